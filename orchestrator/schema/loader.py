"""Read a task file: safe YAML -> overrides -> pydantic models -> semantic checks.

Every problem becomes one :class:`~orchestrator.exceptions.TaskFileError` whose message
names the file, the line and the field, e.g.
``tasks/pour.yaml:42: field states.pour.on.succeeded: unknown target 'dne' (allowed: ...)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from orchestrator.exceptions import TaskFileError
from orchestrator.schema.checks import check_task
from orchestrator.schema.models import TaskFile
from orchestrator.schema.yaml_reader import Located, PathKey, read_yaml


@dataclass(frozen=True)
class LoadedTask:
    """A validated task file and where it came from.

    Attributes:
        task: the validated models.
        path: the task file.
        located: the raw data and the line of every field (for later error messages).
        text: the file's text (logged as an attachment).
    """

    task: TaskFile
    path: Path
    located: Located
    text: str

    @property
    def base_dir(self) -> Path:
        """Folder that relative paths in the file (demos, models) are relative to."""
        return self.path.parent

    def line(self, *field: str | int) -> int:
        """Line of ``field`` (e.g. ``("states", "pour", "goal")``) in the file."""
        return self.located.line(tuple(field))

    def error(self, field: PathKey, message: str) -> TaskFileError:
        """A :class:`TaskFileError` pointing at ``field``."""
        return TaskFileError(self.path, self.line(*field), _dotted(field), message)


def _dotted(loc: PathKey) -> str:
    return ".".join(str(p) for p in loc)


def _allowed_keys(schema: dict[str, Any], loc: PathKey) -> list[str]:
    """Property names allowed at ``loc`` (walking the JSON Schema), for error messages."""
    defs = schema.get("$defs", {})
    node: dict[str, Any] = schema

    def deref(n: dict[str, Any]) -> dict[str, Any]:
        while "$ref" in n:
            n = defs[n["$ref"].split("/")[-1]]
        return n

    for part in loc:
        node = deref(node)
        if isinstance(part, int):
            node = node.get("items", {})
        elif part in node.get("properties", {}):
            node = node["properties"][part]
        elif isinstance(node.get("additionalProperties"), dict):
            node = node["additionalProperties"]
        else:
            return []
        node = deref(node)
        for key in ("anyOf", "oneOf"):
            options = [deref(o) for o in node.get(key, []) if deref(o).get("type") != "null"]
            if options:
                node = (
                    options[0]
                    if len(options) == 1
                    else {
                        "properties": {
                            k: v for o in options for k, v in o.get("properties", {}).items()
                        }
                    }
                )
    return sorted(deref(node).get("properties", {}))


def _pydantic_error(path: Path, located: Located, err: ValidationError) -> TaskFileError:
    errors = sorted(err.errors(), key=lambda e: located.line(_loc(e["loc"])))
    first = errors[0]
    loc = _loc(first["loc"])
    more = f" (and {len(errors) - 1} more problems)" if len(errors) > 1 else ""
    if first["type"] == "extra_forbidden":
        parent, key = loc[:-1], loc[-1]
        allowed = _allowed_keys(TaskFile.model_json_schema(by_alias=True), parent)
        message = f"unknown key {key!r} (allowed: {', '.join(allowed)})"
    elif first["type"] == "missing":
        message = "required field is missing"
    else:
        message = f"{first['msg']}, got {first.get('input')!r}"
    return TaskFileError(path, located.line(loc), _dotted(loc), message + more)


def _loc(raw: tuple[Any, ...]) -> PathKey:
    # pydantic appends the union member / discriminator tag to a location; drop those
    return tuple(p for p in raw if isinstance(p, int) or not str(p).endswith("]"))


def apply_overrides(located: Located, path: Path, overrides: list[str]) -> None:
    """Apply ``KEY=VALUE`` overrides (dotted keys, YAML values) to the raw data in place."""
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise TaskFileError(path, 0, "", f"--set expects KEY=VALUE, got {item!r}")
        try:
            parsed = yaml.safe_load(value) if value.strip() else ""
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
    """Read, override, validate and check a task file.

    Args:
        path: the YAML task file.
        overrides: ``KEY=VALUE`` strings (``states.pour.timeout=5``).
        check_world: also resolve every goal in the nominal world and check it against the
            workspace (imports the simulator; off for schema-only checks).

    Raises:
        TaskFileError: anything wrong, with file and line.
    """
    path = Path(path)
    located = read_yaml(path)
    apply_overrides(located, path, list(overrides or []))
    try:
        task = TaskFile.model_validate(located.data)
    except ValidationError as err:
        raise _pydantic_error(path, located, err) from err
    loaded = LoadedTask(task, path, located, path.read_text(encoding="utf-8"))
    check_task(loaded, check_world=check_world)
    return loaded
