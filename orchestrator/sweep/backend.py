"""Where a sweep's chunks run: the base class of the process-pool and Ray backends."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable

from orchestrator.sweep.worker import ChunkJob, ChunkResult

OnResult = Callable[[ChunkResult], None]


class Backend(ABC):
    """Runs chunks of worlds in parallel.

    Attributes:
        name: ``process`` or ``ray`` (the summary's ``run.backend``).
        workers: how many chunks run at once.
    """

    name: str = ""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    @abstractmethod
    def run(self, jobs: Iterable[ChunkJob], on_result: OnResult) -> int | None:
        """Run every job, calling ``on_result`` (in the calling thread) as each finishes.

        ``jobs`` is read as the workers take them (a few per worker ahead), never all at
        once: a sweep of millions of seeds holds only the chunks in flight. A stop signal
        (a KeyboardInterrupt: Ctrl-C, or SIGTERM and SIGHUP under
        :class:`~orchestrator.sweep.stop_signals.StopSignals`) stops the workers; the
        chunks that finished, and the worlds of running chunks that finished, are still
        passed to ``on_result``.

        Returns:
            the signal that stopped the sweep (``signal.SIGINT`` for a plain
            KeyboardInterrupt), or None when every job ran.
        """


def lost_chunk(job: ChunkJob, message: str) -> ChunkResult:
    """Error records for the worlds of a chunk whose worker died (or that raised): each
    with the scene its seed draws, the task loaded here unchecked as the workers load it
    (no objects when the task no longer loads)."""
    from hal.exceptions import FrameworkError
    from orchestrator.sweep.worker import loaded_task
    from orchestrator.sweep.world_record import ERROR, WorldRecord, error_record

    try:
        loaded = loaded_task(job.task_path, job.overrides)
    except FrameworkError:
        return ChunkResult([
            WorldRecord(seed, ERROR, False, ERROR, message,
                        world={"seed": seed, "objects": {}}).to_dict()
            for seed in job.seeds
        ])
    return ChunkResult([error_record(loaded, seed, message).to_dict() for seed in job.seeds])
