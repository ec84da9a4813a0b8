"""Orchestrator: YAML task files, the state machine, the control loop, MCAP logs, the CLI.

>>> from orchestrator import load_task_file, read_log, run_task
>>> loaded = load_task_file("tasks/pour.yaml", {"states.pour.timeout": 30})  # doctest: +SKIP
>>> result, log = run_task(loaded, seed=7)  # doctest: +SKIP
>>> read_log(log).result["outcome"]  # doctest: +SKIP
'done'

The names are imported when first used (``import orchestrator`` loads neither the robot
model nor the log reader); ``__version__`` is the installed package's version.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from orchestrator.exceptions import OrchestratorError, TaskFileError

if TYPE_CHECKING:
    from orchestrator.control_loop import RunResult
    from orchestrator.logging.log_reader import LogError, RunLog, read_log
    from orchestrator.schema.loader import LoadedTask
    from orchestrator.schema.models import TaskFile
    from orchestrator.session import run_task

    __version__: str

__all__ = [
    "LoadedTask",
    "LogError",
    "OrchestratorError",
    "RunLog",
    "RunResult",
    "TaskFile",
    "TaskFileError",
    "__version__",
    "load_task_file",
    "read_log",
    "run_task",
]

#: the names imported on first use, and the module each comes from
_LAZY = {
    "LoadedTask": "orchestrator.schema.loader",
    "TaskFile": "orchestrator.schema.models",
    "RunResult": "orchestrator.control_loop",
    "run_task": "orchestrator.session",
    "read_log": "orchestrator.logging.log_reader",
    "RunLog": "orchestrator.logging.log_reader",
    "LogError": "orchestrator.logging.log_reader",
}

#: a task file's overrides: ``{"states.pour.timeout": 5}`` or ``["states.pour.timeout=5"]``
Overrides: TypeAlias = Mapping[str, Any] | Sequence[str]


def load_task_file(
    path: str | Path, overrides: Overrides | None = None, check_world: bool = True
) -> LoadedTask:
    """Read, include, override, validate and check a task file
    (:func:`orchestrator.schema.loader.load_task_file`).

    Args:
        path: the YAML task file.
        overrides: dotted keys and their values, as a mapping of Python values
            (``{"states.pour.timeout": 5}``) or as ``KEY=VALUE`` strings with YAML values
            (``["states.pour.timeout=5"]``, as ``run-task --set``).
        check_world: also build the robot in the nominal scene and check every goal.

    Raises:
        TaskFileError: anything wrong, with file and line.
        TypeError: ``overrides`` is neither (a single string, a value that is not YAML
            data).
    """
    from orchestrator.schema.loader import load_task_file as load

    return load(path, overrides, check_world)


def __getattr__(name: str) -> Any:
    if name == "__version__":  # one distribution (baxter-pbd) holds both packages
        import hal

        globals()[name] = version = hal.__version__
        return version
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'orchestrator' has no attribute {name!r}")
