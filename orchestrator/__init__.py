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

import json
import math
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

    return load(path, override_strings(overrides), check_world)


def override_strings(overrides: Overrides | None) -> list[str]:
    """``overrides`` as the loader's ``KEY=VALUE`` strings (a mapping's values written as
    YAML flow text that reads back as the same value)."""
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [f"{key}={_yaml_text(value)}" for key, value in overrides.items()]
    if isinstance(overrides, str) or not all(isinstance(o, str) for o in overrides):
        raise TypeError(
            "overrides: expected a mapping {'KEY': value} or a list of 'KEY=VALUE' strings,"
            f" got {overrides!r}"
        )
    return list(overrides)


def _yaml_text(value: Any) -> str:
    """``value`` as YAML flow text the task file's reader (YAML 1.1 numbers, 1.2
    booleans) reads back as ``value``; numpy arrays and scalars as their lists/numbers."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        mantissa, e, exponent = repr(value).partition("e")
        # YAML 1.1 reads 1e-05 as a string: it wants the dot and the exponent's sign
        return mantissa + ("" if "." in mantissa else ".0") + (e + exponent if e else "")
    if isinstance(value, str):
        return json.dumps(value)  # a double-quoted YAML scalar: never a number or a bool
    if isinstance(value, Mapping):
        items = (f"{json.dumps(str(k))}: {_yaml_text(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_text(v) for v in value) + "]"
    raise TypeError(
        f"override value {value!r}: expected YAML data (None, bool, int, float, str, list,"
        f" dict), got {type(value).__name__}"
    )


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
