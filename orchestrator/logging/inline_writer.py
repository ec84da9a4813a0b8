"""The log written on the control thread: each batch formatted as it arrives.

What a sweep's worlds use (every core runs a world) and where no process can be forked.
The batches are the bytes the writer process would receive, formatted by the same
:class:`~orchestrator.logging.log_formatter.LogFormatter`, so the file holds the same
messages.
"""

from __future__ import annotations

import time as wall
from pathlib import Path

from orchestrator.logging.log_formatter import LogFormatter, LogSetup


class InlineWriter:
    """Formats and writes batches on the calling thread.

    Args:
        path: the log file; setup: the run's layout.
    """

    def __init__(self, path: Path, setup: LogSetup) -> None:
        self.formatter = LogFormatter(setup, path.open("wb"))
        self._flush_s = setup.flush_s

    def send(self, data: bytes) -> None:
        """Write one batch; end the chunk when the last end is ``flush_s`` old."""
        formatter = self.formatter
        formatter.batch(data)
        if wall.perf_counter() - formatter.last_flush >= self._flush_s:
            formatter.flush()

    def close(self, data: bytes, quiet: bool) -> None:
        """Write the last batch: the file is finished."""
        self.formatter.batch(data)

    def reap(self, timeout: float) -> None:
        """Nothing to wait for."""
