"""Errors of the orchestrator, below the framework's root :class:`hal.FrameworkError`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from signal import Signals

from hal.exceptions import FrameworkError, did_you_mean

__all__ = [
    "OrchestratorError",
    "Problem",
    "Stopped",
    "TaskFileError",
    "TaskRuntimeError",
    "did_you_mean",
]


class OrchestratorError(FrameworkError):
    """Root of the orchestrator's errors."""


class Stopped(KeyboardInterrupt):
    """A stop signal (SIGTERM, SIGHUP, a sweep's SIGINT) raised as a KeyboardInterrupt, so
    whatever stops on Ctrl-C stops on it too; the command exits with ``128 + signum``.

    Attributes:
        signum: the signal's number (``signal.SIGTERM``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(Signals(signum).name)
        self.signum = signum


@dataclass(frozen=True)
class Problem:
    """One thing wrong in a task file (or a file it includes).

    Attributes:
        path: the file the problem is in.
        line: 1-based line of the offending node (0 when unknown).
        field: dotted path of the field (``states.pour.timeout``), or "" for the file.
        message: what is wrong, with the bad value and the allowed ones.
    """

    path: str
    line: int
    field: str
    message: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", str(self.path))  # accept a Path too

    def __str__(self) -> str:
        """``FILE:LINE: field X: message`` (no line when it is unknown, no field for the file)."""
        where = f"{self.path}:{self.line}" if self.line > 0 else self.path
        what = f"field {self.field}: " if self.field else ""
        return f"{where}: {what}{self.message}"


class TaskFileError(OrchestratorError):
    """A task file that cannot be used: one or more :class:`Problem`.

    The message is every problem, one ``FILE:LINE: field X: message`` per line, sorted by
    file then line.

    Attributes:
        problems: all of them, in the order of the message.
        path: the first problem's file.
        line: the first problem's line (0 when unknown).
        field: the first problem's field, or "" for the file.
        detail: the first problem's message.
    """

    def __init__(self, path: str | Path, line: int, field: str, message: str) -> None:
        self._set((Problem(str(path), line, field, message),))

    @classmethod
    def of(cls, problems: Sequence[Problem]) -> TaskFileError:
        """One error carrying ``problems`` (duplicates dropped, sorted by file then line)."""
        ordered = sorted(dict.fromkeys(problems), key=lambda p: (p.path, p.line))
        if not ordered:
            raise ValueError("TaskFileError.of needs at least one problem")
        first = ordered[0]
        err = cls(first.path, first.line, first.field, first.message)
        err._set(tuple(ordered))
        return err

    def _set(self, problems: tuple[Problem, ...]) -> None:
        first = problems[0]
        self.problems = problems
        self.path = first.path
        self.line = first.line
        self.field = first.field
        self.detail = first.message
        self.args = ("\n".join(str(p) for p in problems),)

    def __reduce__(self) -> tuple[object, tuple[tuple[Problem, ...]]]:
        # pickled by its problems (a process pool sends errors back to the parent)
        return (type(self).of, (self.problems,))


class TaskRuntimeError(OrchestratorError):
    """A task that cannot be run as configured (skill training failed, unusable world)."""
