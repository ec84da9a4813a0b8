"""Demonstration files: one teleoperated demonstration per MCAP file.

A demonstration is what the teleoperation pipeline records and what skills learn from:
the end-effector pose and velocity and the joint states of one arm, sampled at a fixed
rate (50 Hz by default), with metadata (task, arm, mode, operator, session, seed).

File layout (JSON-encoded MCAP, readable by any MCAP reader and by Foxglove):

* ``/demo/ee_pose`` (schema ``foxglove.PoseInFrame``): ``timestamp``, ``frame_id``,
  ``pose.position {x,y,z}`` in metres and ``pose.orientation {x,y,z,w}``;
* ``/demo/ee_velocity`` (schema ``demo.Twist``): ``t`` in s, ``linear`` [m/s] and
  ``angular`` [rad/s], world frame;
* ``/demo/joint_states`` (schema ``demo.JointState``): ``t``, ``name``, ``position`` [rad]
  and ``velocity`` [rad/s];
* a metadata record named ``demonstration`` holding :attr:`Demonstration.metadata`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hal.exceptions import DemonstrationError

FloatArray = NDArray[np.float64]

_POSE_SCHEMA = {
    "type": "object",
    "properties": {
        "timestamp": {"type": "object"},
        "frame_id": {"type": "string"},
        "pose": {"type": "object"},
    },
}
_TWIST_SCHEMA = {"type": "object", "properties": {"t": {"type": "number"}}}
_JOINT_SCHEMA = {"type": "object", "properties": {"name": {"type": "array"}}}


@dataclass
class Demonstration:
    """One recorded demonstration of one arm.

    Attributes:
        t: (n,) sample times in s, starting at 0.
        position: (n, 3) end-effector position in metres, world (robot base) frame.
        orientation: (n, 4) end-effector orientation, unit quaternions ``[x, y, z, w]``.
        linear_velocity: (n, 3) in m/s. Angular velocity: (n, 3) in rad/s.
        joint_names: names of the arm's joints, in the order of ``q``.
        q, dq: (n, 7) joint positions [rad] and velocities [rad/s].
        metadata: task, arm, mode, operator, session, seed and anything else, JSON-able.
    """

    t: FloatArray
    position: FloatArray
    orientation: FloatArray
    linear_velocity: FloatArray
    angular_velocity: FloatArray
    joint_names: list[str]
    q: FloatArray
    dq: FloatArray
    metadata: dict[str, object] = field(default_factory=dict)
    frame_id: str = "base"

    def __post_init__(self) -> None:
        n = len(self.t)
        shapes = {
            "position": (self.position, 3),
            "orientation": (self.orientation, 4),
            "linear_velocity": (self.linear_velocity, 3),
            "angular_velocity": (self.angular_velocity, 3),
            "q": (self.q, len(self.joint_names)),
            "dq": (self.dq, len(self.joint_names)),
        }
        for name, (arr, width) in shapes.items():
            if np.shape(arr) != (n, width):
                raise DemonstrationError(
                    f"demonstration field {name!r}: expected shape ({n}, {width}), "
                    f"got {np.shape(arr)}"
                )

    @property
    def pose(self) -> FloatArray:
        """(n, 7) array ``[x, y, z, qx, qy, qz, qw]``."""
        return np.hstack([self.position, self.orientation])

    def __len__(self) -> int:
        return len(self.t)


def write_demonstration(path: str | Path, demo: Demonstration) -> Path:
    """Write ``demo`` to an MCAP file at ``path`` (parent folders are created)."""
    from mcap.writer import Writer

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="baxter-pbd demonstration")
        sid_pose = writer.register_schema(
            "foxglove.PoseInFrame", "jsonschema", json.dumps(_POSE_SCHEMA).encode()
        )
        sid_twist = writer.register_schema(
            "demo.Twist", "jsonschema", json.dumps(_TWIST_SCHEMA).encode()
        )
        sid_joint = writer.register_schema(
            "demo.JointState", "jsonschema", json.dumps(_JOINT_SCHEMA).encode()
        )
        ch_pose = writer.register_channel("/demo/ee_pose", "json", sid_pose)
        ch_twist = writer.register_channel("/demo/ee_velocity", "json", sid_twist)
        ch_joint = writer.register_channel("/demo/joint_states", "json", sid_joint)
        for k in range(len(demo)):
            t = float(demo.t[k])
            ns = round(t * 1e9)
            sec, nsec = divmod(ns, 1_000_000_000)
            p = demo.position[k]
            o = demo.orientation[k]
            pose = {
                "timestamp": {"sec": sec, "nsec": nsec},
                "frame_id": demo.frame_id,
                "pose": {
                    "position": {"x": p[0], "y": p[1], "z": p[2]},
                    "orientation": {"x": o[0], "y": o[1], "z": o[2], "w": o[3]},
                },
            }
            twist = {
                "t": t,
                "linear": demo.linear_velocity[k].tolist(),
                "angular": demo.angular_velocity[k].tolist(),
            }
            joints = {
                "t": t,
                "name": list(demo.joint_names),
                "position": demo.q[k].tolist(),
                "velocity": demo.dq[k].tolist(),
            }
            for ch, msg in ((ch_pose, pose), (ch_twist, twist), (ch_joint, joints)):
                writer.add_message(ch, ns, json.dumps(msg, default=float).encode(), ns)
        writer.add_metadata("demonstration", {k: json.dumps(v) for k, v in demo.metadata.items()})
        writer.finish()
    return path


def read_demonstration(path: str | Path) -> Demonstration:
    """Read a demonstration written by :func:`write_demonstration`.

    Raises:
        DemonstrationError: the file is missing, not MCAP, truncated, lacks a topic, or
            holds rows of the wrong length, non-numbers, NaN or inf.
    """
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise DemonstrationError(f"{path}: demonstration file not found")
    t: list[float] = []
    pos: list[list[float]] = []
    ori: list[list[float]] = []
    lin: list[list[float]] = []
    ang: list[list[float]] = []
    q: list[list[float]] = []
    dq: list[list[float]] = []
    names: list[str] = []
    frame_id = "base"
    metadata: dict[str, object] = {}
    try:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            # written in time order per topic; reading in file order skips the reader's
            # time-ordering heap (several times faster)
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                msg = json.loads(message.data.decode())
                if channel.topic == "/demo/ee_pose":
                    t.append(message.log_time * 1e-9)
                    p, o = msg["pose"]["position"], msg["pose"]["orientation"]
                    pos.append([p["x"], p["y"], p["z"]])
                    ori.append([o["x"], o["y"], o["z"], o["w"]])
                    frame_id = msg.get("frame_id", frame_id)
                elif channel.topic == "/demo/ee_velocity":
                    lin.append(msg["linear"])
                    ang.append(msg["angular"])
                elif channel.topic == "/demo/joint_states":
                    names = list(msg["name"])
                    q.append(msg["position"])
                    dq.append(msg["velocity"])
            for record in reader.iter_metadata():
                if record.name == "demonstration":
                    metadata = {k: json.loads(v) for k, v in record.metadata.items()}
    except DemonstrationError:
        raise
    except Exception as err:  # the mcap reader raises several unrelated types
        raise DemonstrationError(f"{path}: not a readable demonstration MCAP file ({err})") from err
    if not t:
        raise DemonstrationError(f"{path}: no messages on /demo/ee_pose")
    if not (len(t) == len(lin) == len(q)):
        raise DemonstrationError(
            f"{path}: topics disagree in length (ee_pose {len(t)}, ee_velocity {len(lin)}, "
            f"joint_states {len(q)})"
        )
    if np.any(np.diff(t) < 0):
        raise DemonstrationError(f"{path}: /demo/ee_pose is not in time order")
    if not all(isinstance(n, str) for n in names):
        raise DemonstrationError(f"{path}: /demo/joint_states: joint names must be strings")
    arrays = {}
    for field_name, values in (
        ("position", pos),
        ("orientation", ori),
        ("linear_velocity", lin),
        ("angular_velocity", ang),
        ("q", q),
        ("dq", dq),
    ):
        try:  # ragged rows or non-numbers in a message
            arr = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as err:
            raise DemonstrationError(
                f"{path}: field {field_name!r}: expected rows of numbers ({err})"
            ) from err
        if arr.size and not np.isfinite(arr).all():
            k = int(np.flatnonzero(~np.isfinite(arr).reshape(len(arr), -1).all(axis=1))[0])
            raise DemonstrationError(
                f"{path}: field {field_name!r}: NaN or inf at sample {k} (t = {t[k] - t[0]:.3f} s)"
            )
        arrays[field_name] = arr
    t0 = t[0]
    try:
        return Demonstration(
            t=np.asarray(t) - t0, joint_names=names, metadata=metadata, frame_id=frame_id, **arrays
        )
    except DemonstrationError as err:
        raise DemonstrationError(f"{path}: {err}") from err
