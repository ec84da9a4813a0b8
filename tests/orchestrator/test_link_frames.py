"""/tf: the transforms built from the joint placements equal those from the link poses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hal.sim import SimBaxter
from orchestrator.logging.link_frames import LinkFrames


@pytest.fixture(scope="module")
def frames() -> LinkFrames:
    robot = SimBaxter()
    right = robot.arm("right")
    robot.gripper("right").close()
    for _ in range(40):
        right.set_joint_velocities(np.full(7, 0.2))
        robot.step()
    return LinkFrames(robot)


def _transforms(frames: LinkFrames, everything: bool, fast: bool) -> list[dict]:
    plan = frames._fast
    if not fast:
        frames._fast = None
    try:
        return json.loads(frames.message(1_700_000_123_456_789_012, everything))["transforms"]
    finally:
        frames._fast = plan


@pytest.mark.parametrize("everything", [True, False])
def test_joint_placement_transforms_equal_the_link_pose_ones(
    frames: LinkFrames, everything: bool
) -> None:
    assert frames._fast is not None  # the simulator takes the fast path
    fast = _transforms(frames, everything, fast=True)
    slow = _transforms(frames, everything, fast=False)
    assert len(fast) == len(slow) == (56 if everything else frames.n_moving)
    for a, b in zip(fast, slow):
        assert (a["parent_frame_id"], a["child_frame_id"], a["timestamp"]) == (
            b["parent_frame_id"],
            b["child_frame_id"],
            b["timestamp"],
        )
        for key in ("translation", "rotation"):
            assert a[key] == pytest.approx(b[key], abs=2e-7)


def test_every_link_is_sent_in_a_full_message_and_the_moving_ones_in_between(
    frames: LinkFrames,
) -> None:
    full = {t["child_frame_id"] for t in _transforms(frames, True, fast=True)}
    moving = {t["child_frame_id"] for t in _transforms(frames, False, fast=True)}
    assert full == set(frames.names) - {"base"}
    assert moving < full and {"right_wrist", "r_gripper_l_finger", "head"} <= moving
    assert "right_gripper" not in moving  # fixed to right_gripper_base_link


def test_links_recomputed_only_when_their_joint_moved_are_still_exact(
    frames: LinkFrames,
) -> None:
    robot = frames.robot
    frames.message(0, False)  # every moving link's text cached
    right = robot.arm("right")
    for _ in range(5):
        right.set_joint_velocities(np.full(7, -0.3))
        robot.step()  # type: ignore[attr-defined]
        fast = _transforms(frames, False, fast=True)
        slow = _transforms(frames, False, fast=False)
        for a, b in zip(fast, slow):
            for key in ("translation", "rotation"):
                assert a[key] == pytest.approx(b[key], abs=2e-7)
    full = _transforms(frames, True, fast=True)
    assert [t["child_frame_id"] for t in full] == [
        t["child_frame_id"] for t in _transforms(frames, True, fast=False)
    ]


def test_a_sample_formatted_by_another_copy_matches_a_fresh_message() -> None:
    """The writer process formats the control side's samples with its own copy (its own
    last joint values and cached texts); after the joints move, the result is still what
    a fresh builder writes."""
    robot = SimBaxter()
    control_side, writer_side = LinkFrames(robot), LinkFrames(robot)
    ns = 1_700_000_000_000_000_000
    first = writer_side.format(ns, True, control_side.sample(True))
    assert first == LinkFrames(robot).message(ns, True)
    right = robot.arm("right")
    for k in range(1, 4):
        right.set_joint_velocities(np.array([0.2, 0.0, -0.1, 0.3, 0.0, 0.0, 0.0]) * k)
        robot.step()
        got = writer_side.format(ns + k, False, control_side.sample(False))
        assert got == LinkFrames(robot).message(ns + k, False)
