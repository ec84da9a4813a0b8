"""The MCAP run log: an observer of the state machine and the control loop.

The log opens as it is in Foxglove (docs/logs.md; a layout in docs/foxglove_layout.json).
Topics (JSON encoding; the ``foxglove.*`` schemas are Foxglove's published ones, the rest
in :mod:`orchestrator.logging.messages`):

* ``/robot_description`` (``std_msgs/msg/String``): the robot's URDF, once at the start;
* ``/tf_static`` (``foxglove.FrameTransforms``): the links fixed in their parent, once;
* ``/tf`` (``foxglove.FrameTransforms``): the moving links in their parents, at
  ``links_hz`` (the URDF animates in Foxglove's 3-D panel);
* ``/robot/joint_states`` (``foxglove.JointStates``): every joint's position and velocity;
* ``/robot/joint_commands`` (``foxglove.JointStates``): the commanded joint velocities;
* ``/robot/<arm>/ee_pose`` (``foxglove.PoseInFrame``): the gripper frames;
* ``/scene`` (``foxglove.SceneUpdate``): each object's shape (once, locked to its frame),
  the containers' contents and the current goal (:mod:`orchestrator.logging.scene_view`);
* ``/world/tf`` (``foxglove.FrameTransforms``): each object's frame in ``base``;
* ``/task/transitions`` (``task.Transition``): every state change;
* ``/task/status`` (``task.Status``): state, phase, arms, distance, the first motion's goal
  and skill reference (Foxglove's State Transitions panel plots ``/task/status.state``);
* ``/events`` (``foxglove.Log``): the HAL events of each step (clipped, timed-out, refused
  commands, gripper events);
* ``/robot/grippers`` (``robot.Grippers``), ``/world/objects`` (every object's pose and who
  holds it), ``/world/liquid`` (the containers' ``liquid_ml`` and the world's figures;
  only when the scene has containers) at ``world_hz``.

Attachments: the robot's URDF (``robot/<type>.urdf``; with ``logging.meshes: embed`` its
mesh files too, each under the ``package://`` URI the URDF names it by), the task file
and every learned skill (JSON). Metadata: ``run`` (task, seed, package version, world
draw, time offset) and ``result`` (outcome, checks, their figures such as ``poured_ml``,
...), strings as they are and other values as JSON. Log times are ``time_offset_ns`` (the
wall clock at the start) plus robot time. Chunks are zstd-compressed unless
``logging.compression`` says otherwise.

One path writes the file: each tick the :class:`~orchestrator.logging.log_sampler.LogSampler`
copies numbers from the tick's snapshot, and the
:class:`~orchestrator.logging.log_formatter.LogFormatter` turns its batches into
messages, on the control thread (``writer="inline"``) or in a forked process
(``writer="process"``, what ``run-task`` uses; a SIGKILL of the control process then loses
only its last batch). The formatter ends the chunk at every transition and at least every
``flush_s`` seconds of wall time, so a killed process loses at most that much;
:meth:`McapLogger.close` writes the summary (call it from ``finally``).
"""

from __future__ import annotations

import json
import logging
import time as wall
from pathlib import Path
from typing import Any

from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.logging.inline_writer import InlineWriter
from orchestrator.logging.link_frames import LinkFrames
from orchestrator.logging.log_batch import BatchWriter, LogWriterError, RecordLayout
from orchestrator.logging.log_formatter import LogSetup
from orchestrator.logging.log_sampler import LogSampler
from orchestrator.logging.mcap_writer import compressor
from orchestrator.logging.scene_view import scene_objects
from orchestrator.logging.writer_process import ProcessWriter
from orchestrator.schema.models import LoggingSpec

_log = logging.getLogger(__name__)


def plain_strings(values: dict[str, Any]) -> dict[str, str]:
    """Metadata values as MCAP wants them: a string as it is, anything else as JSON."""
    return {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}


class McapLogger:
    """Writes one run to an MCAP file.

    Args:
        path: the log file (parent folders are created).
        loop: the control loop to observe (its machine and its ticks).
        run_info: JSON-able run metadata (task, seed, version, ...).
        telemetry_hz: rate of joint states, gripper poses and task status (<= control rate).
        links_hz: rate of ``/tf`` (0: never); world_hz: objects, liquid and grippers.
        flush_s: longest wall time between two chunk ends.
        chunk_kib: chunk size that also ends a chunk.
        compression: of the chunks, ``"zstd"`` (the default: ~9x smaller), ``"lz4"`` or
            ``""`` (none: see ``benchmarks/control_tick.py --compression``).
        writer: ``"inline"`` formats and writes on the control thread; ``"process"``
            in a forked writer process (the same messages), or inline when no process can
            be forked here. :attr:`writer_kind` says which.
        embed_meshes: attach the robot's mesh files (else the URDF's ``package://`` URIs
            are resolved by a viewer's package path).
        live_port: also serve the messages to Foxglove over WebSocket on this loopback
            port (None: no live view).
        robot_type: the robot's ``robot.type`` (names the URDF attachment).
    """

    @classmethod
    def from_task(
        cls,
        path: str | Path,
        loop: ControlLoop,
        run_info: dict[str, Any],
        spec: LoggingSpec,
        compression: str | None = None,
        writer: str = "inline",
        live_port: int | None = None,
    ) -> McapLogger:
        """A logger with the rates, chunking, compression (unless ``compression`` says
        otherwise) and meshes of a task file's ``logging`` block."""
        if compression is None:
            compression = "" if spec.compression == "none" else spec.compression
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
            embed_meshes=spec.meshes == "embed",
            live_port=live_port,
            robot_type=loop.task.robot.type,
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
        compression: str = "zstd",
        writer: str = "inline",
        embed_meshes: bool = False,
        live_port: int | None = None,
        robot_type: str = "robot",
    ) -> None:
        if writer not in ("inline", "process"):
            raise ValueError(f"unknown log writer {writer!r}; valid: 'inline', 'process'")
        compressor(compression)  # an unknown one fails here, not in the writer process
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.loop = loop
        robot = loop.robot
        rate = robot.rate_hz
        every = max(1, round(rate / min(telemetry_hz, rate)))
        links_every = max(1, round(rate / min(links_hz, rate))) if links_hz > 0 else 0
        world_every = max(1, round(rate / min(world_hz, rate)))
        self.offset_ns = wall.time_ns()
        arms = tuple(loop.snapshot.arms)
        joint_names = tuple(tuple(robot.arm(side).joint_names) for side in arms)
        layout = RecordLayout(arms, tuple(len(names) for names in joint_names))
        tree = robot.link_tree()
        links = LinkFrames(tree, robot.moving_link_transforms) if links_every else None
        run = {**run_info, "time_offset_ns": self.offset_ns}
        setup = LogSetup(
            layout,
            joint_names,
            self.offset_ns,
            plain_strings(run),
            flush_s,
            chunk_kib * 1024,
            compression,
            links,
            start_ns=self.offset_ns + round(loop.snapshot.time * 1e9),
            model=robot.model_files(),
            robot_type=robot_type,
            embed_meshes=embed_meshes,
            scene=scene_objects(robot.world, tree.names),
            live_port=live_port,
        )
        sink: BatchWriter | None = None
        if writer == "process":
            try:
                sink = ProcessWriter(self.path, setup)
            except LogWriterError as err:
                _log.warning("writing the log in-process: %s", err)
        self.writer: BatchWriter = sink if sink is not None else InlineWriter(self.path, setup)
        self.writer_kind = "process" if isinstance(self.writer, ProcessWriter) else "inline"
        self.sampler = LogSampler(
            loop, layout, every, world_every, links_every, self.offset_ns, self.writer
        )
        self._unsubscribe = [
            loop.machine.subscribe(self.sampler.on_transition),
            loop.subscribe_tick(self.sampler.on_tick),
        ]

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` ran."""
        return self.sampler.closed

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """Add an attachment (the task file, a learned skill)."""
        self.sampler.attach(name, media_type, data)

    def flush(self) -> None:
        """End the current chunk and push everything to the file."""
        self.sampler.flush()

    def close(self, result: RunResult | None = None, error: str | None = None) -> None:
        """Write the ``result`` metadata and the summary; safe to call twice.

        Raises:
            LogWriterError: the writer process failed (not raised with an ``error``).
        """
        if self.closed:
            return
        data: dict[str, Any] | None = None
        if result is not None or error is not None:
            data = result.to_dict() if result is not None else {}
            if error is not None:
                data["error"] = error
                data.setdefault("outcome", "error")
        meta = None if data is None else plain_strings(data)
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self.sampler.close(meta, quiet=error is not None)

    def reap(self, timeout: float = 5.0) -> None:
        """After :meth:`close`: wait for the writer process to exit (``close`` returns as
        soon as the file is finished; the process's exit takes a few ms more)."""
        if self.closed:
            self.writer.reap(timeout)
