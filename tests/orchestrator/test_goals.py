"""Declarative goals: offsets and rotations in the world and tool frames (METHOD §9)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.sim.sim_baxter import SimBaxter
from orchestrator.goals import GoalResolver, apply_rotations, axis_rotation
from orchestrator.pose import from_pose7, matrix_to_quat, to_pose7
from orchestrator.schema.models import GoalSpec, Rotation

ROBOT = SimBaxter()


def test_grasp_orientation_is_rx90_times_the_left_gripper() -> None:
    resolver = GoalResolver(ROBOT)
    spec = GoalSpec.model_validate(
        {
            "from": "bottle",
            "offset": [0, 0, 0.03],
            "orientation_from": "left_gripper",
            "rotate": {"axis": "x", "deg": 90, "frame": "world"},
        }
    )
    goal = resolver.resolve(spec, np.eye(4))
    left = ROBOT.gripper_pose("left")
    assert np.allclose(goal[:3, :3], axis_rotation("x", 90) @ left[:3, :3])
    assert np.allclose(goal[:3, 3], ROBOT.world.pose("bottle")[:3, 3] + [0, 0, 0.03])
    # the right arm starts in that orientation (METHOD §9)
    assert np.allclose(goal[:3, :3], ROBOT.gripper_pose("right")[:3, :3], atol=0.01)


def test_tool_rotation_of_the_pour_tilts_the_bottle_axis_toward_the_glass() -> None:
    R = ROBOT.gripper_pose("right")[:3, :3]  # its x axis (the bottle's axis) points up
    tilted = apply_rotations(R, [Rotation(axis="z", deg=-90, frame="tool")])
    assert np.allclose(tilted[:, 0], [0, 1, 0], atol=0.01)  # toward +y, the glass


def test_offset_in_the_source_frame_uses_its_axes() -> None:
    spec = GoalSpec.model_validate(
        {"from": "entry", "offset": [0, 0, 0.1], "offset_frame": "source"}
    )
    entry = np.eye(4)
    entry[:3, :3] = axis_rotation("y", 90)
    goal = GoalResolver(ROBOT).resolve(spec, entry)
    assert np.allclose(goal[:3, 3], [0.1, 0, 0])


def test_a_resolved_goal_is_reused_until_its_sources_move_and_is_read_only() -> None:
    robot = SimBaxter()
    resolver = GoalResolver(robot)
    spec = GoalSpec.model_validate(
        {"from": "bottle", "offset": [0, 0, 0.03], "orientation_from": "left_gripper"}
    )
    first = resolver.resolve(spec, np.eye(4))
    assert resolver.resolve(spec, np.eye(4)) is first  # nothing moved: the same array
    assert not first.flags.writeable
    moved = robot.world.pose("bottle")
    moved[:3, 3] += [0.02, -0.01, 0.0]
    robot.world.set_pose("bottle", moved)  # someone moves the bottle
    second = resolver.resolve(spec, np.eye(4))
    assert np.allclose(second[:3, 3] - first[:3, 3], [0.02, -0.01, 0.0])
    other = GoalSpec.model_validate({"from": "bottle", "offset": [0, 0, 0.10]})
    assert resolver.resolve(other, np.eye(4))[2, 3] != second[2, 3]  # per spec
    entry = np.eye(4)
    relative = GoalSpec.model_validate({"from": "entry", "offset": [0.1, 0, 0]})
    a = resolver.resolve(relative, entry)
    entry2 = entry.copy()
    entry2[0, 3] = 0.5  # another state entry
    assert resolver.resolve(relative, entry2)[0, 3] == a[0, 3] + 0.5


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: float(np.linalg.norm(q)) > 0.1
    )
)
def test_pose7_round_trip_keeps_the_rotation_and_a_unit_quaternion(q: list[float]) -> None:
    p = np.array([0.1, 0.2, 0.3, *(np.array(q) / np.linalg.norm(q))])
    T = from_pose7(p)
    back = to_pose7(T)
    assert abs(np.linalg.norm(back[3:]) - 1.0) < 1e-9
    assert np.allclose(from_pose7(back), T, atol=1e-9)
    assert np.allclose(np.abs(matrix_to_quat(T[:3, :3]) @ p[3:]), 1.0, atol=1e-9)
