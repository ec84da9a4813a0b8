"""The run log written by a forked child process: the control loop only copies numbers.

Formatting JSON and writing MCAP costs ~30-45 us a tick. With :class:`ProcessWriter` the
control loop's :class:`~orchestrator.logging.log_sampler.LogSampler` sends its batches of
raw numbers (:mod:`orchestrator.logging.log_batch`) through a pipe to a child process that
formats them with the :class:`~orchestrator.logging.log_formatter.LogFormatter` the inline
writer uses (the same code on the same bytes: the same messages) and runs on the other
core.

The process is *forked*: it starts in 2-4 ms with everything imported and the run's
layout inherited (the ``/tf`` builder with it: the child computes the link transforms of
the sampled configurations on its copy of the robot's kinematics), and reports on a second
pipe, a line each: the file is finished, ~1-2 ms after the close item (``close`` waits for
that line, not for the process's exit, which takes another 5-8 ms of unmapping what it
inherited), the log reached its size limit, or a write failed (a full disk: the line names
the file and the OS error, and ``send`` raises it as a
:class:`~orchestrator.logging.log_batch.LogWriterError`, as it does when the child died);
``spawn``/``forkserver`` would take ~0.5 s of imports before the first write, more than a
whole pour job (~0.15 s). A fork is safe here because the control loop's
process runs one Python thread (checked: with other threads, e.g. in a Ray worker, the
logger writes in-process instead), the child only touches its pipe, its file and
pure-Python formatting, and SIGINT/SIGTERM are blocked around the fork and ignored in the
child: the control process decides when the log ends. The child runs ``SCHED_BATCH`` (no
wake-up preemption of the control loop) off the control process's CPU, with its inherited
objects frozen for its garbage collector. The child is a daemon; ``close`` waits (with a
timeout) for the finished file and ``reap`` for the exit (``run_task`` calls both). When
the control process dies the child sees the pipe's end, keeps everything it received and
exits: no orphan, and a SIGKILL loses only the last batch (< 50 ms). The child inherits
the log path's lock (:class:`~orchestrator.logging.mcap_logger.LogLock`), so the path
stays held until the child is done with the file.
"""

from __future__ import annotations

import atexit
import gc
import logging
import multiprocessing
import multiprocessing.util  # its exit hook is registered before ours
import os
import select
import signal
import threading
import time as wall
import weakref
from multiprocessing.connection import Connection
from pathlib import Path
from typing import IO, Any

from orchestrator.exceptions import OrchestratorError
from orchestrator.logging.log_batch import (
    LogFullError,
    LogWriterError,
    full_message,
    kept,
    write_error,
)
from orchestrator.logging.log_formatter import LogFormatter, LogSetup

log = logging.getLogger(__name__)

#: how long ``close`` waits for the writer process to finish the file [s]
JOIN_S = 30.0
_PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031  # Linux
#: the writer's report lines: the file is finished, the log is full, a write failed
_FINISHED, _FULL, _FAILED = b"F", b"L", b"E"

#: the control process's ends of its writers' pipes (a new child closes its copies)
_LIVE: weakref.WeakSet[Any] = weakref.WeakSet()


def _close_live() -> None:
    """At exit, before multiprocessing joins its children: end the pipes of the writers
    nobody closed (each child then keeps what it received and exits)."""
    for conn in list(_LIVE):
        conn.close()


atexit.register(_close_live)


def _grow_pipe(fd: int) -> None:
    try:
        import fcntl

        fcntl.fcntl(fd, _F_SETPIPE_SZ, _PIPE_BYTES)
    except (ImportError, OSError):  # not Linux, or above the system's limit: 64 KiB
        pass


def python_threads() -> int:
    """Threads this process's Python code started (and the main one). A thread started
    outside Python that once called back into it (a library's runtime: the live view's
    WebSocket server) is listed by :mod:`threading` as a dummy thread for good; it does
    not run Python code, so a fork does not inherit a lock of ours held by it."""
    return sum(1 for t in threading.enumerate() if not isinstance(t, threading._DummyThread))


class ProcessWriter:
    """The control loop's side of a log written by a child process.

    The child reports on a second pipe, one line each: the file is finished, the log
    reached ``max_bytes`` (it goes on), or a write failed (it stops, keeping what reached
    the file). :meth:`send` looks at that pipe after each batch (a poll, ~1 us).

    Args:
        path: the log file (for messages); stream: its open stream (the child's from the
            fork on; left to the caller when no process starts); setup: the run's layout
            (inherited by the child); max_bytes: the size the child reports as full.

    Raises:
        LogWriterError: no process can be forked here (the caller writes in-process).
    """

    def __init__(
        self, path: Path, stream: IO[bytes], setup: LogSetup, max_bytes: int = 2**31
    ) -> None:
        if "fork" not in multiprocessing.get_all_start_methods():
            raise LogWriterError("this platform cannot fork")
        started = python_threads()
        if started > 1:
            raise LogWriterError(f"{started} threads run in this process")
        if multiprocessing.current_process().daemon:
            raise LogWriterError("a daemonic process cannot have a writer process")
        self.path = path
        self.setup = setup
        self._dead = False  # no more batches go to the child
        self._told = False  # a failure was raised by send
        self._finished = False  # the child said the file is finished
        self._full: str | None = None  # the child's "full" line, until raised
        self._error: str | None = None  # the child's "failed" line
        self._reports = b""
        self._start(stream, max_bytes)

    # -- the process ---------------------------------------------------------------------
    def _start(self, stream: IO[bytes], max_bytes: int) -> None:
        ctx = multiprocessing.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        _grow_pipe(send.fileno())
        done_r, done_w = os.pipe()  # the writer's reports
        blocked = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        try:
            self.process = ctx.Process(
                target=writer_main,
                args=(recv, [send, *_LIVE], self.setup, stream, done_w, max_bytes, self.path),
                name="mcap-writer",
                daemon=True,
            )
            self.process.start()
        except BaseException as err:
            send.close()
            os.close(done_r)
            raise LogWriterError(f"cannot start the writer process: {err}") from err
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
            recv.close()
            os.close(done_w)  # only the child holds it: its exit ends the pipe
        try:
            stream.close()  # the child's now (nothing was written here)
        except OSError:
            pass
        self.conn = send
        self._done = done_r
        self._poller = select.poll()
        self._poller.register(done_r, select.POLLIN)
        _LIVE.add(send)

    def _read_reports(self, timeout: float) -> bool:
        """Read the child's report lines for up to ``timeout`` s (0: what is there); True
        when its pipe ended (the child exited)."""
        if self._done < 0:
            return True
        deadline = wall.monotonic() + timeout
        while True:
            wait = max(0.0, deadline - wall.monotonic())
            if not self._poller.poll(wait * 1000.0):
                return False
            data = os.read(self._done, 4096)
            if not data:
                self._poller.unregister(self._done)
                os.close(self._done)
                self._done = -1
                return True
            self._reports += data
            *lines, self._reports = self._reports.split(b"\n")
            for line in lines:
                kind, text = line[:1], line[1:].decode(errors="replace")
                if kind == _FINISHED:
                    self._finished = True
                elif kind == _FULL:
                    self._full = text
                elif kind == _FAILED:
                    self._error = text
            if self._finished or self._error is not None or timeout == 0.0:
                return False

    def _death(self) -> LogWriterError:
        """Why the child is gone: its own line, else how it died."""
        if self._error is None:
            self._read_reports(1.0)  # its last words, if any
        if self._error is not None:
            return LogWriterError(self._error)
        self.process.join(1.0)
        code = self.process.exitcode
        if code is None:
            how = "stopped answering"
        elif code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = "unknown"
            how = f"died (signal {-code}, {name})"
        else:
            how = f"died (exit code {code})"
        return LogWriterError(
            f"the log writer process of {self.path} {how} before the file was finished;"
            f" {kept(self.path)}"
        )

    def send(self, data: bytes) -> None:
        """Send one batch to the writer process.

        Raises:
            LogWriterError: the process failed or died (once; later batches are dropped).
            LogFullError: the file reached ``max_bytes`` (once; the batches still go).
        """
        if self._dead:
            return
        try:
            self.conn.send_bytes(data)
        except OSError as err:
            self._dead = self._told = True
            raise self._death() from err
        if self._poller.poll(0):
            ended = self._read_reports(0.0)
            if self._error is not None or ended:
                self._dead = self._told = True
                raise self._death()
        if self._full is not None:
            text, self._full = self._full, ""
            if text:
                raise LogFullError(text)

    def reap(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the process to exit (after :meth:`close`); an exit
        other than 0 after a finished file is logged (the file is complete)."""
        self.process.join(timeout)
        code = self.process.exitcode
        if code is None:
            log.warning("the log writer process is still running %.0f s after the close", timeout)
        elif code != 0 and self._finished:
            log.warning(
                "the log writer process of %s exited with code %d after finishing it",
                self.path,
                code,
            )

    def close(self, data: bytes, quiet: bool) -> None:
        """Send the last batch, wait for the finished file (after a failure :meth:`send`
        raised: only end the process).

        Raises:
            LogWriterError: the writer process failed now (unless ``quiet``: then logged).
        """
        told = self._told  # a failure the run already heard of
        problem: LogWriterError | None = None
        try:
            self.send(data)
        except LogFullError:
            pass
        except LogWriterError as err:
            problem = err
        finally:
            self.conn.close()
            _LIVE.discard(self.conn)
        process = self.process
        if not self._dead:
            self._dead = True
            deadline = wall.monotonic() + JOIN_S
            ended = False
            while not (self._finished or self._error is not None or ended):
                left = deadline - wall.monotonic()
                if left <= 0.0:
                    break
                ended = self._read_reports(left)
            if self._finished:
                # the file is complete; the process's own exit (unmapping what it inherited)
                # goes on without us, and multiprocessing reaps it later
                self._close_reports()
                return
            if self._error is not None or ended:
                problem = self._death()
        process.join(5.0)
        if process.exitcode is None:
            process.kill()
            process.join(5.0)
            if problem is None:
                problem = LogWriterError(
                    f"the log writer process of {self.path} did not finish the file in"
                    f" {JOIN_S:.0f} s; {kept(self.path)}"
                )
        self._close_reports()
        if problem is None or told:
            return
        self._told = True
        if not quiet:
            raise problem
        log.error("%s", problem)

    def _close_reports(self) -> None:
        if self._done >= 0:
            self._poller.unregister(self._done)
            os.close(self._done)
            self._done = -1


def _keep_off_the_control_core() -> None:
    """No wake-up preemption (a batch does not take the control loop's core from it) and,
    with more than one CPU, not on the CPU the control process runs on: woken by its
    pipe, the scheduler would otherwise like to put this process next to it."""
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        cpus = os.sched_getaffinity(0)
        with open(f"/proc/{os.getppid()}/stat", "rb") as f:
            control_cpu = int(f.read().rsplit(b")", 1)[1].split()[36])
        if len(cpus - {control_cpu}) >= 1:
            os.sched_setaffinity(0, cpus - {control_cpu})
    except (AttributeError, OSError, ValueError, IndexError):  # not Linux
        pass


def writer_main(
    conn: Connection,
    others: list[Connection],
    setup: LogSetup,
    stream: IO[bytes],
    done_fd: int = -1,
    max_bytes: int = 2**31,
    path: Path | str = "the log",
) -> None:
    """The writer process: batches from ``conn`` until the close item or the pipe's end
    (then it keeps what it has, without the summary, as a killed writer would: ``task-log
    recover`` rebuilds it); the chunk ends at least every ``flush_s`` of wall time.

    ``others``: the control process's connection ends this process inherited (closed, so
    only the control process keeps its writers' pipes open). ``done_fd`` (when >= 0): a
    pipe for its reports, a line each: the file is finished and closed (so the control
    process need not wait for this process's exit, which takes 5-8 ms for a process
    forked from a large one: the kernel unmaps everything it inherited), the file reached
    ``max_bytes`` (it goes on), a write failed (the line says which file and why; the
    process then exits with code 3, without a traceback, keeping what reached the file).
    """
    for sig in (signal.SIGINT, signal.SIGTERM):  # the control process decides the end
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    for other in others:
        other.close()
    gc.freeze()  # the inherited objects are never scanned (nor copied for the scan)
    _keep_off_the_control_core()

    def report(kind: bytes, text: str = "") -> None:
        if done_fd >= 0:
            line = " ".join(text.split()).encode(errors="replace")
            try:
                os.write(done_fd, kind + line[:3000] + b"\n")  # atomic: below PIPE_BUF
            except OSError:  # the control process is gone: nobody to tell
                pass

    out: LogFormatter | None = None
    try:
        out = LogFormatter(setup, stream)
        flush_s = setup.flush_s
        clock = wall.perf_counter
        full = False
        while True:
            wait = flush_s - (clock() - out.last_flush)
            if wait <= 0.0:
                out.flush()
                wait = flush_s
            if not conn.poll(wait):
                continue
            try:
                data = conn.recv_bytes()
            except EOFError:
                out.abandon()
                return
            if out.batch(data):
                report(_FINISHED)
                return
            if not full and out.writer.size >= max_bytes:
                full = True
                report(_FULL, full_message(path, max_bytes))
    except (OSError, OrchestratorError) as err:  # a full disk, a live view that is gone
        report(_FAILED, write_error(path, err))
    except Exception as err:  # a bug: its traceback, then the same line
        log.error("the log writer of %s failed", path, exc_info=True)
        report(_FAILED, write_error(path, err))
    if out is not None:
        out.fail()
    else:
        try:
            stream.close()
        except OSError:
            pass
    raise SystemExit(3)
