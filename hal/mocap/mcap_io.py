"""Mocap sessions as MCAP files: one JSON pose topic per tracked object.

Layout: topic ``/mocap/<object>`` (schema ``mocap.Pose``), one message per frame::

    {"frame": 12, "t": 0.12, "pose": [x, y, z, qx, qy, qz, qw], "visible": true}

positions in metres, scalar-last unit quaternion; a frame where the object was not seen
has ``"visible": false`` and ``"pose": null``. A metadata record ``mocap_session`` holds
``rate_hz`` and the session metadata (each value JSON-encoded). Log times are the frame
times in ns.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hal.exceptions import MocapError
from hal.mocap.session import MAX_FRAMES, MocapSession

TOPIC_PREFIX = "/mocap/"
_SCHEMA = {
    "type": "object",
    "properties": {
        "frame": {"type": "integer"},
        "t": {"type": "number"},
        "pose": {"type": ["array", "null"]},
        "visible": {"type": "boolean"},
    },
}


def write_session_mcap(path: str | Path, session: MocapSession) -> Path:
    """Write ``session`` to ``path`` (zstd/lz4 chunk compression, the Writer's default)."""
    from mcap.writer import Writer

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="baxter-pbd mocap")
        sid = writer.register_schema("mocap.Pose", "jsonschema", json.dumps(_SCHEMA).encode())
        channels = {
            name: writer.register_channel(TOPIC_PREFIX + name, "json", sid)
            for name in session.objects
        }
        dt = 1.0 / session.rate_hz
        for k in range(len(session)):
            ns = round(k * dt * 1e9)
            for name, ch in channels.items():
                row = session.poses[name][k]
                seen = not bool(np.isnan(row).any())
                msg = {
                    "frame": k,
                    "t": k * dt,
                    "pose": row.tolist() if seen else None,
                    "visible": seen,
                }
                writer.add_message(ch, ns, json.dumps(msg).encode(), ns)
        meta = {"rate_hz": json.dumps(session.rate_hz)}
        meta.update({k: json.dumps(v) for k, v in session.metadata.items()})
        writer.add_metadata("mocap_session", meta)
        writer.finish()
    return path


def read_session_mcap(path: str | Path) -> MocapSession:
    """Read a session written by :func:`write_session_mcap` (or any tool using its layout).

    Raises:
        MocapError: missing or truncated file, no ``/mocap/*`` topic, a message without a
            pose, a bad frame number, unreadable metadata or frame rate, positions in
            millimetres, non-unit quaternions (names file and object).
    """
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise MocapError(f"{path}: mocap file not found")
    rows: dict[str, dict[int, list[float] | None]] = {}
    meta: dict[str, str] = {}
    current = "?"
    try:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                if not channel.topic.startswith(TOPIC_PREFIX):
                    continue
                current = channel.topic[len(TOPIC_PREFIX) :]
                msg = json.loads(message.data)
                frame = _frame_number(path, current, msg["frame"])
                pose = msg.get("pose")
                if msg.get("visible", pose is not None) and pose is not None:
                    if len(pose) != 7:
                        raise MocapError(
                            f"{path}: object {current!r}: frame {frame}: expected a pose with "
                            f"7 elements [x, y, z, qx, qy, qz, qw], got {len(pose)}"
                        )
                    rows.setdefault(current, {})[frame] = [float(v) for v in pose]
                else:
                    rows.setdefault(current, {})[frame] = None
            for record in reader.iter_metadata():
                if record.name == "mocap_session":
                    meta = dict(record.metadata)
    except MocapError:
        raise
    except Exception as err:  # the mcap reader raises several unrelated types
        raise MocapError(
            f"{path}: not a readable mocap MCAP file, truncated or corrupt "
            f"(last object read: {current!r}): {err}"
        ) from err
    if not rows:
        raise MocapError(f"{path}: no {TOPIC_PREFIX}<object> topics")
    if "rate_hz" not in meta:
        raise MocapError(f"{path}: no 'mocap_session' metadata record (truncated file?)")
    metadata = {}
    for key, value in meta.items():
        try:
            metadata[key] = json.loads(value)
        except ValueError as err:
            raise MocapError(
                f"{path}: metadata {key!r}: expected a JSON value, got {value[:40]!r}"
            ) from err
    rate = metadata.pop("rate_hz")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)):
        raise MocapError(f"{path}: metadata 'rate_hz': expected the frame rate in Hz, got {rate!r}")
    n = max(max(r) for r in rows.values()) + 1
    poses = {}
    for name, frames in rows.items():
        arr = np.full((n, 7), np.nan)
        for k, pose in frames.items():
            if pose is not None:
                arr[k] = pose
        poses[name] = arr
    return MocapSession(str(path), float(rate), poses, metadata)


def _frame_number(path: Path, name: str, value: object) -> int:
    """A message's ``frame``: an integer in ``[0, MAX_FRAMES)``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < MAX_FRAMES:
        raise MocapError(
            f"{path}: object {name!r}: expected a frame number from 0 to {MAX_FRAMES - 1}, "
            f"got {value!r}"
        )
    return value
