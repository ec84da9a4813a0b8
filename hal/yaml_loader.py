"""YAML as the framework reads it: PyYAML's safe loader with YAML 1.2 booleans, bounded.

YAML 1.1 (PyYAML's default) reads bare ``on``, ``off``, ``yes``, ``no``, ``y``, ``n`` as
booleans, which would turn a scene's ``on:`` key or a state's ``on:`` map into ``True``;
here only ``true``/``false`` are booleans.

Every input is bounded, so that a hostile or mistaken file fails with one message instead
of eating the machine's memory:

* :func:`read_limited` reads only a regular file (not a folder, a FIFO, a device or a
  socket: ``/dev/zero`` never ends) of at most :data:`MAX_FILE_BYTES`;
* :class:`Yaml12Loader` refuses more than :data:`MAX_ALIASES` alias uses and nesting deeper
  than :data:`MAX_DEPTH` levels, at the line where it happens;
* :func:`load_yaml` also refuses a document that expands (aliases followed) to more than
  :data:`MAX_NODES` nodes or :data:`MAX_DEPTH` levels (an "alias bomb").

Task files add their own checks on top (:mod:`orchestrator.schema.yaml_reader`).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from hal.exceptions import HalError

#: largest YAML file read (task, scene, mapping files are a few kB)
MAX_FILE_BYTES = 2_000_000
#: alias uses allowed in one document
MAX_ALIASES = 100
#: nesting levels allowed (in the text, and with the aliases expanded)
MAX_DEPTH = 100
#: nodes allowed in a document with its aliases expanded
MAX_NODES = 100_000


class InputFileError(HalError):
    """An input file that is not read: not a regular file, or larger than allowed."""


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _not_regular(mode: int) -> str | None:
    """What a file of ``mode`` is when it is not a regular file, else None."""
    if stat.S_ISREG(mode):
        return None
    return next((kind for test, kind in _KINDS if test(mode)), "not a regular file")


def _refuse(what: str, kind: str, limit: int) -> InputFileError:
    return InputFileError(
        f"the {what} is {kind} (allowed: a regular file of at most {limit} bytes)"
    )


def check_file(path: str | Path, limit: int = MAX_FILE_BYTES, what: str = "file") -> None:
    """Refuse ``path`` unless it is a regular file of at most ``limit`` bytes (checked
    without opening it: opening a FIFO blocks).

    Raises:
        FileNotFoundError: no such file.
        InputFileError: a folder, FIFO, device or socket, or larger than ``limit``.
    """
    info = os.stat(path)
    kind = _not_regular(info.st_mode)
    if kind is not None:
        raise _refuse(what, kind, limit)
    if info.st_size > limit:
        raise _refuse(what, f"{info.st_size} bytes long", limit)


def read_limited(path: str | Path, limit: int = MAX_FILE_BYTES, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, refused beyond ``limit`` bytes.

    The file is checked before it is opened (opening a FIFO blocks; reading a device may
    never end) and again once open (it may have been replaced in between), and at most
    ``limit + 1`` bytes are read whatever its size claims (``/proc`` files claim 0).

    Args:
        what: what the file is, for the messages (``"scene file"``).

    Raises:
        FileNotFoundError: no such file.
        InputFileError: a folder, FIFO, device or socket, or larger than ``limit``.
        OSError: it cannot be read (permissions).
    """
    check_file(path, limit, what)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        kind = _not_regular(info.st_mode)
        if kind is not None:
            raise _refuse(what, kind, limit)
        if info.st_size > limit:
            raise _refuse(what, f"{info.st_size} bytes long", limit)
        chunks: list[bytes] = []
        size = 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    if size > limit:
        raise _refuse(what, f"longer than {limit} bytes", limit)
    return b"".join(chunks)


class Yaml12Loader(yaml.SafeLoader):
    """Safe constructors only, YAML 1.2 booleans, bounded aliases and nesting."""

    _aliases = 0
    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise yaml.MarkedYAMLError(
                    None,
                    None,
                    f"more than {MAX_ALIASES} aliases (alias bomb?)",
                    self.peek_event().start_mark,
                )
        # the composer recurses once per level: refuse deep nesting before Python's stack
        # limit turns it into a RecursionError
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.MarkedYAMLError(
                    None,
                    None,
                    f"nested more than {MAX_DEPTH} levels deep",
                    self.peek_event().start_mark,
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


Yaml12Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)


def _expanded(node: yaml.Node, sizes: dict[int, int], depth: int = 1) -> int:
    """Nodes under ``node`` with its aliases followed (memoised: linear in the text)."""
    if depth > MAX_DEPTH:
        raise yaml.MarkedYAMLError(
            None,
            None,
            f"nested more than {MAX_DEPTH} levels deep (after aliases)",
            node.start_mark,
        )
    known = sizes.get(id(node))
    if known is not None:
        return known
    total = 1
    if isinstance(node, yaml.SequenceNode):
        total += sum(_expanded(item, sizes, depth + 1) for item in node.value)
    elif isinstance(node, yaml.MappingNode):
        total += sum(
            _expanded(k, sizes, depth + 1) + _expanded(v, sizes, depth + 1) for k, v in node.value
        )
    if total > MAX_NODES:
        raise yaml.MarkedYAMLError(
            None,
            None,
            f"the document expands to more than {MAX_NODES} nodes (alias bomb?)",
            node.start_mark,
        )
    sizes[id(node)] = total
    return total


def load_yaml(text: str) -> Any:
    """One YAML document of ``text`` as plain data (None for an empty one), within the
    bounds of this module.

    Raises:
        yaml.YAMLError: not YAML, or beyond a bound (:class:`yaml.MarkedYAMLError`, with
            the line).
    """
    loader = Yaml12Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded(node, {})
        return loader.construct_document(node)
    finally:
        loader.dispose()
