"""The run log written by a child process: the control loop only copies numbers.

Formatting JSON and writing MCAP costs the control thread ~45 us a tick. With
:class:`ProcessWriter` the tick observer appends the tick's raw numbers to a float64
record (time, each arm's joint positions, velocities and command, the gripper poses, the
state's goal and reference) and every ``BATCH`` ticks, every ``SEND_S`` of wall
time and at every transition sends the batch through a pipe to the writer process
(:mod:`orchestrator.logging.log_formatter`), which formats exactly the messages the
in-process :class:`~orchestrator.logging.mcap_logger.McapLogger` writes and runs on the
other core. World, ``/tf`` (the changed joints' placements), events, transitions,
attachments and the result go as items in the same ordered batch. In the pour job the
observer costs the control thread ~10 us a tick (copies, world and ``/tf`` samples, the
batches' encoding and send) and the writer process ~30 us of the other core's.

The process is *forked*: it starts in 2-4 ms with everything imported and the run's
layout inherited, and writes one byte on a second pipe when the file is finished, ~1-2 ms
after the close item (``close`` waits for that byte, not for the process's exit, which
takes another 5-8 ms of unmapping what it inherited); ``spawn``/``forkserver`` would take
~0.5 s of imports before the first write, more than a whole pour job (~0.15 s).
A fork is safe here because the control loop's process runs one Python thread
(checked: with other threads, e.g. in a Ray worker, the logger writes in-process
instead), the child only touches its pipe, its file and pure-Python formatting, and
SIGINT/SIGTERM are blocked around the fork and ignored in the child: the control process
decides when the log ends. The child runs ``SCHED_BATCH`` (no wake-up preemption of the
control loop) off the control process's CPU, with its inherited objects frozen for its
garbage collector. The child is a daemon; ``close`` waits (with a timeout) for the finished
file and ``reap`` for the exit (``run_task`` calls both). When the control process dies the
child sees the pipe's end, keeps everything it received and exits: no orphan, and a
SIGKILL loses only the last batch (< 50 ms).
"""

from __future__ import annotations

import atexit
import json
import logging
import multiprocessing
import multiprocessing.util  # its exit hook is registered before ours
import os
import select
import signal
import struct
import threading
import time as wall
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from hal.events import Event
from orchestrator.control_loop import ControlLoop
from orchestrator.exceptions import OrchestratorError
from orchestrator.logging.link_frames import LinkFrames
from orchestrator.logging.log_formatter import (
    ATTACH,
    CLOSE,
    EVENT,
    FLUSH,
    HEAD,
    LEVELS,
    LINKS,
    STRING,
    TRANSITION,
    WORLD,
    WriterSetup,
    encode_batch,
    escape,
    writer_main,
)
from orchestrator.machine import TransitionRecord

log = logging.getLogger(__name__)

#: ticks per batch (a batch of ~0.6 kB records stays far below the pipe's buffer)
BATCH = 32
#: longest wall time a record waits in the control process [s]
SEND_S = 0.05
#: how long ``close`` waits for the writer process to finish the file [s]
JOIN_S = 30.0
_PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031  # Linux

#: the control process's ends of its writers' pipes (a new child closes its copies)
_LIVE: weakref.WeakSet[Any] = weakref.WeakSet()


class LogWriterError(OrchestratorError):
    """The writer process could not start or died."""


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
        path: the log file; loop: the observed loop; run: the ``run`` metadata.
        every, world_every, links_every: decimation of telemetry, world and ``/tf`` (ticks;
            ``links_every`` 0: no ``/tf``); links: the ``/tf`` builder (or None).

    Raises:
        LogWriterError: no process can be forked here (the caller writes in-process).
    """

    def __init__(
        self,
        path: Path,
        loop: ControlLoop,
        offset_ns: int,
        run: dict[str, str],
        every: int,
        world_every: int,
        links_every: int,
        links: LinkFrames | None,
        flush_s: float,
        chunk_size: int,
        compression: str,
    ) -> None:
        if "fork" not in multiprocessing.get_all_start_methods():
            raise LogWriterError("this platform cannot fork")
        if threading.active_count() > 1:
            raise LogWriterError(f"{threading.active_count()} threads run in this process")
        if multiprocessing.current_process().daemon:
            raise LogWriterError("a daemonic process cannot have a writer process")
        self.loop = loop
        robot = self.robot = loop.robot
        self._arms = list(robot.arms)
        self._arm_index = {side: i for i, side in enumerate(self._arms)}
        self._arm_views = [robot.arm(side) for side in self._arms]
        n_joints = [len(arm.joint_names) for arm in self._arm_views]
        q = getattr(robot, "q", None)
        sliced = isinstance(q, np.ndarray) and all(
            hasattr(arm, "sl") and hasattr(arm, "dq") for arm in self._arm_views
        )
        slices = [arm.sl for arm in self._arm_views] if sliced else None  # type: ignore[attr-defined]
        self.setup = WriterSetup(
            arms=self._arms,
            n_joints=n_joints,
            joint_names=[n for arm in self._arm_views for n in arm.joint_names],
            q_slices=[(s.start, s.stop) for s in slices] if slices is not None else None,
            n_q=len(q) if sliced else 0,  # type: ignore[arg-type]
            offset_ns=offset_ns,
            run=run,
            flush_s=flush_s,
            chunk_size=chunk_size,
            compression=compression,
            links=links,
            grippers=list(robot.grippers),
        )
        self._gripper_sides = self.setup.grippers
        self._world_fmt = f"<{4 + 2 * len(self._gripper_sides)}d"
        self._sliced = sliced
        self._record_bytes = 8 * self.setup.record_size
        self._zeros = [bytes(8 * n) for n in n_joints]
        self._zero7 = bytes(56)
        self._no_command = bytes(8 * (sum(n_joints) + 14))  # commands, goal, reference
        self._head = struct.Struct(f"<{HEAD + 7 * len(self._arms)}d")
        self._every, self._world_every, self._links_every = every, world_every, links_every
        self._links = links
        self._links_all_ns = -(10**18)
        self.offset_ns = offset_ns
        self._ids: dict[str, int] = {}
        self._buf = bytearray()
        self._n = 0  # records in the batch
        self._items: list[tuple[int, int, Any]] = []
        self._ticks = 0
        self._dead = False
        self._clock = wall.perf_counter
        self._last_send = self._clock()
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
        self._conn = send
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

    def _send(self) -> None:
        if self._dead:
            return
        buf = self._buf
        if len(buf) != self._n * self._record_bytes:
            raise LogWriterError(
                f"telemetry records of {len(buf)} bytes for {self._n} ticks, expected"
                f" {self._record_bytes} each (a robot value that is not float64?)"
            )
        data = encode_batch(buf, self._items)
        self._buf, self._items, self._n = bytearray(), [], 0
        self._last_send = self._clock()
        try:
            self._conn.send_bytes(data)
        except OSError as err:
            self._dead = True
            self.process.join(1.0)
            raise LogWriterError(
                f"the log writer process died (exit code {self.process.exitcode})"
            ) from err

    def _put(self, kind: int, payload: Any) -> None:
        self._items.append((self._n, kind, payload))

    # -- observers -----------------------------------------------------------------------
    def on_transition(self, record: TransitionRecord) -> None:
        """Send the state change now (the writer ends the chunk)."""
        self._put(TRANSITION, (record.time, record.to_dict()))
        self._send()

    def on_event(self, event: Event) -> None:
        """Queue a HAL event."""
        text = f"[{event.kind.value}] {event.message}"
        data = escape(event.data)  # free-form: it may use the batch format's own keys
        self._put(EVENT, (event.time, LEVELS.get(event.kind, 2), event.source, text, data))

    def on_tick(self, loop: ControlLoop) -> None:
        """Copy the tick's numbers (decimated to the configured rates)."""
        self._ticks += 1
        ticks = self._ticks
        if ticks % self._every == 0:
            self._record(loop)
        if ticks % self._world_every == 0:
            self._world()
        if self._links_every and ticks % self._links_every == 0:
            self._link_sample()
        if self._n >= BATCH or self._clock() - self._last_send >= SEND_S:
            self._send()

    def _record(self, loop: ControlLoop) -> None:
        robot = self.robot
        active = loop.active
        pose7 = loop.resolver.gripper_pose7
        if active is None:
            head: list[object] = [robot.time, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0]
            index = -1
        else:
            ids = self._ids
            name, phase = active.name, active.phase
            nid = ids.get(name)
            if nid is None:
                nid = ids[name] = len(ids)
                self._put(STRING, name)
            pid = ids.get(phase)
            if pid is None:
                pid = ids[phase] = len(ids)
                self._put(STRING, phase)
            index = self._arm_index[active.spec.arm]
            ref = active.reference
            head = [robot.time, 1.0, index, nid, pid, active.distance, ref is not None]
        for side in self._arms:
            head += pose7(side)
        buf = self._buf
        buf += self._head.pack(*head)
        if self._sliced:
            buf += robot.q.tobytes()  # type: ignore[attr-defined]
            for arm in self._arm_views:
                buf += arm.dq.tobytes()  # type: ignore[attr-defined]
        else:
            states = [arm.state() for arm in self._arm_views]
            for state in states:
                buf += np.asarray(state.q, dtype=np.float64).tobytes()
            for state in states:
                buf += np.asarray(state.dq, dtype=np.float64).tobytes()
        if active is None:
            buf += self._no_command
        else:
            for i, zeros in enumerate(self._zeros):
                buf += active.command.tobytes() if i == index else zeros
            buf += active.goal7.tobytes()
            ref = active.reference
            buf += self._zero7 if ref is None else ref.pose.tobytes()
        self._n += 1

    def _world(self) -> None:
        """The world sample as one float64 blob and its strings (see the formatter's
        ``_world_sample``): one raw region entry a sample instead of a dozen JSON values."""
        robot = self.robot
        world = robot.world
        liquid = world.liquid()
        nums = [robot.time, liquid.in_bottle, liquid.poured, liquid.spilled]
        strings: list[str | None] = []
        grippers = robot.grippers
        for side in self._gripper_sides:
            g = grippers[side]
            nums += (float(g.width), 1.0 if g.is_moving else 0.0)
            strings.append(g.holding)
        blob = struct.pack(self._world_fmt, *nums)
        for name in ("bottle", "glass"):
            blob += np.asarray(world.pose(name), dtype=np.float64).tobytes()
            strings.append(world.attached_to(name))
        self._put(WORLD, (blob, strings))

    def _link_sample(self) -> None:
        if self._links is not None:
            t = self.robot.time
            ns = self.offset_ns + round(t * 1e9)
            everything = ns - self._links_all_ns >= 1_000_000_000
            if everything:
                self._links_all_ns = ns
            self._put(LINKS, (t, everything, self._links.sample(everything)))

    # -- output --------------------------------------------------------------------------
    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """Queue an attachment stamped with the robot's time."""
        now = self.offset_ns + round(self.robot.time * 1e9)
        self._put(ATTACH, (now, now, name, media_type, data))

    def flush(self) -> None:
        """Send everything; the writer ends its chunk."""
        self._put(FLUSH, None)
        self._send()

    def reap(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the process to exit (after :meth:`close`); an exit
        other than 0 after a finished file is logged (the file is complete)."""
        self.process.join(timeout)
        code = self.process.exitcode
        if code is None:
            log.warning("the log writer process is still running %.0f s after the close", timeout)
        elif code != 0:
            log.warning("the log writer process exited with code %d after the file", code)

    def close(self, result: dict[str, Any] | None, quiet: bool = False) -> None:
        """Send the rest and the ``result`` metadata, wait for the finished file.

        Raises:
            LogWriterError: the writer process failed (unless ``quiet``: then logged).
        """
        meta = None if result is None else {k: json.dumps(v) for k, v in result.items()}
        self._put(CLOSE, meta)
        problem = ""
        try:
            self._send()
        except LogWriterError as err:
            problem = str(err)
        finally:
            self._conn.close()
            _LIVE.discard(self._conn)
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
