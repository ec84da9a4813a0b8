"""Calibration on real recordings, through the importer (issue 13 part 2): every window
with a bent elbow is refused naming file, window and angle; straight, still windows give
the skeleton's shoulder joint centres and arm lengths."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from hal.mocap import read_session
from hal.mocap.session import MocapSession
from hal.pose import relative_pose
from hal.teleop.calibration import (
    Calibration,
    CalibrationError,
    calibrate,
    skeleton_calibration,
)

CMU = Path(__file__).resolve().parents[2] / "data" / "mocap" / "cmu"
#: recording -> its shipped mapping (tests/data/mocap/cmu/README.md)
RECORDINGS = {
    "131_01_3dsmax.bvh": "cmu_bvh_3dsmax",
    "05_12_cc.bvh": "cc_base_bvh",
    "05_18_cc.bvh": "cc_base_bvh",
}
WINDOW_S, STEP_S = 0.5, 0.25
#: the shoulder within this of the skeleton's joint centre (issue 13), m
SHOULDER_TOLERANCE = 0.020
#: the arm length within this of the skeleton's bones: the arm is straight only to 15 deg
#: (0.509 m bones, 15 deg at the elbow: 5 mm shorter shoulder to wrist), m
ARM_TOLERANCE = 0.010
#: the elbows of 05_12 turn over 19-23 deg in its 4 s; the default asks for 30
MIN_ARC_DEG = 15.0


def windows(session: MocapSession) -> list[tuple[float, float]]:
    end = len(session) / session.rate_hz
    starts = np.arange(0.0, end - WINDOW_S + 1e-9, STEP_S)
    return [(float(t), float(t) + WINDOW_S) for t in starts]


def true_bend_deg(session: MocapSession, side: str, window: tuple[float, float]) -> float:
    """Mean angle at the skeleton's elbow joint over ``window``, from its joint centres."""
    inside = (session.times >= window[0]) & (session.times < window[1])
    s, e, w = (session.object(f"{n}_{side}")[inside, :3] for n in ("shoulder", "elbow", "wrist"))
    u, v = e - s, w - e
    cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).mean())


def skeleton_shoulder(session: MocapSession, side: str, window: tuple[float, float]) -> np.ndarray:
    inside = (session.times >= window[0]) & (session.times < window[1])
    body = session.object("body")[inside]
    return relative_pose(body, session.object(f"shoulder_{side}")[inside])[:, :3].mean(axis=0)


def bones(session: MocapSession, side: str) -> float:
    s, e, w = (session.object(f"{n}_{side}")[0, :3] for n in ("shoulder", "elbow", "wrist"))
    return float(np.linalg.norm(e - s) + np.linalg.norm(w - e))


def outcomes(file: str) -> list[tuple[str, tuple[float, float], float, object]]:
    """Per side and window: the true bend and the calibration (or its error)."""
    session = read_session(CMU / file, RECORDINGS[file])
    whole = (0.0, len(session) / session.rate_hz)
    out: list[tuple[str, tuple[float, float], float, object]] = []
    for side in ("left", "right"):
        for window in windows(session):
            try:
                result: object = calibrate(
                    session,
                    sides=(side,),
                    shoulder_window=whole,
                    straight_window=window,
                    shoulder_method="sphere",
                    min_arc_deg=MIN_ARC_DEG,
                )
            except CalibrationError as err:
                result = err
            out.append((side, window, true_bend_deg(session, side, window), result))
    return out


@pytest.mark.parametrize("file", sorted(RECORDINGS))
def test_every_window_with_a_bent_elbow_is_refused_naming_file_window_and_angle(
    file: str,
) -> None:
    """The angle named is the one measured on the filtered objects: within 3 deg of the
    skeleton's in most windows (the moving average lags a moving arm). In a few windows of
    131_01 the filter holds the wrist (the hand turns faster than its 10/s quaternion-element
    limit) and the angle is off by up to 23 deg, still above the limit."""
    errors = []
    for side, (t0, t1), bend, result in outcomes(file):
        if bend <= 16.0:  # bent more than the default 15 deg, with 1 deg to spare
            continue
        assert isinstance(result, CalibrationError), (side, t0, bend)
        message = str(result)
        head = (
            f"{CMU / file}: straight window [{t0:.2f}, {t1:.2f}] s: {side} arm: elbow "
            f"'elbow_{side}' bent "
        )
        assert message.startswith(head), message
        measured = float(message[len(head) :].split(" deg")[0])
        assert measured > 15.0
        assert "the arm must be held straight (max 15.0 deg)" in message
        errors.append(abs(measured - bend))
    assert len(errors) >= 10  # the recordings have bent elbows in most windows
    assert np.mean(np.array(errors) < 3.0) >= 0.75
    assert np.median(errors) < 1.5


def test_straight_still_windows_give_the_skeletons_shoulders_and_arm_lengths() -> None:
    accepted = 0
    for file in RECORDINGS:
        session = read_session(CMU / file, RECORDINGS[file])
        for side, window, bend, result in outcomes(file):
            if not isinstance(result, Calibration):
                continue
            assert bend < 15.5  # nothing bent got through
            arm = result[side]
            error = np.linalg.norm(arm.shoulder - skeleton_shoulder(session, side, window))
            assert error < SHOULDER_TOLERANCE, (file, side, window, error)
            assert abs(arm.arm_length - bones(session, side)) < ARM_TOLERANCE
            accepted += 1
    assert accepted >= 3  # 05_18_cc: the right arm held straight and still, 2.0-3.25 s


def test_a_straight_moving_window_is_refused_naming_the_object_and_speed() -> None:
    moving = [
        r
        for side, w, bend, r in outcomes("05_12_cc.bvh")
        if side == "right" and bend < 14.0 and isinstance(r, CalibrationError)
    ]
    assert moving
    for err in moving:
        assert re.search(
            r"right arm: object '(elbow|wrist)_right' moved at 0\.\d+ m/s; the arm must be held "
            r"still \(max 0\.05 m/s\)",
            str(err),
        ), str(err)


def test_the_sphere_fit_needs_the_upper_arm_moved_over_an_arc() -> None:
    session = read_session(CMU / "05_12_cc.bvh", "cc_base_bvh")
    with pytest.raises(
        CalibrationError,
        match=r"05_12_cc\.bvh: shoulder window \[0\.00, 4\.00\] s: right arm: 'elbow_right': the "
        r"segment turned over 23 deg; a joint-centre fit needs it moved over at least 30 deg",
    ):
        calibrate(
            session,
            sides=("right",),
            shoulder_window=(0.0, 4.0),
            straight_window=(0.0, 0.5),
            shoulder_method="sphere",
        )


def test_an_unknown_shoulder_method_is_refused_listing_the_methods() -> None:
    session = read_session(CMU / "05_18_cc.bvh", "cc_base_bvh")
    with pytest.raises(
        CalibrationError,
        match=r"unknown shoulder method 'sphre'; allowed: "
        r"rule, sphere; did you mean 'sphere'\?",
    ):
        calibrate(session, shoulder_method="sphre")


@pytest.mark.parametrize("file", [*sorted(RECORDINGS), "143_36_start.bvh"])
def test_a_skeleton_calibration_is_the_skeletons_shoulders_and_bones(file: str) -> None:
    mapping = RECORDINGS.get(file, "cmu_bvh")
    session = read_session(CMU / file, mapping)
    cal = skeleton_calibration(session)
    whole = (0.0, len(session) / session.rate_hz)
    for side in ("left", "right"):
        np.testing.assert_allclose(cal[side].shoulder, skeleton_shoulder(session, side, whole))
        assert cal[side].arm_length == pytest.approx(bones(session, side), abs=1e-9)
        assert cal[side].misalignment.tolist() == [0.0, 0.0, 0.0, 1.0]
    assert Calibration.from_dict(cal.to_dict()).to_dict() == cal.to_dict()


def test_a_skeleton_calibration_needs_the_shoulder_objects(tmp_path: Path) -> None:
    session = read_session(CMU / "05_18_cc.bvh", "cc_base_bvh")
    del session.poses["shoulder_left"]
    with pytest.raises(CalibrationError, match=r"shoulder_left.*need shoulder_<side> objects"):
        skeleton_calibration(session)
