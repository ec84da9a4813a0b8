"""Output habits every command of the project shares (``run-task``, ``task-log``,
``python -m hal.teleop``): a reader that leaves (``| head``) ends nothing with a
traceback, ``-`` is stdout, an output path is checked before the work, integers are
checked by ``argparse``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TextIO, cast

#: the output name that means stdout
STDOUT = "-"


def at_least(low: int) -> Callable[[str], int]:
    """An ``argparse`` type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        return value

    return parse


#: an ``argparse`` type: a seed, an integer >= 0 (numpy's seeds)
seed_value = at_least(0)


class _ReaderStdout:
    """``sys.stdout`` while a command runs: once the reader has gone (``| head`` closed
    the pipe), what is written goes to ``os.devnull`` instead of raising."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.reader_gone = False

    def write(self, text: str) -> int:
        if not self.reader_gone:
            try:
                self.stream.write(text)
            except BrokenPipeError:
                self._to_devnull()
        return len(text)

    def flush(self) -> None:
        if not self.reader_gone:
            try:
                self.stream.flush()
            except BrokenPipeError:
                self._to_devnull()

    def _to_devnull(self) -> None:
        # what is still buffered goes to devnull too (the interpreter flushes it at exit)
        self.reader_gone = True
        try:
            fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):  # not a file (a test's capture)
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


@contextmanager
def reader_may_leave() -> Iterator[None]:
    """Run a command whose stdout may be closed by its reader: see the module's text."""
    real = sys.stdout
    guard = _ReaderStdout(real)
    sys.stdout = cast(TextIO, guard)
    try:
        yield
    finally:
        guard.flush()
        sys.stdout = real


def output_problem(path: str | Path, folder: bool = False) -> str | None:
    """Why a command cannot write the file (or the folder) ``path``, None when it can:
    checked before the work, so that a wrong path costs nothing. Missing parent folders
    are fine (the commands create them)."""
    path = Path(path)
    if path.is_dir() and not folder:
        return f"{path} is a folder, expected a file name"
    if path.exists() and folder and not path.is_dir():
        return f"{path} is a file, expected a folder"
    if path.exists():
        writable = os.access(path, os.W_OK | (os.X_OK if folder else 0))
        return None if writable else f"{path} is not writable"
    above = path.parent
    while not above.exists() and above != above.parent:
        above = above.parent
    if not above.is_dir():
        return f"{above} is a file, not a folder"
    if not os.access(above, os.W_OK | os.X_OK):
        return f"{above} is not writable"
    return None


def os_problem(err: OSError) -> str:
    """An ``OSError`` as ``FILE: what`` (no ``[Errno N]``)."""
    what = err.strerror or str(err)
    return f"{err.filename}: {what}" if err.filename else what
