"""Reading operator-motion files: YAML (the HAL's bounded loader) into :class:`OperatorMotion`.

The motions live beside the task files, one per task: ``tasks/operator/<task>.yaml``
(:data:`MOTIONS_DIR`). A file is validated against the scene it names (every frame must be
a scene object, a gripper of the operator's arms or ``start``; a held object must be
graspable). Every error names the file, the line, the field and the allowed values
(:class:`MotionError`, a :class:`~hal.exceptions.HalError`: the command-line tools exit
with status 2).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from pydantic import BaseModel, ValidationError

from hal.exceptions import HalError, did_you_mean
from hal.scene import SceneError, SceneSpec, read_scene
from hal.sim.operator.motion import START, OperatorMotion
from hal.yaml_loader import InputFileError, Yaml12Loader, load_yaml, read_limited

if TYPE_CHECKING:
    from hal.sim.sim_robot import SimRobot

#: the motion files, relative to the project's folder (or the working directory)
MOTIONS_DIR = Path("tasks/operator")

Loc = tuple[str | int, ...]


class MotionError(HalError):
    """An operator-motion file that cannot be used (names file, line, field, allowed)."""


#: the folder :func:`motions_in` chose (a task's own ``operator/``), None: the default
_CHOSEN: ContextVar[Path | None] = ContextVar("operator_motions", default=None)


def motions_dir() -> Path:
    """The folder :func:`motions_in` chose; else :data:`MOTIONS_DIR` in the source checkout
    the package runs from, else in the working directory."""
    chosen = _CHOSEN.get()
    if chosen is not None:
        return chosen
    beside = Path(__file__).resolve().parents[3] / MOTIONS_DIR
    return beside if beside.is_dir() else MOTIONS_DIR


@contextmanager
def motions_in(folder: Path) -> Iterator[Path]:
    """Inside the block, the motions are ``folder``'s (a task's own ``operator/`` folder,
    beside its task file) for every lookup by name."""
    token = _CHOSEN.set(Path(folder).resolve())
    try:
        yield Path(folder)
    finally:
        _CHOSEN.reset(token)


def _line(node: yaml.Node | None, loc: Loc) -> int:
    """The 1-based line of field ``loc`` in the composed document (its nearest parent)."""
    line = 1 if node is None else node.start_mark.line + 1
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            hit = next(((k, v) for k, v in node.value if k.value == part), None)
            if hit is None:
                break
            line, node = hit[0].start_mark.line + 1, hit[1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                break
            node = node.value[part]
            line = node.start_mark.line + 1
        else:
            break
    return line


def _model_at(loc: Loc) -> type[BaseModel] | None:
    """The model whose keys the mapping at ``loc`` takes (for the allowed keys)."""
    model: type[BaseModel] | None = OperatorMotion
    for part in loc:
        if model is None or isinstance(part, int):
            continue
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        ann = field.annotation
        args = [*getattr(ann, "__args__", ()), ann]
        model = next((a for a in args if isinstance(a, type) and issubclass(a, BaseModel)), None)
    return model


def _field_loc(raw: Loc) -> Loc:
    """``raw`` without pydantic's union-member tags (``literal['keep']``, ``Orientation``)."""
    return tuple(
        p for p in raw if isinstance(p, int) or not ("[" in p or "(" in p or p[:1].isupper())
    )


def _message(error: Any) -> str:
    loc = _field_loc(tuple(error["loc"]))
    if any(isinstance(p, str) and p.startswith("literal['keep']") for p in error["loc"]):
        return (
            "expected keep or an orientation {axes | rpy_deg | quaternion: ...}, "
            f"got {error.get('input')!r}"
        )
    if error["type"] == "extra_forbidden":
        model = _model_at(loc[:-1])
        allowed = tuple(model.model_fields) if model else ()
        return (
            f"unknown key {loc[-1]!r}; allowed: {', '.join(allowed)}"
            f"{did_you_mean(loc[-1], allowed)}"
        )
    if error["type"] == "missing":
        return f"missing required key {loc[-1]!r}"
    msg = str(error["msg"]).removeprefix("Value error, ")
    return f"{msg} (got {error.get('input')!r})" if error["type"] != "value_error" else msg


def _text(path: Path) -> str:
    try:
        return read_limited(path, what="motion file").decode("utf-8")
    except FileNotFoundError:
        raise MotionError(f"{path}: motion file not found") from None
    except InputFileError as err:
        raise MotionError(f"{path}: {err}") from err
    except UnicodeDecodeError as err:
        raise MotionError(f"{path}: not UTF-8 text ({err.reason})") from err
    except OSError as err:
        raise MotionError(f"{path}: cannot read the motion file ({err.strerror})") from err


def sim_robot_class(name: str) -> type[SimRobot]:
    """The simulated robot type ``name`` (``robot.type``: ``sim_baxter``, ``sim_panda``).

    Raises:
        MotionError: no simulated robot type of that name (the message lists them).
    """
    import hal.sim  # noqa: F401  (registers the simulated robots)
    from hal.robot import ROBOTS
    from hal.sim.sim_robot import SimRobot

    names = [n for n in ROBOTS.names() if issubclass(ROBOTS.get(n), SimRobot)]
    if name not in names:
        raise MotionError(_unknown("simulated robot type", name, names))
    cls = ROBOTS.get(name)
    assert issubclass(cls, SimRobot)
    return cls


def robot_grippers(name: str) -> tuple[str, ...]:
    """The grippers (``<arm>_gripper``) of the simulated robot type ``name``, in arm order.

    Raises:
        MotionError: an unknown robot type.
    """
    return tuple(f"{arm}_gripper" for arm in sim_robot_class(name).description.gripper_arms)


def read_motion(path: str | Path, grippers: Sequence[str] | None = None) -> OperatorMotion:
    """The operator motion of ``path``, validated against its scene and ``grippers``
    (None: its robot's, :func:`robot_grippers`).

    Raises:
        MotionError: unreadable, not YAML, a bad field, an unknown frame, object or
            gripper, a ``task`` that is not the file's name, or a scene that cannot be read.
    """
    path = Path(path)
    text = _text(path)
    try:
        data = load_yaml(text)
        loader = Yaml12Loader(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else 0
        raise MotionError(f"{path}:{line}: not YAML: {err.problem or err.context}") from err
    except yaml.YAMLError as err:
        raise MotionError(f"{path}: not YAML: {err}") from err
    if not isinstance(data, dict):
        raise MotionError(f"{path}:1: expected a mapping of keys (version, task, ...)")
    try:
        motion = OperatorMotion.model_validate(data)
    except ValidationError as err:
        first = min(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
        loc = _field_loc(tuple(first["loc"]))
        field = ".".join(str(p) for p in loc) or "(top)"
        raise MotionError(f"{path}:{_line(node, loc)}: field {field}: {_message(first)}") from err

    def fail(loc: Loc, message: str) -> MotionError:
        return MotionError(f"{path}:{_line(node, loc)}: field {'.'.join(map(str, loc))}: {message}")

    if motion.task != path.stem:
        raise fail(("task",), f"{motion.task!r} is not the file's name ({path.stem!r})")
    try:
        scene = read_scene((path.parent / motion.scene).resolve())
    except SceneError as err:
        raise fail(("scene",), str(err)) from err
    if grippers is None:
        try:
            grippers = robot_grippers(motion.robot)
        except MotionError as err:
            raise fail(("robot",), str(err)) from err
    _check_names(motion, scene, tuple(grippers), fail)
    motion._file = path
    return motion


def _unknown(kind: str, name: str, allowed: Iterable[str]) -> str:
    allowed = tuple(allowed)
    return f"unknown {kind} {name!r}; allowed: {', '.join(allowed)}{did_you_mean(name, allowed)}"


def _check_names(
    motion: OperatorMotion, scene: SceneSpec, grippers: tuple[str, ...], fail: Any
) -> None:
    frames = (*scene.objects, *grippers, START)
    if motion.gripper not in grippers:
        raise fail(("gripper",), _unknown("gripper", motion.gripper, grippers))
    if motion.start.at.frame == START:
        raise fail(("start", "at", "frame"), "the start cannot be relative to itself")
    other = motion.other
    if other is not None:
        others = tuple(g for g in grippers if g != motion.gripper)
        if other.gripper not in others:
            raise fail(
                ("other", "gripper"),
                _unknown("gripper", other.gripper, others) + " (not the steered one)",
            )
    places: list[tuple[Loc, str]] = [(("start", "at", "frame"), motion.start.at.frame)]
    if other is not None:
        if other.at.frame == START:
            raise fail(
                ("other", "at", "frame"),
                "the other gripper is set up before the start: its place cannot be relative to it",
            )
        places.append((("other", "at", "frame"), other.at.frame))
    places += [
        (("steps", i, "move", "to", "frame"), s.move.to.frame)
        for i, s in enumerate(motion.steps)
        if s.move is not None
    ]
    for loc, name in places:
        if name not in frames:
            raise fail(loc, _unknown("frame", name, frames))
    graspable = [n for n, o in scene.objects.items() if o.graspable and o.held_in is None]
    held = [(("start", "holding"), motion.start.holding)]
    if other is not None:
        held.append((("other", "holding"), other.holding))
        if other.holding is not None and other.holding == motion.start.holding:
            raise fail(
                ("other", "holding"),
                f"{other.holding!r} is in the steered gripper at the start: the other "
                "one cannot hold it too (let the steered gripper close on it: a grip step)",
            )
    for loc, obj in held:
        if obj is not None and obj not in graspable:
            raise fail(loc, _unknown("graspable object", obj, graspable))
    for i, step in enumerate(motion.steps):
        if step.grip is not None and not isinstance(step.grip, str):
            if step.grip.gripper not in grippers:
                loc = ("steps", i, "grip", "gripper")
                raise fail(loc, _unknown("gripper", step.grip.gripper, grippers))
    for name in motion.vary.positions:
        if name not in frames:
            raise fail(("vary", "positions", name), _unknown("frame", name, frames))


@lru_cache(maxsize=32)
def _cached(path: Path, mtime_ns: int) -> OperatorMotion:
    del mtime_ns  # part of the key: an edited file is read again
    return read_motion(path)


def operator_motion(task: str | OperatorMotion, folder: Path | None = None) -> OperatorMotion:
    """The motion of ``task`` (``<folder>/<task>.yaml``, default :func:`motions_dir`), or
    ``task`` itself when it is a motion already.

    Raises:
        MotionError: no such motion (the message lists the motions there), or a bad file.
    """
    if isinstance(task, OperatorMotion):
        return task
    folder = folder or motions_dir()
    path = folder / f"{task}.yaml"
    if not path.is_file():
        raise MotionError(_unknown("task", task, task_names(folder)) + f" (motions in {folder})")
    return _cached(path, path.stat().st_mtime_ns)


def task_names(folder: Path | None = None) -> tuple[str, ...]:
    """The tasks with a motion file in ``folder``, in the order of their ``seed_stream``.

    Raises:
        MotionError: a bad file, or two motions with one ``seed_stream``.
    """
    folder = folder or motions_dir()
    motions = [operator_motion(p.stem, folder) for p in sorted(folder.glob("*.yaml"))]
    streams: dict[int, str] = {}
    for m in motions:
        if m.seed_stream in streams:
            raise MotionError(
                f"{folder / (m.task + '.yaml')}: seed_stream {m.seed_stream} is also "
                f"{streams[m.seed_stream]!r}'s (each task takes its own number)"
            )
        streams[m.seed_stream] = m.task
    return tuple(streams[k] for k in sorted(streams))
