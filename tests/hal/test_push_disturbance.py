"""The simulated arms can be pushed (a disturbance for tests and monitors), within the
same safety rules as any motion."""

from __future__ import annotations

import numpy as np
import pytest

from hal.events import EventKind
from hal.exceptions import CommandError
from hal.sim import SimBaxter
from hal.sim.operator.scene import pour_world
from hal.sim.sim_baxter import SimBaxterConfig
from hal.sim.sim_robot_config import Disturbance


def _hold_still(robot: SimBaxter, side: str, steps: int) -> None:
    arm = robot.arm(side)
    for _ in range(steps):
        arm.set_joint_velocities(np.zeros(7))
        robot.step()


def test_a_push_moves_the_gripper_by_about_its_displacement_and_is_logged() -> None:
    robot = SimBaxter(scene=pour_world().draw(None))
    events = []
    robot.events.subscribe(events.append)
    p0 = robot.gripper_pose("right")[:3, 3].copy()
    robot.push("right", [0.0, 0.08, 0.0], 0.4)
    _hold_still(robot, "right", 60)
    moved = robot.gripper_pose("right")[:3, 3] - p0
    assert moved[1] == pytest.approx(0.08, abs=0.01)
    assert abs(moved[0]) < 0.01 and abs(moved[2]) < 0.01
    pushes = [e for e in events if e.kind is EventKind.DISTURBANCE]
    assert len(pushes) == 1 and pushes[0].source == "right"
    assert pushes[0].data["displacement_m"] == [0.0, 0.08, 0.0]


def test_a_push_stops_at_its_duration() -> None:
    robot = SimBaxter(scene=pour_world().draw(None))
    robot.push("right", [0.0, 0.05, 0.0], 0.2)
    _hold_still(robot, "right", 25)
    after = robot.gripper_pose("right")[:3, 3].copy()
    _hold_still(robot, "right", 50)
    np.testing.assert_allclose(robot.gripper_pose("right")[:3, 3], after, atol=1e-9)


def test_a_push_never_takes_a_joint_past_its_limit() -> None:
    robot = SimBaxter(scene=pour_world().draw(None))
    arm = robot.arm("right")
    for _ in range(5):
        robot.push("right", [0.0, -3.0, 0.0], 0.5)  # far more than the arm can go
        _hold_still(robot, "right", 60)
        q = arm.positions()
        assert np.all(q >= arm.lower - 1e-12) and np.all(q <= arm.upper + 1e-12)


def test_scheduled_disturbances_push_at_their_time() -> None:
    push = Disturbance(arm="right", at_s=0.3, displacement_m=(0.0, 0.05, 0.0), duration_s=0.5)
    robot = SimBaxter(SimBaxterConfig(disturbances=(push,)), scene=pour_world().draw(None))
    p0 = robot.gripper_pose("right")[:3, 3].copy()
    _hold_still(robot, "right", 30)  # up to t = 0.3 s: not yet
    np.testing.assert_allclose(robot.gripper_pose("right")[:3, 3], p0, atol=1e-9)
    _hold_still(robot, "right", 80)
    assert robot.gripper_pose("right")[1, 3] - p0[1] == pytest.approx(0.05, abs=0.01)


@pytest.mark.parametrize(
    ("displacement", "duration"), [([0.0, 0.1], 0.5), ([0.0, np.nan, 0.0], 0.5), ([0, 0, 0], 0.0)]
)
def test_a_malformed_push_is_a_command_error(displacement: list, duration: float) -> None:
    robot = SimBaxter(scene=pour_world().draw(None))
    with pytest.raises(CommandError, match="push: expected a displacement of 3 finite numbers"):
        robot.push("right", displacement, duration)
