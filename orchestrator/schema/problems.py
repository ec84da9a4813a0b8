"""Pydantic's validation errors of a task file as :class:`~orchestrator.exceptions.Problem`
objects: each at its own file and line, with the allowed keys or values and a suggestion.

Messages are bounded whatever the file holds: a value is quoted as an excerpt
(:func:`shown`: ``[1, 1, 1, 1, 1, 1, ...]``), a message is at most :data:`MAX_MESSAGE`
characters (:func:`excerpt`) and an error lists at most :data:`MAX_PROBLEMS` problems.
"""

from __future__ import annotations

import re
import reprlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from pydantic_core import ErrorDetails

from orchestrator.exceptions import Problem, TaskFileError, did_you_mean
from orchestrator.schema.models import TaskFile
from orchestrator.schema.yaml_reader import Located, PathKey

#: longest message of one problem, characters
MAX_MESSAGE = 1000
#: longest quoted value, characters
MAX_SHOWN = 200
#: most problems one error lists (the last one says how many more there are)
MAX_PROBLEMS = 100


def _repr() -> reprlib.Repr:
    r = reprlib.Repr()
    r.maxlevel, r.maxstring, r.maxother, r.maxlong = 2, 80, 80, 40
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = r.maxfrozenset = 6
    return r


_REPR = _repr()


def shown(value: object) -> str:
    """``repr(value)``, or an excerpt of it (``[1, 1, 1, 1, 1, 1, ...]``) of at most
    :data:`MAX_SHOWN` characters when it is long: cheap even for a huge value."""
    return excerpt(_REPR.repr(value), MAX_SHOWN)


def excerpt(text: str, limit: int = MAX_MESSAGE) -> str:
    """``text``, cut to ``limit`` characters with ``...`` when it is longer."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def bounded(problems: Sequence[Problem]) -> list[Problem]:
    """``problems`` in the error's order (file, then line), each message an
    :func:`excerpt`, at most :data:`MAX_PROBLEMS` of them (the last says how many more)."""
    ordered = sorted(dict.fromkeys(problems), key=lambda p: (p.path, p.line))
    out = [
        p
        if len(p.message) <= MAX_MESSAGE and len(p.field) <= MAX_MESSAGE
        else Problem(p.path, p.line, excerpt(p.field), excerpt(p.message))
        for p in ordered[:MAX_PROBLEMS]
    ]
    if len(ordered) > MAX_PROBLEMS:
        last = out[-1]
        more = len(ordered) - MAX_PROBLEMS
        out[-1] = Problem(
            last.path, last.line, last.field, f"{last.message} (and {more} more problems)"
        )
    return out


def dotted(loc: PathKey) -> str:
    """``states.pour.timeout`` for ``("states", "pour", "timeout")``."""
    return ".".join(str(p) for p in loc)


def _deref(schema: dict[str, Any], node: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in node:
        node = schema.get("$defs", {})[node["$ref"].split("/")[-1]]
    return node


def _options(schema: dict[str, Any], node: dict[str, Any]) -> list[dict[str, Any]]:
    """The non-null members of a union node ([] for anything else)."""
    members = node.get("oneOf", node.get("anyOf", []))
    return [o for o in (_deref(schema, m) for m in members) if o.get("type") != "null"]


def _merged(options: list[dict[str, Any]]) -> dict[str, Any]:
    if len(options) == 1:
        return options[0]
    return {"properties": {k: v for o in options for k, v in o.get("properties", {}).items()}}


def _schema_at(schema: dict[str, Any], loc: PathKey) -> dict[str, Any]:
    """The JSON Schema node of pydantic location ``loc`` (a union's tag or member name in
    ``loc`` picks that member); {} when it cannot be followed."""
    node = _deref(schema, schema)
    for part in loc:
        options = _options(schema, node)
        if options:
            mapping = node.get("discriminator", {}).get("mapping", {})
            named = [o for o in options if o.get("title") == part]
            if isinstance(part, str) and part in mapping:
                node = _deref(schema, {"$ref": mapping[part]})
                continue
            if named:
                node = named[0]
                continue
            node = _merged(options)
        if isinstance(part, int):
            node = node.get("items", {})
        elif part in node.get("properties", {}):
            node = node["properties"][part]
        elif isinstance(node.get("additionalProperties"), dict):
            node = node["additionalProperties"]
        else:
            return {}
        node = _deref(schema, node)
    return node


def _allowed_keys(schema: dict[str, Any], loc: PathKey) -> list[str]:
    """Property names allowed at pydantic location ``loc``, for error messages."""
    node = _schema_at(schema, loc)
    options = _options(schema, node)
    return sorted((_merged(options) if options else node).get("properties", {}))


def _schema_loc(raw: tuple[Any, ...]) -> PathKey:
    # pydantic marks validators and dict keys in a location (``function-after[...]``,
    # ``[key]``); the JSON Schema walk does not need them
    return tuple(p for p in raw if isinstance(p, int) or not str(p).endswith("]"))


def _data_loc(raw: tuple[Any, ...], data: Any, missing: bool) -> PathKey:
    """The field path of pydantic location ``raw`` in the file's ``data``.

    Drops what pydantic inserts (validator and ``[key]`` markers, a union's tag or member
    name). ``missing``: the last part is a key absent from the data (a required field).
    """
    out: list[str | int] = []
    node = data
    for i, part in enumerate(raw):
        if isinstance(part, str) and part.endswith("]"):
            continue
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, int):
            out.append(part)  # a lone mapping given for a list (rotate: {axis: x, deg: 90})
        elif isinstance(node, (dict, list)) and missing and i == len(raw) - 1:
            out.append(part)
    return tuple(out)


def _member(raw: tuple[Any, ...], data: Any) -> tuple[tuple[Any, ...], str] | None:
    """Where pydantic entered a union member in location ``raw`` (the location before it
    and the member's name, e.g. ``tuple[float, float]``), or None."""
    node = data
    for i, part in enumerate(raw):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
        elif isinstance(part, str) and part != "[key]":
            return raw[:i], part
        else:
            return None
    return None


def _closest_members(errors: list[ErrorDetails], data: Any) -> list[ErrorDetails]:
    """``errors`` with, for each union every member of which refused the value, only the
    errors of the members it came closest to: the deepest errors, then the fewest
    (``[0.1, -0.2, -0.3]`` for ``tuple[2] | tuple[3]`` of non-negatives: the two
    negative numbers, not "at most 2 items"). Members that tie all stay (``int | str``)."""
    unions: dict[tuple[Any, ...], dict[str, list[int]]] = {}
    for i, e in enumerate(errors):
        found = _member(e["loc"], data)
        if found is not None:
            unions.setdefault(found[0], {}).setdefault(found[1], []).append(i)
    dropped: set[int] = set()
    for by_member in unions.values():
        scores = {
            name: (max(len(errors[i]["loc"]) for i in indices), -len(indices))
            for name, indices in by_member.items()
        }
        best = max(scores.values())
        dropped.update(i for name, ix in by_member.items() if scores[name] != best for i in ix)
    return [e for i, e in enumerate(errors) if i not in dropped]


def _node(data: Any, loc: PathKey) -> Any:
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _values(expected: str) -> list[str]:
    """The values of pydantic's ``"'a', 'b' or 'c'"`` (quoted strings, else as written)."""
    quoted = re.findall(r"'((?:[^'\\]|\\.)*)'", expected)
    return quoted or [v for v in re.split(r", | or ", expected) if v]


def _either(alternatives: list[str]) -> str:
    return (
        alternatives[0]
        if len(alternatives) == 1
        else f"{', '.join(alternatives[:-1])} or {alternatives[-1]}"
    )


def _describe(
    schema: dict[str, Any], data: Any, where: PathKey, errors: list[ErrorDetails]
) -> tuple[PathKey, str]:
    """The field and the message of the pydantic ``errors`` at field path ``where``."""
    first = errors[0]
    kind, ctx, value = first["type"], first.get("ctx") or {}, first.get("input")
    if len(errors) > 1:  # every member of a union refused the value
        messages = list(dict.fromkeys(e["msg"] for e in errors))
        prefix = "Input should be "
        if all(m.startswith(prefix) for m in messages):
            text = prefix + _either([m[len(prefix) :] for m in messages])
        else:
            text = "; ".join(messages)
        return where, f"{text}, got {shown(value)}"
    if kind == "extra_forbidden":
        loc = _schema_loc(first["loc"])
        key, keys = str(loc[-1]), _allowed_keys(schema, loc[:-1])
        allowed = f"(allowed: {', '.join(keys)}){did_you_mean(key, keys)}"
        return where, f"unknown key {shown(key)} {allowed}"
    if kind == "missing":
        return where, "required field is missing"
    if kind == "literal_error":
        expected = str(ctx.get("expected", ""))
        values, quoted = _values(expected), "'" in expected
        listed = ", ".join(repr(v) if quoted else v for v in values)
        hint = did_you_mean(value, values) if quoted and isinstance(value, str) else ""
        one = "" if len(values) == 1 else "one of "
        return where, f"expected {one}{listed}, got {shown(value)}{hint}"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        # pydantic quotes the discriminator's name: 'check'
        name = str(ctx.get("discriminator", "")).strip("'\"")
        here = (*where, name) if name and isinstance(_node(data, where), dict) else where
        if kind == "union_tag_not_found":
            node = _schema_at(schema, _schema_loc(first["loc"]))
            tags = list(node.get("discriminator", {}).get("mapping", {}))
            return here, "required field is missing" + (
                f" (allowed: {', '.join(tags)})" if tags else ""
            )
        tag, tags = str(ctx.get("tag", "")), _values(str(ctx.get("expected_tags", "")))
        allowed = f"(allowed: {', '.join(tags)}){did_you_mean(tag, tags)}"
        # robot.type chooses the robot: "unknown robot 'x'" says what was not found
        label = "robot" if name == "type" and tuple(where[-1:]) == ("robot",) else name
        return here, f"unknown {label} {shown(tag)} {allowed}"
    message = first["msg"]
    if kind == "value_error":  # a model's own check: its message says what is wrong
        message = message.removeprefix("Value error, ")
        if isinstance(value, (dict, list)) or shown(value) in message:
            return where, message
    return where, f"{message}, got {shown(value)}"


def pydantic_error(path: Path, located: Located, err: ValidationError) -> TaskFileError:
    """Every pydantic error as one :class:`Problem` (its own file, line and field)."""
    schema = TaskFile.model_json_schema(by_alias=True)
    by_field: dict[PathKey, list[ErrorDetails]] = {}
    for e in _closest_members(err.errors(), located.data):
        where = _data_loc(e["loc"], located.data, missing=e["type"] == "missing")
        by_field.setdefault(where, []).append(e)
    problems = []
    for where, errors in by_field.items():
        loc, message = _describe(schema, located.data, where, errors)
        source = located.source(loc) or path
        problems.append(Problem(str(source), located.line(loc), dotted(loc), message))
    return TaskFileError.of(bounded(problems))
