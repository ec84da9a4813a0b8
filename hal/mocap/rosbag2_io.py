"""Mocap sessions from ROS 2 bags, as a mocap bridge records them (docs/mocap_import.md).

A bridge (vrpn_client_ros2, mocap4r2, motion_capture_tracking, ...) publishes each rigid
body as one of:

* ``geometry_msgs/msg/PoseStamped``: one topic per body;
* ``geometry_msgs/msg/TransformStamped``: one topic per body (or several bodies told apart
  by ``child_frame_id``);
* ``tf2_msgs/msg/TFMessage`` (``/tf``): every body a transform, by ``child_frame_id``.

A :class:`~hal.mocap.mapping.MocapMapping` names, per tracked object, its topic (and its
frame). Each object's samples are timed by their header stamps (by the bag's log times when
the stamps are zero, as some bridges leave them), then put on a uniform grid at the
mapping's ``rate_hz``: a grid frame takes the nearest sample within half a period, or is
"not seen" (NaN). Nothing is interpolated or averaged, so a gap stays a gap and a
recording at the grid's rate comes back sample for sample. Positions are converted to
metres, then positions and orientations to the session axes.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hal.exceptions import MocapError
from hal.mocap.mapping import MocapMapping, ObjectSource
from hal.mocap.session import MAX_FRAMES, FloatArray, MocapSession

logger = logging.getLogger(__name__)

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
SUPPORTED_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED, TF_MESSAGE)


@dataclass
class _Track:
    """The samples of one object as read: times in ns, poses as recorded."""

    name: str
    spec: ObjectSource
    stamps: list[int] = field(default_factory=list)
    log_times: list[int] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)
    parents: set[str] = field(default_factory=set)
    children: set[str] = field(default_factory=set)  # child frames seen on its topic

    def add(self, stamp: int, log_time: int, parent: str, row: list[float]) -> None:
        self.stamps.append(stamp)
        self.log_times.append(log_time)
        self.parents.add(parent)
        self.rows.append(row)


def read_rosbag2_session(path: Path, mapping: MocapMapping) -> MocapSession:
    """Read a ROS 2 bag as a mocap session, as ``mapping`` says.

    Args:
        path: the bag directory (``metadata.yaml`` and its ``.mcap`` or ``.db3`` files), or
            one ``.mcap`` (ros2 profile) or ``.db3`` file.
        mapping: which topic (and frame) each tracked object comes from, the rate, units
            and axes.

    Returns:
        The session: ``source`` the bag's path, metadata the bag's ``custom_data`` (values
        that are JSON decoded: this is where calibration windows and scene go) and
        ``{"format": "rosbag2", "mapping": mapping.to_dict()}``.

    Raises:
        MocapError: not a readable bag; a mapped topic missing, of an unsupported type or
            without messages; a frame not on its topic; objects in different parent
            frames; a span too long for the rate. Names the bag, topic and types found.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if mapping.source != "ros2_bag":
        raise MocapError(f"{path}: a ROS 2 bag needs a mapping with source ros2_bag")
    if not path.exists():
        raise MocapError(f"{path}: ROS 2 bag not found")
    typestore = get_typestore(Stores.LATEST)
    tracks = {name: _Track(name, spec) for name, spec in mapping.objects.items()}
    try:
        with Reader(path) as reader:
            types = _topic_types(reader.connections)
            for track in tracks.values():
                _check_topic(path, mapping, track, types)
            wanted = {t.spec.topic for t in tracks.values()}
            connections = [c for c in reader.connections if c.topic in wanted]
            by_topic: dict[str, list[_Track]] = {}
            for track in tracks.values():
                by_topic.setdefault(track.spec.topic, []).append(track)
            for conn, log_time, raw in reader.messages(connections=connections):
                msg = typestore.deserialize_cdr(raw, conn.msgtype)
                for stamped in _transforms(conn.msgtype, msg):
                    for track in by_topic[conn.topic]:
                        _take(track, stamped, int(log_time))
            custom = dict(reader.storage.metadata.custom or {})
    except MocapError:
        raise
    except Exception as err:  # rosbags raises its own, OSError, KeyError, CDR errors
        raise MocapError(f"{path}: not a readable ROS 2 bag: {err}") from err
    if path.suffix == ".mcap" and not custom:
        custom = _mcap_custom_data(path)
    for track in tracks.values():
        _check_samples(path, mapping, track)
    parents = {p for t in tracks.values() for p in t.parents if p}  # "": not said
    if len(parents) > 1:
        listed = "; ".join(f"{t.name}: {', '.join(sorted(t.parents))}" for t in tracks.values())
        raise MocapError(
            f"{path}: the objects' poses are in different frames ({listed}); all mapped "
            "topics must give poses in one frame (the tracker's)"
        )
    times = {name: _times(track) for name, track in tracks.items()}
    rate = mapping.rate_hz or _median_rate(path, times)
    poses = _resample(path, rate, times, {n: _convert(mapping, t) for n, t in tracks.items()})
    metadata: dict[str, object] = {k: _decoded(v) for k, v in custom.items()}
    metadata.update({"format": "rosbag2", "mapping": mapping.to_dict()})
    return MocapSession(str(path), float(rate), poses, metadata)


# -- reading ----------------------------------------------------------------------------


def _topic_types(connections: Any) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for c in connections:
        if c.msgtype not in out.setdefault(c.topic, []):
            out[c.topic].append(c.msgtype)
    return out


def _found(types: dict[str, list[str]]) -> str:
    return ", ".join(f"{t} ({'/'.join(ts)})" for t, ts in sorted(types.items())) or "none"


def _check_topic(
    path: Path, mapping: MocapMapping, track: _Track, types: dict[str, list[str]]
) -> None:
    """The track's topic is in the bag, of one supported type that fits its keys."""
    topic, frame = track.spec.topic, track.spec.frame
    where = f"{path}: object {track.name!r} ({mapping.where('objects', track.name)})"
    if topic not in types:
        raise MocapError(
            f"{where}: topic {topic!r} is not in the bag; topics found: {_found(types)}"
        )
    found = types[topic]
    if len(found) != 1 or found[0] not in SUPPORTED_TYPES:
        raise MocapError(
            f"{where}: topic {topic!r} has type {'/'.join(found)}; supported: "
            f"{', '.join(SUPPORTED_TYPES)}"
        )
    if found[0] == TF_MESSAGE and frame is None:
        raise MocapError(
            f"{where}: topic {topic!r} is a {TF_MESSAGE}: give the object's 'frame' "
            "(its child_frame_id)"
        )
    if found[0] == POSE_STAMPED and frame is not None:
        raise MocapError(
            f"{where}: topic {topic!r} is a {POSE_STAMPED}, which has no child frame: "
            f"remove 'frame: {frame}'"
        )


def _transforms(msgtype: str, msg: Any) -> Iterator[tuple[Any, str | None, list[float]]]:
    """``(header, child_frame_id or None, [x, y, z, qx, qy, qz, qw])`` of each pose."""
    if msgtype == POSE_STAMPED:
        p, q = msg.pose.position, msg.pose.orientation
        yield msg.header, None, [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
        return
    for tf in msg.transforms if msgtype == TF_MESSAGE else (msg,):
        t, q = tf.transform.translation, tf.transform.rotation
        yield tf.header, tf.child_frame_id, [t.x, t.y, t.z, q.x, q.y, q.z, q.w]


def _take(track: _Track, stamped: tuple[Any, str | None, list[float]], log_time: int) -> None:
    header, child, row = stamped
    if child is not None:
        track.children.add(child)
        if track.spec.frame is not None and child.lstrip("/") != track.spec.frame.lstrip("/"):
            return
    stamp = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    track.add(stamp, log_time, str(header.frame_id), [float(v) for v in row])


def _check_samples(path: Path, mapping: MocapMapping, track: _Track) -> None:
    if track.rows:
        return
    where = f"{path}: object {track.name!r} ({mapping.where('objects', track.name)})"
    topic = track.spec.topic
    if track.spec.frame is not None and track.children:
        raise MocapError(
            f"{where}: no transform with child_frame_id {track.spec.frame!r} on {topic!r}; "
            f"child frames found: {', '.join(sorted(track.children))}"
        )
    raise MocapError(f"{where}: no messages on topic {topic!r}")


def _times(track: _Track) -> np.ndarray:
    """(N,) int64 sample times in ns: header stamps, or log times if any stamp is zero."""
    if any(s == 0 for s in track.stamps):
        logger.info("object %r: zero header stamps; using the bag's log times", track.name)
        return np.asarray(track.log_times, dtype=np.int64)
    return np.asarray(track.stamps, dtype=np.int64)


def _mcap_custom_data(path: Path) -> dict[str, str]:
    """The ``custom_data`` of the rosbag2 metadata record of a lone ``.mcap`` file."""
    import yaml
    from mcap.reader import make_reader

    try:
        with path.open("rb") as stream:
            for record in make_reader(stream).iter_metadata():
                if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                    info = yaml.safe_load(record.metadata["serialized_metadata"])
                    info = info.get("rosbag2_bagfile_information", info)
                    return dict(info.get("custom_data") or {})
    except Exception as err:  # an unreadable record: the bag's data was read already
        logger.warning("%s: cannot read the rosbag2 metadata record: %s", path, err)
    return {}


def _decoded(value: str) -> object:
    try:
        return json.loads(value)
    except ValueError:
        return value


# -- conversion and resampling ----------------------------------------------------------


def _convert(mapping: MocapMapping, track: _Track) -> FloatArray:
    """(N, 7) poses in metres and session axes: ``p' = A p``, ``R' = A R A^T``."""
    rows = np.asarray(track.rows, dtype=float).reshape(-1, 7)
    out = rows.copy()
    out[:, :3] *= mapping.scale
    if not mapping.axes.identity:
        a = mapping.axes.matrix()
        out[:, :3] = out[:, :3] @ a.T
        out[:, 3:6] = rows[:, 3:6] @ a.T  # the rotation axis turns with the frame
    return out


def _median_rate(path: Path, times: dict[str, np.ndarray]) -> float:
    steps = np.concatenate([np.diff(np.unique(t)) for t in times.values()])
    if steps.size == 0:
        raise MocapError(f"{path}: one sample per object: cannot tell the rate; give rate_hz")
    return float(1e9 / np.median(steps))


def _resample(
    path: Path, rate: float, times: dict[str, np.ndarray], rows: dict[str, FloatArray]
) -> dict[str, FloatArray]:
    """Per object, (T, 7) poses on the grid ``t0 + k / rate`` (NaN: no sample near).

    ``t0`` is the first sample's time shifted by the samples' mean phase on the grid (a
    circular mean, within half a period), so that stamps jittered around a steady clock
    fall on their frames whatever the first one's jitter.
    """
    first = min(int(t.min()) for t in times.values())
    t1 = max(int(t.max()) for t in times.values())
    pooled = np.concatenate(list(times.values())) - first
    turns = np.exp(2j * np.pi * (pooled * (rate / 1e9) % 1.0))
    t0 = first + round(float(np.angle(turns.mean())) / (2 * np.pi) * 1e9 / rate)
    n = int(np.floor((t1 - t0) * rate / 1e9 + 0.5)) + 1
    if n > MAX_FRAMES:
        raise MocapError(
            f"{path}: the samples span {(t1 - t0) / 1e9:.0f} s, more than {MAX_FRAMES} frames "
            f"at {rate:g} Hz (objects timed by different clocks?)"
        )
    grid = t0 + np.round(np.arange(n) * (1e9 / rate)).astype(np.int64)
    half = 0.5e9 / rate
    out = {}
    for name, t in times.items():
        order = np.argsort(t, kind="stable")
        ts, poses = t[order], rows[name][order]
        hi = np.clip(np.searchsorted(ts, grid), 0, len(ts) - 1)
        lo = np.clip(hi - 1, 0, len(ts) - 1)
        pick = np.where(np.abs(ts[hi] - grid) < np.abs(grid - ts[lo]), hi, lo)
        near = np.abs(ts[pick] - grid) <= half
        arr = np.full((n, 7), np.nan)
        arr[near] = poses[pick[near]]
        out[name] = arr
    return out
