"""Read a task file: safe YAML -> included files -> overrides -> pydantic models -> checks.

Every problem becomes a :class:`~orchestrator.exceptions.Problem` naming the file, the line
and the field, e.g.
``tasks/pour.yaml:42: field states.pour.on.succeeded: unknown target 'dne' (allowed: ...)``;
a :class:`~orchestrator.exceptions.TaskFileError` carries all the pydantic problems of a
file at once, one per line.

A top-level field listed in :data:`INCLUDABLE` (``scene``) may name a YAML file, relative
to the task file, instead of holding a mapping (``scene: scenes/pour.yaml``): the file is
read with the same safe reader and put in its place before the ``--set`` overrides, and
the problems of every field under it name that file and its lines. An included file does
not include in turn (a ``scene:`` key inside it is just a key).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from hal.yaml_loader import Yaml12Loader
from orchestrator.exceptions import Problem, TaskFileError
from orchestrator.schema.models import TaskFile
from orchestrator.schema.problems import dotted, pydantic_error
from orchestrator.schema.validation import check_goals, check_task
from orchestrator.schema.yaml_reader import Located, PathKey, read_yaml

#: top-level fields whose value may be the name of a YAML file holding the mapping
INCLUDABLE: tuple[str, ...] = ("scene",)


@dataclass(frozen=True)
class LoadedTask:
    """A validated task file and where it came from.

    Attributes:
        task: the validated models.
        path: the task file.
        located: the raw data, the line and the file of every field (for later messages).
        text: the task file's text (logged as an attachment).
        included: the included files' texts by their path as the task file names them,
            relative to it (``{"scenes/pour.yaml": "..."}``; logged as attachments too).
        scene_dir: the folder of the scene file, which paths in the scene (meshes) are
            relative to; None for a scene written in the task file (then
            :attr:`base_dir`, see :attr:`scene_base_dir`).
    """

    task: TaskFile
    path: Path
    located: Located
    text: str
    included: dict[str, str] = field(default_factory=dict)
    scene_dir: Path | None = None

    @property
    def base_dir(self) -> Path:
        """Folder that relative paths in the file (demos, models) are relative to."""
        return self.path.parent

    @property
    def scene_base_dir(self) -> Path:
        """Folder that relative paths in the scene are relative to."""
        return self.scene_dir if self.scene_dir is not None else self.base_dir

    def line(self, *field: str | int) -> int:
        """Line of ``field`` (e.g. ``("states", "pour", "goal")``) in its file."""
        return self.located.line(tuple(field))

    def problem(self, field: PathKey, message: str) -> Problem:
        """A :class:`Problem` pointing at ``field`` (in the file it came from)."""
        return Problem(
            str(self.located.source(field) or self.path),
            self.located.line(field),
            dotted(field),
            message,
        )

    def error(self, field: PathKey, message: str) -> TaskFileError:
        """A :class:`TaskFileError` pointing at ``field`` (in the file it came from)."""
        return TaskFileError.of([self.problem(field, message)])


# -- included files ------------------------------------------------------------------------
def include_file(located: Located, path: Path, key: str) -> tuple[str, Located] | None:
    """Replace a string at top-level ``key`` by the mapping of the YAML file it names
    (relative to ``path``, the task file).

    Returns:
        the name as written and the included file's data, or None when ``key`` does not
        hold a string (absent, or written in the task file).

    Raises:
        TaskFileError: the file is missing (at the task file's line of ``key``), or cannot
            be read, is not YAML or not a mapping (naming the included file and its line).
    """
    name = located.data.get(key)
    if not isinstance(name, str):
        return None
    at: PathKey = (key,)
    if not name.strip():
        raise TaskFileError(
            path, located.line(at), key, f"expected a mapping or a YAML file, got {name!r}"
        )
    other_path = path.parent / name
    if not other_path.is_file():
        raise TaskFileError(path, located.line(at), key, f"{key} file not found: {other_path}")
    other = read_yaml(other_path, what=f"{key} file")
    located.include(at, other, other_path)
    return name, other


def _yaml12(text: str) -> Any:
    """A ``--set`` value as the task file's reader reads values (YAML 1.2 booleans)."""
    loader = Yaml12Loader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def apply_overrides(located: Located, path: Path, overrides: list[str]) -> None:
    """Apply ``KEY=VALUE`` overrides (dotted keys, YAML values) to the raw data in place."""
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise TaskFileError(path, 0, "", f"--set expects KEY=VALUE, got {item!r}")
        try:
            parsed = _yaml12(value) if value.strip() else ""
        except yaml.YAMLError as err:
            raise TaskFileError(path, 0, key, f"--set value {value!r} is not YAML") from err
        node: Any = located.data
        parts = key.split(".")
        for i, part in enumerate(parts[:-1]):
            index: str | int = int(part) if isinstance(node, list) and part.isdigit() else part
            try:
                node = node[index]
            except (KeyError, IndexError, TypeError):
                if isinstance(node, dict):
                    node = node.setdefault(part, {})
                else:
                    raise TaskFileError(
                        path, 0, ".".join(parts[: i + 1]), f"--set {key}: no such field"
                    ) from None
        if isinstance(node, list) and not parts[-1].isdigit():
            raise TaskFileError(
                path, 0, key, f"--set {key}: expected a list index, got {parts[-1]!r}"
            )
        last: str | int = int(parts[-1]) if isinstance(node, list) else parts[-1]
        try:
            node[last] = parsed
        except (IndexError, TypeError):
            raise TaskFileError(path, 0, key, f"--set {key}: no such field") from None


def load_task_file(
    path: str | Path, overrides: list[str] | None = None, check_world: bool = True
) -> LoadedTask:
    """Read, include, override, validate and check a task file.

    Args:
        path: the YAML task file.
        overrides: ``KEY=VALUE`` strings (``states.pour.timeout=5``), applied after the
            included files are in place (``scene.objects.bottle.range.position=[0.3, 0.3]``).
        check_world: also build the robot in the nominal scene and check every goal on
            it (workspace, reachability: :func:`~orchestrator.schema.validation.check_goals`;
            a run checks its goals on its own robot instead).

    Raises:
        TaskFileError: anything wrong, with file and line (every pydantic problem at once).
    """
    path = Path(path)
    located = read_yaml(path)
    included: dict[str, str] = {}
    folders: dict[str, Path] = {}
    for key in INCLUDABLE:
        if key not in TaskFile.model_fields:  # not a field (yet): reported as unknown key
            continue
        found = include_file(located, path, key)
        if found is not None:
            name, other = found
            included[name] = other.text
            folders[key] = (path.parent / name).parent
    apply_overrides(located, path, list(overrides or []))
    try:
        task = TaskFile.model_validate(located.data)
    except ValidationError as err:
        raise pydantic_error(path, located, err) from err
    loaded = LoadedTask(task, path, located, located.text, included, folders.get("scene"))
    check_task(loaded)
    if check_world:
        from orchestrator.exceptions import TaskRuntimeError
        from orchestrator.world_setup import build_robot

        try:
            robot = build_robot(loaded)
        except TaskRuntimeError as err:
            raise loaded.error(("robot",), str(err)) from err
        check_goals(loaded, robot)
    return loaded
