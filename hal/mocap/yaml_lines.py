"""A YAML mapping file as plain data, with the line of every field (for error messages).

Read with the framework's safe loader (:class:`hal.yaml_loader.Yaml12Loader`: YAML 1.2
booleans, no tags, no duplicate keys, bounded size); used by :mod:`hal.mocap.mapping`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from hal.exceptions import MocapError
from hal.yaml_loader import Yaml12Loader

PathKey = tuple[str | int, ...]
#: a mapping file is a few lines: refuse a document with more nodes (or an alias bomb)
MAX_NODES = 100_000


def load_with_lines(path: Path, text: str) -> tuple[Any, dict[PathKey, int]]:
    """The plain data of ``text`` and the 1-based line of every field path."""
    try:
        loader = Yaml12Loader(text)
    except yaml.reader.ReaderError as err:
        raise MocapError(f"{path}: character {err.character:#06x} is not allowed in YAML") from err
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise MocapError(f"{where}: YAML syntax error: {err.problem or err.context}") from err
    except (yaml.YAMLError, RecursionError) as err:
        raise MocapError(f"{path}: not a readable YAML file ({err})") from err
    finally:
        loader.dispose()
    if node is None:
        raise MocapError(f"{path}: the mapping file is empty (expected a mapping)")
    lines: dict[PathKey, int] = {}
    count = [0]

    def build(node: yaml.Node, where: PathKey) -> Any:
        count[0] += 1
        line = node.start_mark.line + 1
        if count[0] > MAX_NODES or len(where) > 50:
            raise MocapError(f"{path}:{line}: document too large or too deeply nested")
        lines.setdefault(where, line)
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                key = str(key_node.value) if isinstance(key_node, yaml.ScalarNode) else None
                if key is None or key_node.tag == "tag:yaml.org,2002:merge":
                    raise MocapError(f"{path}:{key_node.start_mark.line + 1}: keys must be names")
                here = (*where, key)
                if key in out:
                    raise MocapError(
                        f"{path}:{key_node.start_mark.line + 1}: field "
                        f"{'.'.join(map(str, here))}: duplicate key {key!r} "
                        f"(first at line {lines[here]})"
                    )
                lines[here] = key_node.start_mark.line + 1
                out[key] = build(value_node, here)
            return out
        if isinstance(node, yaml.SequenceNode):
            return [build(item, (*where, i)) for i, item in enumerate(node.value)]
        try:
            return _SCALARS.construct_object(node, deep=True)
        except (yaml.constructor.ConstructorError, ValueError) as err:
            raise MocapError(
                f"{path}:{line}: value {node.value!r} not allowed (tag {node.tag}): plain "
                "data only (maps, lists, strings, numbers, true/false, null)"
            ) from err

    data = build(node, ())
    if not isinstance(data, dict):
        raise MocapError(f"{path}:{node.start_mark.line + 1}: expected a mapping of keys")
    return data, lines


_SCALARS = yaml.constructor.SafeConstructor()


def line_of(lines: dict[PathKey, int], loc: PathKey) -> int:
    p = loc
    while p and p not in lines:
        p = p[:-1]
    return lines.get(p, 0)
