"""The run log written by a forked child process: the control loop only copies numbers.

Formatting JSON and writing MCAP costs ~30-45 us a tick. With :class:`ProcessWriter` the
control loop's :class:`~orchestrator.logging.log_sampler.LogSampler` sends its batches of
raw numbers (:mod:`orchestrator.logging.log_batch`) through a pipe to a child process that
formats them with the :class:`~orchestrator.logging.log_formatter.LogFormatter` the inline
writer uses (the same code on the same bytes: the same messages) and runs on the other
core.

The process is *forked*: it starts in 2-4 ms with everything imported and the run's
layout inherited (the ``/tf`` builder with it: the child computes the link transforms of
the sampled configurations on its copy of the robot's kinematics), and writes one byte on
a second pipe when the file is finished, ~1-2 ms after the close item (``close`` waits for
that byte, not for the process's exit, which takes another 5-8 ms of unmapping what it
inherited); ``spawn``/``forkserver`` would take ~0.5 s of imports before the first write,
more than a whole pour job (~0.15 s). A fork is safe here because the control loop's
process runs one Python thread (checked: with other threads, e.g. in a Ray worker, the
logger writes in-process instead), the child only touches its pipe, its file and
pure-Python formatting, and SIGINT/SIGTERM are blocked around the fork and ignored in the
child: the control process decides when the log ends. The child runs ``SCHED_BATCH`` (no
wake-up preemption of the control loop) off the control process's CPU, with its inherited
objects frozen for its garbage collector. The child is a daemon; ``close`` waits (with a
timeout) for the finished file and ``reap`` for the exit (``run_task`` calls both). When
the control process dies the child sees the pipe's end, keeps everything it received and
exits: no orphan, and a SIGKILL loses only the last batch (< 50 ms).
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

from orchestrator.logging.log_batch import LogWriterError
from orchestrator.logging.log_formatter import LogFormatter, LogSetup

log = logging.getLogger(__name__)

#: how long ``close`` waits for the writer process to finish the file [s]
JOIN_S = 30.0
_PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031  # Linux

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


class ProcessWriter:
    """The control loop's side of a log written by a child process.

    Args:
        path: the log file; setup: the run's layout (inherited by the child).

    Raises:
        LogWriterError: no process can be forked here (the caller writes in-process).
    """

    def __init__(self, path: Path, setup: LogSetup) -> None:
        if "fork" not in multiprocessing.get_all_start_methods():
            raise LogWriterError("this platform cannot fork")
        if threading.active_count() > 1:
            raise LogWriterError(f"{threading.active_count()} threads run in this process")
        if multiprocessing.current_process().daemon:
            raise LogWriterError("a daemonic process cannot have a writer process")
        self.setup = setup
        self._dead = False
        self._start(path)

    # -- the process ---------------------------------------------------------------------
    def _start(self, path: Path) -> None:
        ctx = multiprocessing.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        _grow_pipe(send.fileno())
        stream = path.open("wb")  # here, so a bad path fails in the caller
        done_r, done_w = os.pipe()  # the writer's "file finished" byte
        blocked = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        try:
            self.process = ctx.Process(
                target=writer_main,
                args=(recv, [send, *_LIVE], self.setup, stream, done_w),
                name="mcap-writer",
                daemon=True,
            )
            self.process.start()
        except BaseException as err:
            stream.close()
            send.close()
            os.close(done_r)
            raise LogWriterError(f"cannot start the writer process: {err}") from err
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
            recv.close()
            os.close(done_w)  # only the child holds it: its exit ends the pipe
        stream.close()
        self.conn = send
        self._done = done_r
        _LIVE.add(send)

    def _wait_finished(self, timeout: float) -> bool:
        """Whether the writer said the file is finished within ``timeout`` s (False: it
        ended without saying so, or is still running)."""
        poller = select.poll()
        poller.register(self._done, select.POLLIN)
        try:  # a readable pipe holds the byte or has ended (the writer died: b"")
            return bool(poller.poll(timeout * 1000.0)) and os.read(self._done, 1) == b"\x01"
        finally:
            os.close(self._done)
            self._done = -1

    def send(self, data: bytes) -> None:
        """Send one batch to the writer process.

        Raises:
            LogWriterError: the process died (once; later batches are dropped).
        """
        if self._dead:
            return
        try:
            self.conn.send_bytes(data)
        except OSError as err:
            self._dead = True
            self.process.join(1.0)
            raise LogWriterError(
                f"the log writer process died (exit code {self.process.exitcode})"
            ) from err

    def reap(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the process to exit (after :meth:`close`); an exit
        other than 0 after a finished file is logged (the file is complete)."""
        self.process.join(timeout)
        code = self.process.exitcode
        if code is None:
            log.warning("the log writer process is still running %.0f s after the close", timeout)
        elif code != 0:
            log.warning("the log writer process exited with code %d after the file", code)

    def close(self, data: bytes, quiet: bool) -> None:
        """Send the last batch, wait for the finished file.

        Raises:
            LogWriterError: the writer process failed (unless ``quiet``: then logged).
        """
        problem = ""
        try:
            self.send(data)
            if self._dead:
                problem = f"the log writer process died (exit code {self.process.exitcode})"
        except LogWriterError as err:
            problem = str(err)
        finally:
            self.conn.close()
            _LIVE.discard(self.conn)
        process = self.process
        if self._wait_finished(0.0 if problem else JOIN_S):
            # the file is complete; the process's own exit (unmapping what it inherited)
            # goes on without us, and multiprocessing reaps it later
            return
        process.join(5.0)
        if process.exitcode is None:
            process.kill()
            process.join(5.0)
            problem = problem or f"the log writer process did not finish in {JOIN_S:.0f} s"
        elif process.exitcode != 0:
            problem = problem or f"the log writer process failed (exit code {process.exitcode})"
        if problem:
            if not quiet:
                raise LogWriterError(problem)
            log.error("%s", problem)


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
) -> None:
    """The writer process: batches from ``conn`` until the close item or the pipe's end
    (then it keeps what it has, without the summary, as a killed writer would: ``task-log
    recover`` rebuilds it); the chunk ends at least every ``flush_s`` of wall time.

    ``others``: the control process's connection ends this process inherited (closed, so
    only the control process keeps its writers' pipes open). ``done_fd`` (when >= 0): a
    pipe on which one byte says the file is finished and closed, so the control process
    need not wait for this process's exit (which takes 5-8 ms for a process forked from a
    large one: the kernel unmaps everything it inherited).
    """
    for sig in (signal.SIGINT, signal.SIGTERM):  # the control process decides the end
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    for other in others:
        other.close()
    gc.freeze()  # the inherited objects are never scanned (nor copied for the scan)
    _keep_off_the_control_core()
    out = LogFormatter(setup, stream)
    flush_s = setup.flush_s
    clock = wall.perf_counter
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
            if done_fd >= 0:
                os.write(done_fd, b"\x01")
            return
