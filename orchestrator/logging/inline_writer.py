"""The log written on the control thread: each batch formatted as it arrives.

What a sweep's worlds use (every core runs a world) and where no process can be forked.
The batches are the bytes the writer process would receive, formatted by the same
:class:`~orchestrator.logging.log_formatter.LogFormatter`, so the file holds the same
messages. A write that fails (a full disk) is raised once as a
:class:`~orchestrator.logging.log_batch.LogWriterError` naming the file; the file keeps
what reached it and nothing more is written.
"""

from __future__ import annotations

import logging
import time as wall
from pathlib import Path
from typing import IO

from orchestrator.logging.log_batch import LogFullError, LogWriterError, full_message, write_error
from orchestrator.logging.log_formatter import LogFormatter, LogSetup

log = logging.getLogger(__name__)


class InlineWriter:
    """Formats and writes batches on the calling thread.

    Args:
        path: the log file (for messages); stream: its open stream (closed when the file
            is finished or a write fails); setup: the run's layout; max_bytes: the size
            at which :meth:`send` raises :class:`LogFullError` (once).
    """

    def __init__(
        self, path: Path, stream: IO[bytes], setup: LogSetup, max_bytes: int = 2**31
    ) -> None:
        self.path = path
        self._flush_s = setup.flush_s
        self._max_bytes = max_bytes
        self._full = False
        #: the write error, once one happened; ``_told``: :meth:`send` raised it
        self.failure: LogWriterError | None = None
        self._told = False
        self.formatter: LogFormatter | None = None
        try:  # the header, the run metadata and the robot's model are written here
            self.formatter = LogFormatter(setup, stream)
        except OSError as err:
            self.failure = LogWriterError(write_error(path, err))
            _close(stream)
        except BaseException:  # a live view that cannot start: the caller reports it
            _close(stream)
            raise

    def _fail(self, err: OSError) -> LogWriterError:
        if self.formatter is not None:
            self.formatter.fail()
        self.failure = LogWriterError(write_error(self.path, err))
        return self.failure

    def send(self, data: bytes) -> None:
        """Write one batch; end the chunk when the last end is ``flush_s`` old.

        Raises:
            LogWriterError: a write failed (once; later batches are dropped).
            LogFullError: the file reached ``max_bytes`` (once).
        """
        formatter = self.formatter
        if self.failure is not None or formatter is None:
            if not self._told:
                self._told = True
                raise self.failure or LogWriterError(f"{self.path}: no log writer")
            return
        try:
            formatter.batch(data)
            if wall.perf_counter() - formatter.last_flush >= self._flush_s:
                formatter.flush()
        except OSError as err:
            self._told = True
            raise self._fail(err) from err
        if not self._full and formatter.writer.size >= self._max_bytes:
            self._full = True
            raise LogFullError(full_message(self.path, self._max_bytes))

    def close(self, data: bytes, quiet: bool) -> None:
        """Write the last batch: the file is finished (after a failure :meth:`send`
        raised: nothing to do).

        Raises:
            LogWriterError: a write failed now (unless ``quiet``: then logged).
        """
        if self.failure is None and self.formatter is not None:
            try:
                self.formatter.batch(data)
                return
            except OSError as err:
                self._fail(err)
        if self._told or self.failure is None:
            return
        self._told = True
        if not quiet:
            raise self.failure
        log.error("%s", self.failure)

    def reap(self, timeout: float) -> None:
        """Nothing to wait for."""


def _close(stream: IO[bytes]) -> None:
    try:
        stream.close()
    except OSError:
        pass
