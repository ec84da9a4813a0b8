"""Chunks in worker processes on this machine (``concurrent.futures``, spawn context).

Spawn, not fork, deliberately: each worker is a fresh interpreter that inherits no threads,
locks or BLAS state from the parent (which has trained skills and may hold a terminal
progress thread), it behaves the same on Linux and macOS, and its start-up (~1 s of
imports) is paid once per worker, not per world.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from orchestrator.sweep.backend import Backend, OnResult, lost_chunk
from orchestrator.sweep.worker import ChunkJob, ChunkResult, init_pool_worker, run_chunk


class ProcessBackend(Backend):
    """``workers`` processes; a stop event set on Ctrl-C makes them drop the current
    world within 50 ticks, so a stop takes well under a second."""

    name = "process"

    def run(self, jobs: Sequence[ChunkJob], on_result: OnResult) -> bool:
        ctx = multiprocessing.get_context("spawn")
        cancel = ctx.Event()
        pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=ctx,
            initializer=init_pool_worker,
            initargs=(cancel,),
        )
        pending: dict[Future[ChunkResult], ChunkJob] = {}
        interrupted = False
        try:
            for job in jobs:
                pending[pool.submit(run_chunk, job)] = job
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    job = pending.pop(fut)
                    on_result(_result(fut, job))
        except KeyboardInterrupt:
            interrupted = True
            cancel.set()
            for fut in pending:
                fut.cancel()
            pool.shutdown(wait=True, cancel_futures=True)
            for fut, job in pending.items():
                if not fut.cancelled():
                    on_result(_result(fut, job))
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return interrupted


def _result(fut: Future[ChunkResult], job: ChunkJob) -> ChunkResult:
    try:
        return fut.result()
    except BrokenProcessPool as err:
        return lost_chunk(job, f"BrokenProcessPool: a worker process died ({err})")
    except Exception as err:  # the chunk itself failed (e.g. the task no longer loads)
        return lost_chunk(job, f"{type(err).__name__}: {err}".splitlines()[0])
