"""A safe YAML reader that remembers where every value came from.

* Only the safe constructors: a tag that would build a Python object (``!!python/...``) or
  any unknown tag is an error naming its line.
* Duplicate keys in a mapping are an error (PyYAML silently keeps the last one).
* Aliases are bounded: at most :data:`MAX_ALIASES` alias uses per document, and at most
  :data:`MAX_NODES` nodes after expanding them, so an "alias bomb" (billion laughs) fails
  fast instead of eating the memory; nesting is bounded (:data:`MAX_DEPTH` levels, and
  after expanding aliases) so that it fails with the line instead of a RecursionError.
* Booleans follow YAML 1.2 (only ``true``/``false``): YAML 1.1 reads bare ``on``, ``off``,
  ``yes``, ``no``, ``y``, ``n`` as booleans, which would turn an ``on:`` key or a ``no``
  value into ``True``/``False``. Mapping keys are always strings.
* :class:`Located` returns the data together with a map from a field path (a tuple of keys
  and list indices) to its 1-based line, and the file each field came from (another
  file's data can be grafted in, :meth:`Located.include`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hal.yaml_loader import (  # the bounds are the HAL reader's, shared by every YAML input
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_NODES,
    InputFileError,
    Yaml12Loader,
    read_limited,
)
from orchestrator.exceptions import TaskFileError

MAX_BYTES = MAX_FILE_BYTES
PathKey = tuple[str | int, ...]


_SAFE_TAGS = {
    "tag:yaml.org,2002:" + t
    for t in ("str", "int", "float", "bool", "null", "map", "seq", "timestamp")
}


@dataclass
class Located:
    """Plain data read from YAML, the line of every field in it and the file it came from.

    Data from other files can be grafted in (:meth:`include`): then every field path knows
    its file (:meth:`source`) and its line in that file (:meth:`line`).

    Attributes:
        data: the plain data (dicts, lists, scalars).
        lines: field path -> 1-based line (in the field's file).
        path: the file the data was read from (None for data built in memory).
        text: that file's text.
        sources: field path -> file, for the subtrees grafted from other files.
    """

    data: Any
    lines: dict[PathKey, int] = field(default_factory=dict)
    path: Path | None = None
    text: str = ""
    sources: dict[PathKey, Path] = field(default_factory=dict)

    def line(self, path: PathKey) -> int:
        """The line of ``path`` or, if it is missing, of its nearest present parent."""
        p = tuple(path)
        while p and p not in self.lines:
            p = p[:-1]
        return self.lines.get(p, 1)

    def source(self, path: PathKey) -> Path | None:
        """The file ``path`` came from: the file grafted at its nearest parent (or at
        ``path`` itself), else :attr:`path`."""
        p = tuple(path)
        while p not in self.sources:
            if not p:
                return self.path
            p = p[:-1]
        return self.sources[p]

    def include(self, at: PathKey, other: Located, path: Path) -> None:
        """Put ``other``'s data at ``at`` (whose parent must exist), replacing the value
        there, with ``other``'s lines; fields under ``at`` then come from ``path``."""
        if not at:
            raise ValueError("include needs a field path, not the top of the document")
        parent = self.data
        for part in at[:-1]:
            parent = parent[part]
        parent[at[-1]] = other.data
        n = len(at)
        for table in (self.lines, self.sources):
            for key in [k for k in table if k[:n] == at]:
                del table[key]
        self.lines.update({(*at, *k): v for k, v in other.lines.items()})
        self.sources.update({(*at, *k): v for k, v in other.sources.items()})
        self.sources[at] = Path(path)


class _Builder:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.lines: dict[PathKey, int] = {}
        self.nodes = 0

    def fail(self, node: yaml.Node, message: str) -> TaskFileError:
        return TaskFileError(self.path, node.start_mark.line + 1, "", message)

    def build(self, node: yaml.Node, where: PathKey) -> Any:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise self.fail(node, f"document expands to more than {MAX_NODES} nodes (alias bomb?)")
        if len(where) > MAX_DEPTH:  # aliases nested in aliases, each within MAX_DEPTH
            raise self.fail(node, f"nested more than {MAX_DEPTH} levels deep (after aliases)")
        self.lines.setdefault(where, node.start_mark.line + 1)
        if node.tag not in _SAFE_TAGS:
            raise self.fail(
                node,
                f"YAML tag {node.tag!r} is not allowed (task files are plain data; "
                "allowed: maps, lists, strings, numbers, true/false, null)",
            )
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    raise self.fail(key_node, "mapping keys must be plain names")
                if key_node.tag == "tag:yaml.org,2002:merge":
                    raise self.fail(key_node, "merge keys (<<) are not allowed")
                key = str(key_node.value)
                here: PathKey = (*where, key)
                if key in out:
                    raise TaskFileError(
                        self.path,
                        key_node.start_mark.line + 1,
                        ".".join(str(p) for p in here),
                        f"duplicate key {key!r} (first at line {self.lines[here]})",
                    )
                self.lines[here] = key_node.start_mark.line + 1
                out[key] = self.build(value_node, here)
            return out
        if isinstance(node, yaml.SequenceNode):
            return [self.build(item, (*where, i)) for i, item in enumerate(node.value)]
        return _SCALARS.construct_object(node, deep=True)


_SCALARS = yaml.constructor.SafeConstructor()


def read_yaml(path: str | Path, what: str = "task file") -> Located:
    """Read one YAML document safely, with line numbers.

    Args:
        path: the YAML file.
        what: what the file is, for the messages (``"scene file"``: "scene file not found").

    Raises:
        TaskFileError: missing or unreadable file, empty document, syntax error, a tag,
            a duplicate key, an alias bomb.
    """
    path = Path(path)
    try:
        raw = read_limited(path, MAX_BYTES, what)
    except FileNotFoundError:
        raise TaskFileError(path, 0, "", f"{what} not found") from None
    except InputFileError as err:
        raise TaskFileError(path, 0, "", str(err)) from err
    except OSError as err:
        raise TaskFileError(path, 0, "", f"cannot read the {what} ({err.strerror})") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise TaskFileError(path, 0, "", f"not UTF-8 text ({err.reason})") from err
    try:
        loader = Yaml12Loader(text)  # the reader checks for unprintable characters here
    except yaml.reader.ReaderError as err:
        line = text.count("\n", 0, max(err.position, 0)) + 1
        raise TaskFileError(
            path, line, "", f"character {err.character:#06x} is not allowed in YAML"
        ) from err
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else 0
        problem = err.problem or err.context or "invalid YAML"
        raise TaskFileError(path, line, "", f"YAML syntax error: {problem}") from err
    except yaml.YAMLError as err:
        raise TaskFileError(path, 0, "", f"YAML error: {err}") from err
    finally:
        loader.dispose()
    if node is None:
        raise TaskFileError(path, 1, "", f"the {what} is empty (expected a mapping)")
    builder = _Builder(path)
    try:
        data = builder.build(node, ())
    except (yaml.constructor.ConstructorError, ValueError) as err:
        raise TaskFileError(path, 0, "", f"unreadable value: {err}") from err
    if not isinstance(data, dict):
        raise TaskFileError(
            path, node.start_mark.line + 1, "", "expected a mapping at the top of the file"
        )
    return Located(data, builder.lines, path, text)
