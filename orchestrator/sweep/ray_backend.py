"""Chunks as Ray tasks: a local Ray instance or a cluster (``--ray auto|local|ADDRESS``).

Ray is an optional extra (``pip install 'baxter-pbd[ray]'``). Every node must see the
task file, its demonstrations and the sweep's output folder at the same paths (a shared
file system): a task gets the file's path, not its contents.

A local instance (``--ray local``) is started by this process and shares its fate: Ray
binds the processes it starts to their parent (``prctl(PR_SET_PDEATHSIG)`` on Linux), so
they end with the sweep however it ends. ``ray.init`` puts its own SIGTERM handler in
place (an immediate exit); the sweep's stop handler is put back after it, so SIGTERM and
SIGHUP stop a Ray sweep as Ctrl-C does (:mod:`orchestrator.sweep.stop_signals`).
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Iterable, Iterator
from typing import Any

from orchestrator.sweep.backend import Backend, OnResult, lost_chunk
from orchestrator.sweep.errors import SweepError
from orchestrator.sweep.stop_signals import reinstall, stop_signal
from orchestrator.sweep.worker import ChunkJob, ChunkResult, run_chunk_pinned, thread_env

#: ``--ray`` values that are not addresses
LOCAL, AUTO = "local", "auto"


def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        SweepError: Ray is not installed.
    """
    try:
        import ray
    except ImportError as err:
        raise SweepError(
            "--ray: Ray is not installed (pip install 'baxter-pbd[ray]')"
        ) from err
    return ray


def probe(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast on a ``host:port`` (or ``ray://host:port``) nobody listens on: Ray
    itself retries such an address for minutes.

    Raises:
        SweepError: the TCP connection is refused or times out.
    """
    if address in (LOCAL, AUTO):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise SweepError(
            f"--ray: expected local, auto, HOST:PORT or ray://HOST:PORT, got {address!r}"
        )
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s).close()
    except OSError as err:
        raise SweepError(f"--ray {address}: cannot connect ({err})") from err


class RayBackend(Backend):
    """Connects to (or starts) Ray; ``workers`` is the CPU count of a ``local`` instance
    and, on a cluster, only the size of the chunks (Ray schedules on every CPU).

    Args:
        address: ``local`` (start an instance in this process), ``auto`` (the running
            cluster) or a cluster address (``ray://host:10001``, ``host:6379``).
    """

    name = "ray"

    def __init__(self, workers: int, address: str) -> None:
        super().__init__(workers)
        self.address = address
        self.ray = import_ray()
        probe(address)

    def _connect(self) -> bool:
        """Initialise Ray unless it already is; returns whether this call started it."""
        ray = self.ray
        if ray.is_initialized():
            return False
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": logging.WARNING,
        }
        try:
            if self.address == LOCAL:
                ray.init(num_cpus=self.workers, **kwargs)
            else:
                ray.init(address=self.address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise SweepError(f"--ray {self.address}: cannot connect ({err})") from err
        return True

    def run(self, jobs: Iterable[ChunkJob], on_result: OnResult) -> int | None:
        ray = self.ray
        started = self._connect()
        reinstall()  # ray.init replaced the stop handler of SIGTERM
        stopped: int | None = None
        pending: dict[Any, ChunkJob] = {}
        try:
            remote = ray.remote(num_cpus=1, runtime_env={"env_vars": thread_env()})(
                run_chunk_pinned
            )
            # twice the cluster's CPUs in flight: every CPU busy, one chunk queued for each
            cpus = int(ray.cluster_resources().get("CPU", self.workers))
            limit = 2 * max(1, cpus, self.workers)
            todo: Iterator[ChunkJob] = iter(jobs)
            self._submit(remote, todo, pending, limit)
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    job = pending.pop(ref)
                    on_result(self._result(ref, job))
                self._submit(remote, todo, pending, limit)
        except KeyboardInterrupt as err:
            stopped = stop_signal(err)  # later signals: ignored by StopSignals
            for ref in pending:
                ray.cancel(ref, force=True)
        finally:
            if started:
                ray.shutdown()
        return stopped

    @staticmethod
    def _submit(remote: Any, todo: Iterator[ChunkJob], pending: dict[Any, ChunkJob],
                limit: int) -> None:
        while len(pending) < limit:
            job = next(todo, None)
            if job is None:
                return
            pending[remote.remote(job)] = job

    def _result(self, ref: Any, job: ChunkJob) -> ChunkResult:
        try:
            result: ChunkResult = self.ray.get(ref)
        except Exception as err:  # a worker died or the task failed: its worlds errored
            return lost_chunk(job, f"{type(err).__name__}: {err}".splitlines()[0])
        return result
