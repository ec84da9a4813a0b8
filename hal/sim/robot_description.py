"""A simulated robot declared as data: its model files, arms, grippers, limits and settings.

One YAML file per robot (``hal/sim/robots/<name>.yaml``, read with the project's bounded
safe loader, :mod:`hal.yaml_loader`) becomes a frozen :class:`SimRobotDescription`; the
generic :class:`~hal.sim.sim_robot.SimRobot` is built from it. What a description holds:

* ``model``: the URDF and SRDF, as paths inside an installed distribution's file list
  (``example-robot-data`` by default; never a machine path);
* ``base``: the pose of the URDF's root in the world frame (scene poses are in the world
  frame);
* ``arms``: per arm name (in the order of the configuration vector) its 7 joints, its
  home configuration, optional narrower limits than the URDF's, and its gripper (the
  frame at the fingertip centre, the finger joints, stroke and speed), and how an
  operator's hand steers it in teleoperation (``teleop``: the hand, the shoulder frame
  the Cartesian scaling is about, the workspace box, whether joint mapping applies);
* ``control``: the control modes the arms accept, the velocity-command timeout and the
  position mode's default speed ratio;
* ``collision``: whether motions are checked by default, and the joints never commanded
  (their geometry counts as static, like the base's).

See docs/hal.md, "Adding a robot".
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from hal.arm import ControlMode
from hal.exceptions import HalError

Vec3 = tuple[float, float, float]
Joints7 = tuple[float, float, float, float, float, float, float]

#: folder of the framework's own robot descriptions
ROBOTS_DIR = Path(__file__).parent / "robots"


class RobotDescriptionError(HalError):
    """A robot description file that cannot be read or is not valid (names file and field)."""


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class ModelSpec(_Frozen):
    """Where the robot's URDF and SRDF are: paths inside an installed distribution."""

    distribution: str = Field(
        "example-robot-data", description="installed distribution holding the files"
    )
    urdf: str = Field(description="path ending of the URDF in the distribution's file list")
    srdf: str = Field(description="path ending of the SRDF (disabled collision pairs)")


class BaseSpec(_Frozen):
    """The pose of the URDF's root link in the world frame."""

    position: Vec3 = Field((0.0, 0.0, 0.0), description="m")
    rpy_deg: Vec3 = Field((0.0, 0.0, 0.0), description="roll, pitch, yaw in degrees (fixed axes)")


class LimitsSpec(_Frozen):
    """Limits narrower than the URDF's (each None: the URDF's); they may not widen them."""

    lower: Joints7 | None = Field(None, description="lower joint limits, rad")
    upper: Joints7 | None = Field(None, description="upper joint limits, rad")
    velocity: Joints7 | None = Field(None, description="joint speed limits, rad/s")


class GripperSpec(_Frozen):
    """A parallel gripper: its frame, its fingers and how fast they move."""

    frame: str = Field(
        description="URDF frame at the fingertip centre; the robot names it <arm>_gripper"
    )
    finger_joints: Annotated[tuple[str, ...], Field(min_length=1, max_length=4)] = Field(
        description="the finger joints; each at width w is at w / max_width of its upper limit"
    )
    max_width: float = Field(gt=0.0, le=0.5, description="finger distance fully open, m")
    speed: float = Field(gt=0.0, le=1.0, description="finger-distance rate, m/s")
    radial_tolerance: float = Field(
        0.025, gt=0.0, le=0.1, description="how far off the frame's origin an object is grasped, m"
    )


Interval = tuple[float, float]


class TeleopSpec(_Frozen):
    """How the operator's hand steers one arm (Cartesian teleoperation, METHOD §3)."""

    hand: Literal["left", "right"] = Field(description="the operator's hand that steers it")
    shoulder: str = Field(
        description="URDF frame whose origin at the zero configuration is the robot's "
        "shoulder: the wrist is scaled about it"
    )
    arm_length: float | None = Field(
        None,
        gt=0.0,
        le=3.0,
        description="R_arm, shoulder to gripper at full stretch, m (None: measured at the "
        "zero configuration)",
    )
    workspace: tuple[Interval, Interval, Interval] = Field(
        description="the saturation box, base frame, m: [[x_min, x_max], [y_min, y_max], "
        "[z_min, z_max]]"
    )
    joint_mapping: bool = Field(
        False,
        description="the operator's joint angles map onto its joints (METHOD §4: Baxter's "
        "S/E/W joints only)",
    )

    @model_validator(mode="after")
    def _ordered(self) -> TeleopSpec:
        for axis, (lo, hi) in zip("xyz", self.workspace, strict=True):
            if not lo < hi:
                raise ValueError(f"workspace {axis}: expected [min, max] with min < max")
        return self


class ArmSpec(_Frozen):
    """One 7-DoF arm."""

    joints: Annotated[tuple[str, ...], Field(min_length=7, max_length=7)] = Field(
        description="the arm's joints, base to tip"
    )
    home: Joints7 = Field(description="start joint positions, rad")
    limits: LimitsSpec = Field(LimitsSpec(), description="narrower limits than the URDF's")
    gripper: GripperSpec | None = Field(None, description="its gripper (None: no gripper)")
    teleop: TeleopSpec | None = Field(None, description="its teleoperation (None: not taught)")


class ControlSpec(_Frozen):
    """How the arms' motor controller takes commands."""

    modes: Annotated[tuple[ControlMode, ...], Field(min_length=1)] = Field(
        tuple(ControlMode), description="control modes the arms accept"
    )
    velocity_timeout: float = Field(
        0.2, gt=0.0, le=5.0, description="default s after which a velocity command stops"
    )
    position_speed: float = Field(
        0.3, gt=0.0, le=1.0, description="position mode speed, fraction of the limits"
    )

    @model_validator(mode="after")
    def _holds_in_position_mode(self) -> ControlSpec:
        if ControlMode.POSITION not in self.modes:
            raise ValueError("modes must include position (a stopped arm holds in it)")
        return self


class CollisionSpec(_Frozen):
    """Collision settings."""

    check: bool = Field(True, description="refuse colliding motions by default")
    static_joints: tuple[str, ...] = Field(
        (), description="joints never commanded: their links count as static (like the base)"
    )


class SimRobotDescription(_Frozen):
    """A simulated robot (one file of ``hal/sim/robots``)."""

    name: str = Field(description="the robot's name (in messages)")
    description: str = Field("", description="what the robot is")
    model: ModelSpec
    base: BaseSpec = Field(BaseSpec(), description="root pose in the world frame")
    arms: Annotated[dict[str, ArmSpec], Field(min_length=1)] = Field(
        description="arms by name, in the order of the configuration vector"
    )
    control: ControlSpec = Field(ControlSpec(), description="the motor controller")
    collision: CollisionSpec = Field(CollisionSpec(), description="collision settings")

    @model_validator(mode="after")
    def _distinct_joints(self) -> SimRobotDescription:
        seen: dict[str, str] = {}
        for arm, spec in self.arms.items():
            if not arm.isidentifier():
                raise ValueError(f"arm name {arm!r} must be an identifier (letters, digits, _)")
            fingers = spec.gripper.finger_joints if spec.gripper is not None else ()
            for joint in (*spec.joints, *fingers):
                if joint in seen:
                    raise ValueError(f"joint {joint!r} belongs to arms {seen[joint]} and {arm}")
                seen[joint] = arm
        hands = [(a, s.teleop.hand) for a, s in self.arms.items() if s.teleop is not None]
        for i, (arm, hand) in enumerate(hands):
            other = next((a for a, h in hands[:i] if h == hand), None)
            if other is not None:
                raise ValueError(f"arms {other} and {arm} are both steered by the {hand} hand")
        return self

    @property
    def arm_names(self) -> tuple[str, ...]:
        return tuple(self.arms)

    @property
    def gripper_arms(self) -> tuple[str, ...]:
        """The arms that have a gripper."""
        return tuple(a for a, s in self.arms.items() if s.gripper is not None)

    @property
    def teleop_arms(self) -> dict[str, TeleopSpec]:
        """The arms an operator can teach, with their teleoperation (in arm order)."""
        return {a: s.teleop for a, s in self.arms.items() if s.teleop is not None}

    @property
    def key(self) -> str:
        """The description as JSON text (hashable: caches key on it)."""
        return self.model_dump_json()


def read_description(path: str | Path) -> SimRobotDescription:
    """A robot description file (YAML, the bounded safe loader), validated.

    Raises:
        RobotDescriptionError: the file is missing, not YAML or not a valid description
            (the message names the file, the field and the error).
    """
    import yaml

    from hal.yaml_loader import InputFileError, load_yaml, read_limited

    path = Path(path)
    try:
        data = load_yaml(read_limited(path, what="robot description").decode("utf-8"))
        return SimRobotDescription.model_validate(data)
    except (InputFileError, OSError, UnicodeDecodeError) as err:
        raise RobotDescriptionError(f"{path}: cannot read the robot description: {err}") from err
    except yaml.YAMLError as err:
        raise RobotDescriptionError(f"{path}: not YAML: {err}") from err
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top level)"
        raise RobotDescriptionError(f"{path}: field {where}: {first['msg']}") from err


@lru_cache(maxsize=16)
def builtin_description(name: str) -> SimRobotDescription:
    """The framework's description ``hal/sim/robots/<name>.yaml``.

    Raises:
        RobotDescriptionError: no such description (the message lists them), or invalid.
    """
    path = ROBOTS_DIR / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in ROBOTS_DIR.glob("*.yaml"))) or "none"
        raise RobotDescriptionError(f"no robot description {name!r}; known: {known}")
    return read_description(path)
