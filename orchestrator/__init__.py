"""Orchestrator: YAML task files, the state machine, the control loop, MCAP logs, the CLI.

>>> from orchestrator import load_task_file, run_task
"""

from orchestrator.exceptions import OrchestratorError, TaskFileError
from orchestrator.schema.loader import LoadedTask, load_task_file
from orchestrator.schema.models import TaskFile

__all__ = ["LoadedTask", "OrchestratorError", "TaskFile", "TaskFileError", "load_task_file"]
