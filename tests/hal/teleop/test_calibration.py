"""Calibration recovers the operator's shoulders, misalignment and arm length (METHOD §2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.mocap import write_session_mcap
from hal.mocap.session import MocapSession
from hal.sim.human_operator import HumanOperator, OperatorConfig, RobotReference
from hal.sim.operator.faults import TrackerFaults
from hal.teleop import CalibrationError, calibrate
from hal.teleop.cli import main

CLEAN = OperatorConfig(faults=TrackerFaults.none())


def angle_deg(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(np.degrees((Rotation.from_quat(q1).inv() * Rotation.from_quat(q2)).magnitude()))


@pytest.mark.parametrize("config", [CLEAN, OperatorConfig()], ids=["noise-free", "faulty"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_shoulder_misalignment_and_arm_length(
    reference: RobotReference, config: OperatorConfig, seed: int
) -> None:
    op = HumanOperator(reference, seed, config)
    cal = calibrate(op.calibration_session())
    for side, arm in op.arms.items():
        assert np.linalg.norm(cal[side].shoulder - arm.shoulder) < 0.01
        assert angle_deg(cal[side].misalignment, arm.misalignment_rotation.as_quat()) < 1.0
        assert abs(cal[side].arm_length - arm.length) < 0.01


def test_noise_free_calibration_is_exact_to_a_millimetre(reference: RobotReference) -> None:
    op = HumanOperator(reference, 5, CLEAN)
    cal = calibrate(op.calibration_session())
    for side, arm in op.arms.items():
        assert np.linalg.norm(cal[side].shoulder - arm.shoulder) < 1e-3


def test_shoulder_rule_is_configurable_per_axis(reference: RobotReference) -> None:
    op = HumanOperator(reference, 0, CLEAN)
    # a rule that puts the shoulder off makes the straight arm read bent: allow it here
    cal = calibrate(
        op.calibration_session(),
        rules={"right": ("mean", "max", "max")},
        max_elbow_bend_deg=90.0,
    )
    assert cal["right"].shoulder[1] > op.arms["right"].shoulder[1] + 0.1  # forward pose
    with pytest.raises(ValueError, match="allowed: mean, median, min, max"):
        calibrate(op.calibration_session(), rules={"right": ("avg", "min", "max")})


def test_operator_who_never_raises_the_arm_fails_calibration(reference: RobotReference) -> None:
    session = HumanOperator(reference, 0, CLEAN).calibration_session()
    still = session.slice(7.5, 9.0)
    with pytest.raises(CalibrationError, match=r"object 'elbow_left' moved .* 'upper limb down'"):
        calibrate(still, shoulder_window=(0.0, 1.5), straight_window=(0.0, 1.5))


def test_missing_object_fails_calibration_naming_it(reference: RobotReference) -> None:
    session = HumanOperator(reference, 0, CLEAN).calibration_session()
    poses = {k: v for k, v in session.poses.items() if k != "wrist_right"}
    broken = MocapSession("cal.mcap", session.rate_hz, poses, session.metadata)
    with pytest.raises(
        CalibrationError, match=r"cal\.mcap: missing tracked object\(s\) 'wrist_right'"
    ):
        calibrate(broken)


def test_mostly_invisible_elbow_fails_calibration(reference: RobotReference) -> None:
    session = HumanOperator(reference, 0, CLEAN).calibration_session()
    session.poses["elbow_right"][100:700] = np.nan
    with pytest.raises(CalibrationError, match=r"right arm: objects 'elbow_right'.* seen in only"):
        calibrate(session)


def test_cli_records_nothing_when_calibration_fails(
    reference: RobotReference, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    op = HumanOperator(reference, 0)
    task = op.task_session("grasp_bottle")[0]
    cal_file = write_session_mcap(tmp_path / "cal.mcap", task)  # no calibration poses in it
    task_file = write_session_mcap(tmp_path / "task.mcap", task)
    out = tmp_path / "demo.mcap"
    code = main(
        ["teach", "--calibration", str(cal_file), "--session", str(task_file), "--out", str(out)]
    )
    assert code == 2
    assert not out.exists()
    assert "cal.mcap: no 'shoulder' calibration window" in capsys.readouterr().err
