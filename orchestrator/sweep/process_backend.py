"""Chunks in worker processes on this machine (``concurrent.futures``, spawn context).

Spawn, not fork, deliberately: each worker is a fresh interpreter that inherits no threads,
locks or BLAS state from the parent (which has trained skills and may hold a terminal
progress thread), it behaves the same on Linux and macOS, and its start-up (~1 s of
imports) is paid once per worker, not per world.

Each worker dies with the parent, however the parent ends
(:func:`~orchestrator.sweep.worker.die_with_parent`), and a stop (a stop signal) cancels
the running chunks through an event, waits :data:`STOP_GRACE_S` at most for them, then
kills what is left.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from orchestrator.sweep.backend import Backend, OnResult, lost_chunk
from orchestrator.sweep.stop_signals import stop_signal
from orchestrator.sweep.worker import ChunkJob, ChunkResult, init_pool_worker, run_chunk

#: chunks queued per worker beyond the one it runs
AHEAD = 1
#: longest wait for the running chunks after a stop, s (they stop within 50 ticks)
STOP_GRACE_S = 30.0


class ProcessBackend(Backend):
    """``workers`` processes; a stop event set on a stop signal makes them drop the
    current world within 50 ticks, so a stop takes well under a second."""

    name = "process"

    def run(self, jobs: Iterable[ChunkJob], on_result: OnResult) -> int | None:
        ctx = multiprocessing.get_context("spawn")
        cancel = ctx.Event()
        pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=ctx,
            initializer=init_pool_worker,
            initargs=(cancel, os.getpid()),
        )
        todo: Iterator[ChunkJob] = iter(jobs)
        pending: dict[Future[ChunkResult], ChunkJob] = {}
        stopped: int | None = None
        try:
            self._submit(pool, todo, pending)
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    job = pending.pop(fut)
                    on_result(_result(fut, job))
                self._submit(pool, todo, pending)
        except KeyboardInterrupt as err:
            stopped = stop_signal(err)  # later signals: ignored by StopSignals
            cancel.set()
            for fut in pending:
                fut.cancel()
            running = [f for f in pending if not f.cancelled()]
            _, late = wait(running, timeout=STOP_GRACE_S)
            if late:
                _kill_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)
            for fut, job in pending.items():
                if not fut.cancelled() and fut not in late:
                    on_result(_result(fut, job))
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return stopped

    def _submit(
        self,
        pool: ProcessPoolExecutor,
        todo: Iterator[ChunkJob],
        pending: dict[Future[ChunkResult], ChunkJob],
    ) -> None:
        """Keep ``(1 + AHEAD) * workers`` chunks in flight."""
        while len(pending) < (1 + AHEAD) * self.workers:
            job = next(todo, None)
            if job is None:
                return
            pending[pool.submit(run_chunk, job)] = job


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's processes (a chunk that did not stop when asked)."""
    for process in list((pool._processes or {}).values()):  # None once shut down
        process.kill()


def _result(fut: Future[ChunkResult], job: ChunkJob) -> ChunkResult:
    try:
        return fut.result()
    except BrokenProcessPool as err:
        return lost_chunk(job, f"BrokenProcessPool: a worker process died ({err})")
    except Exception as err:  # the chunk itself failed (e.g. the task no longer loads)
        return lost_chunk(job, f"{type(err).__name__}: {err}".splitlines()[0])
