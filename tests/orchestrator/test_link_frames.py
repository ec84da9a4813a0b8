"""/tf and /tf_static: the transforms built from the robot's link tree are Pinocchio's link
poses; the fixed links go once on /tf_static, the moving ones on /tf."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from hal.robot import LinkTree
from hal.sim import SimBaxter
from orchestrator.logging.link_frames import LinkFrames

NS = 1_700_000_123_456_789_012


def _moved(robot: SimBaxter, velocity: float, steps: int) -> None:
    right = robot.arm("right")
    for _ in range(steps):
        right.set_joint_velocities(np.full(7, velocity))
        robot.step()


@pytest.fixture(scope="module")
def robot() -> SimBaxter:
    robot = SimBaxter()
    robot.gripper("right").close()
    _moved(robot, 0.2, 40)
    return robot


def _frames(robot: SimBaxter) -> LinkFrames:
    return LinkFrames(robot.link_tree(), robot.moving_link_transforms)


def _transforms(frames: LinkFrames, robot: SimBaxter, static: bool) -> list[dict]:
    if static:
        data = frames.static_message(NS)
    else:
        data = frames.message(NS, robot.snapshot().configuration)
    return json.loads(data)["transforms"]  # type: ignore[no-any-return]


def _pinocchio_poses(robot: SimBaxter) -> dict[str, np.ndarray]:
    """Every body frame's pose in the base frame, from Pinocchio directly."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, np.array(robot.snapshot().configuration))
    pin.updateFramePlacements(model, data)
    return {
        f.name: data.oMf[i].homogeneous
        for i, f in enumerate(model.frames)
        if f.type == pin.FrameType.BODY
    }


def _assert_pinocchio(transforms: list[dict], robot: SimBaxter, ns: int = NS) -> None:
    poses = _pinocchio_poses(robot)
    for tf in transforms:
        parent, child = tf["parent_frame_id"], tf["child_frame_id"]
        P = poses[parent] if parent != "base" else np.eye(4)
        rel = np.linalg.inv(P) @ poses[child]
        t = [tf["translation"][k] for k in "xyz"]
        q = np.array([tf["rotation"][k] for k in "xyzw"])
        assert t == pytest.approx(rel[:3, 3].tolist(), abs=1e-6), child
        expected = pin.Quaternion(rel[:3, :3]).coeffs()  # x, y, z, w
        if float(np.dot(q, expected)) < 0.0:
            expected = -expected
        assert q.tolist() == pytest.approx(expected.tolist(), abs=1e-6), child
        assert tf["timestamp"] == {"sec": ns // 10**9, "nsec": ns % 10**9}


@pytest.mark.parametrize("static", [True, False])
def test_link_tree_transforms_are_pinocchios_link_poses(robot: SimBaxter, static: bool) -> None:
    frames = _frames(robot)
    transforms = _transforms(frames, robot, static)
    assert len(transforms) == (frames.n_fixed if static else frames.n_moving)
    assert frames.n_fixed + frames.n_moving == 56
    _assert_pinocchio(transforms, robot)


def test_fixed_links_are_static_and_the_moving_ones_sent_each_time(robot: SimBaxter) -> None:
    frames = _frames(robot)
    static = {t["child_frame_id"] for t in _transforms(frames, robot, True)}
    moving = {t["child_frame_id"] for t in _transforms(frames, robot, False)}
    tree = robot.link_tree()
    assert static | moving == {n for n, p in zip(tree.names, tree.parents) if n != p}
    assert not static & moving
    assert moving == set(tree.moving)
    assert {"right_wrist", "r_gripper_l_finger", "head"} <= moving
    assert "right_gripper" in static  # fixed to right_gripper_base


def test_links_recomputed_only_when_they_moved_are_still_exact() -> None:
    """A builder that formatted earlier configurations (its cached texts) writes what a
    fresh one writes, and Pinocchio's poses, after the joints move."""
    robot = SimBaxter()
    used = _frames(robot)
    used.message(NS, robot.snapshot().configuration)
    right = robot.arm("right")
    for k in range(1, 5):
        right.set_joint_velocities(np.array([0.2, 0.0, -0.1, 0.3, 0.0, 0.0, 0.0]) * k)
        robot.step()
        q = robot.snapshot().configuration
        got = used.message(NS + k, q)
        assert got == _frames(robot).message(NS + k, q)
        _assert_pinocchio(json.loads(got)["transforms"], robot, NS + k)


def test_a_generic_tree_bakes_fixed_links_and_skips_what_it_cannot_place() -> None:
    """Any robot's tree: fixed links formatted once, moving ones at each message, a link
    that is its own parent or neither fixed nor moving left out, names JSON-escaped."""
    shift = np.eye(4)
    shift[:3, 3] = [0.1, 0.2, 0.3]
    tree = LinkTree(
        names=("base", "body", 'arm "1" %d', "tool", "ghost"),
        parents=("base", "base", "body", 'arm "1" %d', "body"),
        fixed={"base": np.eye(4), "body": shift, "tool": np.eye(4)},
        moving=('arm "1" %d',),
    )
    calls: list[np.ndarray] = []

    def moving(configuration: np.ndarray) -> np.ndarray:
        calls.append(configuration)
        T = np.eye(4)
        c, s = np.cos(configuration[0]), np.sin(configuration[0])
        T[:2, :2] = [[c, -s], [s, c]]
        return T[None]

    frames = LinkFrames(tree, moving)
    static = json.loads(frames.static_message(5))["transforms"]
    assert [(t["parent_frame_id"], t["child_frame_id"]) for t in static] == [
        ("base", "body"),
        ('arm "1" %d', "tool"),
    ]
    assert static[0]["translation"] == {"x": 0.1, "y": 0.2, "z": 0.3}
    assert static[0]["timestamp"] == {"sec": 0, "nsec": 5}
    turned = json.loads(frames.message(5, np.array([np.pi / 2])))["transforms"]
    assert [(t["parent_frame_id"], t["child_frame_id"]) for t in turned] == [
        ("body", 'arm "1" %d')
    ]
    assert turned[0]["rotation"] == pytest.approx(
        {"x": 0.0, "y": 0.0, "z": np.sqrt(0.5), "w": np.sqrt(0.5)}, abs=1e-7
    )
    only = json.loads(frames.message(6, np.array([0.0])))["transforms"]
    assert [t["child_frame_id"] for t in only] == ['arm "1" %d']
    assert only[0]["rotation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    assert len(calls) == 2
