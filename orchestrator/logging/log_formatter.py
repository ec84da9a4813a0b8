"""The writer process's half of the run log: raw numbers in, the MCAP file out.

:class:`~orchestrator.logging.writer_process.ProcessWriter` (the control loop's side)
copies each tick's numbers into fixed-size float64 records and sends them in batches with
the rarer items (world, ``/tf``, events, transitions, attachments, the result), in the
order the in-process :class:`~orchestrator.logging.mcap_logger.McapLogger` would write
them. :class:`LogFormatter` turns them into exactly the messages that logger writes (the
same templates from :mod:`orchestrator.logging.messages`, the same log times) and
:func:`writer_main` is the process's loop: it ends the chunk at every transition and at
least every ``flush_s`` of wall time, finishes the file on the close item and, when the
pipe ends without one (the control process died), flushes what it has and leaves the
file without its summary, as a killed writer would (``task-log recover`` rebuilds it).
"""

from __future__ import annotations

import gc
import json
import os
import signal
import struct
import time as wall
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import IO, Any

import numpy as np

from hal.events import EventKind
from orchestrator.logging import messages as msg
from orchestrator.logging.link_frames import LinkFrames
from orchestrator.logging.mcap_writer import McapWriter
from orchestrator.pose import pose7_tuple

# -- the pipe's batch format -------------------------------------------------------------
# A batch is the telemetry records (raw float64 bytes), a raw region with the items' bytes
# and float64 arrays, and the ordered items as JSON, in which each of those is a reference
# into the raw region (floats keep every bit: JSON writes repr). No pickle: both ends are
# this module's, and nothing on the pipe can construct objects.
_LENGTHS = struct.Struct("<QQ")


def encode_batch(records: bytes | bytearray, items: list[Any]) -> bytes:
    """One batch for the pipe: ``records`` (float64 rows) and ``items`` (JSON values,
    bytes, float64 arrays, numpy scalars; tuples arrive as lists). A dict whose keys are
    exactly the format's own (``$b``, ``$a`` and ``shape``, ``$d``) must go through
    :func:`escape` first: the framework's items have none, a HAL event's data may."""
    raw = bytearray()

    def value(obj: Any) -> Any:
        if isinstance(obj, (bytes, bytearray)):
            at = len(raw)
            raw.extend(obj)
            return {"$b": [at, len(obj)]}
        if isinstance(obj, np.ndarray):
            data = np.ascontiguousarray(obj, dtype=np.float64)
            at = len(raw)
            raw.extend(data.tobytes())
            return {"$a": [at, data.size], "shape": data.shape}
        if isinstance(obj, np.generic):
            return obj.item()
        raise TypeError(f"cannot send {type(obj).__name__} to the log writer")

    body = json.dumps(items, default=value, separators=(",", ":")).encode()
    return _LENGTHS.pack(len(records), len(raw)) + bytes(records) + bytes(raw) + body


_OURS = ({"$b"}, {"$a", "shape"}, {"$d"})


def _looks_like_ours(value: Any) -> bool:
    """Whether a plain dict in ``value`` has exactly the keys the batch format uses."""
    if isinstance(value, dict):
        return value.keys() in _OURS or any(_looks_like_ours(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_looks_like_ours(v) for v in value)
    return False


def _escaped(value: Any) -> Any:
    if isinstance(value, dict):
        if value.keys() in _OURS:
            return {"$d": [[k, _escaped(v)] for k, v in value.items()]}
        return {k: _escaped(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_escaped(v) for v in value]
    return value


def escape(value: Any) -> Any:
    """Free-form data (a HAL event's ``data``) made safe for a batch: a dict with exactly
    the keys the format uses for its references is sent as ``{"$d": [[key, value], ...]}``
    and comes back as it was. The framework's own items never need it."""
    return _escaped(value) if _looks_like_ours(value) else value


def decode_batch(data: bytes) -> tuple[bytes, list[Any]]:
    """The ``(records, items)`` of :func:`encode_batch`."""
    n_records, n_raw = _LENGTHS.unpack_from(data)
    start = _LENGTHS.size
    records = data[start : start + n_records]
    base = start + n_records
    raw = memoryview(data)[base : base + n_raw]

    def span(ref: Any, width: int) -> tuple[int, int]:
        at, n = ref
        if not (type(at) is int and type(n) is int and 0 <= at and 0 <= n):
            raise ValueError(f"bad reference {ref!r} in a log batch")
        if at + n * width > n_raw:
            raise ValueError(f"reference {ref!r} past the batch's {n_raw} raw bytes")
        return at, n

    def value(obj: dict[str, Any]) -> Any:
        keys = obj.keys()
        if keys == {"$b"}:
            at, n = span(obj["$b"], 1)
            return bytes(raw[at : at + n])
        if keys == {"$a", "shape"}:
            at, n = span(obj["$a"], 8)
            return np.frombuffer(raw, dtype=np.float64, count=n, offset=at).reshape(obj["shape"])
        if keys == {"$d"}:  # an escaped dict of the data
            return dict(obj["$d"])
        return obj

    items = json.loads(data[base + n_raw :], object_hook=value)
    return records, items


#: item kinds of a batch (``(records before it, kind, payload)``)
STRING, WORLD, LINKS, EVENT, TRANSITION, ATTACH, FLUSH, CLOSE = range(8)
#: a telemetry record's head: time [s], active (0/1), the active arm's index, state
#: name id, phase id, distance [m], has a reference (0/1); then each arm's gripper pose7,
#: the joint vector (or each arm's positions), each arm's velocities, each arm's command
#: (zeros but the active arm's), the goal's and the reference's pose7
HEAD = 7

_OBJECTS_FMT = (
    '{"t":%.4f,"objects":{'
    + ",".join(
        f'"{n}":{{"pose":[{",".join(["%.6f"] * 7)}],"held_by":%s}}' for n in ("bottle", "glass")
    )
    + "}}"
)
_HELD = {None: "null", "left": '"left"', "right": '"right"'}
#: ``foxglove.Log`` level of a HAL event (2, info, when not listed)
LEVELS = {
    EventKind.COLLISION_REFUSED: 4,
    EventKind.COMMAND_REJECTED: 4,
    EventKind.VELOCITY_TIMEOUT: 3,
    EventKind.VELOCITY_CLIPPED: 3,
    EventKind.POSITION_CLIPPED: 3,
}


@dataclass
class WriterSetup:
    """What the writer process needs to know of the run (inherited by the fork).

    Attributes:
        arms: the arms' names; n_joints: each arm's joint count; joint_names: all of them.
        q_slices: each arm's ``(start, stop)`` in the robot's joint vector (length
            ``n_q``), or None: the records hold each arm's positions.
        offset_ns: the log's time offset; run: the ``run`` metadata (JSON values).
    """

    arms: list[str]
    n_joints: list[int]
    joint_names: list[str]
    q_slices: list[tuple[int, int]] | None
    n_q: int
    offset_ns: int
    run: dict[str, str]
    flush_s: float
    chunk_size: int
    compression: str
    links: LinkFrames | None
    #: the robot's grippers, in the order of a world sample
    grippers: list[str]

    @property
    def record_size(self) -> int:
        """float64 numbers per telemetry record."""
        n = sum(self.n_joints)
        return HEAD + (self.n_q if self.q_slices is not None else n) + 2 * n + 14 * len(self.arms)


class _Texts:
    """:class:`~orchestrator.logging.messages.NumbersText` on a list of floats."""

    __slots__ = ("_fmt", "_key", "_text")

    def __init__(self, n: int) -> None:
        self._fmt = ",".join(["%.6f"] * n)
        self._key: list[float] | None = None
        self._text = ""

    def __call__(self, values: list[float]) -> str:
        if values != self._key:
            self._text = self._fmt % tuple(values)
            self._key = values
        return self._text


class LogFormatter:
    """Formats the items of the control loop's batches into an MCAP file.

    Args:
        setup: the run's layout; stream: the output file (closed by :meth:`close`).
    """

    def __init__(self, setup: WriterSetup, stream: IO[bytes]) -> None:
        self.setup = setup
        self._stream = stream
        self.writer = McapWriter(stream, setup.chunk_size, setup.compression)
        self.writer.start(profile="", library="baxter-pbd orchestrator")
        self._add = self.writer.add_message
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.offset_ns = setup.offset_ns
        self._strings: list[str] = []
        self._joint_fmt = msg.joint_state_template(setup.joint_names, len(setup.arms))
        self._texts = [[_Texts(n) for n in setup.n_joints] for _ in range(3)]
        self._goal_text = _Texts(7)
        head, body = msg.pose_formatter("base").split('"pose":', 1)
        self._pose_head, self._pose_body = head + '"pose":', body
        self._poses: list[list[Any]] = [[f"/robot/{s}/ee_pose", None, ""] for s in setup.arms]
        self.finished = False
        self.writer.add_metadata("run", setup.run)

    def _write(self, topic: str, schema: str, ns: int, data: bytes) -> None:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema)
            if sid is None:
                body = json.dumps(msg.SCHEMAS[schema]).encode()
                sid = self._schemas[schema] = self.writer.register_schema(
                    schema, "jsonschema", body
                )
            cid = self._channels[topic] = self.writer.register_channel(topic, "json", sid)
        self._add(cid, ns, data, ns)

    def batch(self, data: bytes) -> bool:
        """Write one batch; True when it ended with the close item."""
        records, items = decode_batch(data)
        width = self.setup.record_size
        rows = np.frombuffer(records, dtype=np.float64).reshape(-1, width).tolist()
        done = 0
        for at, kind, payload in items:
            while done < at:
                self._telemetry(rows[done])
                done += 1
            if self._item(kind, payload):
                return True
        for row in rows[done:]:
            self._telemetry(row)
        return False

    def _item(self, kind: int, payload: Any) -> bool:
        off = self.offset_ns
        if kind == STRING:
            self._strings.append(payload)
        elif kind == WORLD:
            self._world_sample(*payload)
        elif kind == LINKS:
            t, everything, (first, second) = payload
            self._links(off + round(t * 1e9), everything, (first, second))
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

    def _telemetry(self, row: list[float]) -> None:
        setup = self.setup
        t = row[0]
        ns = self.offset_ns + round(t * 1e9)
        sec, nsec = divmod(ns, 1_000_000_000)
        poses = []
        at = HEAD
        for _ in setup.arms:
            poses.append(tuple(row[at : at + 7]))
            at += 7
        values: list[object] = [sec, nsec]
        positions, velocities, commands = self._texts
        if setup.q_slices is not None:
            q = row[at : at + setup.n_q]
            at += setup.n_q
            values += [text(q[a:b]) for text, (a, b) in zip(positions, setup.q_slices)]
        else:
            for text, n in zip(positions, setup.n_joints):
                values.append(text(row[at : at + n]))
                at += n
        for group in (velocities, commands):
            for text, n in zip(group, setup.n_joints):
                values.append(text(row[at : at + n]))
                at += n
        write = self._write
        joints = (self._joint_fmt % tuple(values)).encode()
        write("/robot/joint_states", "baxter.JointState", ns, joints)
        head = self._pose_head % (sec, nsec)
        for entry, pose in zip(self._poses, poses):
            if pose != entry[1]:
                entry[1], entry[2] = pose, self._pose_body % pose
            write(entry[0], "foxglove.PoseInFrame", ns, (head + entry[2]).encode())
        if row[1]:
            strings = self._strings
            ref = row[at + 7 : at + 14]
            reference = "null" if not row[6] else f"[{msg.POSE7_NUMS % tuple(ref)}]"
            status = msg.STATUS_TEMPLATE % (
                t,
                strings[int(row[3])],
                strings[int(row[4])],
                setup.arms[int(row[2])],
                row[5],
                self._goal_text(row[at : at + 7]),
                reference,
            )
            write("/task/status", "task.Status", ns, status.encode())

    def _world_sample(self, blob: bytes, strings: list[str | None]) -> None:
        """A world sample (``ProcessWriter._world``): ``blob`` is float64 time, liquid (in
        the bottle, poured, spilled), each gripper's width and moving flag, then the
        bottle's and the glass's (4, 4) poses; ``strings``: what each gripper holds, then
        who holds the bottle and the glass."""
        sides = self.setup.grippers
        n = 4 + 2 * len(sides)
        nums = struct.unpack_from(f"<{n}d", blob)
        grippers = {
            side: {"width": w, "holding": strings[i], "moving": moving != 0.0}
            for i, (side, w, moving) in enumerate(zip(sides, nums[4::2], nums[5::2]))
        }
        size = 8 * 16
        objects = [
            (blob[8 * n + size * k : 8 * n + size * (k + 1)], strings[len(sides) + k])
            for k in range(2)
        ]
        self._world(nums[0], objects, (nums[1], nums[2], nums[3]), grippers)

    def _world(
        self,
        t: float,
        objects: list[tuple[bytes, str | None]],
        liquid: tuple[float, float, float],
        grippers: dict[str, dict[str, object]],
    ) -> None:
        ns = self.offset_ns + round(t * 1e9)
        values: list[object] = [t]
        for pose, held in objects:
            values.extend(pose7_tuple(np.frombuffer(pose, dtype=np.float64).reshape(4, 4)))
            values.append(_HELD.get(held) or json.dumps(held))
        self._write("/world/objects", "world.Objects", ns, (_OBJECTS_FMT % tuple(values)).encode())
        self._write(
            "/world/liquid",
            "world.Liquid",
            ns,
            b'{"t":%.4f,"in_bottle_ml":%.4f,"poured_ml":%.4f,"spilled_ml":%.4f}' % (t, *liquid),
        )
        self._write(
            "/robot/grippers", "baxter.Grippers", ns, msg.json_message({"t": t, **grippers})
        )

    def _links(self, ns: int, everything: bool, sample: tuple[Any, Any]) -> None:
        links = self.setup.links
        if links is not None:
            self._write("/tf", "foxglove.FrameTransforms", ns, links.format(ns, everything, sample))

    def flush(self) -> None:
        """End the chunk and push it to the file."""
        if not self.finished:
            self.writer.flush()

    def close(self) -> None:
        """Write the summary and close the file."""
        if not self.finished:
            self.writer.finish()
            self.finished = True
        self._stream.close()

    def abandon(self) -> None:
        """The control process is gone: keep what arrived, without a summary."""
        if not self.finished:
            self.writer.flush()
        self._stream.close()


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
    setup: WriterSetup,
    stream: IO[bytes],
    done_fd: int = -1,
) -> None:
    """The writer process: batches from ``conn`` until the close item or the pipe's end.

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
    last = clock()
    while True:
        wait = flush_s - (clock() - last)
        if wait <= 0.0:
            out.flush()
            last, wait = clock(), flush_s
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
