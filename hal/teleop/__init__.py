"""Teleoperation: filtering, calibration, Cartesian and joint-mapping teleop, teaching."""

from hal.teleop.calibration import ArmCalibration, Calibration, CalibrationError, calibrate
from hal.teleop.cartesian import CartesianConfig, CartesianTeleop
from hal.teleop.filters import FilterBank, PoseFilter
from hal.teleop.joint_mapping import JointMappingConfig, JointMappingTeleop
from hal.teleop.saturation import SaturationConfig, TickTarget
from hal.teleop.session_report import ArmReport, SessionReport
from hal.teleop.teach import TeachResult, teach

__all__ = [
    "ArmCalibration",
    "ArmReport",
    "Calibration",
    "CalibrationError",
    "CartesianConfig",
    "CartesianTeleop",
    "FilterBank",
    "JointMappingConfig",
    "JointMappingTeleop",
    "PoseFilter",
    "SaturationConfig",
    "SessionReport",
    "TeachResult",
    "TickTarget",
    "calibrate",
    "teach",
]
