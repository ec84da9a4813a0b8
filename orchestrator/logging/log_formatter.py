"""The log's formatter: batches of samples in, MCAP messages out.

The control loop's :class:`~orchestrator.logging.log_sampler.LogSampler` takes a compact
sample of numbers from each tick's snapshot and sends batches of them
(:mod:`orchestrator.logging.log_batch`); :class:`LogFormatter` is the only code that turns
them into messages (the templates of :mod:`orchestrator.logging.messages`) and writes
them with :class:`~orchestrator.logging.mcap_writer.McapWriter`. It runs on the control
thread (``writer="inline"``) or in the forked writer process
(:mod:`orchestrator.logging.writer_process`): the same code on the same bytes, so both
write the same file.
"""

from __future__ import annotations

import json
import struct
import time as wall
from dataclasses import dataclass
from typing import IO, Any

import numpy as np

from hal.events import EventKind
from hal.pose import to_pose7_s
from hal.robot import RobotModelFiles
from orchestrator.logging import messages as msg
from orchestrator.logging.link_frames import LinkFrames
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
    RecordLayout,
    decode_batch,
)
from orchestrator.logging.mcap_writer import McapWriter
from orchestrator.logging.scene_view import MESH_MEDIA_TYPES, SceneObject, SceneView

#: ``foxglove.Log`` level of a HAL event (2, info, when not listed)
LEVELS = {
    EventKind.COLLISION_REFUSED: 4,
    EventKind.COMMAND_REJECTED: 4,
    EventKind.VELOCITY_TIMEOUT: 3,
    EventKind.VELOCITY_CLIPPED: 3,
    EventKind.POSITION_CLIPPED: 3,
}


@dataclass(frozen=True)
class LogSetup:
    """What the formatter knows of the run (inherited by the writer process).

    Attributes:
        layout: the telemetry records' layout; joint_names: each arm's joints, in order.
        offset_ns: the log's time offset (log time = offset + robot time);
        run: the ``run`` metadata (plain strings); flush_s: longest wall time between two
        chunk ends; chunk_size: bytes that end a chunk; compression: ``""``, ``"lz4"`` or
        ``"zstd"``; links: the ``/tf`` builder (None: no ``/tf``).
        start_ns: log time of the start (``/robot_description``, ``/tf_static``);
        model: the robot's URDF and meshes (None: the robot has none); robot_type: its
        name (the URDF attachment's name); embed_meshes: attach the mesh files;
        scene: the objects as the viewer draws them; live_port: serve the messages over
        the Foxglove WebSocket protocol on this loopback port (None: no live view).
    """

    layout: RecordLayout
    joint_names: tuple[tuple[str, ...], ...]
    offset_ns: int
    run: dict[str, str]
    flush_s: float
    chunk_size: int
    compression: str
    links: LinkFrames | None
    start_ns: int = 0
    model: RobotModelFiles | None = None
    robot_type: str = "robot"
    embed_meshes: bool = False
    scene: tuple[SceneObject, ...] = ()
    live_port: int | None = None




@dataclass(frozen=True)
class _WorldLayout:
    """A world sample's layout and the templates of its messages."""

    grippers: list[str]
    objects: list[str]
    containers: list[str]
    figures: list[str]
    numbers: struct.Struct  # time, each gripper's width and moving flag, liquid, figures
    objects_fmt: str
    liquid_fmt: str


class LogFormatter:
    """Writes the messages of batches into an MCAP file.

    Args:
        setup: the run's layout; stream: the output file (closed by :meth:`close`).
    """

    def __init__(self, setup: LogSetup, stream: IO[bytes]) -> None:
        self.setup = setup
        self._stream = stream
        self.writer = McapWriter(stream, setup.chunk_size, setup.compression)
        self.writer.start(profile="", library="baxter-pbd orchestrator")
        self._add = self.writer.add_message
        self._schemas: dict[str, int] = {}
        self._schema_texts: dict[str, bytes] = {}
        self._channels: dict[str, int] = {}
        self.offset_ns = setup.offset_ns
        layout = setup.layout
        self._width = layout.size
        self._strings: list[str] = []
        self._world: _WorldLayout | None = None
        self._held: dict[tuple[str, ...], str] = {}
        self._states = [
            msg.CachedText(msg.joint_states_chunk(names)) for names in setup.joint_names
        ]
        #: per arm, its joints' (q, dq) pairs flat, filled in place each tick
        self._pairs = [[0.0] * (2 * len(names)) for names in setup.joint_names]
        self._commands = [
            msg.CachedText(msg.joint_states_chunk(names, velocity_only=True))
            for names in setup.joint_names
        ]
        self._goal_text = msg.CachedText(msg.POSE7_NUMS)
        self._goal: tuple[float, ...] | None = None
        head, body = msg.pose_formatter("base").split('"pose":', 1)
        self._pose_head, self._pose_body = head + '"pose":', body
        self._poses: list[list[Any]] = [[f"/robot/{s}/ee_pose", None, ""] for s in layout.arms]
        self._scene = SceneView(setup.scene)
        self.finished = False
        #: wall time (``time.perf_counter``) of the last chunk end
        self.last_flush = wall.perf_counter()
        self.live: Any = None
        if setup.live_port is not None:
            from orchestrator.logging.live import LiveSink

            assets = dict(setup.model.assets) if setup.model is not None else {}
            self.live = LiveSink(setup.live_port, assets=assets)
        self.writer.add_metadata("run", setup.run)
        self._start()

    def _start(self) -> None:
        """The robot's model (attachments, ``/robot_description``) and ``/tf_static``."""
        setup = self.setup
        ns = setup.start_ns
        model = setup.model
        if model is not None:
            urdf = model.urdf.encode()
            self.writer.add_attachment(
                ns, ns, f"robot/{setup.robot_type}.urdf", "application/xml", urdf
            )
            if setup.embed_meshes:
                for uri, path in model.assets.items():
                    media = MESH_MEDIA_TYPES.get(path.suffix.lower(), "application/octet-stream")
                    self.writer.add_attachment(ns, ns, uri, media, path.read_bytes())
            body = json.dumps({"data": model.urdf}).encode()
            self._write("/robot_description", "std_msgs/msg/String", ns, body)
        if setup.links is not None and setup.links.n_fixed:
            self._write(
                "/tf_static", "foxglove.FrameTransforms", ns, setup.links.static_message(ns)
            )

    def _write(self, topic: str, schema: str, ns: int, data: bytes) -> None:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema)
            if sid is None:
                body = self._schema_texts[schema] = json.dumps(msg.SCHEMAS[schema]).encode()
                sid = self._schemas[schema] = self.writer.register_schema(
                    schema, "jsonschema", body
                )
            cid = self._channels[topic] = self.writer.register_channel(topic, "json", sid)
        self._add(cid, ns, data, ns)
        if self.live is not None:
            self.live.write(
                topic,
                schema,
                "jsonschema",
                self._schema_texts[schema],
                "json",
                ns,
                data,
                latched=topic in msg.LATCHED,
            )

    def batch(self, data: bytes) -> bool:
        """Write one batch; True when it ended with the close item (the file is done)."""
        records, items = decode_batch(data)
        rows = np.frombuffer(records, dtype=np.float64).reshape(-1, self._width).tolist()
        done = 0
        for at, kind, payload in items:
            while done < at:
                self._telemetry(rows[done])
                done += 1
            if self._item(kind, payload):
                return True
        for row in rows[done:]:
            self._telemetry(row)
        self.writer.pump()  # compress now, before waiting for the next batch
        return False

    def _item(self, kind: int, payload: Any) -> bool:
        off = self.offset_ns
        if kind == STRING:
            self._strings.append(payload)
        elif kind == WORLD:
            self._world_sample(*payload)
        elif kind == WORLD_LAYOUT:
            self._world = self._world_layout(*payload)
        elif kind == LINKS:
            t, configuration = payload
            links = self.setup.links
            if links is not None and links.n_moving:
                ns = off + round(t * 1e9)
                self._write("/tf", "foxglove.FrameTransforms", ns, links.message(ns, configuration))
        elif kind == EVENT:
            t, level, source, text, data = payload
            ns = off + round(t * 1e9)
            self._write(
                "/events", "foxglove.Log", ns, msg.log_message(ns, level, source, text, data)
            )
        elif kind == TRANSITION:
            t, record = payload
            ns = off + round(t * 1e9)
            self._write("/task/transitions", "task.Transition", ns, msg.json_message(record))
            self.flush()
        elif kind == ATTACH:
            self.writer.add_attachment(*payload)
        elif kind == FLUSH:
            self.flush()
        elif kind == CLOSE:
            if payload is not None:
                self.writer.add_metadata("result", payload)
            self.close()
            return True
        return False

    # -- telemetry: joint states, gripper poses, status --------------------------------
    def _telemetry(self, row: list[float]) -> None:
        layout = self.setup.layout
        t = row[0]
        ns = self.offset_ns + round(t * 1e9)
        sec, nsec = divmod(ns, 1_000_000_000)
        at = layout.HEAD
        poses = []
        for _ in layout.arms:
            poses.append(tuple(row[at : at + 7]))
            at += 7
        states: list[str] = []
        for text, n, pairs in zip(self._states, layout.n_joints, self._pairs):
            pairs[0::2] = row[at : at + n]  # q and dq interleaved, joint by joint
            pairs[1::2] = row[at + n : at + 2 * n]
            states.append(text(tuple(pairs)))
            at += 2 * n
        commands: list[str] = []
        for text, n in zip(self._commands, layout.n_joints):
            commands.append(text(tuple(row[at : at + n])))
            at += n
        write = self._write
        template = msg.JOINT_STATES_TEMPLATE
        joints = (template % (sec, nsec, ",".join(states))).encode()
        write("/robot/joint_states", "foxglove.JointStates", ns, joints)
        sent = (template % (sec, nsec, ",".join(commands))).encode()
        write("/robot/joint_commands", "foxglove.JointStates", ns, sent)
        head = self._pose_head % (sec, nsec)
        for entry, pose in zip(self._poses, poses):
            if pose != entry[1]:
                entry[1], entry[2] = pose, self._pose_body % pose
            write(entry[0], "foxglove.PoseInFrame", ns, (head + entry[2]).encode())
        self._goal = tuple(row[at : at + 7]) if row[1] and row[6] else None
        if row[1]:
            strings = self._strings
            goal = f"[{self._goal_text(self._goal)}]" if self._goal is not None else "null"
            ref = f"[{msg.POSE7_NUMS % tuple(row[at + 7 : at + 14])}]" if row[7] else "null"
            status = msg.STATUS_TEMPLATE % (
                t,
                strings[int(row[2])],
                strings[int(row[3])],
                strings[int(row[4])],
                row[5],
                goal,
                ref,
            )
            write("/task/status", "task.Status", ns, status.encode())

    # -- the world: grippers, objects, liquid ------------------------------------------
    @staticmethod
    def _world_layout(
        grippers: list[str], objects: list[str], containers: list[str], figures: list[str]
    ) -> _WorldLayout:
        n = 1 + 2 * len(grippers) + len(containers) + len(figures)
        return _WorldLayout(
            grippers,
            objects,
            containers,
            figures,
            struct.Struct(f"<{n}d"),
            msg.objects_template(objects),
            msg.liquid_template(containers, figures),
        )

    def _held_text(self, holders: list[str]) -> str:
        key = tuple(holders)
        text = self._held.get(key)
        if text is None:
            text = self._held[key] = json.dumps(holders)
        return text

    def _world_sample(self, blob: bytes, strings: list[Any]) -> None:
        """A world sample (see ``LogSampler._world``): ``blob`` is float64 time, each
        gripper's width and moving flag, each container's liquid, each figure, then each
        object's (4, 4) pose; ``strings``: what each gripper holds, then who holds each
        object."""
        world = self._world
        assert world is not None, "a world sample before its layout"
        nums = world.numbers.unpack_from(blob)
        t = nums[0]
        ns = self.offset_ns + round(t * 1e9)
        sides = world.grippers
        k = len(sides)
        grippers: dict[str, object] = {"t": t}
        for i, side in enumerate(sides):
            width, moving = nums[1 + 2 * i], nums[2 + 2 * i]
            grippers[side] = {"width": width, "holding": strings[i], "moving": moving != 0.0}
        values: list[object] = [t]
        at = world.numbers.size
        poses = {}
        for n, name in enumerate(world.objects):
            pose = np.frombuffer(blob, dtype=np.float64, count=16, offset=at + 128 * n)
            poses[name] = pose = pose.reshape(4, 4)
            values.extend(to_pose7_s(pose))
            values.append(self._held_text(strings[k + n]))
        frames = self._scene.transforms(ns, poses)
        if frames is not None:
            self._write("/world/tf", "foxglove.FrameTransforms", ns, frames)
        contents = dict(zip(world.containers, nums[1 + 2 * k :]))
        update = self._scene.update(ns, contents, self._goal)
        if update is not None:
            self._write("/scene", "foxglove.SceneUpdate", ns, update)
        self._write(
            "/world/objects", "world.Objects", ns, (world.objects_fmt % tuple(values)).encode()
        )
        if world.containers:
            liquid = (t, *nums[1 + 2 * k :])
            self._write("/world/liquid", "world.Liquid", ns, (world.liquid_fmt % liquid).encode())
        self._write("/robot/grippers", "robot.Grippers", ns, msg.json_message(grippers))

    # -- the file ------------------------------------------------------------------------
    def flush(self) -> None:
        """End the chunk and push it to the file."""
        if not self.finished:
            self.writer.flush()
            self.last_flush = wall.perf_counter()

    def close(self) -> None:
        """Write the summary and close the file (and the live view)."""
        if not self.finished:
            self.writer.finish()
            self.finished = True
        self._stream.close()
        self._close_live()

    def abandon(self) -> None:
        """The control process is gone: keep what arrived, without a summary."""
        if not self.finished:
            self.writer.flush()
        self._stream.close()
        self._close_live()

    def fail(self) -> None:
        """A write failed: close the file as it is (what reached it stays; nothing more is
        written) and the live view."""
        self.finished = True
        try:
            self._stream.close()  # flushes what it holds, which fails again: dropped
        except OSError:
            pass
        self._close_live()

    def _close_live(self) -> None:
        if self.live is not None:
            live, self.live = self.live, None
            live.close()
