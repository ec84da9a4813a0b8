"""Sweeps: one task over many randomised worlds, in parallel processes or on a Ray cluster.

``run-task sweep TASK.yaml --seeds 0:1000 --workers 2`` (see :mod:`orchestrator.sweep.cli`)
trains the task's skills once, runs one world per seed (:mod:`.world_record`) in worker
processes (:mod:`.process_backend`) or Ray tasks (:mod:`.ray_backend`), and writes a
summary (:mod:`.summary`: success, causes, time per state, statistics of the checks'
figures) and a plot of where in the scene the failures are (:mod:`.failure_plot`, drawn
from the scene's :mod:`.footprint`). Ctrl-C, SIGTERM and SIGHUP stop it with a partial
summary, and no worker outlives it (:mod:`.stop_signals`).

>>> from orchestrator.sweep import run_sweep, parse_seeds
"""

from orchestrator.sweep.runner import SweepOptions, SweepResult, run_sweep
from orchestrator.sweep.seed_range import parse_seeds
from orchestrator.sweep.world_record import WorldRecord

__all__ = ["SweepOptions", "SweepResult", "WorldRecord", "parse_seeds", "run_sweep"]
