"""A goal with ``free_yaw_deg`` turns about the vertical only where the arm cannot reach it
as written, or only in collision (orchestrator/goal_yaw.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.robot import Robot
from orchestrator.exceptions import TaskFileError
from orchestrator.goal_yaw import REACH_LIMIT, YawChoice, choose_yaw, turned, yaw_candidates
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.validation import check_goals, planned_motions
from orchestrator.session import run_task
from orchestrator.world_setup import build_robot_in, draw_scene

from .conftest import REPO

WIDE = [
    "scene.objects.bottle.range.position=[0.3, 0.3]",
    "scene.objects.glass.range.position=[0.1, 0.1, 0.0]",
]
#: worlds of the wide-range pour sweep: the bottle just in front of the robot's middle
#: (the unturned grasp puts the forearm into the pedestal), in the far right corner
#: (unturned out of reach, turned outward reached), and farther still (out of reach)
NEAR_PEDESTAL, FAR_CORNER, OUT_OF_REACH = 34, 31, 106


def test_the_turns_tried_start_unturned_and_alternate_in_steps() -> None:
    assert yaw_candidates(0.0) == [0.0]
    assert yaw_candidates(10.0) == [0.0]
    assert yaw_candidates(45.0) == [0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0]


def test_a_turn_rotates_about_world_z_through_the_goal_position() -> None:
    goal = np.eye(4)
    goal[:3, 3] = [0.8, -0.4, 0.1]
    goal[:3, :3] = [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]  # approach along x
    out = turned(goal, 90.0)
    assert np.allclose(out[:3, 3], goal[:3, 3])
    assert np.allclose(out[:3, 2], [0.0, 1.0, 0.0])  # the approach now along y
    assert np.allclose(out[2, :3], goal[2, :3])  # what is vertical stays vertical
    assert not out.flags.writeable
    assert turned(goal, 0.0) is goal


def _grasp(seed: int | None) -> tuple[Robot, np.ndarray]:
    loaded = load_task_file(REPO / "tasks" / "pour.yaml", WIDE, check_world=False)
    robot = build_robot_in(loaded, draw_scene(loaded, seed))
    motion = next(p for p in planned_motions(loaded, robot) if p.state == "grasp_bottle")
    return robot, motion.goal


def _choose(robot: Robot, goal: np.ndarray, free_yaw: float = 45.0) -> YawChoice:
    distance = robot.collision_distance()
    assert distance is not None
    arm = robot.arm("right")
    return choose_yaw(
        arm, goal, arm.positions(), free_yaw, lambda q: distance.in_collision("right", q)
    )


def test_a_goal_the_arm_reaches_free_is_kept_as_written() -> None:
    robot, goal = _grasp(None)
    choice = _choose(robot, goal)
    assert choice.yaw_deg == 0.0 and choice.free and choice.residual < 1e-3
    assert choice.goal is goal


def test_a_grasp_that_puts_the_forearm_into_the_pedestal_turns_to_a_free_one() -> None:
    robot, goal = _grasp(NEAR_PEDESTAL)
    unturned = _choose(robot, goal, free_yaw=0.0)
    assert unturned.yaw_deg == 0.0 and not unturned.free  # reached, but only in collision
    choice = _choose(robot, goal)
    assert choice.yaw_deg != 0.0 and choice.free and choice.residual < 1e-3
    assert np.allclose(choice.goal[:3, 3], goal[:3, 3])


def test_a_grasp_out_of_reach_unturned_is_reached_turned_outward() -> None:
    robot, goal = _grasp(FAR_CORNER)
    assert _choose(robot, goal, free_yaw=0.0).residual > REACH_LIMIT
    choice = _choose(robot, goal)
    assert choice.yaw_deg < 0.0 and choice.free and choice.residual < REACH_LIMIT


def test_a_goal_no_turn_reaches_is_kept_as_written_with_the_nearest_miss() -> None:
    robot, goal = _grasp(OUT_OF_REACH)
    choice = _choose(robot, goal)
    assert choice.yaw_deg == 0.0 and choice.goal is goal
    assert REACH_LIMIT < choice.best_residual < choice.residual


def test_the_goal_check_refuses_a_goal_no_turn_reaches_and_names_the_turns() -> None:
    loaded = load_task_file(REPO / "tasks" / "pour.yaml", WIDE, check_world=False)
    with pytest.raises(
        TaskFileError,
        match=r"grasp_bottle\.goal: the right arm cannot reach "
        r"\[1\.039, -0\.676, -0\.06\] m at any turn within \+-45 deg about z",
    ):
        check_goals(loaded, build_robot_in(loaded, draw_scene(loaded, OUT_OF_REACH)))
    # the far corner passes: the check takes the turn the run will take
    check_goals(loaded, build_robot_in(loaded, draw_scene(loaded, FAR_CORNER)))


def test_the_turned_grasp_pours_where_the_unturned_one_timed_out(shipped: Path) -> None:
    fixed, _ = run_task(
        load_task_file(shipped, [*WIDE, "states.grasp_bottle.goal.free_yaw_deg=0"]),
        seed=NEAR_PEDESTAL,
        log_path="",
    )
    assert fixed.states == ["grasp_bottle"] and fixed.reason.startswith("not finished within")
    free, _ = run_task(load_task_file(shipped, WIDE), seed=NEAR_PEDESTAL, log_path="")
    assert free.success, free.reason
    assert free.figures["poured_ml"] == pytest.approx(200.0, abs=1.0)
    assert free.figures["spilled_ml"] == pytest.approx(0.0, abs=0.5)
