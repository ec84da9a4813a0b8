"""The control loop's half of the log: each tick's numbers, from the tick's snapshot.

A :class:`LogSampler` observes the machine (transitions) and the control loop (ticks). It
reads only the tick's :attr:`~orchestrator.control_loop.ControlLoop.snapshot` (joints,
gripper poses through the goal resolver's per-snapshot cache, grippers, objects, their
``liquid_ml``, the world's figures, the HAL events of the step, the configuration for
``/tf``) and the active state's motions (commands, goal, reference), and copies them into
float64 records and a few items (:mod:`orchestrator.logging.log_batch`). Every ``BATCH``
ticks, every ``SEND_S`` of wall time and at every transition it hands the batch to its
writer: the formatter on this thread (:class:`~orchestrator.logging.inline_writer.InlineWriter`)
or the forked writer process
(:class:`~orchestrator.logging.writer_process.ProcessWriter`); no message is formatted
here. In the pour job this costs the control thread ~4 us a tick measured alone, 10-15 us
within the loop (``benchmarks/control_tick.py``'s ``breakdown_us``).

When the writer cannot go on (a write failed, its process died:
:class:`~orchestrator.logging.log_batch.LogWriterError`) or the log reached its size limit
(:class:`~orchestrator.logging.log_batch.LogFullError`), the sampler asks the loop to end
the run with the error's outcome (``log_error``, ``log_full``) and its one-line reason
(:meth:`~orchestrator.control_loop.ControlLoop.end_run`: the arms stop at once, the active
state ends at the next tick); after a failure it samples nothing more.
"""

from __future__ import annotations

import json
import struct
import time as wall
from typing import Any

import numpy as np

from hal.snapshot import Snapshot
from orchestrator.control_loop import ControlLoop
from orchestrator.logging.log_batch import (
    ATTACH,
    CLOSE,
    EVENT,
    FLUSH,
    LINKS,
    STRING,
    TRANSITION,
    WORLD,
    WORLD_LAYOUT,
    BatchWriter,
    LogFullError,
    LogWriterError,
    RecordLayout,
    encode_batch,
    escape,
)
from orchestrator.logging.log_formatter import LEVELS
from orchestrator.machine import TransitionRecord
from orchestrator.motion_runner import MotionRunner
from orchestrator.state_runner import StateRunner

#: ticks per batch (a batch of ~0.7 kB records stays far below a pipe's buffer)
BATCH = 32
#: longest wall time a record waits on the control side [s]
SEND_S = 0.05
_ZERO7 = bytes(56)


class LogSampler:
    """Samples the ticks of ``loop`` for ``writer``.

    Args:
        loop: the observed loop; layout: the records' layout (its arms, in order).
        every, world_every, links_every: decimation of telemetry, world and ``/tf``, in
            ticks (``links_every`` 0: no ``/tf``); offset_ns: the log's time offset.
        writer: where the batches go.
    """

    def __init__(
        self,
        loop: ControlLoop,
        layout: RecordLayout,
        every: int,
        world_every: int,
        links_every: int,
        offset_ns: int,
        writer: BatchWriter,
    ) -> None:
        self.loop = loop
        self.writer = writer
        self._arms = layout.arms
        self._zeros = [bytes(8 * n) for n in layout.n_joints]
        #: per arm: its last snapshot, that snapshot's gripper pose7 and its joints' bytes
        #: (an arm that did not move keeps its snapshot: nothing to convert again)
        self._arm_cache: list[list[Any]] = [[None, (), b""] for _ in layout.arms]
        self._idle_tail = bytes(8 * (sum(layout.n_joints) + 14))  # commands, goal, reference
        self._head = struct.Struct(f"<{layout.HEAD + 7 * len(layout.arms)}d")
        self._record_bytes = 8 * layout.size
        self._every, self._world_every, self._links_every = every, world_every, links_every
        self.offset_ns = offset_ns
        self._ids: dict[Any, int] = {}
        self._active: StateRunner | None = None  # the state _plan planned for
        self._n_motions = 0
        self._state_ids = (0, 0)
        self._first: MotionRunner | None = None
        self._single = False
        self._movers: list[MotionRunner | None] = []
        self._world_key: tuple[tuple[str, ...], ...] | None = None
        self._world_numbers = struct.Struct("<d")
        self._buf = bytearray()
        self._n = 0  # records in the batch
        self._items: list[tuple[int, int, Any]] = []
        self._ticks = 0
        self._clock = wall.perf_counter
        self._last_send = self._clock()
        self._seen: Snapshot = loop.snapshot  # its events came before the log
        self.closed = False
        #: the writer's failure (None: none so far); full: the log reached its limit
        self.failure: LogWriterError | None = None
        self.full = False

    # -- batches -------------------------------------------------------------------------
    def _put(self, kind: int, payload: Any) -> None:
        self._items.append((self._n, kind, payload))

    def _batch(self) -> bytes:
        buf = self._buf
        if len(buf) != self._n * self._record_bytes:
            raise LogWriterError(
                f"telemetry records of {len(buf)} bytes for {self._n} ticks, expected"
                f" {self._record_bytes} each (a joint vector that is not float64 or has"
                " another length?)"
            )
        data = encode_batch(buf, self._items)
        self._buf, self._items, self._n = bytearray(), [], 0
        self._last_send = self._clock()
        return data

    def _send(self) -> None:
        data = self._batch()
        if self.failure is not None:
            return
        try:
            self.writer.send(data)
        except LogFullError as err:
            if not self.full:
                self.full = True
                self.loop.end_run(err.outcome, str(err))
        except LogWriterError as err:
            self.failure = err
            self.loop.end_run(err.outcome, str(err))

    def _intern(self, key: Any, text: str) -> int:
        """The id of a JSON text (sent once)."""
        i = self._ids[key] = len(self._ids)
        self._put(STRING, text)
        return i

    # -- observers -----------------------------------------------------------------------
    def on_transition(self, record: TransitionRecord) -> None:
        """Send the state change now (the formatter ends the chunk)."""
        if self.closed:
            return
        self._put(TRANSITION, (record.time, record.to_dict()))
        self._send()

    def on_tick(self, loop: ControlLoop) -> None:
        """Copy the tick's numbers (decimated to the configured rates)."""
        if self.closed or self.failure is not None:
            return
        snap = loop.snapshot
        if snap is not self._seen:
            self._seen = snap
            for event in snap.events:
                text = f"[{event.kind.value}] {event.message}"
                data = escape(event.data)  # free-form: it may use the batch format's keys
                level = LEVELS.get(event.kind, 2)
                self._put(EVENT, (event.time, level, event.source, text, data))
        self._ticks += 1
        ticks = self._ticks
        if ticks % self._every == 0:
            self._record(loop, snap)
        if ticks % self._world_every == 0:
            self._world(snap)
        if self._links_every and ticks % self._links_every == 0:
            self._link_sample(snap)
        if self._n >= BATCH or self._clock() - self._last_send >= SEND_S:
            self._send()

    def _plan(self, active: StateRunner) -> None:
        """What the records of ``active`` read: its ids, its first motion, each arm's
        motion (or None); planned again when its motions are made (its first tick)."""
        ids = self._ids
        name, arms = active.name, active.arms
        nid = ids.get(name)
        if nid is None:
            nid = self._intern(name, json.dumps(name))
        aid = ids.get(arms)
        if aid is None:
            aid = self._intern(arms, json.dumps(list(arms)))
        motions = active.motions
        self._active, self._n_motions = active, len(motions)
        self._state_ids = (nid, aid)
        self._first = next(iter(motions.values()), None)
        self._single = len(motions) == 1
        self._movers = [motions.get(side) for side in self._arms]

    def _record(self, loop: ControlLoop, snap: Snapshot) -> None:
        active = loop.active
        pose7 = loop.resolver.gripper_pose7
        goal = ref = None
        if active is None:
            head: list[Any] = [snap.time, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        else:
            if active is not self._active or len(active.motions) != self._n_motions:
                self._plan(active)
            phase = active.phase
            pid = self._ids.get(phase)
            if pid is None:
                pid = self._intern(phase, json.dumps(phase))
            nid, aid = self._state_ids
            first = self._first
            if first is None:
                distance = active.distance
            else:
                goal, ref = first.goal7, first.reference
                distance = first.distance if self._single else active.distance
            head = [snap.time, 1.0, nid, pid, aid, distance, goal is not None, ref is not None]
        states = snap.arms
        joints = b""
        for side, cached in zip(self._arms, self._arm_cache):
            arm = states[side]
            if arm is not cached[0]:
                cached[0], cached[1] = arm, pose7(side)
                cached[2] = arm.q.tobytes() + arm.dq.tobytes()
            head += cached[1]
            joints += cached[2]
        buf = self._buf
        buf += self._head.pack(*head)
        buf += joints
        if active is None:
            buf += self._idle_tail
        else:
            for motion, zeros in zip(self._movers, self._zeros):
                buf += zeros if motion is None else motion.command.tobytes()
            buf += _ZERO7 if goal is None else goal.tobytes()
            buf += _ZERO7 if ref is None else ref.pose.tobytes()
        self._n += 1

    def _world(self, snap: Snapshot) -> None:
        """Grippers, objects, containers and figures as one float64 blob and its strings
        (see ``LogFormatter._world_sample``); the layout when it changed."""
        grippers, objects, figures = snap.grippers, snap.objects, snap.figures
        containers = tuple(n for n, obj in objects.items() if "liquid_ml" in obj.properties)
        key = (tuple(grippers), tuple(objects), containers, tuple(figures))
        if key != self._world_key:
            self._world_key = key
            self._world_numbers = struct.Struct(
                f"<{1 + 2 * len(key[0]) + len(containers) + len(key[3])}d"
            )
            self._put(WORLD_LAYOUT, key)
        nums: list[float] = [snap.time]
        strings: list[Any] = []
        for g in grippers.values():
            nums += (float(g.width), 1.0 if g.moving else 0.0)
            strings.append(g.holding)
        nums += [float(objects[n].properties["liquid_ml"]) for n in containers]
        nums += [float(v) for v in figures.values()]
        blob = self._world_numbers.pack(*nums)
        for obj in objects.values():
            blob += np.asarray(obj.pose, dtype=np.float64).tobytes()
            strings.append(obj.held_by)
        self._put(WORLD, (blob, strings))

    def _link_sample(self, snap: Snapshot) -> None:
        self._put(LINKS, (snap.time, snap.configuration))

    # -- output --------------------------------------------------------------------------
    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """Queue an attachment stamped with the snapshot's time."""
        now = self.offset_ns + round(self.loop.snapshot.time * 1e9)
        self._put(ATTACH, (now, now, name, media_type, data))

    def flush(self) -> None:
        """Send everything; the formatter ends its chunk."""
        if not self.closed:
            self._put(FLUSH, None)
            self._send()

    def close(self, result: dict[str, str] | None, quiet: bool = False) -> None:
        """Send the rest and the ``result`` metadata (JSON texts); returns when the file is
        finished (at once after a failure).

        Raises:
            LogWriterError: the writer failed now (unless ``quiet``: then logged).
        """
        if self.closed:
            return
        self.closed = True
        self._put(CLOSE, result)
        self.writer.close(self._batch(), quiet)
