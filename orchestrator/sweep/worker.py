"""What runs inside a sweep worker (a pool process or a Ray task): a chunk of seeds.

A :class:`ChunkJob` is small and picklable (the task file's path and overrides, the
seeds); the worker loads the task once per process (:func:`loaded_task`, cached) from the
models the parent trained, so no worker ever trains. BLAS/OpenMP pools are pinned to one
thread per worker (:func:`pin_threads`): N workers on N cores, no oversubscription. A pool
worker dies with its parent, however the parent ends (:func:`die_with_parent`: even a
SIGKILL of the parent leaves no worker behind holding the caller's pipes).
"""

from __future__ import annotations

import ctypes
import functools
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: environment variables that size the BLAS/OpenMP thread pools
THREAD_VARS = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)

_cancel_event: Any = None  # a multiprocessing.Event set by the parent to stop the sweep

#: ``prctl`` option: the signal this process gets when its parent dies (Linux)
PR_SET_PDEATHSIG = 1
#: how often the fallback watch of the parent looks, s
PARENT_POLL_S = 0.5


@dataclass(frozen=True)
class ChunkJob:
    """A chunk of worlds to run.

    Attributes:
        task_path: the task file (absolute).
        overrides: ``KEY=VALUE`` overrides, the sweep's and ``models_dir=<snapshot>``.
        seeds: the worlds' seeds.
        log_dir: where to write one MCAP log per world (None: no logs).
        argv: the sweep's command line (the logs' ``run`` metadata).
    """

    task_path: str
    overrides: tuple[str, ...]
    seeds: tuple[int, ...]
    log_dir: str | None = None
    argv: tuple[str, ...] = ()


@dataclass(frozen=True)
class ChunkResult:
    """The records (as dicts) of the worlds of a chunk that ran; ``cancelled``: the
    sweep stopped before the chunk's last world; ``cpu_s``: the worker's CPU time for the
    chunk (user + system, s: a throughput figure that contention on the machine does not
    inflate, unlike wall time)."""

    records: list[dict[str, Any]]
    cancelled: bool = False
    cpu_s: float = 0.0


def thread_env() -> dict[str, str]:
    """``{VAR: "1"}`` for every thread-pool variable."""
    return dict.fromkeys(THREAD_VARS, "1")


def pin_threads() -> None:
    """One BLAS/OpenMP thread in this process (libraries loaded later read the
    environment; already loaded ones are limited through threadpoolctl)."""
    os.environ.update(thread_env())
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # scikit-learn brings it; without it the variables must do
        return
    threadpool_limits(limits=1)


def _parent_death_signal(signum: int) -> bool:
    """Ask Linux to send ``signum`` to this process when its parent dies; False when
    this is not Linux or ``prctl`` is unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return False
    prctl.restype = ctypes.c_int
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    return bool(prctl(PR_SET_PDEATHSIG, signum, 0, 0, 0) == 0)


def _watch_parent(parent_pid: int, poll_s: float) -> None:
    while os.getppid() == parent_pid:
        time.sleep(poll_s)
    os._exit(1)  # the parent is gone: nobody will read a result


def die_with_parent(parent_pid: int, poll_s: float = PARENT_POLL_S) -> str:
    """End this process as soon as its parent (``parent_pid``) ends, however it ends.

    On Linux the kernel does it (``prctl(PR_SET_PDEATHSIG, SIGKILL)``); elsewhere, or if
    ``prctl`` fails, a daemon thread polls :func:`os.getppid` every ``poll_s`` s (a parent
    that dies is replaced by another: init or a subreaper). A parent that died before
    this call ends the process at once.

    Returns:
        ``"prctl"`` or ``"poll"``: how the parent is watched.
    """
    how = "prctl" if _parent_death_signal(signal.SIGKILL) else "poll"
    if os.getppid() != parent_pid:  # died before the watch began
        os._exit(1)
    if how == "poll":
        threading.Thread(
            target=_watch_parent, args=(parent_pid, poll_s), name="parent-watch", daemon=True
        ).start()
    return how


def init_pool_worker(cancel_event: Any, parent_pid: int | None = None) -> None:
    """Initialiser of a pool process: pinned threads, the parent's stop event, deaf to
    the terminal's Ctrl-C (the parent decides when to stop, through the event) and dead
    with the parent ``parent_pid`` (:func:`die_with_parent`; None: not watched)."""
    global _cancel_event
    _cancel_event = cancel_event
    if parent_pid is not None:
        die_with_parent(parent_pid)
    pin_threads()
    if sys.platform != "win32":
        os.setpgrp()  # out of the terminal's foreground group: Ctrl-C reaches the parent
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _cancelled() -> bool:
    return _cancel_event is not None and bool(_cancel_event.is_set())


@functools.lru_cache(maxsize=4)
def loaded_task(task_path: str, overrides: tuple[str, ...]) -> Any:
    """The task, loaded once per process (already checked by the parent)."""
    from orchestrator.schema.loader import load_task_file

    return load_task_file(task_path, list(overrides), check_world=False)


def log_name(task: str, seed: int) -> str:
    """A world's log file name: ``<task>-seed<seed>.mcap``."""
    return f"{task}-seed{seed}.mcap"


def run_chunk(job: ChunkJob, cancelled: Callable[[], bool] | None = None) -> ChunkResult:
    """Run the worlds of ``job`` in order; stops early when the sweep is cancelled."""
    from orchestrator.sweep.world_record import WorldCancelled, run_world

    is_cancelled = cancelled or _cancelled
    # a world's contract warnings are in its record (the summary relates them), not
    # printed by every worker
    logging.getLogger("orchestrator.contracts").setLevel(logging.ERROR)
    cpu0 = time.process_time()
    loaded = loaded_task(job.task_path, job.overrides)
    records: list[dict[str, Any]] = []
    for seed in job.seeds:
        if is_cancelled():
            return ChunkResult(records, True, time.process_time() - cpu0)
        path = name = None
        if job.log_dir is not None:
            name = log_name(loaded.task.name, seed)
            path = Path(job.log_dir) / name
            name = f"logs/{name}"
        try:
            record = run_world(loaded, seed, path, name, is_cancelled, list(job.argv) or None)
        except WorldCancelled:
            return ChunkResult(records, True, time.process_time() - cpu0)
        records.append(record.to_dict())
    return ChunkResult(records, False, time.process_time() - cpu0)


def run_chunk_pinned(job: ChunkJob) -> ChunkResult:
    """:func:`run_chunk` after :func:`pin_threads` (Ray tasks have no initialiser)."""
    _pin_once()
    return run_chunk(job, cancelled=lambda: False)


@functools.lru_cache(maxsize=1)
def _pin_once() -> None:
    pin_threads()
