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
* ``/demo/teleop_target`` (schema ``demo.TeleopTarget``, teleoperated demonstrations;
  optional: older files have none): ``t``, ``target`` and ``desired``, each
  ``{position [x, y, z] m, orientation [x, y, z, w]}``: the teleoperation's target of the
  tick after scaling and saturation (what the robot tracked) and before saturation, and
  ``saturation``, one of :data:`SATURATION_KINDS`. The gripper pose the robot achieved at
  the end of that tick is the ``/demo/ee_pose`` sample of the same time;
* a metadata record named ``demonstration`` holding :attr:`Demonstration.metadata`.

:func:`read_demonstration` refuses a file that is not a usable recording of one arm, naming
the file, the sample and what is wrong (:func:`check_demonstration`): unit quaternions
(``| |q| - 1 | <=`` :data:`QUATERNION_TOLERANCE`), strictly increasing times at a rate
between 1 Hz and 10 kHz (:data:`SAMPLE_PERIOD_RANGE_S`), positions within
:data:`MAX_POSITION_M` of the base, finite numbers. Whether a *set* of demonstrations
belongs together (same task, arm, frame; no outlier) is the learner's question
(:mod:`skills.demonstration_set`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hal.exceptions import DemonstrationError

FloatArray = NDArray[np.float64]

#: largest accepted ``| |q| - 1 |`` of an orientation sample (the recorders write unit
#: quaternions to ~1e-16; a 0.99 norm or a zero quaternion is a broken sample)
QUATERNION_TOLERANCE = 1e-3
#: farthest accepted end-effector position from the robot base, in metres (Baxter reaches
#: ~1.3 m: a sample beyond this is a glitch or the wrong unit)
MAX_POSITION_M = 10.0
#: accepted median sample period, in seconds: 1 Hz .. 10 kHz (outside: times in the wrong
#: unit, e.g. microseconds read as seconds)
SAMPLE_PERIOD_RANGE_S = (1e-4, 1.0)
#: what saturated a teleoperation target: nothing, the arm's reach (joint limits, length)
#: or a collision (the table, the other arm)
SATURATION_KINDS = ("none", "reach", "collision")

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
_TARGET_SCHEMA = {
    "type": "object",
    "properties": {
        "t": {"type": "number"},
        "target": {"type": "object"},
        "desired": {"type": "object"},
        "saturation": {"type": "string", "enum": list(SATURATION_KINDS)},
    },
}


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
        frame_id: the frame of the poses.
        target: (n, 7) teleoperation target per sample ``[x, y, z, qx, qy, qz, qw]`` (m),
            after scaling and saturation, or None (not teleoperated, or an older file).
        desired: (n, 7) the same before saturation, or None (given with ``target``).
        saturation: (n,) what saturated each target (:data:`SATURATION_KINDS`), or None.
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
    target: FloatArray | None = None
    desired: FloatArray | None = None
    saturation: list[str] | None = None

    @property
    def has_targets(self) -> bool:
        """Whether the per-tick teleoperation targets are recorded."""
        return self.target is not None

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
        extra = (self.target, self.desired, self.saturation)
        if any(v is not None for v in extra) and any(v is None for v in extra):
            raise DemonstrationError(
                "demonstration fields 'target', 'desired', 'saturation': give all three or none"
            )
        if self.target is not None:
            shapes["target"] = (self.target, 7)
            shapes["desired"] = (self.desired, 7)  # type: ignore[assignment]
            if len(self.saturation or ()) != n:
                raise DemonstrationError(
                    f"demonstration field 'saturation': expected {n} entries, "
                    f"got {len(self.saturation or ())}"
                )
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
        ch_target = None
        if demo.target is not None:
            sid_target = writer.register_schema(
                "demo.TeleopTarget", "jsonschema", json.dumps(_TARGET_SCHEMA).encode()
            )
            ch_target = writer.register_channel("/demo/teleop_target", "json", sid_target)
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
            if ch_target is not None:
                assert demo.target is not None and demo.desired is not None
                assert demo.saturation is not None
                target = {
                    "t": t,
                    "target": _pose_message(demo.target[k]),
                    "desired": _pose_message(demo.desired[k]),
                    "saturation": demo.saturation[k],
                }
                writer.add_message(ch_target, ns, json.dumps(target).encode(), ns)
        writer.add_metadata("demonstration", {k: json.dumps(v) for k, v in demo.metadata.items()})
        writer.finish()
    return path


def _pose_message(pose: FloatArray) -> dict[str, list[float]]:
    values = [float(v) for v in pose]
    return {"position": values[:3], "orientation": values[3:]}


def _teleop_targets(
    path: Path, messages: list[dict[str, object]], n: int
) -> tuple[FloatArray, FloatArray, list[str]]:
    """The ``/demo/teleop_target`` messages as (n, 7), (n, 7) and (n,) (refusing bad ones)."""
    if len(messages) != n:
        raise DemonstrationError(
            f"{path}: /demo/teleop_target: {len(messages)} messages, expected one per "
            f"/demo/ee_pose sample ({n})"
        )
    rows: dict[str, list[list[float]]] = {"target": [], "desired": []}
    kinds: list[str] = []
    for k, msg in enumerate(messages):
        try:
            for key, out in rows.items():
                pose = msg[key]
                assert isinstance(pose, dict)
                row = [float(v) for v in (*pose["position"], *pose["orientation"])]
                if len(row) != 7:
                    raise ValueError(f"{key}: expected 3 + 4 numbers, got {len(row)}")
                out.append(row)
            kind = msg["saturation"]
        except (KeyError, TypeError, ValueError, AssertionError) as err:
            raise DemonstrationError(
                f"{path}: /demo/teleop_target: sample {k}: expected 'target' and 'desired' "
                f"poses {{position: [x, y, z], orientation: [x, y, z, w]}} and "
                f"'saturation' ({err!r})"
            ) from err
        if kind not in SATURATION_KINDS:
            raise DemonstrationError(
                f"{path}: /demo/teleop_target: sample {k}: saturation {kind!r}; allowed: "
                f"{', '.join(SATURATION_KINDS)}"
            )
        kinds.append(str(kind))
    return np.asarray(rows["target"]), np.asarray(rows["desired"]), kinds


def read_demonstration(path: str | Path) -> Demonstration:
    """Read a demonstration written by :func:`write_demonstration`.

    Raises:
        DemonstrationError: the file is missing, not MCAP, truncated, lacks a topic, or
            holds rows of the wrong length, non-numbers, NaN or inf, or fails
            :func:`check_demonstration` (names the file, the field and the sample).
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
    topics: dict[str, list[bytes]] = {
        "/demo/ee_pose": [],
        "/demo/ee_velocity": [],
        "/demo/joint_states": [],
        "/demo/teleop_target": [],
    }
    try:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            # written in time order per topic; reading in file order skips the reader's
            # time-ordering heap (several times faster)
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                datas = topics.get(channel.topic)
                if datas is not None:
                    datas.append(message.data)
                    if channel.topic == "/demo/ee_pose":
                        t.append(message.log_time * 1e-9)
            # one JSON document a topic: a third of the time of one per message
            poses, twists, joints, targets = (
                json.loads(b"[" + b",".join(datas) + b"]") for datas in topics.values()
            )
            for msg in poses:
                p, o = msg["pose"]["position"], msg["pose"]["orientation"]
                pos.append([p["x"], p["y"], p["z"]])
                ori.append([o["x"], o["y"], o["z"], o["w"]])
                frame_id = msg.get("frame_id", frame_id)
            for msg in twists:
                lin.append(msg["linear"])
                ang.append(msg["angular"])
            for msg in joints:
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
    teleop: dict[str, object] = {}
    if targets:
        target, desired, kinds = _teleop_targets(path, targets, len(t))
        teleop = {"target": target, "desired": desired, "saturation": kinds}
    t0 = t[0]
    try:
        demo = Demonstration(
            t=np.asarray(t) - t0,
            joint_names=names,
            metadata=metadata,
            frame_id=frame_id,
            **arrays,  # type: ignore[arg-type]
            **teleop,  # type: ignore[arg-type]
        )
    except DemonstrationError as err:
        raise DemonstrationError(f"{path}: {err}") from err
    check_demonstration(demo, str(path))
    return demo


def check_demonstration(demo: Demonstration, source: str = "demonstration") -> None:
    """Refuse a demonstration that is not a usable recording (the first problem found).

    Args:
        demo: the demonstration, e.g. as read from a file.
        source: what to name in the message (the file).

    Raises:
        DemonstrationError: ``"<source>: <field>: sample K (t = T s): <what is wrong>"`` for
            times that do not increase, a sample period outside
            :data:`SAMPLE_PERIOD_RANGE_S`, NaN or inf, a position farther than
            :data:`MAX_POSITION_M` from the base or a quaternion that is not unit.
    """
    t = np.asarray(demo.t, dtype=float)

    def at(k: int) -> str:
        return f"sample {k} (t = {t[k]:.3f} s)"

    if not np.isfinite(t).all():
        k = int(np.argmax(~np.isfinite(t)))
        raise DemonstrationError(f"{source}: time: NaN or inf at sample {k}")
    steps = np.diff(t)
    if len(steps) and steps.min() <= 0.0:
        k = int(np.argmax(steps <= 0.0)) + 1
        what = "repeats" if steps[k - 1] == 0.0 else "goes back from"
        raise DemonstrationError(
            f"{source}: time: {at(k)} {what} the time of sample {k - 1} "
            "(expected strictly increasing times)"
        )
    if len(steps):
        period = float(np.median(steps))
        lo, hi = SAMPLE_PERIOD_RANGE_S
        if not lo <= period <= hi:
            raise DemonstrationError(
                f"{source}: time: median sample period {period:.3g} s, expected {lo:g} to "
                f"{hi:g} s (1 Hz to 10 kHz; times in the wrong unit?)"
            )
    names = ["position", "orientation", "linear_velocity", "angular_velocity", "q", "dq"]
    if demo.target is not None:
        names += ["target", "desired"]
    for name in names:
        arr = np.asarray(getattr(demo, name), dtype=float)
        bad = ~np.isfinite(arr).all(axis=1) if arr.size else np.zeros(len(t), dtype=bool)
        if bad.any():
            raise DemonstrationError(f"{source}: {name}: NaN or inf at {at(int(np.argmax(bad)))}")
    poses = [("position", "orientation", demo.position, demo.orientation)]
    if demo.target is not None and demo.desired is not None:
        for name, pose in (("target", demo.target), ("desired", demo.desired)):
            p = np.asarray(pose, dtype=float)
            poses.append((f"{name} position", f"{name} orientation", p[:, :3], p[:, 3:]))
    for position_name, orientation_name, position, orientation in poses:
        distance = np.linalg.norm(np.asarray(position, dtype=float), axis=1)
        if len(distance) and distance.max() > MAX_POSITION_M:
            k = int(np.argmax(distance > MAX_POSITION_M))
            raise DemonstrationError(
                f"{source}: {position_name}: {at(k)} is {distance[k]:.4g} m from the base, "
                f"expected within {MAX_POSITION_M:g} m (a glitch, or not metres?)"
            )
        norm = np.linalg.norm(np.asarray(orientation, dtype=float), axis=1)
        off = np.abs(norm - 1.0) > QUATERNION_TOLERANCE
        if off.any():
            k = int(np.argmax(off))
            raise DemonstrationError(
                f"{source}: {orientation_name}: {at(k)} has a quaternion of norm "
                f"{norm[k]:.4g}, expected a unit quaternion (| |q| - 1 | <= "
                f"{QUATERNION_TOLERANCE:g})"
            )
    if demo.saturation is not None:
        bad = [k for k, kind in enumerate(demo.saturation) if kind not in SATURATION_KINDS]
        if bad:
            raise DemonstrationError(
                f"{source}: saturation: {at(bad[0])} is {demo.saturation[bad[0]]!r}; "
                f"allowed: {', '.join(SATURATION_KINDS)}"
            )
