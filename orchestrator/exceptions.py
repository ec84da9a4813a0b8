"""Errors of the orchestrator, below the framework's root :class:`hal.FrameworkError`."""

from __future__ import annotations

from pathlib import Path

from hal.exceptions import FrameworkError


class OrchestratorError(FrameworkError):
    """Root of the orchestrator's errors."""


class TaskFileError(OrchestratorError):
    """A task file that cannot be used; the message is ``FILE:LINE: field X: message``.

    Attributes:
        path: the task file.
        line: 1-based line of the offending node (0 when unknown).
        field: dotted path of the field (``states.pour.timeout``), or "" for the file.
    """

    def __init__(self, path: str | Path, line: int, field: str, message: str) -> None:
        self.path = str(path)
        self.line = line
        self.field = field
        self.detail = message
        where = f"{self.path}:{line}" if line > 0 else self.path
        what = f"field {field}: " if field else ""
        super().__init__(f"{where}: {what}{message}")


class TaskRuntimeError(OrchestratorError):
    """A task that cannot be run as configured (skill training failed, unusable world)."""
