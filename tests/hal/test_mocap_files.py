"""Mocap sessions: MCAP and Vicon CSV files, validation, replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap import (
    MocapSession,
    ReplaySource,
    read_session,
    read_session_mcap,
    read_vicon_csv,
    write_session_mcap,
    write_vicon_csv,
)
from hal.mocap.session import from_arrays


def make_session(n: int = 30, source: str = "test") -> MocapSession:
    rng = np.random.default_rng(0)
    poses = {}
    for name in ("body", "wrist_right"):
        p = rng.uniform(-2, 2, (n, 3))
        q = Rotation.random(n, random_state=1).as_quat()
        poses[name] = np.hstack([p, q])
    seen = np.ones(n, bool)
    seen[[k for k in (3, 4, 10) if k < n]] = False
    return from_arrays(source, 100.0, poses, {"wrist_right": seen}, {"operator": "x"})


def test_mcap_round_trip_keeps_poses_dropouts_and_metadata(tmp_path: Path) -> None:
    s = make_session()
    back = read_session_mcap(write_session_mcap(tmp_path / "s.mcap", s))
    assert back.rate_hz == 100.0 and back.metadata == {"operator": "x"}
    for name in s.objects:
        np.testing.assert_array_equal(back.poses[name], s.poses[name])
    assert not back.visible("wrist_right")[3]


def test_vicon_csv_round_trip_in_millimetres_and_axis_angle(tmp_path: Path) -> None:
    s = make_session()
    path = write_vicon_csv(tmp_path / "s.csv", s)
    lines = path.read_text().splitlines()
    assert lines[0] == "Objects" and lines[3].startswith("Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ")
    assert lines[4].split(",")[5] == "mm"
    back = read_vicon_csv(path)
    for name in s.objects:
        a, b = back.poses[name], s.poses[name]
        np.testing.assert_allclose(a[:, :3], b[:, :3], atol=1e-12, equal_nan=True)
        ok = ~np.isnan(b[:, 0])
        dots = np.abs(np.sum(a[ok, 3:] * b[ok, 3:], axis=1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    assert np.isnan(back.poses["wrist_right"][10]).all()


def test_truncated_mcap_names_the_file(tmp_path: Path) -> None:
    path = write_session_mcap(tmp_path / "cut.mcap", make_session(200))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(MocapError, match=r"cut\.mcap: .*truncated"):
        read_session(path)


def test_truncated_csv_row_names_file_line_and_object(tmp_path: Path) -> None:
    path = write_vicon_csv(tmp_path / "cut.csv", make_session())
    text = path.read_text().rstrip("\n")
    path.write_text(text[: text.rfind(",", 0, len(text) - 30)] + "\n")
    with pytest.raises(MocapError, match=r"cut\.csv: line 35: object 'wrist_right'.*truncated"):
        read_session(path)


def test_missing_object_is_named(tmp_path: Path) -> None:
    path = write_session_mcap(tmp_path / "s.mcap", make_session())
    with pytest.raises(MocapError, match=r"s\.mcap: missing tracked object\(s\) 'elbow_right'"):
        ReplaySource(path, require=("body", "elbow_right"))


def test_millimetres_instead_of_metres_are_refused(tmp_path: Path) -> None:
    s = make_session()
    s.poses["body"][:, :3] *= 1000.0  # after validation: a file written by a buggy tool
    path = write_session_mcap(tmp_path / "mm.mcap", s)
    with pytest.raises(MocapError, match=r"mm\.mcap: object 'body': position .*millimetres"):
        read_session(path)


def test_non_unit_quaternion_is_refused_with_file_and_object(tmp_path: Path) -> None:
    good = make_session(source="q.csv")
    path = write_vicon_csv(tmp_path / "q.csv", good)
    back = read_vicon_csv(path)  # CSV rotations are axis-angle: always unit
    assert np.allclose(np.linalg.norm(back.poses["body"][:, 3:], axis=1), 1.0)
    good.poses["wrist_right"][5, 3:] *= 1.2
    path = write_session_mcap(tmp_path / "q.mcap", good)
    with pytest.raises(MocapError, match=r"q\.mcap: object 'wrist_right': quaternion of norm"):
        read_session(path)


def test_csv_in_millimetres_with_metre_units_row_is_refused(tmp_path: Path) -> None:
    path = write_vicon_csv(tmp_path / "u.csv", make_session())
    lines = path.read_text().splitlines()
    lines[4] = lines[4].replace("mm", "m")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MocapError, match=r"u\.csv: object 'body': .*millimetres"):
        read_session(path)


def test_replay_surfaces_dropouts_as_none_and_ends() -> None:
    src = ReplaySource(make_session(12))
    frames = list(src.frames())
    assert len(frames) == 12 and frames[4].poses["wrist_right"] is None
    assert not frames[4].visible("wrist_right") and frames[4].visible("body")
    assert frames[5].time == pytest.approx(0.05)
    assert src.next_frame() is None
    src.reset()
    assert src.next_frame() is not None


def test_wall_clock_pacing_sleeps_until_each_frame_is_due() -> None:
    now = [10.0]
    slept: list[float] = []

    def sleep(dt: float) -> None:
        slept.append(dt)
        now[0] += dt

    src = ReplaySource(make_session(5), pacing="wall", clock=lambda: now[0], sleep=sleep)
    list(src.frames())
    assert now[0] == pytest.approx(10.04)
    assert len(slept) == 4


def test_unknown_pacing_lists_the_allowed_ones() -> None:
    with pytest.raises(MocapError, match="allowed: step, wall"):
        ReplaySource(make_session(), pacing="fast")
