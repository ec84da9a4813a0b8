"""An operator motion as data: what the simulated operator makes a robot's gripper do.

A motion file (``tasks/operator/<task>.yaml``, docs/operator.md) says where the steered
gripper starts, the steps it then makes (minimum-jerk moves to poses relative to scene
objects, grippers or its start; turns about its own axes; holds; gripper open/close
events) and what varies between demonstrations (positions drawn with the seed, a time
scale). :func:`hal.sim.operator.motion_file.read_motion` reads it into these frozen models;
:func:`hal.sim.operator.gripper_path.gripper_path` samples it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PrivateAttr,
    model_validator,
)
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Axis = Literal["x", "y", "z"]
Direction = Literal["+x", "-x", "+y", "-y", "+z", "-z"]
#: the frame name that means the motion's own start position
START = "start"
AXES: tuple[str, ...] = ("x", "y", "z")


class MotionModel(BaseModel):
    """Base of the motion's models: immutable, unknown keys refused, numbers finite."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Place(MotionModel):
    """A position relative to a frame, base-frame axes: ``{frame: bottle, offset: [0, 0, 0.1]}``."""

    frame: str = Field(
        description="a scene object (its centre), a gripper (right_gripper: where it is at "
        "the start of the demonstration) or start (the motion's start position)"
    )
    offset: Vec3 = Field((0.0, 0.0, 0.0), description="added to the frame's position, m")


class Orientation(MotionModel):
    """An explicit gripper orientation in the base frame: exactly one of the fields."""

    axes: dict[Axis, Direction] | None = Field(
        None,
        description="two gripper axes along base axes, e.g. {z: +x, x: +z} (gripper z "
        "forward, x up); the third follows (right-handed)",
    )
    rpy_deg: Vec3 | None = Field(None, description="roll, pitch, yaw in degrees (fixed axes)")
    quaternion: tuple[float, float, float, float] | None = Field(None, description="x, y, z, w")

    @model_validator(mode="after")
    def _one(self) -> Orientation:
        given = [k for k in ("axes", "rpy_deg", "quaternion") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of axes, rpy_deg, quaternion (got {', '.join(given) or 'none'})"
            )
        if self.axes is not None:
            if len(self.axes) != 2:
                raise ValueError(f"axes: name two gripper axes (x, y, z), got {len(self.axes)}")
            if len({d[1] for d in self.axes.values()}) != 2:
                raise ValueError("axes: the two gripper axes must lie along different base axes")
        if self.quaternion is not None and not np.linalg.norm(self.quaternion) > 1e-9:
            raise ValueError("quaternion: must not be zero")
        return self

    def matrix(self) -> FloatArray:
        """(3, 3) rotation matrix (columns: the gripper's axes in the base frame)."""
        if self.rpy_deg is not None:
            return Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
        if self.quaternion is not None:
            return Rotation.from_quat(self.quaternion).as_matrix()
        assert self.axes is not None
        cols: dict[str, FloatArray] = {}
        for axis, direction in self.axes.items():
            v = np.zeros(3)
            v[AXES.index(direction[1])] = 1.0 if direction[0] == "+" else -1.0
            cols[axis] = v
        third = next(x for x in AXES if x not in cols)
        # right-handed: x = y × z, y = z × x, z = x × y
        k = AXES.index(third)
        first, second = AXES[(k + 1) % 3], AXES[(k + 2) % 3]
        cols[third] = np.cross(cols[first], cols[second])
        return np.stack([cols[x] for x in AXES], axis=1) + 0.0  # no negative zeros


class Start(MotionModel):
    """Where the steered gripper is when the demonstration starts."""

    at: Place = Field(description="the start position")
    orientation: Orientation = Field(description="the gripper's orientation at the start")
    holding: str | None = Field(
        None,
        description="a graspable scene object already in the gripper (the scene set-up "
        "grasps it at its centre plus grasp_offset in the start orientation, then moves to "
        "the start)",
    )
    grasp_offset: Vec3 = Field(
        (0.0, 0.0, 0.0),
        description="where the set-up grasps the held object: the gripper's offset from its "
        "centre, base-frame axes, m (a top grasp holds it above its centre)",
    )


class OtherGripper(Start):
    """The gripper the operator does not steer, set up before the demonstration and held
    still there (a handover: the other hand holds the object out, or holds it too)."""

    gripper: str = Field(description="the other gripper, e.g. right_gripper")


class Move(MotionModel):
    """A minimum-jerk move of the gripper to a position (and orientation)."""

    to: Place = Field(description="the goal position")
    duration: PositiveFloat = Field(description="s (stretched by the time scale)")
    orientation: Literal["keep"] | Orientation = Field(
        "keep", description="keep, or the orientation reached at the end (slerp)"
    )
    arrive: dict[Axis, float] = Field(
        {},
        description="per base axis, the fraction of the duration in (0, 1] after which "
        "that coordinate arrives (e.g. {z: 0.6}: rise first)",
    )

    @model_validator(mode="after")
    def _fractions(self) -> Move:
        for axis, f in self.arrive.items():
            if not 0.0 < f <= 1.0:
                raise ValueError(f"arrive.{axis}: expected a fraction in (0, 1], got {f}")
        return self


class Turn(MotionModel):
    """A minimum-jerk rotation of the gripper about one of its own axes, position held."""

    axis: Axis = Field(description="the gripper's own axis: x, y or z")
    deg: float = Field(description="angle, degrees (right-handed about the axis)")
    duration: PositiveFloat = Field(description="s (stretched by the time scale)")


class Grip(MotionModel):
    """The operator presses a gripper's button: ``{action: open, gripper: right_gripper}``
    (the other gripper letting go in a handover)."""

    action: Literal["open", "close"] = Field(description="open or close")
    gripper: str = Field(description="whose gripper, e.g. right_gripper")


class Step(MotionModel):
    """One step: exactly one of move, turn, hold, grip."""

    move: Move | None = None
    turn: Turn | None = None
    hold: PositiveFloat | None = Field(None, description="stand still, s (stretched)")
    grip: Literal["open", "close"] | Grip | None = Field(
        None,
        description="the operator opens or closes the steered gripper here (open, close), "
        "or another one ({action: open, gripper: right_gripper})",
    )

    @model_validator(mode="after")
    def _one(self) -> Step:
        given = [k for k in ("move", "turn", "hold", "grip") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "a step is exactly one of move, turn, hold, grip "
                f"(got {', '.join(given) or 'none'})"
            )
        return self


class Rest(MotionModel):
    """The operator stands still at the start and the end (not stretched by the time scale:
    the teleoperation aligns on the first frames)."""

    before: NonNegativeFloat = Field(0.5, description="s before the first step")
    after: NonNegativeFloat = Field(0.5, description="s after the last step")


class Vary(MotionModel):
    """Per-demonstration variation, drawn with the demonstration's seed."""

    positions: dict[str, tuple[NonNegativeFloat, NonNegativeFloat] | Vec3] = Field(
        {},
        description="name -> +- m along x, y (and z): a scene object (an object held in a "
        "gripper moves the gripper), a gripper (its start position) or start (the "
        "motion's start, after its frame). Drawn uniformly, in the order of the file",
    )
    durations: float = Field(
        0.0, description="+- relative variation of every step's duration (drawn last)"
    )

    @model_validator(mode="after")
    def _fraction(self) -> Vary:
        if not 0.0 <= self.durations < 1.0:
            raise ValueError(f"durations: expected a fraction in [0, 1), got {self.durations}")
        return self


class OperatorMotion(MotionModel):
    """One task's operator motion (a motion file)."""

    version: Literal[1] = Field(description="format version: 1")
    task: str = Field(description="the task (skill) it demonstrates; the file's name")
    seed_stream: NonNegativeInt = Field(
        description="the task's number in the demonstration seeds "
        "(SeedSequence([set seed, seed_stream, index])); a new task takes a free number"
    )
    scene: str = Field(description="the scene file it is performed in, relative to this file")
    robot: str = Field(
        "sim_baxter",
        description="the simulated robot type it is taught on (robot.type: sim_baxter, "
        "sim_panda); its grippers are the ones the motion may steer and name",
    )
    gripper: str = Field(description="the gripper the operator steers, e.g. right_gripper")
    start: Start
    other: OtherGripper | None = Field(
        None,
        description="where the other gripper is set up (its place, orientation and the "
        "object it holds; default: it holds still where the robot has it)",
    )
    rest: Rest = Rest()
    steps: list[Step] = Field(min_length=1, description="what the gripper does, in order")
    vary: Vary = Vary()
    _file: Path | None = PrivateAttr(None)

    def scene_path(self) -> Path:
        """The scene file, resolved against the motion file's folder (read_motion sets it;
        a motion built in memory resolves against the working directory)."""
        base = self._file.parent if self._file is not None else Path(".")
        return (base / self.scene).resolve()

    @property
    def file(self) -> Path | None:
        """The file it was read from (None: a motion built in memory)."""
        return self._file

    @property
    def side(self) -> str:
        """The steered arm: ``right`` for ``right_gripper``."""
        return self.gripper.removesuffix("_gripper")

    def step_frames(self) -> tuple[str, ...]:
        """The frames the steps' moves go to (in order of appearance)."""
        return tuple(dict.fromkeys(s.move.to.frame for s in self.steps if s.move is not None))

    def frames_used(self) -> tuple[str, ...]:
        """Every frame the start and the steps name (in order of appearance)."""
        other = [self.other.at.frame] if self.other is not None else []
        return tuple(dict.fromkeys([self.start.at.frame, *other, *self.step_frames()]))
