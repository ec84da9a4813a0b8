"""Control-loop behaviour: goals follow the glass, NaN skills stop safely, timeouts, retries."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hal.diff_ik import DifferentialIK
from orchestrator.control_loop import ControlLoop
from orchestrator.schema.loader import load_task_file
from orchestrator.skill_runner import Reference, SkillRunner, train_runners
from orchestrator.world_setup import build_robot


def _loop(task: Path, overrides: list[str] | None = None) -> ControlLoop:
    loaded = load_task_file(task, overrides)
    return ControlLoop(loaded, build_robot(loaded), train_runners(loaded))


def test_reach_goal_follows_the_glass_when_the_left_arm_moves(pour_task: Path) -> None:
    loop = _loop(pour_task)
    left = loop.robot.arm("left")
    ik = DifferentialIK(left)
    ends: dict[str, np.ndarray] = {}

    def move_glass(lp: ControlLoop) -> None:
        if lp.state == "reach_glass" and lp.active is not None and lp.active.phase == "move":
            if lp.robot.time - lp.active.started < 1.0:  # 4 cm toward +y in the first second
                left.set_joint_velocities(
                    ik.joint_velocities(np.array([0, 0.04, 0, 0, 0, 0]), 0.01)
                )

    def record(record: object) -> None:
        if loop.state == "pour":
            ends["right"] = loop.resolver.gripper_pose("right")
            ends["left"] = loop.resolver.gripper_pose("left")

    loop.subscribe_tick(move_glass)
    loop.machine.subscribe(record)
    start_left = loop.resolver.gripper_pose("left")[:3, 3].copy()
    result = loop.run()
    assert result.success, result
    moved = ends["left"][:3, 3] - start_left
    assert moved[1] > 0.03
    expected = ends["left"][:3, 3] + np.array([0.0, -0.10, 0.15])
    assert np.linalg.norm(ends["right"][:3, 3] - expected) < 0.015


class _NaNRunner(SkillRunner):
    def step(self, dt: float) -> Reference:
        ref = super().step(dt)
        return Reference(ref.pose * np.nan, ref.twist, ref.phase)


def test_a_skill_returning_nan_stops_the_arm_with_skill_error(pour_task: Path) -> None:
    loaded = load_task_file(pour_task)
    runners = train_runners(loaded)
    bad = runners["grasp_bottle"]
    runners["grasp_bottle"] = _NaNRunner(bad.name, bad.skill, bad.skill_type)
    loop = ControlLoop(loaded, build_robot(loaded), runners)
    q0 = loop.robot.arm("right").state().q.copy()
    result = loop.run()
    assert not result.success
    assert result.outcome == "failed"
    assert loop.last_ending is not None and loop.last_ending.outcome == "skill_error"
    assert "NaN" in result.reason
    for _ in range(30):
        loop.robot.step()
    assert np.allclose(loop.robot.arm("right").state().q, q0, atol=1e-6)


def test_a_timeout_goes_where_the_file_says(pour_task: Path) -> None:
    loop = _loop(pour_task, ["states.reach_glass.timeout=0.5"])
    result = loop.run()
    assert result.outcome == "failed"
    assert result.states == ["grasp_bottle", "reach_glass"]
    assert loop.last_ending is not None and loop.last_ending.outcome == "timeout"


def test_a_failed_grasp_is_retried_then_exhausted(pour_task: Path) -> None:
    # a bottle the gripper cannot reach in time: the holding check fails, retry, give up
    loop = _loop(pour_task, ["states.grasp_bottle.goal.offset=[0, 0.05, 0.03]"])
    transitions: list[str] = []
    loop.machine.subscribe(lambda r: transitions.append(f"{r.source}>{r.dest}:{r.trigger}"))
    result = loop.run()
    assert result.outcome == "failed"
    assert transitions == [
        "grasp_bottle>grasp_bottle:check_failed",
        "grasp_bottle>failed:retries_exhausted",
    ]
    assert result.states == ["grasp_bottle", "grasp_bottle"]
