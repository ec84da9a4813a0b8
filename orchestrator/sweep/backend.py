"""Where a sweep's chunks run: the base class of the process-pool and Ray backends."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

from orchestrator.sweep.worker import ChunkJob, ChunkResult
from orchestrator.sweep.world_record import ERROR, WorldRecord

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
    def run(self, jobs: Sequence[ChunkJob], on_result: OnResult) -> bool:
        """Run every job, calling ``on_result`` (in the calling thread) as each finishes.

        Ctrl-C (KeyboardInterrupt) stops the workers; the chunks that finished, and the
        worlds of running chunks that finished, are still passed to ``on_result``.

        Returns:
            True if the sweep was interrupted.
        """


def lost_chunk(job: ChunkJob, message: str) -> ChunkResult:
    """Error records for the worlds of a chunk whose worker died."""
    from orchestrator.schema.loader import load_task_file
    from orchestrator.world_setup import draw_world

    spec = load_task_file(job.task_path, list(job.overrides), check_world=False).task.robot
    records = []
    for seed in job.seeds:
        draw = draw_world(spec, seed)
        records.append(
            WorldRecord(
                seed, ERROR, False, ERROR, message,
                bottle_xy=draw.bottle_xy,
                glass_offset=draw.glass_offset,
            ).to_dict()
        )
    return ChunkResult(records)
