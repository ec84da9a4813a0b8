"""The task file as frozen pydantic models (``extra="forbid"``): plain data, no code.

A task file names a robot and its world, the skills (by registry type, with their
demonstrations and parameters), the states of the job (skill, arm, declarative goal,
tolerances, timeout, gripper actions, success checks, monitors, the outcome -> next map,
retries), the initial state, the final outcomes and the logging options. Units: metres,
degrees (``*_deg``), seconds, ml.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    field_validator,
)

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Joints7 = tuple[float, float, float, float, float, float, float]
Side = Literal["left", "right"]
#: where a goal's position or orientation comes from: a world object, a gripper, or the
#: pose of the state's own arm when the state was entered.
Source = Literal["bottle", "glass", "table", "left_gripper", "right_gripper", "entry"]
#: outcomes a state can end with (the triggers of the state machine).
Outcome = Literal[
    "succeeded",
    "timeout",
    "collision",
    "check_failed",
    "dropped",
    "tracking_error",
    "skill_error",
    "retries_exhausted",
]
OUTCOMES: tuple[str, ...] = Outcome.__args__  # type: ignore[attr-defined]
#: the target that re-enters the same state (counted against ``retries``).
RETRY = "retry"


class Frozen(BaseModel):
    """Base of every task-file model: immutable, unknown keys rejected, numbers finite
    (YAML's ``.nan`` and ``.inf`` are refused: a NaN goal or an infinite timeout would
    only fail, or never end, at run time)."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", populate_by_name=True, allow_inf_nan=False
    )


class BottleSpec(Frozen):
    """The bottle standing on the table; ``range`` (m, +-) is drawn with ``--seed``."""

    xy: Vec2 = (0.75, -0.40)
    yaw_deg: float = 0.0
    range: tuple[NonNegativeFloat, NonNegativeFloat] = (0.0, 0.0)


class GlassSpec(Frozen):
    """The glass held by the left gripper; ``range`` (m, +-) moves the left gripper."""

    range: tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat] = (0.0, 0.0, 0.0)


class WorldSpec(Frozen):
    """The simulated world."""

    bottle: BottleSpec = BottleSpec()
    glass: GlassSpec = GlassSpec()
    liquid_ml: PositiveFloat = 200.0


class Workspace(Frozen):
    """Axis-aligned box (base frame, m) every goal position must lie in."""

    min: Vec3 = (0.25, -0.95, -0.30)
    max: Vec3 = (1.20, 0.95, 0.80)


class MocapSpec(Frozen):
    """The mocap replay device of a teaching task: recorded sessions (MCAP or Vicon CSV,
    relative to the task file). ``scene_from_session``: place the bottle, the glass and the
    right arm as the task session's metadata says (the scene the operator saw)."""

    calibration: str
    session: str
    scene_from_session: bool = True


class RobotSpec(Frozen):
    """The robot: the simulated Baxter and its world.

    ``collision_every``: check collisions every n-th control step (1: every step).
    """

    type: Literal["sim_baxter"] = "sim_baxter"
    rate_hz: Annotated[float, Field(gt=0.0, le=1000.0)] = 100.0
    check_collisions: bool = True
    collision_every: Annotated[int, Field(ge=1, le=10)] = 1
    q_left: Joints7 | None = None
    q_right: Joints7 | None = None
    world: WorldSpec = WorldSpec()
    workspace: Workspace = Workspace()
    mocap: MocapSpec | None = None


class SkillSpec(Frozen):
    """A skill: a registry type trained on demonstration files (globs, relative to the
    task file) with constructor parameters."""

    type: str = "gmr_dmp"
    demos: Annotated[list[str], Field(min_length=1)]
    params: dict[str, int | float | str | bool | None] = {}


class Rotation(Frozen):
    """A rotation by ``deg`` about ``axis`` of the world frame or of the tool frame."""

    axis: Literal["x", "y", "z"]
    deg: float
    frame: Literal["world", "tool"] = "tool"


class GoalSpec(Frozen):
    """A goal pose, resolved from the world and the HAL at run time.

    Position: ``from``'s position plus ``offset`` (in world axes, or in the source's own
    axes with ``offset_frame: source``). Orientation: ``orientation_from``'s orientation
    (default: ``from``'s), then each ``rotate`` in order (world: ``R <- Rot R``; tool:
    ``R <- R Rot``). With ``follow`` the goal is re-resolved during the motion (e.g. when
    the glass arm moves).
    """

    source: Source = Field(alias="from")
    offset: Vec3 = (0.0, 0.0, 0.0)
    offset_frame: Literal["world", "source"] = "world"
    orientation_from: Source | None = None
    rotate: list[Rotation] = []
    follow: bool = True

    @field_validator("rotate", mode="before")
    @classmethod
    def _one_or_many(cls, value: object) -> object:
        return [value] if isinstance(value, dict) else value


class TeachSpec(Frozen):
    """Teach by teleoperation: calibrate from ``robot.mocap.calibration``, then teleoperate
    the state's arm from ``robot.mocap.session`` while recording; the demonstration is
    written to ``record`` (relative to the task file)."""

    mode: Literal["cartesian", "joint_mapping"] = "cartesian"
    record: str
    align: bool = True


class Tolerances(Frozen):
    """When the goal counts as reached."""

    position_m: PositiveFloat = 0.01
    orientation_deg: PositiveFloat = 3.0
    speed_m_s: PositiveFloat = 0.03


class GripperAction(Frozen):
    """Open or close a gripper (default: the state's arm); ``wait`` until it stops."""

    gripper: Literal["open", "close"]
    side: Side | None = None
    wait: bool = True


class HoldingCheck(Frozen):
    """Success needs the gripper (default: the state's arm) to hold ``object``."""

    check: Literal["holding"]
    object: str
    side: Side | None = None


class PouredCheck(Frozen):
    """Success needs at least ``min_ml`` in the glass."""

    check: Literal["poured"]
    min_ml: NonNegativeFloat


class SpilledCheck(Frozen):
    """Success needs the spilled liquid to stay at or below ``max_fraction`` of the start."""

    check: Literal["spilled"]
    max_fraction: Annotated[float, Field(ge=0.0, le=1.0)]


Check = Annotated[HoldingCheck | PouredCheck | SpilledCheck, Field(discriminator="check")]


class Monitors(Frozen):
    """Conditions watched every tick while the state runs (each ends it with an outcome).

    ``holding``: the object must stay in the arm's gripper (else ``dropped``);
    ``max_tracking_error_m``: distance between the skill's reference and the gripper
    (else ``tracking_error``); collisions (``collision``) and a skill returning NaN
    (``skill_error``) are always monitored.
    """

    holding: str | None = None
    max_tracking_error_m: PositiveFloat = 0.15


class StateSpec(Frozen):
    """One state of the job."""

    description: str = ""
    skill: str | None = None
    teach: TeachSpec | None = None
    arm: Side = "right"
    goal: GoalSpec | None = None
    tolerances: Tolerances = Tolerances()
    timeout: PositiveFloat = 30.0
    dwell: NonNegativeFloat = 0.0
    on_enter: list[GripperAction] = []
    on_exit: list[GripperAction] = []
    checks: list[Check] = []
    monitors: Monitors = Monitors()
    retries: NonNegativeInt = 0
    on: dict[Outcome, str] = {}


class LoggingSpec(Frozen):
    """MCAP logging options (rates in Hz, each at most the control rate).

    ``telemetry_hz``: joint states, gripper poses, task status; ``world_hz``: objects,
    liquid, grippers; ``links_hz``: every link's transform (0: none).
    """

    dir: str = "logs"
    telemetry_hz: PositiveFloat = 100.0
    links_hz: NonNegativeFloat = 10.0
    world_hz: PositiveFloat = 20.0
    flush_s: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    chunk_kib: Annotated[int, Field(ge=16, le=65536)] = 1024


class TaskFile(Frozen):
    """A whole task file (``version: 1``)."""

    version: Literal[1]
    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    robot: RobotSpec = RobotSpec()
    skills: dict[str, SkillSpec] = {}
    models_dir: str = "models"
    states: Annotated[dict[str, StateSpec], Field(min_length=1)]
    initial: str
    final: Annotated[dict[str, Literal["success", "failure"]], Field(min_length=1)]
    logging: LoggingSpec = LoggingSpec()
