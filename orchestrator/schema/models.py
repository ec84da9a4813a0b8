"""The task file as frozen pydantic models (``extra="forbid"``): plain data, no code.

A task file names a robot (a registered ``robot.type`` with its parameters), its scene
(objects as data, :mod:`hal.scene`), the skills (by registry type, with their
demonstrations and parameters), the states of the job (per moving arm a skill and a
declarative goal; tolerances, timeout, gripper actions, checks, monitors, the outcome ->
next map, retries), the initial state, the final outcomes and the logging options.
Checks, monitors, robots, skill types and world plug-ins are plug-ins: the models for
their entries are made from the registered plug-ins' parameter models
(:mod:`orchestrator.schema.plugins`), so ``run-task --schema`` describes every parameter
and a bad one is reported at its own field. Units: metres, degrees (``*_deg``), seconds,
ml.

Every duration, rate and count is bounded, so that no value makes a job run for ever or
fill the disk: a state's ``timeout`` at most :data:`MAX_TIMEOUT_S`, its ``dwell`` at most
:data:`MAX_DWELL_S`, ``retries`` at most :data:`MAX_RETRIES`; the log's rates at most the
robot's control rate, its size at most ``logging.max_mb``. A number field never takes a
boolean (pydantic would read ``true`` as 1): :class:`TaskFile` refuses one anywhere in
the file, the plug-ins' and the scene's fields included.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ModelWrapValidatorHandler,
    PositiveFloat,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from hal.robot import ROBOTS, RobotParams
from hal.scene import PluginSpec, SceneSpec
from hal.sim.world_plugin import WORLD_PLUGINS
from orchestrator.check import CHECKS
from orchestrator.monitor import MONITORS
from orchestrator.references import ArmRef, FrameRef
from orchestrator.schema.plugins import kept_as, keyed, tagged_union
from skills.registry import SKILLS, params_model

Vec3 = tuple[float, float, float]
#: outcomes every state can end with, whatever its checks and monitors (the triggers of
#: the state machine; checks and monitors add their own, e.g. ``dropped``)
CORE_OUTCOMES: tuple[str, ...] = (
    "succeeded",
    "timeout",
    "check_failed",
    "skill_error",
    "outside_contract",
    "retries_exhausted",
)
#: the target that re-enters the same state (counted against ``retries``).
RETRY = "retry"
#: longest ``timeout`` of a state, s (an hour: a teaching session is minutes)
MAX_TIMEOUT_S = 3600.0
#: longest ``dwell`` of a state, s
MAX_DWELL_S = 600.0
#: most ``retries`` of a state
MAX_RETRIES = 100
#: highest rate of a log stream, Hz (the highest control rate, ``robot.rate_hz``)
MAX_LOG_HZ = 1000.0
#: largest ``logging.max_mb`` (a terabyte)
MAX_LOG_MB = 1e6


def known_outcomes() -> tuple[str, ...]:
    """Every outcome a state may end with: the core ones and those of every registered
    check and monitor, in that order."""
    out = list(CORE_OUTCOMES)
    for registry in (CHECKS, MONITORS):
        for _, plugin in registry.items():
            out += [o for o in plugin.outcomes if o not in out]
    return tuple(out)


class Frozen(BaseModel):
    """Base of every task-file model: immutable, unknown keys rejected, numbers finite
    (YAML's ``.nan`` and ``.inf`` are refused: a NaN goal or an infinite timeout would
    only fail, or never end, at run time)."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", populate_by_name=True, allow_inf_nan=False
    )


class Workspace(Frozen):
    """Axis-aligned box (base frame, m) every goal position must lie in."""

    min: Vec3 = Field((0.25, -0.95, -0.30), description="lower corner, m")
    max: Vec3 = Field((1.20, 0.95, 0.80), description="upper corner, m")

    @model_validator(mode="after")
    def _ordered(self) -> Workspace:
        if any(lo >= hi for lo, hi in zip(self.min, self.max)):
            raise ValueError(
                f"min {list(self.min)} must be below max {list(self.max)} on every axis"
            )
        return self


class MocapSpec(Frozen):
    """The mocap replay device of a teaching task: recorded sessions (MCAP, Vicon CSV or,
    with a ``mapping``, ROS 2 bags; relative to the task file). ``scene_from_session``:
    place the objects and the arms as the task session's metadata says (the scene the
    operator saw)."""

    calibration: str | dict[str, dict[str, Any]] = Field(
        description="the calibration session (straight arms), or an explicit calibration: "
        "{left|right: {shoulder: [x, y, z] m in the body frame, arm_length: m, "
        "misalignment: [x, y, z, w] (optional, default identity)}}"
    )
    session: str = Field(description="the task session to teleoperate from")
    scene_from_session: bool = Field(True, description="set the scene up from the session")
    mapping: str | None = Field(
        None,
        description="mapping file of outside recordings (ROS 2 bags: which topic is which "
        "tracked object; docs/mocap_import.md), relative to the task file",
    )


class RobotCommon(Frozen):
    """Keys of the ``robot:`` block every robot type takes (the framework's)."""

    workspace: Workspace = Field(Workspace(), description="where goals may lie")
    mocap: MocapSpec | None = Field(None, description="mocap sessions of a teaching task")
    avoid_obstacles: bool = Field(
        True,
        description="skills' motions slide along the scene's collision geometry near it "
        "instead of being refused (the robot's collision distance; docs/orchestrator.md)",
    )


if TYPE_CHECKING:

    class RobotSpec(RobotParams, RobotCommon):  # the union of the registered robots
        type: str

    class CheckSpec(BaseModel):
        check: str

    class MonitorsSpec(BaseModel):
        pass
else:
    RobotSpec = tagged_union(ROBOTS, "type", "Robot", RobotCommon)
    CheckSpec = tagged_union(CHECKS, "check", "Check")
    MonitorsSpec = keyed(
        MONITORS,
        "Monitors",
        "Conditions watched every tick while the state runs, by monitor name (each ends "
        "it with its outcome). collision and tracking_error watch every moving state "
        "unless set here.",
    )


def default_robot() -> Any:
    """The robot block when a task file has none: the simulated Baxter."""
    from pydantic import TypeAdapter

    return TypeAdapter(RobotSpec).validate_python({"type": "sim_baxter"})


class ContractSpec(Frozen):
    """How far outside its demonstrations a skill may be asked to go (in demonstration
    spreads: :mod:`skills.contract`): past ``warn`` the run and ``--validate`` warn, past
    ``refuse`` the state ends with the outcome ``outside_contract`` before it moves."""

    warn: PositiveFloat = Field(4.0, description="warn past this many spreads")
    refuse: PositiveFloat | None = Field(
        None, description="refuse past this many spreads (null: never)"
    )

    @model_validator(mode="after")
    def _ordered(self) -> ContractSpec:
        if self.refuse is not None and self.refuse < self.warn:
            raise ValueError(
                f"expected refuse >= warn, got refuse {self.refuse} < warn {self.warn}"
            )
        return self


#: the skill type of a skill that names none
DEFAULT_SKILL_TYPE = "gmr_dmp"
#: the parameters of a skill type without a parameter model: scalars by name
OpenParams = dict[str, int | float | str | bool | None]


class SkillCommon(Frozen):
    """Keys of a skill every skill type takes (the framework's)."""

    demos: Annotated[
        list[str],
        Field(min_length=1, max_length=100, description="demonstration file globs (1 to 100)"),
    ]
    contract: ContractSpec = Field(
        ContractSpec(), description="limits on requests outside the demonstrated region"
    )


class SkillSpec(SkillCommon):
    """A skill: a registry type trained on demonstration files (globs, relative to the
    task file) with constructor parameters.

    In a task file a skill is checked against its type's parameter model
    (:func:`skills.registry.params_model`; ``SkillEntry``), then kept as this model with
    ``params`` as written: what :func:`skills.create_skill` is given."""

    type: str = Field(DEFAULT_SKILL_TYPE, description="registered skill type")
    params: OpenParams = Field({}, description="the skill type's constructor parameters")


def _skill_params(skill_type: str) -> Any:
    return params_model(skill_type) or OpenParams


if TYPE_CHECKING:
    SkillEntry = SkillSpec
    WorldPluginEntry = PluginSpec
else:
    #: a skill of a task file: by ``type``, its parameters as its type's model has them
    SkillEntry = kept_as(
        SkillSpec,
        tagged_union(
            SKILLS,
            "type",
            "Skill",
            SkillCommon,
            params_in="params",
            params_of=_skill_params,
            default=DEFAULT_SKILL_TYPE,
        ),
        "type",
        SKILLS.names(),
        DEFAULT_SKILL_TYPE,
        raw="params",
    )
    #: a world plug-in of the scene: by ``plugin``, with its parameters beside it
    WorldPluginEntry = kept_as(
        PluginSpec,
        tagged_union(WORLD_PLUGINS, "plugin", "WorldPlugin"),
        "plugin",
        WORLD_PLUGINS.names(),
    )


class TaskScene(SceneSpec):
    """The scene of a task file (:class:`hal.scene.SceneSpec`), each world plug-in
    checked against its registered parameter model."""

    plugins: list[WorldPluginEntry] = Field(
        [], description="world plug-ins: [{plugin: NAME, ...its parameters}]"
    )


class Rotation(Frozen):
    """A rotation by ``deg`` about ``axis`` of the world frame or of the tool frame."""

    axis: Literal["x", "y", "z"] = Field(description="rotation axis")
    deg: float = Field(description="angle in degrees")
    frame: Literal["world", "tool"] = Field(
        "tool", description="world: R <- Rot R; tool: R <- R Rot"
    )


class GoalSpec(Frozen):
    """A goal pose, resolved from the robot's snapshot at run time.

    Position: ``from``'s position plus ``offset`` (in world axes, or in the source's own
    axes with ``offset_frame: source``). Orientation: ``orientation_from``'s orientation
    (default: ``from``'s), then each ``rotate`` in order (world: ``R <- Rot R``; tool:
    ``R <- R Rot``). A source is a scene object, a robot frame (``left_gripper``, a link)
    or ``entry`` (the moving arm's gripper at the state's entry). With ``follow`` the
    goal is re-resolved during the motion (e.g. when the glass arm moves). With
    ``free_yaw_deg`` the orientation may turn about the world z axis by up to that many
    degrees either way (an upright object symmetric about its axis, a bottle grasped from
    any side): where the arm cannot reach the goal unturned, or only in collision, the
    smallest turn it reaches free is taken (:mod:`orchestrator.goal_yaw`).
    """

    source: FrameRef = Field(alias="from", description="object, robot frame or entry")
    offset: Vec3 = Field((0.0, 0.0, 0.0), description="added to the source's position, m")
    offset_frame: Literal["world", "source"] = Field("world", description="axes of offset")
    orientation_from: FrameRef | None = Field(None, description="default: from")
    rotate: list[Rotation] = Field([], description="rotations applied in order")
    follow: bool = Field(True, description="re-resolve while moving")
    free_yaw_deg: float = Field(
        0.0,
        ge=0.0,
        le=180.0,
        description="the orientation may turn about world z by up to this, degrees (0-180)",
    )

    @field_validator("rotate", mode="before")
    @classmethod
    def _one_or_many(cls, value: object) -> object:
        return [value] if isinstance(value, dict) else value


class TeachSpec(Frozen):
    """Teach by teleoperation: calibrate from ``robot.mocap.calibration``, then teleoperate
    the state's arm from ``robot.mocap.session`` while recording; the demonstration is
    written to ``record`` (relative to the task file)."""

    mode: Literal["cartesian", "joint_mapping"] = Field("cartesian", description="mapping")
    record: str = Field(description="demonstration file to write")
    align: bool = Field(True, description="align the arm with the operator first")


class Tolerances(Frozen):
    """When the goal counts as reached."""

    position_m: PositiveFloat = Field(0.01, description="distance to the goal, m")
    orientation_deg: float = Field(
        3.0, gt=0.0, le=180.0, description="angle to the goal, degrees (0 to 180)"
    )
    speed_m_s: PositiveFloat = Field(0.03, description="gripper speed, m/s")


class MotionSpec(Frozen):
    """One arm's motion in a state: its skill (optional: without one the arm servos to
    the goal) toward a declarative goal."""

    skill: str | None = Field(None, description="a skill of the task file")
    goal: GoalSpec = Field(description="where the arm's gripper goes")
    tolerances: Tolerances = Field(Tolerances(), description="when the goal is reached")


class GripperAction(Frozen):
    """Open or close a gripper (default: the state's arm); ``wait`` until it stops."""

    gripper: Literal["open", "close"] = Field(description="open or close")
    arm: ArmRef | None = Field(None, description="whose gripper (default: the state's arm)")
    wait: bool = Field(True, description="wait until the fingers stop")


class StateSpec(Frozen):
    """One state of the job.

    A state moves one arm (``arm`` with ``skill``, ``goal``, ``tolerances``) or several at
    once (``motions``: per arm name a skill, goal and tolerances); it ends when every
    motion has reached its goal (and dwelt), its exit actions are done and its checks
    pass, or earlier with a monitor's outcome or ``timeout``.
    """

    description: str = Field("", description="what the state does")
    arm: ArmRef | None = Field(None, description="the arm the state moves (one motion)")
    skill: str | None = Field(None, description="the skill moving it")
    goal: GoalSpec | None = Field(None, description="where its gripper goes")
    tolerances: Tolerances = Field(Tolerances(), description="when the goal is reached")
    motions: dict[str, MotionSpec] = Field({}, description="several arms at once: per arm")
    teach: TeachSpec | None = Field(None, description="teach by teleoperation instead")
    timeout: float = Field(
        30.0,
        gt=0.0,
        le=MAX_TIMEOUT_S,
        description=f"longest time in the state, s (0 < timeout <= {MAX_TIMEOUT_S:g})",
    )
    dwell: float = Field(
        0.0,
        ge=0.0,
        le=MAX_DWELL_S,
        description=f"time held at the goal, s (0 <= dwell <= {MAX_DWELL_S:g})",
    )
    on_enter: list[GripperAction] = Field([], description="gripper actions at entry")
    on_exit: list[GripperAction] = Field([], description="gripper actions before checks")
    checks: list[CheckSpec] = Field([], description="what must hold for success")
    monitors: MonitorsSpec = Field(
        default_factory=lambda: MonitorsSpec(), description="watched every tick"
    )
    retries: int = Field(
        0,
        ge=0,
        le=MAX_RETRIES,
        description=f"re-entries allowed by on: retry (0 to {MAX_RETRIES})",
    )
    on: dict[str, str] = Field({}, description="outcome -> next state, final or retry")

    @model_validator(mode="after")
    def _one_form(self) -> StateSpec:
        if self.motions and (
            self.skill is not None or self.goal is not None or self.arm is not None
        ):
            raise ValueError("give motions, or arm with skill and goal, not both")
        return self

    def motion_list(self) -> list[tuple[str, MotionSpec]]:
        """The state's motions as (arm, motion) pairs (empty: it moves no arm)."""
        if self.motions:
            return list(self.motions.items())
        if self.goal is not None and self.arm is not None:
            return [
                (self.arm, MotionSpec(skill=self.skill, goal=self.goal, tolerances=self.tolerances))
            ]
        return []

    def arms(self) -> tuple[str, ...]:
        """The arms the state concerns: its motions' (or its ``arm``)."""
        if self.motions:
            return tuple(self.motions)
        return (self.arm,) if self.arm is not None else ()


class LoggingSpec(Frozen):
    """MCAP logging options (rates in Hz, each at most the control rate ``robot.rate_hz``:
    :class:`TaskFile` checks it).

    ``telemetry_hz``: joint states, gripper poses, task status; ``world_hz``: objects,
    containers, grippers; ``links_hz``: every link's transform (0: none). ``max_mb``: the
    largest log; reaching it ends the run (``log_full``), the log finished and readable.
    """

    dir: str = Field("logs", description="folder of the logs (relative to the task file)")
    telemetry_hz: float = Field(
        100.0,
        gt=0.0,
        le=MAX_LOG_HZ,
        description="joint states, poses, status, Hz (0 < telemetry_hz <= robot.rate_hz)",
    )
    links_hz: float = Field(
        10.0,
        ge=0.0,
        le=MAX_LOG_HZ,
        description="link transforms (/tf), Hz (0: none; at most robot.rate_hz)",
    )
    world_hz: float = Field(
        20.0,
        gt=0.0,
        le=MAX_LOG_HZ,
        description="objects and grippers, Hz (0 < world_hz <= robot.rate_hz)",
    )
    max_mb: float = Field(
        2048.0,
        gt=0.0,
        le=MAX_LOG_MB,
        description=f"largest log file, MB (10^6 bytes; 0 < max_mb <= {MAX_LOG_MB:g}): "
        "reaching it ends the run (log_full), the log finished and readable",
    )
    flush_s: Annotated[
        float, Field(gt=0.0, le=1.0, description="longest time between two flushes, s")
    ] = 1.0
    chunk_kib: Annotated[int, Field(ge=16, le=65536, description="chunk size, KiB")] = 1024
    compression: Literal["zstd", "lz4", "none"] = Field(
        "zstd", description="chunk compression of the log (none: the fastest to write)"
    )
    format: Literal["foxglove", "ros2"] = Field(
        "foxglove",
        description="foxglove: one MCAP file for Foxglove (JSON, foxglove.* schemas); ros2:"
        " also a rosbag2 bag (CDR, standard ROS 2 messages) beside it",
    )
    meshes: Literal["reference", "embed"] = Field(
        "reference",
        description="the robot's meshes: reference (package:// paths, resolved by a package"
        " path; see docs/logs.md) or embed (attached to the log, ~20 MB for Baxter)",
    )


class TaskFile(Frozen):
    """A whole task file (``version: 1``)."""

    version: Literal[1] = Field(description="the task-file format version")
    name: Annotated[str, Field(min_length=1, description="the job's name")]
    description: str = Field("", description="what the job does")
    robot: RobotSpec = Field(
        default_factory=default_robot, description="the robot and its parameters (by type)"
    )
    scene: TaskScene = Field(
        TaskScene(),
        description="the objects (inline, or a scene file's name relative to the task file)",
    )
    skills: dict[str, SkillEntry] = Field({}, description="skills by name")
    models_dir: str = Field("models", description="trained-model cache, relative to the task file")
    states: Annotated[dict[str, StateSpec], Field(min_length=1, description="states by name")]
    initial: str = Field(description="the first state")
    final: Annotated[
        dict[str, Literal["success", "failure"]],
        Field(min_length=1, description="final outcomes: success or failure"),
    ]
    logging: LoggingSpec = Field(LoggingSpec(), description="the MCAP log")

    @model_validator(mode="wrap")
    @classmethod
    def _numbers_and_rates(
        cls, data: Any, handler: ModelWrapValidatorHandler[TaskFile]
    ) -> TaskFile:
        """Refuse a boolean given for a number anywhere (pydantic coerces ``true`` to 1) and
        a log rate above the control rate, each at its own field."""
        task = handler(data)
        if not isinstance(data, dict):
            return task
        errors = [
            InitErrorDetails(
                type=PydanticCustomError("bool_number", _BOOL_NUMBER), loc=loc, input=raw
            )
            for loc, raw in bools_as_numbers(data, task, ())
        ]
        if not errors:  # a rate read from a boolean would only add noise
            errors = task._rates_above_control()
        if errors:
            raise ValidationError.from_exception_data(cls.__name__, errors)
        return task

    def _rates_above_control(self) -> list[InitErrorDetails]:
        rate = float(self.robot.rate_hz)
        out: list[InitErrorDetails] = []
        logging = self.logging
        for name, value in (
            ("telemetry_hz", logging.telemetry_hz),
            ("world_hz", logging.world_hz),
            ("links_hz", logging.links_hz),
        ):
            if value > rate:
                low = "0 <=" if name == "links_hz" else "0 <"
                out.append(
                    InitErrorDetails(
                        type=PydanticCustomError(
                            "rate_above_control",
                            "Input should be at most the control rate robot.rate_hz "
                            f"(allowed: {low} {name} <= {rate:g})",
                            {"rate_hz": rate},
                        ),
                        loc=("logging", name),
                        input=value,
                    )
                )
        return out


_BOOL_NUMBER = "Input should be a number, not a boolean"


def bools_as_numbers(
    raw: Any, value: Any, loc: tuple[str | int, ...]
) -> Iterator[tuple[tuple[str | int, ...], bool]]:
    """Where the data as read (``raw``) holds a boolean that validation turned into a
    number of ``value`` (a model, or anything in one): each field path and the boolean.

    Follows the validated models field by field (by alias or name, as written), lists and
    tuples item by item, mappings key by key; a lone mapping given for a list (``rotate:
    {axis: x, deg: 90}``) as its first item. Whatever base model a plug-in's parameters
    derive from, the walk sees them."""
    if isinstance(raw, bool):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            yield loc, raw
        return
    if isinstance(value, BaseModel) and isinstance(raw, dict):
        for name, info in type(value).model_fields.items():
            key = info.alias if info.alias is not None and info.alias in raw else name
            if key in raw:
                yield from bools_as_numbers(raw[key], getattr(value, name), (*loc, key))
    elif isinstance(value, dict) and isinstance(raw, dict):
        for key, item in value.items():
            if key in raw:
                yield from bools_as_numbers(raw[key], item, (*loc, key))
    elif isinstance(value, (list, tuple)) and isinstance(raw, (list, tuple)):
        if len(value) == len(raw):
            for i, (r, v) in enumerate(zip(raw, value)):
                yield from bools_as_numbers(r, v, (*loc, i))
    elif isinstance(value, list) and isinstance(raw, dict) and len(value) == 1:
        yield from bools_as_numbers(raw, value[0], (*loc, 0))
