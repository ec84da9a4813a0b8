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

Every input is bounded: the task file and an included file must be regular files of at
most :data:`~hal.yaml_loader.MAX_FILE_BYTES` (``/dev/zero``, a FIFO or a folder is one
message, never read); a ``--set`` value is read with the task file's safe reader and its
bounds (aliases, nesting, nodes: :mod:`orchestrator.schema.yaml_reader`), at most
:data:`MAX_SET_CHARS` characters, its key at most :data:`MAX_SET_KEY` characters and
:data:`~orchestrator.schema.yaml_reader.MAX_DEPTH` parts, at most :data:`MAX_OVERRIDES` of
them; every message quotes an excerpt of a long value (:mod:`orchestrator.schema.problems`).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from hal.yaml_loader import MAX_FILE_BYTES, InputFileError, Yaml12Loader, check_file
from orchestrator.exceptions import Problem, TaskFileError
from orchestrator.schema.models import TaskFile
from orchestrator.schema.problems import (
    MAX_PROBLEMS,
    _data_loc,
    bounded,
    dotted,
    excerpt,
    pydantic_error,
    shown,
)
from orchestrator.schema.validation import check_goals, check_task, nominal_robot
from orchestrator.schema.yaml_reader import MAX_DEPTH, Located, PathKey, read_yaml

# the task file's own reader for --set values: the same tags, duplicate keys, alias and
# node bounds (shared across the values of one load), nesting counted from the key's depth
from orchestrator.schema.yaml_reader import _Builder as _ValueBuilder

#: top-level fields whose value may be the name of a YAML file holding the mapping
INCLUDABLE: tuple[str, ...] = ("scene",)
#: longest ``--set`` value, characters
MAX_SET_CHARS = 65_536
#: longest ``--set`` key, characters
MAX_SET_KEY = 1000
#: most ``--set`` overrides in one load
MAX_OVERRIDES = 1000


@dataclass(frozen=True)
class LoadedTask:
    """A validated task file and where it came from.

    Attributes:
        task: the validated models.
        path: the task file.
        located: the raw data, the line and the file of every field (for later messages).
        text: the task file's text (logged as an attachment).
        overrides: the ``--set`` overrides applied, as given (logged, replayed).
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
    #: the overrides applied (``KEY=VALUE`` strings, or a mapping), for the log's metadata
    overrides: Any = ()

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
        """A :class:`Problem` pointing at ``field`` (in the file it came from); a long
        message is cut to an :func:`~orchestrator.schema.problems.excerpt`."""
        return Problem(
            str(self.located.source(field) or self.path),
            self.located.line(field),
            excerpt(dotted(field)),
            excerpt(message),
        )

    def error(self, field: PathKey, message: str) -> TaskFileError:
        """A :class:`TaskFileError` pointing at ``field`` (in the file it came from)."""
        return TaskFileError.of([self.problem(field, message)])


# -- input files ---------------------------------------------------------------------------
def check_input(path: Path, what: str) -> None:
    """Refuse ``path`` unless it is a regular file of at most
    :data:`~hal.yaml_loader.MAX_FILE_BYTES` bytes, before anything opens it.

    Raises:
        TaskFileError: missing, not a regular file (a folder, FIFO, device), too large.
    """
    try:
        check_file(path, MAX_FILE_BYTES, what)
    except FileNotFoundError:
        raise TaskFileError(path, 0, "", f"{what} not found") from None
    except InputFileError as err:
        raise TaskFileError(path, 0, "", str(err)) from err
    except OSError as err:
        raise TaskFileError(path, 0, "", f"cannot read the {what} ({err.strerror})") from err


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
            path, located.line(at), key, f"expected a mapping or a YAML file, got {shown(name)}"
        )
    other_path = path.parent / name
    try:
        check_input(other_path, f"{key} file")
    except TaskFileError as err:  # at the task file's line naming it
        raise TaskFileError(path, located.line(at), key, f"{err.detail}: {other_path}") from err
    other = read_yaml(other_path, what=f"{key} file")
    located.include(at, other, other_path)
    return name, other


def _value(path: Path, key: str, value: str, builder: _ValueBuilder) -> Any:
    """A ``--set`` value as the task file's reader reads values (YAML 1.2 booleans, plain
    data only, bounded), its nesting counted from the key's depth."""
    if len(value) > MAX_SET_CHARS:
        raise TaskFileError(
            path,
            0,
            key,
            f"--set {key}: a value of {len(value)} characters (allowed: at most "
            f"{MAX_SET_CHARS}; put large data in the task file)",
        )
    if not value.strip():
        return ""
    try:
        loader = Yaml12Loader(value)
    except yaml.reader.ReaderError as err:
        raise TaskFileError(
            path, 0, key, f"--set {key}: character {err.character:#06x} is not allowed in YAML"
        ) from err
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as err:
        problem = err.problem or err.context or "invalid YAML"
        raise TaskFileError(
            path, 0, key, f"--set {key}: value {shown(value)} is not YAML ({problem})"
        ) from err
    except yaml.YAMLError as err:
        raise TaskFileError(path, 0, key, f"--set {key}: value {shown(value)} is not YAML") from err
    finally:
        loader.dispose()
    if node is None:  # only a comment
        return None
    try:
        return builder.build(node, tuple(key.split(".")))
    except TaskFileError as err:
        raise TaskFileError(path, 0, key, f"--set {key}: {excerpt(err.detail)}") from err
    except (yaml.constructor.ConstructorError, ValueError) as err:
        raise TaskFileError(
            path, 0, key, f"--set {key}: unreadable value {shown(value)} ({excerpt(str(err), 200)})"
        ) from err


def apply_overrides(
    located: Located, path: Path, overrides: Mapping[str, Any] | Sequence[str]
) -> None:
    """Apply overrides to the raw data in place: ``KEY=VALUE`` strings (dotted keys, YAML
    values, as ``run-task --set``) or a mapping of dotted keys to Python values (plain data:
    None, bool, int, float, str, lists and mappings of them; numpy arrays as lists).

    Raises:
        TaskFileError: not ``KEY=VALUE``, a key or value beyond the bounds (see the module),
            a value that is not YAML (or not plain data), a key that is no field.
        TypeError: ``overrides`` is a single string.
    """
    if isinstance(overrides, str):
        raise TypeError(
            "overrides: expected a mapping {'KEY': value} or a list of 'KEY=VALUE' strings,"
            f" got {overrides!r}"
        )
    if len(overrides) > MAX_OVERRIDES:
        raise TaskFileError(
            path, 0, "", f"{len(overrides)} --set overrides (allowed: at most {MAX_OVERRIDES})"
        )
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            _check_key(path, str(key))
            _set(located, path, str(key), _plain_value(path, str(key), value))
        return
    builder = _ValueBuilder(path)
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise TaskFileError(path, 0, "", f"--set expects KEY=VALUE, got {shown(item)}")
        _check_key(path, key)
        _set(located, path, key, _value(path, key, value, builder))


def _check_key(path: Path, key: str) -> None:
    parts = key.split(".")
    if len(key) > MAX_SET_KEY or len(parts) > MAX_DEPTH:
        raise TaskFileError(
            path,
            0,
            "",
            f"--set {shown(key)}: a key of {len(key)} characters and {len(parts)} parts "
            f"(allowed: at most {MAX_SET_KEY} characters and {MAX_DEPTH} parts)",
        )


def _plain_value(path: Path, key: str, value: Any) -> Any:
    """A Python override value as the task file's plain data, bounded like a ``--set``
    value (its JSON text at most :data:`MAX_SET_CHARS`)."""

    def plain(v: Any) -> Any:
        if isinstance(v, (np.ndarray, np.generic)):
            v = v.tolist()
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, Mapping):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        raise TaskFileError(
            path,
            0,
            key,
            f"override {key}: {type(v).__name__} {shown(repr(v))} is not plain data "
            "(allowed: None, bool, int, float, str, lists and mappings of them)",
        )

    data = plain(value)
    if len(json.dumps(data)) > MAX_SET_CHARS:
        raise TaskFileError(
            path, 0, key, f"override {key}: a value of more than {MAX_SET_CHARS} characters"
        )
    return data


def _set(located: Located, path: Path, key: str, parsed: Any) -> None:
    """Put ``parsed`` at the dotted ``key`` of the raw data."""
    parts = key.split(".")
    node: Any = located.data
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
            path, 0, key, f"--set {key}: expected a list index, got {shown(parts[-1])}"
        )
    last: str | int = int(parts[-1]) if isinstance(node, list) else parts[-1]
    try:
        node[last] = parsed
    except (IndexError, TypeError):
        raise TaskFileError(path, 0, key, f"--set {key}: no such field") from None


def load_task_file(
    path: str | Path,
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
    check_world: bool = True,
    check_demos: bool = True,
) -> LoadedTask:
    """Read, include, override, validate and check a task file.

    Args:
        path: the YAML task file.
        overrides: ``KEY=VALUE`` strings (``states.pour.timeout=5``), applied after the
            included files are in place (``scene.objects.bottle.range.position=[0.3, 0.3]``).
        check_world: also build the robot in the nominal scene and check every goal on
            it (workspace, reachability: :func:`~orchestrator.schema.validation.check_goals`);
            False where the caller builds the one robot it checks (``--validate`` and a
            sweep's parent: :func:`orchestrator.contracts.validate_world`; a run: its own).
        check_demos: the skills' demonstration globs must match files (False: the
            skills come from elsewhere, e.g. a log's models replayed).

    Raises:
        TaskFileError: anything wrong, with file and line: every pydantic problem at
            once, with the semantic checks' problems when unknown keys are the only
            pydantic ones; else every semantic problem at once; then the goals'.
    """
    path = Path(path)
    check_input(path, "task file")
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
    apply_overrides(located, path, overrides or [])
    given = overrides or []
    kept = dict(given) if isinstance(given, Mapping) else [str(o) for o in given]

    def loaded_of(task: TaskFile) -> LoadedTask:
        return LoadedTask(
            task, path, located, located.text, included, folders.get("scene"), overrides=kept
        )

    try:
        task = TaskFile.model_validate(located.data)
    except ValidationError as err:
        schema = pydantic_error(path, located, err)
        if len(schema.problems) >= MAX_PROBLEMS:  # already as many as one error lists
            raise schema from err
        later = _without_unknown_keys(located, err, loaded_of, check_demos)
        raise TaskFileError.of(bounded([*schema.problems, *later])) from err
    loaded = loaded_of(task)
    check_task(loaded, demos=check_demos)
    if check_world:
        check_goals(loaded, nominal_robot(loaded))
    return loaded


def _without_unknown_keys(
    located: Located,
    err: ValidationError,
    loaded_of: Callable[[TaskFile], LoadedTask],
    check_demos: bool,
) -> list[Problem]:
    """The problems of :func:`~orchestrator.schema.validation.check_task` (names, skill and
    plug-in parameters, files) in the file read without its unknown keys, when unknown
    keys are all that pydantic refused: a key the schema does not know changes nothing
    else, so the rest is checked as it would be once the key is removed. Any other
    schema problem (a wrong or missing value) leaves the file's meaning unknown: [].
    """
    errors = err.errors()
    if not errors or any(e["type"] != "extra_forbidden" for e in errors):
        return []
    data = copy.deepcopy(located.data)
    for e in errors:
        where = _data_loc(e["loc"], located.data, missing=False)
        parent = _node_at(data, where[:-1])
        if where and isinstance(parent, dict):
            parent.pop(where[-1], None)
    try:
        task = TaskFile.model_validate(data)
    except ValidationError:
        return []
    try:
        check_task(loaded_of(task), demos=check_demos)
    except TaskFileError as later:
        return list(later.problems)
    return []


def _node_at(data: Any, where: PathKey) -> Any:
    """The node at ``where`` in plain data (None: no such node)."""
    for part in where:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data
