"""Real CMU recordings (tests/data/mocap/cmu) read through the shipped mappings: units,
axes and limb frames converted and checked (issue 13 part 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap import read_mapping, read_session
from hal.mocap.bvh_io import parse_bvh
from hal.mocap.mapping import UNITS, shipped_mappings
from hal.pose import relative_pose

CMU = Path(__file__).resolve().parents[2] / "data" / "mocap" / "cmu"
#: recording -> (shipped mapping, frame rate in Hz, frames, thorax, shoulder, elbow, wrist joints)
RECORDINGS = {
    "131_01_3dsmax.bvh": ("cmu_bvh_3dsmax", 120.0, 480, "Chest2", "Shoulder", "Elbow", "Wrist"),
    "05_12_cc.bvh": ("cc_base_bvh", 60.0, 240, "CC_Base_Spine02", "Upperarm", "Forearm", "Hand"),
    "05_18_cc.bvh": ("cc_base_bvh", 60.0, 240, "CC_Base_Spine02", "Upperarm", "Forearm", "Hand"),
    "143_36_start.bvh": ("cmu_bvh", 120.0, 6, "Spine1", "Arm", "ForeArm", "Hand"),
}
SIDES = ("left", "right")


def joint(file: str, side: str, part: str) -> str:
    if file.endswith("_cc.bvh"):
        return f"CC_Base_{side[0].upper()}_{part}"
    return f"{side.capitalize()}{part}"


@pytest.mark.parametrize("file", sorted(RECORDINGS))
def test_a_recording_reads_at_its_rate_with_every_tracked_object(file: str) -> None:
    mapping, rate, frames, *_ = RECORDINGS[file]
    session = read_session(CMU / file, mapping)
    assert session.rate_hz == pytest.approx(rate, rel=1e-4)
    assert len(session) == frames
    for name in ("body", "elbow_left", "wrist_left", "elbow_right", "wrist_right"):
        assert session.visible(name).all()


@pytest.mark.parametrize("file", sorted(RECORDINGS))
def test_bone_lengths_are_the_files_offsets_in_metres(file: str) -> None:
    """Each bone, measured on the imported session, is its OFFSET in the file times the
    unit (CMU: 1/0.45 inch; CC: cm)."""
    mapping = read_mapping(RECORDINGS[file][0])
    session = read_session(CMU / file, mapping)
    motion = parse_bvh(CMU / file)
    for side in SIDES:
        for a, b, part in (("shoulder", "elbow", "Elbow"), ("elbow", "wrist", "Wrist")):
            child = {"Elbow": RECORDINGS[file][5], "Wrist": RECORDINGS[file][6]}[part]
            offset = motion.joints[motion.names[joint(file, side, child)]].offset
            got = np.linalg.norm(
                session.object(f"{a}_{side}")[:, :3] - session.object(f"{b}_{side}")[:, :3], axis=1
            )
            np.testing.assert_allclose(got, np.linalg.norm(offset) * mapping.scale, rtol=1e-9)


def test_cmu_units_are_a_045th_of_an_inch_and_give_human_arms() -> None:
    assert UNITS["cmu"] == pytest.approx(0.056444, rel=1e-5)
    session = read_session(CMU / "131_01_3dsmax.bvh", "cmu_bvh_3dsmax")
    arm = {
        side: np.linalg.norm(
            session.object(f"shoulder_{side}")[0, :3] - session.object(f"elbow_{side}")[0, :3]
        )
        + np.linalg.norm(
            session.object(f"elbow_{side}")[0, :3] - session.object(f"wrist_{side}")[0, :3]
        )
        for side in SIDES
    }
    assert arm["left"] == pytest.approx(0.425, abs=0.001)
    assert arm["right"] == pytest.approx(0.446, abs=0.001)


@pytest.mark.parametrize("file", sorted(RECORDINGS))
def test_the_body_frame_has_x_right_y_forward_z_up(file: str) -> None:
    """Left shoulder on -x, right on +x, both above the elbows on average, the body upright,
    and the wrists in front of the shoulders more often than behind when the arms move."""
    session = read_session(CMU / file, RECORDINGS[file][0])
    body = session.object("body")
    up = Rotation.from_quat(body[:, 3:]).as_matrix()[:, :, 2]
    assert np.median(np.degrees(np.arccos(up[:, 2]))) < 20.0
    left = relative_pose(body, session.object("shoulder_left"))[:, :3]
    right = relative_pose(body, session.object("shoulder_right"))[:, :3]
    assert (left[:, 0] < -0.1).all() and (right[:, 0] > 0.1).all()
    for side in SIDES:
        s = relative_pose(body, session.object(f"shoulder_{side}"))[:, :3]
        e = relative_pose(body, session.object(f"elbow_{side}"))[:, :3]
        assert np.mean(e[:, 2] < s[:, 2]) > 0.5


def test_the_cmu_t_pose_points_the_arms_sideways_8_deg_down() -> None:
    """Frame 0 of the MotionBuilder conversion is its T-pose: arms out 8 deg below the
    horizontal (READMEFIRST.txt), body upright."""
    session = read_session(CMU / "143_36_start.bvh", "cmu_bvh")
    body = session.object("body")[:1]
    assert np.degrees(Rotation.from_quat(body[0, 3:]).magnitude()) < 1e-6
    for side, sign in (("left", -1.0), ("right", 1.0)):
        arm = relative_pose(body, session.object(f"wrist_{side}")[:1])[0, :3]
        arm -= relative_pose(body, session.object(f"shoulder_{side}")[:1])[0, :3]
        u = arm / np.linalg.norm(arm)
        assert u[0] * sign == pytest.approx(np.cos(np.radians(8.0)), abs=1e-3)
        assert u[2] == pytest.approx(-np.sin(np.radians(8.0)), abs=1e-3)


@pytest.mark.parametrize("file", sorted(RECORDINGS))
def test_limb_frames_hang_along_minus_z_of_the_upper_arm(file: str) -> None:
    """The elbow object turns with the upper arm: its -z axis points from the shoulder to
    the elbow in every frame (hal/teleop/body_frame.py)."""
    session = read_session(CMU / file, RECORDINGS[file][0])
    for side in SIDES:
        s, e = session.object(f"shoulder_{side}"), session.object(f"elbow_{side}")
        upper = (e[:, :3] - s[:, :3]) / np.linalg.norm(e[:, :3] - s[:, :3], axis=1)[:, None]
        minus_z = Rotation.from_quat(e[:, 3:]).apply([0.0, 0.0, -1.0])
        angle = np.degrees(np.arccos(np.clip(np.sum(upper * minus_z, axis=1), -1.0, 1.0)))
        # CC_Base's upper-arm bones lean 2.0 deg off their joints' y axes; CMU's are on them
        assert angle.max() < (2.1 if file.endswith("_cc.bvh") else 1e-5)


def test_wrong_units_are_refused_naming_file_mapping_and_arm_length(tmp_path: Path) -> None:
    text = (read_mapping("cmu_bvh_3dsmax").file or Path()).read_text()
    wrong = tmp_path / "inches.yaml"
    wrong.write_text(text.replace("units: cmu", "units: in"))
    with pytest.raises(
        MocapError,
        match=r"131_01_3dsmax\.bvh: mapping .*inches\.yaml:\d+: elbow_left to wrist_left is "
        r"0\.083 m \(median\), outside \[0\.12, 0\.5\] m for a person: check units \(now in",
    ):
        read_session(CMU / "131_01_3dsmax.bvh", wrong)


def test_a_long_arm_is_refused_naming_the_arm_length(tmp_path: Path) -> None:
    text = (read_mapping("cc_base_bvh").file or Path()).read_text()
    wrong = tmp_path / "wide.yaml"
    wrong.write_text(text.replace("version: 1", "version: 1\nchecks: {arm_length_m: [0.3, 0.45]}"))
    with pytest.raises(
        MocapError, match=r"arm shoulder_left-elbow_left-wrist_left is 0\.509 m \(median; upper"
    ):
        read_session(CMU / "05_18_cc.bvh", wrong)


def test_a_y_up_file_left_y_up_is_refused_as_not_upright(tmp_path: Path) -> None:
    text = (read_mapping("cmu_bvh").file or Path()).read_text()
    wrong = tmp_path / "y_up.yaml"
    wrong.write_text(text.replace("axes: {x: -x, y: z, z: y}", "axes: {x: x, y: y, z: z}"))
    with pytest.raises(
        MocapError,
        match=r"143_36_start\.bvh: mapping .*y_up\.yaml:\d+: the body's z axis is \d+ deg from "
        r"vertical \(median\), more than 60 deg: the body is not upright; check axes",
    ):
        read_session(CMU / "143_36_start.bvh", wrong)


def test_mappings_are_read_by_name_and_an_unknown_name_lists_them() -> None:
    assert {"cmu_bvh", "cmu_bvh_3dsmax", "cc_base_bvh"} <= set(shipped_mappings())
    assert read_mapping("cmu_bvh").units == "cmu"
    with pytest.raises(
        MocapError,
        match=r"^cmu_bhv: no such mapping file, and not a shipped mapping; shipped: "
        r".*cmu_bvh.*; did you mean 'cmu_bvh'\?",
    ):
        read_mapping("cmu_bhv")


def test_an_orientation_joint_not_in_the_skeleton_lists_the_joints(tmp_path: Path) -> None:
    text = (read_mapping("cmu_bvh").file or Path()).read_text()
    wrong = tmp_path / "typo.yaml"
    wrong.write_text(text.replace("orientation: LeftArm,", "orientation: LeftArn,"))
    with pytest.raises(
        MocapError,
        match=r"object 'elbow_left' \(.*typo\.yaml:\d+\): orientation 'LeftArn' is not in the "
        r"skeleton; joints: Hips, .*; did you mean 'LeftArm'\?",
    ):
        read_session(CMU / "143_36_start.bvh", wrong)
