"""The MCAP run log: an observer of the state machine, the control loop and the HAL events.

Topics (JSON encoding, JSON Schemas in :mod:`orchestrator.logging.messages`):

* ``/task/transitions`` (``task.Transition``): every state change;
* ``/task/status`` (``task.Status``): state, phase, goal, skill reference, distance;
* ``/robot/joint_states`` (``baxter.JointState``): both arms' positions, velocities and
  commanded velocities;
* ``/robot/<arm>/ee_pose`` (``foxglove.PoseInFrame``): the gripper frames;
* ``/tf`` (``foxglove.FrameTransforms``): the links relative to their parents (the URDF
  animates in Foxglove's 3-D panel), at ``links_hz``: the moving links every time, all of
  them once a (robot) second;
* ``/events`` (``foxglove.Log``): clipped, timed-out, refused commands, gripper events;
* ``/robot/grippers``, ``/world/objects``, ``/world/liquid`` at ``world_hz``.

Attachments: the task file and every learned skill (JSON). Metadata: ``run`` (task, seed,
package version, world draw, time offset) and ``result`` (outcome, poured_ml, spilled_ml,
...). Log times are ``time_offset_ns`` (the wall clock at the start) plus robot time.

The writer ends the current chunk at every transition and at least every ``flush_s``
seconds of wall time, so a killed process loses at most that much; :meth:`close` writes
the summary (call it from ``finally``). With ``writer="process"`` (what ``run-task``
uses) the formatting and writing run in a forked process
(:mod:`orchestrator.logging.writer_process`): the tick only copies numbers, the messages
are the same; a SIGKILL of the control process then loses only its last batch.
"""

from __future__ import annotations

import json
import logging
import time as wall
from pathlib import Path
from typing import IO, Any

import numpy as np

from hal.events import Event
from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.logging import messages as msg
from orchestrator.logging.link_frames import LinkFrames
from orchestrator.logging.log_formatter import _HELD, _OBJECTS_FMT, LEVELS
from orchestrator.logging.mcap_writer import McapWriter
from orchestrator.logging.writer_process import LogWriterError, ProcessWriter
from orchestrator.machine import TransitionRecord
from orchestrator.pose import pose7_tuple
from orchestrator.schema.models import LoggingSpec

_log = logging.getLogger(__name__)


class McapLogger:
    """Writes one run to an MCAP file.

    Args:
        path: the log file (parent folders are created).
        loop: the control loop to observe (its machine, ticks and robot events).
        run_info: JSON-able run metadata (task, seed, version, ...).
        telemetry_hz: rate of joint states, gripper poses and task status (<= control rate).
        links_hz: rate of ``/tf`` (0: never); world_hz: objects, liquid and grippers.
        flush_s: longest wall time between two chunk ends.
        chunk_kib: chunk size that also ends a chunk.
        compression: of the chunks, ``""`` (none, the fastest: see
            ``benchmarks/control_tick.py --compression``), ``"lz4"`` or ``"zstd"``.
        writer: ``"inline"`` formats and writes on the control thread; ``"process"``
            in a forked writer process (:mod:`orchestrator.logging.writer_process`: the
            tick only copies numbers; the same messages), or inline when no process can
            be forked here. :attr:`writer_kind` says which.
    """

    @classmethod
    def from_task(
        cls,
        path: str | Path,
        loop: ControlLoop,
        run_info: dict[str, Any],
        spec: LoggingSpec,
        compression: str = "",
        writer: str = "inline",
    ) -> McapLogger:
        """A logger with the rates and chunking of a task file's ``logging`` block."""
        return cls(
            path,
            loop,
            run_info,
            spec.telemetry_hz,
            spec.links_hz,
            spec.world_hz,
            spec.flush_s,
            spec.chunk_kib,
            compression,
            writer,
        )

    def __init__(
        self,
        path: str | Path,
        loop: ControlLoop,
        run_info: dict[str, Any],
        telemetry_hz: float = 100.0,
        links_hz: float = 10.0,
        world_hz: float = 20.0,
        flush_s: float = 1.0,
        chunk_kib: int = 1024,
        compression: str = "",
        writer: str = "inline",
    ) -> None:
        if writer not in ("inline", "process"):
            raise ValueError(f"unknown log writer {writer!r}; valid: 'inline', 'process'")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.loop = loop
        self.robot = loop.robot
        rate = self.robot.rate_hz
        self._every = max(1, round(rate / min(telemetry_hz, rate)))
        self._links_every = max(1, round(rate / min(links_hz, rate))) if links_hz > 0 else 0
        self._world_every = max(1, round(rate / min(world_hz, rate)))
        self.flush_s = flush_s
        self.offset_ns = wall.time_ns()
        self.closed = False
        self._links_msg = LinkFrames(self.robot) if self._links_every else None
        run = {**run_info, "time_offset_ns": self.offset_ns}
        run_meta = {k: json.dumps(v) for k, v in run.items()}
        self._process: ProcessWriter | None = None
        self.writer_kind = "inline"
        if writer == "process":
            try:
                self._process = ProcessWriter(
                    self.path,
                    loop,
                    self.offset_ns,
                    run_meta,
                    self._every,
                    self._world_every,
                    self._links_every,
                    self._links_msg,
                    flush_s,
                    chunk_kib * 1024,
                    compression,
                )
            except LogWriterError as err:
                _log.warning("writing the log in-process: %s", err)
        if self._process is not None:
            self.writer_kind = "process"
            proc = self._process
            self.on_tick = proc.on_tick  # type: ignore[method-assign]
            self.on_transition = proc.on_transition  # type: ignore[method-assign]
            self.on_event = proc.on_event  # type: ignore[method-assign]
            loop.machine.subscribe(self.on_transition)
            loop.subscribe_tick(self.on_tick)
            self._unsubscribe = self.robot.events.subscribe(self.on_event)
            return
        self._stream: IO[bytes] = self.path.open("wb")
        self.writer = McapWriter(self._stream, chunk_kib * 1024, compression)
        self.writer.start(profile="", library="baxter-pbd orchestrator")
        self._add = self.writer.add_message
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._ticks = 0
        self._last_flush = wall.perf_counter()
        self._arms = list(self.robot.arms)
        self._arm_views = [self.robot.arm(side) for side in self._arms]
        names = [n for arm in self._arm_views for n in arm.joint_names]
        self._joint_fmt = msg.joint_state_template(names, len(self._arms))
        self._goal_text = msg.NumbersText(7)
        # a robot whose arms are slices of one joint vector (the simulator's ``q``, each
        # arm's ``sl`` and ``dq``) is read without building JointState copies
        q = getattr(self.robot, "q", None)
        self._slices = (
            [arm.sl for arm in self._arm_views]  # type: ignore[attr-defined]
            if isinstance(q, np.ndarray)
            and all(hasattr(arm, "sl") and hasattr(arm, "dq") for arm in self._arm_views)
            else None
        )
        self._joint_texts = [
            [msg.NumbersText(len(arm.joint_names)) for arm in self._arm_views] for _ in range(3)
        ]
        head, body = msg.pose_formatter("base").split('"pose":', 1)
        #: per arm: topic, the last pose7 (the resolver's cached tuple) and its text
        self._poses: list[list[Any]] = [
            [side, f"/robot/{side}/ee_pose", None, ""] for side in self._arms
        ]
        self._pose_head, self._pose_body = head + '"pose":', body
        self._links_all_ns = -(10**18)
        self.writer.add_metadata("run", run_meta)
        loop.machine.subscribe(self.on_transition)
        loop.subscribe_tick(self.on_tick)
        self._unsubscribe = self.robot.events.subscribe(self.on_event)

    # -- set-up --------------------------------------------------------------------------
    def channel(self, topic: str, schema: str) -> int:
        """The channel id of ``topic`` (registered on first use)."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema)
            if sid is None:
                body = json.dumps(msg.SCHEMAS[schema]).encode()
                sid = self.writer.register_schema(schema, "jsonschema", body)
                self._schemas[schema] = sid
            cid = self.writer.register_channel(topic, "json", sid)
            self._channels[topic] = cid
        return cid

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """Add an attachment (the task file, a learned skill)."""
        if self._process is not None:
            self._process.attach(name, media_type, data)
            return
        now = self.offset_ns + round(self.robot.time * 1e9)
        self.writer.add_attachment(now, now, name, media_type, data)

    # -- observers -----------------------------------------------------------------------
    def _ns(self) -> int:
        return self.offset_ns + round(self.robot.time * 1e9)

    def _write(self, topic: str, schema: str, ns: int, data: bytes) -> None:
        cid = self._channels.get(topic)
        if cid is None:
            cid = self.channel(topic, schema)
        self._add(cid, ns, data, ns)

    def on_transition(self, record: TransitionRecord) -> None:
        """Log a state change and end the chunk (so it survives a crash)."""
        ns = self.offset_ns + round(record.time * 1e9)
        self._write("/task/transitions", "task.Transition", ns, msg.json_message(record.to_dict()))
        self.flush()

    def on_event(self, event: Event) -> None:
        """Log a HAL event."""
        ns = self.offset_ns + round(event.time * 1e9)
        level = LEVELS.get(event.kind, 2)
        text = f"[{event.kind.value}] {event.message}"
        self._write(
            "/events",
            "foxglove.Log",
            ns,
            msg.log_message(ns, level, event.source, text, event.data),
        )

    def on_tick(self, loop: ControlLoop) -> None:
        """Log the telemetry of one tick (decimated to the configured rates)."""
        self._ticks += 1
        ns = self._ns()
        if self._ticks % self._every == 0:
            self._telemetry(loop, ns)
        if self._ticks % self._world_every == 0:
            self._world()
        if self._links_every and self._ticks % self._links_every == 0:
            self._links(ns)
        if wall.perf_counter() - self._last_flush >= self.flush_s:
            self.flush()

    def _telemetry(self, loop: ControlLoop, ns: int) -> None:
        active = loop.active
        sec, nsec = divmod(ns, 1_000_000_000)
        active_arm = active.spec.arm if active is not None else None
        positions, velocities, commands = self._joint_texts
        values: list[object] = [sec, nsec]
        if self._slices is not None:  # the simulator: its joint vector and arm velocities
            q = self.robot.q  # type: ignore[attr-defined]
            values += [text(q[sl]) for text, sl in zip(positions, self._slices)]
            values += [text(arm.dq) for text, arm in zip(velocities, self._arm_views)]  # type: ignore[attr-defined]
        else:
            states = [arm.state() for arm in self._arm_views]
            values += [text(state.q) for text, state in zip(positions, states)]
            values += [text(state.dq) for text, state in zip(velocities, states)]
        values += [
            text(active.command if side == active_arm else _ZERO7)  # type: ignore[union-attr]
            for text, side in zip(commands, self._arms)
        ]
        write = self._write
        write(
            "/robot/joint_states",
            "baxter.JointState",
            ns,
            (self._joint_fmt % tuple(values)).encode(),
        )
        gripper_pose7 = loop.resolver.gripper_pose7
        head = self._pose_head % (sec, nsec)
        for entry in self._poses:
            pose = gripper_pose7(entry[0])
            if pose is not entry[2]:  # a new pose (the same tuple: the arm did not move)
                entry[2], entry[3] = pose, self._pose_body % pose
            write(entry[1], "foxglove.PoseInFrame", ns, (head + entry[3]).encode())
        if active is not None:
            ref = active.reference
            reference = "null" if ref is None else f"[{msg.POSE7_NUMS % tuple(ref.pose.tolist())}]"
            status = msg.STATUS_TEMPLATE % (
                self.robot.time,
                active.name,
                active.phase,
                active.spec.arm,
                active.distance,
                self._goal_text(active.goal7),
                reference,
            )
            write("/task/status", "task.Status", ns, status.encode())

    def _world(self) -> None:
        robot = self.robot
        world = robot.world
        t = robot.time
        ns = self._ns()
        values: list[object] = [t]
        for name in ("bottle", "glass"):
            values.extend(pose7_tuple(world.pose(name)))
            held = world.attached_to(name)
            values.append(_HELD.get(held) or json.dumps(held))
        self._write("/world/objects", "world.Objects", ns, (_OBJECTS_FMT % tuple(values)).encode())
        liquid = world.liquid()
        self._write(
            "/world/liquid",
            "world.Liquid",
            ns,
            b'{"t":%.4f,"in_bottle_ml":%.4f,'
            b'"poured_ml":%.4f,"spilled_ml":%.4f}'
            % (t, liquid.in_bottle, liquid.poured, liquid.spilled),
        )
        grippers = {  # as numbers and flags (the writer process sends them so)
            side: {"width": float(g.width), "holding": g.holding, "moving": bool(g.is_moving)}
            for side, g in robot.grippers.items()
        }
        self._write(
            "/robot/grippers", "baxter.Grippers", ns, msg.json_message({"t": t, **grippers})
        )

    def _links(self, ns: int) -> None:
        if self._links_msg is not None:
            everything = ns - self._links_all_ns >= 1_000_000_000
            if everything:
                self._links_all_ns = ns
            data = self._links_msg.message(ns, everything)
            self._write("/tf", "foxglove.FrameTransforms", ns, data)

    # -- output --------------------------------------------------------------------------
    def flush(self) -> None:
        """End the current chunk and push everything to the file."""
        if self._process is not None:
            if not self.closed:
                self._process.flush()
            return
        if not self.closed:
            self.writer.flush()
            self._last_flush = wall.perf_counter()

    def close(self, result: RunResult | None = None, error: str | None = None) -> None:
        """Write the ``result`` metadata and the summary; safe to call twice."""
        if self.closed:
            return
        self._unsubscribe()
        data: dict[str, Any] | None = None
        if result is not None or error is not None:
            data = result.to_dict() if result is not None else {}
            if error is not None:
                data["error"] = error
                data.setdefault("outcome", "error")
        if self._process is not None:
            self.closed = True
            self._process.close(data, quiet=error is not None)
            return
        if data is not None:
            self.writer.add_metadata("result", {k: json.dumps(v) for k, v in data.items()})
        self.writer.finish()
        self._stream.close()
        self.closed = True

    def reap(self, timeout: float = 5.0) -> None:
        """After :meth:`close`: wait for the writer process to exit (``close`` returns as
        soon as the file is finished; the process's exit takes a few ms more)."""
        if self._process is not None and self.closed:
            self._process.reap(timeout)


_ZERO7 = np.zeros(7)
