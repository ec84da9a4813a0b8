"""Mocap sessions from BVH skeleton recordings, through a mapping file (docs/mocap_import.md).

A BVH file is a joint hierarchy (``ROOT``/``JOINT`` with an ``OFFSET`` from the parent and
``CHANNELS``) followed by ``MOTION``: ``Frames: N``, ``Frame Time: dt`` and one line of
channel values per frame. The mapping names, per tracked object, a joint (``segment``);
its world pose per frame is the product of the local transforms from the root down,
vectorised over frames:

* local translation = ``OFFSET`` + the joint's position channels (usually on the root only);
* local rotation = the rotation channels multiplied in the order the file declares them
  (``Zrotation Xrotation Yrotation`` is ``Rz @ Rx @ Ry``), angles in degrees;
* world = parent world @ local.

Positions are converted to metres by the mapping's ``units`` and both positions and
orientations to the session axes (BVH is usually Y up: ``axes: {x: x, y: -z, z: y}``).
An object is at its ``segment``; its orientation is that of its ``orientation`` joint (default
the segment: an elbow object sits at the forearm joint but turns with the upper arm) turned
by its ``rotation_deg`` (so that a skeleton's rest pose gives the project's limb frames,
:mod:`hal.teleop.body_frame`). The result is checked to be a person
(:func:`hal.mocap.plausibility.check_human`). The frame rate is the file's
(``1 / Frame Time``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError, did_you_mean
from hal.mocap.mapping import MocapMapping
from hal.mocap.plausibility import check_human
from hal.mocap.session import MAX_FRAMES, FloatArray, MocapSession
from hal.pose import align_hemisphere

#: a BVH file larger than this is refused (a long recording at 120 Hz is a few MB)
MAX_BYTES = 200_000_000
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


@dataclass
class BvhJoint:
    """One joint of the hierarchy.

    Attributes:
        name: the ROOT or JOINT name.
        parent: index of the parent joint (-1 for the root).
        offset: (3,) offset from the parent, in the file's units.
        channels: channel names as declared, e.g. ``("Zrotation", "Xrotation", "Yrotation")``.
        first: column of its first channel in a motion line.
    """

    name: str
    parent: int
    offset: FloatArray
    channels: tuple[str, ...]
    first: int


@dataclass
class BvhMotion:
    """A parsed BVH file: the joints in file order and the (T, C) channel values."""

    joints: list[BvhJoint]
    frame_time: float
    values: FloatArray
    names: dict[str, int] = field(init=False)

    def __post_init__(self) -> None:
        self.names = {j.name: i for i, j in enumerate(self.joints)}

    def world(self) -> tuple[FloatArray, FloatArray]:
        """Forward kinematics of every joint: (J, T, 3) positions and (J, T, 3, 3)
        rotations in the file's units and axes."""
        n = self.values.shape[0]
        pos = np.zeros((len(self.joints), n, 3))
        rot = np.zeros((len(self.joints), n, 3, 3))
        for i, joint in enumerate(self.joints):  # a parent comes before its children
            t_local = np.broadcast_to(joint.offset, (n, 3)).copy()
            r_local = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
            for k, channel in enumerate(joint.channels):
                v = self.values[:, joint.first + k]
                if channel in POSITION_CHANNELS:
                    t_local[:, POSITION_CHANNELS.index(channel)] += v
                else:
                    r_local = (
                        r_local
                        @ Rotation.from_euler(
                            channel[0].lower(), v[:, None], degrees=True
                        ).as_matrix()
                    )
            if joint.parent < 0:
                pos[i], rot[i] = t_local, r_local
            else:
                p_rot = rot[joint.parent]
                pos[i] = pos[joint.parent] + np.einsum("tij,tj->ti", p_rot, t_local)
                rot[i] = p_rot @ r_local
        return pos, rot


def read_bvh_session(path: Path, mapping: MocapMapping) -> MocapSession:
    """Read a BVH file as a mocap session, as ``mapping`` (``source: bvh``) says.

    Args:
        path: the ``.bvh`` file.
        mapping: per tracked object its ``segment`` (a joint name), units and axes. Its
            ``rate_hz``, if given, must be the file's rate (nothing is resampled).

    Returns:
        The session at the file's rate; metadata ``{"format": "bvh", "frame_time": dt,
        "mapping": ...}``.

    Raises:
        MocapError: not a readable BVH file (the message names the line); a segment or
            orientation joint that is not in the skeleton (the joints are listed); a
            ``rate_hz`` that is not the file's; a result that is not a person (arm lengths,
            body tilt: :func:`~hal.mocap.plausibility.check_human`).
    """
    path = Path(path)
    if mapping.source != "bvh":
        raise MocapError(
            f"{path}: a BVH file needs a mapping with source bvh, not {mapping.source}"
        )
    motion = parse_bvh(path)
    for name, spec in mapping.objects.items():
        for key in ("segment", "orientation"):
            joint = getattr(spec, key)
            if joint is not None and joint not in motion.names:
                joints = list(motion.names)
                raise MocapError(
                    f"{path}: object {name!r} ({mapping.where('objects', name, key)}): "
                    f"{key} {joint!r} is not in the skeleton; joints: {', '.join(joints)}"
                    f"{did_you_mean(joint, joints)}"
                )
    rate = 1.0 / motion.frame_time
    _check_rate(path, mapping, rate)
    pos, rot = motion.world()
    a = mapping.axes.matrix()
    poses = {}
    for name, spec in mapping.objects.items():
        j = motion.names[str(spec.segment)]
        k = motion.names[spec.orientation or str(spec.segment)]
        p = pos[j] * mapping.scale @ a.T
        r = a @ rot[k] @ a.T @ spec.frame_rotation()
        # q and -q are one rotation, but the filters compare elements: no sign flips
        poses[name] = np.hstack([p, align_hemisphere(Rotation.from_matrix(r).as_quat())])
    check_human(str(path), poses, mapping)
    metadata: dict[str, object] = {
        "format": "bvh",
        "frame_time": motion.frame_time,
        "mapping": mapping.to_dict(),
    }
    return MocapSession(str(path), rate, poses, metadata)


def _check_rate(path: Path, mapping: MocapMapping, rate: float) -> None:
    if mapping.rate_hz is not None and abs(mapping.rate_hz - rate) > 1e-6 * rate:
        raise MocapError(
            f"{path}: {mapping.where('rate_hz')}: rate_hz {mapping.rate_hz:g} is not the "
            f"file's rate ({rate:g} Hz); a {mapping.source} recording is not resampled: "
            "remove rate_hz or give the file's rate"
        )


# -- parsing ----------------------------------------------------------------------------


class _Tokens:
    """Whitespace tokens of the hierarchy with their line numbers."""

    def __init__(self, path: Path, lines: list[str]) -> None:
        self.path = path
        self.items = [(w, n + 1) for n, line in enumerate(lines) for w in line.split()]
        self.i = 0

    def next(self, what: str) -> tuple[str, int]:
        if self.i >= len(self.items):
            raise MocapError(f"{self.path}: unexpected end of file; expected {what}")
        self.i += 1
        return self.items[self.i - 1]

    def expect(self, word: str) -> int:
        got, line = self.next(repr(word))
        if got != word:
            raise MocapError(f"{self.path}:{line}: expected {word!r}, got {got!r}")
        return line

    def number(self, what: str) -> float:
        got, line = self.next(what)
        try:
            return float(got)
        except ValueError:
            raise MocapError(f"{self.path}:{line}: expected {what}, got {got!r}") from None


def parse_bvh(path: Path) -> BvhMotion:
    """Parse a BVH file (hierarchy and motion) without computing any pose.

    Raises:
        MocapError: a missing or unreadable file, or a syntax error (with its line).
    """
    try:
        if path.stat().st_size > MAX_BYTES:
            raise MocapError(f"{path}: larger than {MAX_BYTES} bytes: not a BVH recording")
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise MocapError(f"{path}: BVH file not found") from None
    except OSError as err:
        raise MocapError(f"{path}: cannot read the BVH file ({err.strerror})") from err
    lines = text.splitlines()
    motion_at = next((n for n, ln in enumerate(lines) if ln.strip() == "MOTION"), None)
    if motion_at is None:
        raise MocapError(f"{path}: not a BVH file: no MOTION section")
    tokens = _Tokens(path, lines[:motion_at])
    tokens.expect("HIERARCHY")
    joints: list[BvhJoint] = []
    tokens.expect("ROOT")
    _joint(tokens, joints, -1)
    if tokens.i != len(tokens.items):
        word, line = tokens.items[tokens.i]
        raise MocapError(f"{path}:{line}: expected MOTION after the hierarchy, got {word!r}")
    width = sum(len(j.channels) for j in joints)
    frames, frame_time, values = _motion(path, lines, motion_at, width)
    if values.shape[0] != frames:
        raise MocapError(
            f"{path}: Frames: {frames} but {values.shape[0]} motion lines (truncated file?)"
        )
    return BvhMotion(joints, frame_time, values)


def _joint(tokens: _Tokens, joints: list[BvhJoint], parent: int) -> None:
    """Read one ROOT/JOINT block after its keyword, children included."""
    name, line = tokens.next("a joint name")
    if any(j.name == name for j in joints):
        raise MocapError(f"{tokens.path}:{line}: joint {name!r} appears twice")
    tokens.expect("{")
    tokens.expect("OFFSET")
    offset = np.array([tokens.number("an OFFSET number") for _ in range(3)])
    tokens.expect("CHANNELS")
    count = tokens.number("the number of channels")
    channels = tuple(tokens.next("a channel name")[0] for _ in range(int(count)))
    allowed = POSITION_CHANNELS + ROTATION_CHANNELS
    for c in channels:
        if c not in allowed:
            raise MocapError(
                f"{tokens.path}:{line}: joint {name!r}: unknown channel {c!r}; allowed: "
                f"{', '.join(allowed)}"
            )
    first = sum(len(j.channels) for j in joints)
    joints.append(BvhJoint(name, parent, offset, channels, first))
    me = len(joints) - 1
    while True:
        word, line = tokens.next("JOINT, End Site or '}'")
        if word == "}":
            return
        if word == "JOINT":
            _joint(tokens, joints, me)
        elif word == "End":
            tokens.expect("Site")
            tokens.expect("{")
            tokens.expect("OFFSET")
            for _ in range(3):
                tokens.number("an OFFSET number")
            tokens.expect("}")
        else:
            raise MocapError(
                f"{tokens.path}:{line}: expected JOINT, End Site or '}}', got {word!r}"
            )


def _motion(path: Path, lines: list[str], at: int, width: int) -> tuple[int, float, FloatArray]:
    """``Frames``, ``Frame Time`` and the (T, width) values after the MOTION line ``at``."""
    head = [(n, ln.strip()) for n, ln in enumerate(lines[at + 1 :], at + 1) if ln.strip()]
    if len(head) < 2 or not head[0][1].startswith("Frames:"):
        raise MocapError(f"{path}:{at + 2}: expected 'Frames: N' after MOTION")
    if not head[1][1].startswith("Frame Time:"):
        raise MocapError(f"{path}:{head[1][0] + 1}: expected 'Frame Time: SECONDS'")
    try:
        frames = int(head[0][1].split(":", 1)[1])
        frame_time = float(head[1][1].split(":", 1)[1])
    except ValueError:
        raise MocapError(f"{path}:{head[0][0] + 1}: bad Frames or Frame Time value") from None
    if not 0 < frames <= MAX_FRAMES:
        raise MocapError(f"{path}:{head[0][0] + 1}: Frames: {frames}; expected 1 to {MAX_FRAMES}")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise MocapError(f"{path}:{head[1][0] + 1}: Frame Time must be positive, got {frame_time}")
    rows = []
    for n, line in head[2:]:
        try:
            row = [float(v) for v in line.split()]
        except ValueError:
            raise MocapError(f"{path}:{n + 1}: a motion line must be numbers") from None
        if len(row) != width:
            raise MocapError(
                f"{path}:{n + 1}: expected {width} channel values (the hierarchy's), got {len(row)}"
            )
        rows.append(row)
    values = np.asarray(rows, dtype=float).reshape(-1, width)
    return frames, frame_time, values
