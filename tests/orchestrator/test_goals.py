"""Declarative goals: offsets and rotations in the world and tool frames (METHOD §9)."""

from __future__ import annotations

import numpy as np

from hal.scene import SceneSpec
from hal.sim.operator.scene import pour_world
from hal.sim.sim_baxter import SimBaxter
from orchestrator.goals import GoalResolver, apply_rotations, axis_rotation
from orchestrator.schema.models import GoalSpec, Rotation


def _pour_robot() -> SimBaxter:
    return SimBaxter(scene=pour_world().draw(None))


ROBOT = _pour_robot()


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
    robot = _pour_robot()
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
    assert resolver.resolve(spec, np.eye(4)) is first  # not seen before the next snapshot
    resolver.update(robot.step())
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


def test_a_goal_may_start_from_any_scene_object_or_robot_frame() -> None:
    scene = SceneSpec.model_validate(
        {"objects": {"coaster": {"shape": "cylinder", "radius": 0.05, "height": 0.01,
                                 "position": [0.7, 0.2, -0.195]}}}
    )
    robot = SimBaxter(scene=scene.draw(None))
    resolver = GoalResolver(robot)
    above = GoalSpec.model_validate({"from": "coaster", "offset": [0, 0, 0.1]})
    assert np.allclose(resolver.resolve(above, np.eye(4))[:3, 3], [0.7, 0.2, -0.095])
    head = GoalSpec.model_validate({"from": "head"})
    expected = robot.frame_pose("head")
    assert np.allclose(resolver.resolve(head, np.eye(4))[:3, 3], expected[:3, 3])
    assert np.allclose(robot.frame_pose("left_gripper"), robot.arm("left").forward_kinematics())
