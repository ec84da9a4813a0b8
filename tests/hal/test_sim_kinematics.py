"""Forward kinematics of the simulated Baxter against an independent computation.

The reference composes the URDF's joint chain by hand (origins and axes parsed from the
XML, rotations by scipy), so it shares nothing with Pinocchio but the file.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hal.sim import SimBaxter
from hal.sim.baxter_model import locate_baxter


def _chain_to(link: str) -> list[ET.Element]:
    root = ET.parse(locate_baxter().urdf).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
    chain = []
    while link in by_child:
        joint = by_child[link]
        chain.append(joint)
        link = joint.find("parent").get("link")  # type: ignore[union-attr]
    return chain[::-1]


def _urdf_fk(link: str, joint_values: dict[str, float]) -> np.ndarray:
    T = np.eye(4)
    for joint in _chain_to(link):
        origin = joint.find("origin")
        xyz = [
            float(v)
            for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()
        ]
        rpy = [
            float(v)
            for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()
        ]
        step = np.eye(4)
        step[:3, :3] = Rotation.from_euler(
            "xyz", rpy
        ).as_matrix()  # URDF: fixed-axis roll, pitch, yaw
        step[:3, 3] = xyz
        if joint.get("type") in ("revolute", "continuous"):
            axis_el = joint.find("axis")
            axis = np.array(
                [float(v) for v in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()]
            )
            motion = np.eye(4)
            motion[:3, :3] = Rotation.from_rotvec(
                axis * joint_values.get(joint.get("name"), 0.0)
            ).as_matrix()
            step = step @ motion
        T = T @ step
    return T


@pytest.fixture(scope="module")
def robot() -> SimBaxter:
    return SimBaxter()


@settings(max_examples=40, deadline=None)
@given(data=st.data(), side=st.sampled_from(["left", "right"]))
def test_gripper_pose_matches_urdf_chain_composed_with_scipy(
    robot: SimBaxter, data, side: str
) -> None:
    arm = robot.arm(side)
    q = np.array(
        [data.draw(st.floats(float(lo), float(hi))) for lo, hi in zip(arm.lower, arm.upper)]
    )
    ours = arm.forward_kinematics(q=q)
    reference = _urdf_fk(f"{side}_gripper", dict(zip(arm.joint_names, q)))
    assert np.allclose(ours, reference, atol=1e-9)


def test_intermediate_frames_match_too(robot: SimBaxter) -> None:
    arm = robot.arm("right")
    q = np.array([0.3, -0.4, 0.5, 1.0, -0.6, 0.7, 0.2])
    for frame in ("right_upper_shoulder", "right_lower_elbow", "right_wrist"):
        ours = arm.forward_kinematics(frame, q)
        assert np.allclose(ours, _urdf_fk(frame, dict(zip(arm.joint_names, q))), atol=1e-9)


def test_urdf_is_found_through_the_installed_package() -> None:
    files = locate_baxter()
    assert files.urdf.name == "baxter.urdf" and files.urdf.is_file()
    assert files.srdf.is_file()
