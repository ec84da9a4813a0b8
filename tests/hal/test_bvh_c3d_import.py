"""BVH skeletons and C3D markers read through a mapping file (hal/mocap/bvh_io.py,
hal/mocap/c3d_io.py), against ground truth built independently in the test."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap import read_mapping, read_session
from hal.mocap.c3d_io import marker_frame

DATA = Path(__file__).resolve().parents[1] / "data" / "mocap"
Y_UP = "{x: x, y: -z, z: y}"
A_Y_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])

# -- a known skeleton --------------------------------------------------------------------

#: name, parent, offset (cm), channels (the root also has positions)
SKELETON = [
    ("Hips", None, (0.0, 0.0, 0.0), "ZXY"),
    ("Spine2", "Hips", (0.0, 25.0, -1.5), "ZXY"),
    ("RightArm", "Spine2", (-18.0, 12.0, 0.5), "XYZ"),
    ("RightForeArm", "RightArm", (-28.0, 0.0, 0.0), "YZX"),
    ("RightHand", "RightForeArm", (-25.0, 0.0, 1.0), "ZYX"),
    ("LeftArm", "Spine2", (18.0, 12.0, 0.5), "ZXY"),
    ("LeftForeArm", "LeftArm", (28.0, 0.0, 0.0), "ZXY"),
    ("LeftHand", "LeftForeArm", (25.0, 0.0, 1.0), "ZXY"),
]
FRAMES = 24
FRAME_TIME = 1.0 / 120.0


def _motion(seed: int = 3) -> dict[str, np.ndarray]:
    """Per joint, (T, 3) Euler angles (degrees, in its channel order); root positions."""
    rng = np.random.default_rng(seed)
    out = {name: rng.uniform(-80.0, 80.0, (FRAMES, 3)) for name, *_ in SKELETON}
    out["Hips/position"] = rng.uniform(-50.0, 50.0, (FRAMES, 3)) + [0.0, 95.0, 0.0]
    return out


def _bvh_text(motion: dict[str, np.ndarray], frame_time: float = FRAME_TIME) -> str:
    lines = ["HIERARCHY"]
    depth: dict[str | None, int] = {None: -1}
    children = {name: [n for n, p, *_ in SKELETON if p == name] for name, *_ in SKELETON}

    def block(name: str, level: int) -> None:
        _, parent, offset, order = next(j for j in SKELETON if j[0] == name)
        pad = "  " * level
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {offset[0]:.17g} {offset[1]:.17g} {offset[2]:.17g}")
        chans = [f"{a}rotation" for a in order]
        if parent is None:
            chans = ["Xposition", "Yposition", "Zposition", *chans]
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        for child in children[name]:
            block(child, level + 1)
        if not children[name]:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 -5 0", pad + "  }"])
        lines.append(pad + "}")
        depth[name] = level

    block("Hips", 0)
    lines += ["MOTION", f"Frames: {FRAMES}", f"Frame Time: {frame_time:.17g}"]
    order_names = _file_order()
    for t in range(FRAMES):
        row = list(motion["Hips/position"][t])
        for name in order_names:
            row += list(motion[name][t])
        lines.append(" ".join(f"{v:.17g}" for v in row))
    return "\n".join(lines) + "\n"


def _file_order() -> list[str]:
    children = {name: [n for n, p, *_ in SKELETON if p == name] for name, *_ in SKELETON}
    out: list[str] = []

    def walk(name: str) -> None:
        out.append(name)
        for c in children[name]:
            walk(c)

    walk("Hips")
    return out


def _truth(motion: dict[str, np.ndarray], joint: str) -> tuple[np.ndarray, np.ndarray]:
    """(T, 4, 4) world transforms of ``joint`` (cm, file axes), frame by frame."""
    out = np.zeros((FRAMES, 4, 4))
    for t in range(FRAMES):
        chain = []
        name: str | None = joint
        while name is not None:
            chain.append(name)
            name = next(j for j in SKELETON if j[0] == name)[1]
        m = np.eye(4)
        for name in reversed(chain):
            _, parent, offset, order = next(j for j in SKELETON if j[0] == name)
            local = np.eye(4)
            local[:3, :3] = Rotation.from_euler(order, motion[name][t], degrees=True).as_matrix()
            local[:3, 3] = offset
            if parent is None:
                local[:3, 3] += motion["Hips/position"][t]
            m = m @ local
        out[t] = m
    return out[:, :3, 3], out[:, :3, :3]


def _bvh_mapping(tmp_path: Path, extra: str = "", objects: str | None = None) -> Path:
    objects = objects or (
        "  body: {segment: Spine2}\n"
        "  elbow_left: {segment: LeftForeArm}\n"
        "  wrist_left: {segment: LeftHand}\n"
        "  elbow_right: {segment: RightForeArm}\n"
        "  wrist_right: {segment: RightHand}\n"
    )
    path = tmp_path / "skeleton.yaml"
    # random joint angles up to 80 deg: the body is not a person's upright one
    checks = "checks: {max_body_tilt_deg: 180}\n"
    path.write_text(
        f"version: 1\nsource: bvh\nunits: cm\naxes: {Y_UP}\n{extra}objects:\n{objects}{checks}"
    )
    return path


@pytest.fixture
def bvh_file(tmp_path: Path) -> tuple[Path, dict[str, np.ndarray]]:
    motion = _motion()
    path = tmp_path / "take.bvh"
    path.write_text(_bvh_text(motion))
    return path, motion


def test_bvh_poses_are_the_skeletons_forward_kinematics_in_metres_z_up(
    tmp_path: Path, bvh_file: tuple[Path, dict[str, np.ndarray]]
) -> None:
    path, motion = bvh_file
    session = read_session(path, _bvh_mapping(tmp_path))
    assert session.objects == ("body", "elbow_left", "wrist_left", "elbow_right", "wrist_right")
    for name, joint in [
        ("body", "Spine2"),
        ("elbow_right", "RightForeArm"),
        ("wrist_right", "RightHand"),
        ("wrist_left", "LeftHand"),
    ]:
        p, r = _truth(motion, joint)
        got = session.object(name)
        np.testing.assert_allclose(got[:, :3], 0.01 * p @ A_Y_UP.T, atol=1e-9)
        want = A_Y_UP @ r @ A_Y_UP.T
        np.testing.assert_allclose(Rotation.from_quat(got[:, 3:]).as_matrix(), want, atol=1e-9)


def test_an_object_can_turn_with_another_joint_and_a_fixed_rotation(
    tmp_path: Path, bvh_file: tuple[Path, dict[str, np.ndarray]]
) -> None:
    """``orientation`` takes another joint's rotation, ``rotation_deg`` turns the object's
    frame in it (session axes): R = A R_joint A^T R_fixed; the position stays the segment's."""
    path, motion = bvh_file
    objects = (
        "  elbow_left: {segment: LeftForeArm, orientation: LeftArm, rotation_deg: [10, 90, -5]}\n"
    )
    session = read_session(path, _bvh_mapping(tmp_path, objects=objects))
    p, _ = _truth(motion, "LeftForeArm")
    _, r = _truth(motion, "LeftArm")
    fixed = Rotation.from_euler("xyz", [10.0, 90.0, -5.0], degrees=True).as_matrix()
    got = session.object("elbow_left")
    np.testing.assert_allclose(got[:, :3], 0.01 * p @ A_Y_UP.T, atol=1e-9)
    want = A_Y_UP @ r @ A_Y_UP.T @ fixed
    np.testing.assert_allclose(Rotation.from_quat(got[:, 3:]).as_matrix(), want, atol=1e-9)
    q = got[:, 3:]
    assert (np.sum(q[1:] * q[:-1], axis=1) > 0.0).all()  # no sign flips between frames


def test_bvh_frame_rate_is_the_files_frame_time(
    tmp_path: Path, bvh_file: tuple[Path, dict[str, np.ndarray]]
) -> None:
    path, _ = bvh_file
    session = read_session(path, _bvh_mapping(tmp_path))
    assert session.rate_hz == pytest.approx(120.0, rel=1e-12)
    assert len(session) == FRAMES
    assert session.metadata["format"] == "bvh"


def test_bvh_in_inches_scales_by_0_0254(tmp_path: Path) -> None:
    motion = _motion()
    path = tmp_path / "take.bvh"
    path.write_text(_bvh_text(motion))
    mapping = _bvh_mapping(tmp_path, objects="  body: {segment: Spine2}\n")
    mapping.write_text(mapping.read_text().replace("units: cm", "units: in"))
    got = read_session(path, mapping).object("body")
    p, _ = _truth(motion, "Spine2")
    np.testing.assert_allclose(got[:, :3], 0.0254 * p @ A_Y_UP.T, atol=1e-9)


def test_a_rate_hz_other_than_the_files_is_refused(
    tmp_path: Path, bvh_file: tuple[Path, dict[str, np.ndarray]]
) -> None:
    path, _ = bvh_file
    with pytest.raises(MocapError, match=r"rate_hz 100 is not the file's rate \(120 Hz\)"):
        read_session(path, _bvh_mapping(tmp_path, extra="rate_hz: 100\n"))
    assert read_session(path, _bvh_mapping(tmp_path, extra="rate_hz: 120\n")).rate_hz == 120


def test_a_missing_segment_names_the_file_and_lists_the_joints(
    tmp_path: Path, bvh_file: tuple[Path, dict[str, np.ndarray]]
) -> None:
    path, _ = bvh_file
    mapping = _bvh_mapping(tmp_path, objects="  wrist_right: {segment: RightHnd}\n")
    with pytest.raises(
        MocapError,
        match=r"take\.bvh: object 'wrist_right' \(.*skeleton\.yaml:6\): segment 'RightHnd' is "
        r"not in the skeleton; joints: Hips, Spine2, RightArm, .*; did you mean 'RightHand'\?",
    ):
        read_session(path, mapping)


def test_a_bvh_without_a_mapping_is_refused(
    bvh_file: tuple[Path, dict[str, np.ndarray]],
) -> None:
    with pytest.raises(MocapError, match=r"a BVH file needs a mapping file"):
        read_session(bvh_file[0])


def test_a_truncated_bvh_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.bvh"
    text = _bvh_text(_motion()).splitlines()
    text[-1] = " ".join(text[-1].split()[:-2])
    path.write_text("\n".join(text))
    with pytest.raises(MocapError, match=rf"bad\.bvh:{len(text)}: expected 27 channel values"):
        read_session(path, _bvh_mapping(tmp_path))


def test_bvh_mapping_keys_are_checked_against_the_source(tmp_path: Path) -> None:
    mapping = _bvh_mapping(tmp_path, objects="  body: {topic: /body}\n")
    with pytest.raises(
        MocapError,
        match=r"skeleton\.yaml:6: field objects\.body: key 'topic' does not apply to source bvh; "
        r"allowed: segment",
    ):
        read_mapping(mapping)
    mapping = _bvh_mapping(tmp_path, objects="  body: {segmnt: Spine2}\n")
    with pytest.raises(
        MocapError,
        match=r"unknown key 'segmnt'; allowed: segment, orientation, rotation_deg; did you mean",
    ):
        read_mapping(mapping)


# -- C3D ------------------------------------------------------------------------------

LABELS = ["C7", "STRN", "RELB", "RWRA", "RWRB", "RFIN", "LELB", "LWRA"]


def _write_c3d(path: Path, points: np.ndarray, rate: float = 100.0, units: str = "mm") -> None:
    """Write (T, M, 3) points (NaN: missing) with the c3d package's writer."""
    import c3d

    writer = c3d.Writer(point_rate=rate, point_units=units.ljust(4))
    writer.set_point_labels(LABELS)
    frames = []
    for frame in points:
        p = np.zeros((len(LABELS), 5), dtype=np.float32)
        missing = np.isnan(frame).any(axis=1)
        p[:, :3] = np.nan_to_num(frame)
        p[:, 3] = np.where(missing, -1.0, 0.5)
        frames.append((p, np.zeros((0, 0), dtype=np.float32)))
    writer.add_frames(frames)
    with path.open("wb") as stream, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        writer.write(stream)


def _markers(seed: int = 5, frames: int = 30) -> np.ndarray:
    """(T, M, 3) positions in mm, multiples of 1/16 mm (exact in float32)."""
    rng = np.random.default_rng(seed)
    return np.round(rng.uniform(-900.0, 900.0, (frames, len(LABELS), 3)) * 16) / 16


def _c3d_mapping(tmp_path: Path, objects: str | None = None, extra: str = "") -> Path:
    objects = objects or (
        "  body: {origin: STRN, x_toward: RELB, plane: C7}\n"
        "  elbow_right: {marker: RELB}\n"
        "  wrist_right: {marker: RWRA, origin: RWRA, x_toward: RWRB, plane: RFIN}\n"
        "  elbow_left: {marker: LELB}\n"
        "  wrist_left: {marker: LWRA}\n"
    )
    path = tmp_path / "markers.yaml"
    path.write_text(f"version: 1\nsource: c3d\naxes: {Y_UP}\n{extra}objects:\n{objects}")
    return path


def _gram_schmidt(o: np.ndarray, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(T, 3, 3) frames: x toward ``x``, y the in-plane part of p - o, z = x × y."""
    ex = (x - o) / np.linalg.norm(x - o, axis=1, keepdims=True)
    v = p - o
    ey = v - np.sum(v * ex, axis=1, keepdims=True) * ex
    ey /= np.linalg.norm(ey, axis=1, keepdims=True)
    return np.stack([ex, ey, np.cross(ex, ey)], axis=2)


def test_c3d_markers_and_marker_frames_match_the_ground_truth(tmp_path: Path) -> None:
    pts = _markers()
    path = tmp_path / "take.c3d"
    _write_c3d(path, pts)
    session = read_session(path, _c3d_mapping(tmp_path))
    m = {name: pts[:, i] * 0.001 for i, name in enumerate(LABELS)}
    elbow = session.object("elbow_right")
    np.testing.assert_allclose(elbow[:, :3], m["RELB"] @ A_Y_UP.T, atol=1e-9)
    np.testing.assert_allclose(elbow[:, 3:], np.tile([0, 0, 0, 1.0], (len(pts), 1)), atol=1e-12)
    body = session.object("body")
    np.testing.assert_allclose(body[:, :3], m["STRN"] @ A_Y_UP.T, atol=1e-9)
    want = A_Y_UP @ _gram_schmidt(m["STRN"], m["RELB"], m["C7"]) @ A_Y_UP.T
    np.testing.assert_allclose(Rotation.from_quat(body[:, 3:]).as_matrix(), want, atol=1e-9)
    wrist = session.object("wrist_right")
    want = A_Y_UP @ _gram_schmidt(m["RWRA"], m["RWRB"], m["RFIN"]) @ A_Y_UP.T
    np.testing.assert_allclose(Rotation.from_quat(wrist[:, 3:]).as_matrix(), want, atol=1e-9)


def test_a_three_marker_frame_of_a_known_rotation() -> None:
    o = np.array([[10.0, 20.0, 30.0]])
    r = Rotation.from_euler("z", 90, degrees=True)
    pose = marker_frame(o, o + r.apply([2.0, 0, 0]), o + r.apply([1.0, 3.0, 0]))
    assert abs(abs(np.dot(pose[0, 3:], r.as_quat())) - 1.0) < 1e-12
    np.testing.assert_allclose(pose[0, :3], o[0])
    collinear = marker_frame(o, o + [1.0, 0, 0], o + [2.0, 0, 0])
    assert np.isnan(collinear).all()


def test_c3d_units_and_rate_come_from_the_file(tmp_path: Path) -> None:
    pts = _markers() / 10.0  # within 20 m as centimetres
    path = tmp_path / "cm.c3d"
    _write_c3d(path, pts, rate=250.0, units="cm")
    session = read_session(path, _c3d_mapping(tmp_path, objects="  body: {marker: STRN}\n"))
    assert session.rate_hz == 250.0
    assert session.metadata["point_units"] == "cm"
    want = pts[:, LABELS.index("STRN")] * 0.01 @ A_Y_UP.T
    np.testing.assert_allclose(session.object("body")[:, :3], want, atol=1e-7)
    disagree = _c3d_mapping(tmp_path, objects="  body: {marker: STRN}\n", extra="units: mm\n")
    with pytest.raises(MocapError, match=r"units mm but the file's POINT:UNITS is cm"):
        read_session(path, disagree)


def test_missing_markers_make_the_object_not_seen(tmp_path: Path) -> None:
    pts = _markers()
    pts[3, LABELS.index("RELB")] = np.nan  # residual -1 in the file
    pts[7, LABELS.index("C7")] = np.nan
    path = tmp_path / "gaps.c3d"
    _write_c3d(path, pts)
    session = read_session(path, _c3d_mapping(tmp_path))
    assert np.flatnonzero(~session.visible("elbow_right")).tolist() == [3]
    assert np.flatnonzero(~session.visible("body")).tolist() == [3, 7]  # RELB and C7
    assert session.visible("wrist_left").all()


def test_a_missing_marker_names_the_file_and_lists_the_labels(tmp_path: Path) -> None:
    path = tmp_path / "take.c3d"
    _write_c3d(path, _markers())
    mapping = _c3d_mapping(tmp_path, objects="  body: {origin: STRN, x_toward: RELBW, plane: C7}\n")
    with pytest.raises(
        MocapError,
        match=r"take\.c3d: object 'body' \(.*markers\.yaml:5\): marker 'RELBW' is not in the "
        r"file; markers: C7, STRN, RELB, .*; did you mean 'RELB'\?",
    ):
        read_session(path, mapping)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("{origin: A, x_toward: B}", r"needs origin, x_toward and plane; missing 'plane'"),
        ("{origin: A, x_toward: A, plane: B}", r"three different markers"),
        ("{segment: A}", r"key 'segment' does not apply to source c3d; allowed: marker, origin"),
    ],
)
def test_c3d_object_keys_are_checked(tmp_path: Path, spec: str, message: str) -> None:
    with pytest.raises(MocapError, match=r"markers\.yaml:5: field objects\.body: .*" + message):
        read_mapping(_c3d_mapping(tmp_path, objects=f"  body: {spec}\n"))


def test_shipped_recordings_read(tmp_path: Path) -> None:
    """The files in tests/data/mocap (if any) read with their mappings."""
    for rec in sorted(DATA.glob("*.bvh")) + sorted(DATA.glob("*.c3d")):
        mapping = rec.with_suffix(".yaml")
        session = read_session(rec, mapping)
        assert len(session) > 0
