"""Cartesian teleoperation tracks the scaled wrist and never jumps (METHOD §3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hal.mocap import ReplaySource
from hal.sim.human_operator import HumanOperator, OperatorConfig, RobotReference
from hal.sim.operator.faults import TrackerFaults
from hal.sim.operator.scene import build_robot
from hal.teleop import CartesianConfig, CartesianTeleop
from hal.teleop.teach import align

CLEAN = OperatorConfig(faults=TrackerFaults.none())


def run(op: HumanOperator, task: str, config: CartesianConfig | None = None):  # type: ignore[no-untyped-def]
    session, scene, path = op.task_session(task)
    robot = build_robot(task, scene, path)
    teleop = CartesianTeleop(robot, op.true_calibration(), config)
    source = ReplaySource(session)
    align(robot, teleop, source)
    ee, targets, qs = [], [], []
    while True:
        frames = [source.next_frame(), source.next_frame()]
        if frames[-1] is None:
            break
        for f in frames:
            teleop.feed(f)  # type: ignore[arg-type]
        teleop.tick()
        robot.step()
        robot.step()
        ee.append(robot.arm("right").forward_kinematics())
        targets.append(teleop.last_targets["right"])
        qs.append(robot.arm("right").state().q)
    return robot, np.array(ee), np.array(targets), np.array(qs)


@pytest.mark.parametrize("task", ["grasp_bottle", "reach_glass", "pour"])
def test_tracks_the_scaled_wrist_within_5_mm_rms(reference: RobotReference, task: str) -> None:
    _, ee, targets, _ = run(HumanOperator(reference, 1, CLEAN), task)
    err = np.linalg.norm(ee[:, :3, 3] - targets[:, :3, 3], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.005
    assert err[-1] < 0.001


def test_scaling_maps_the_wrist_about_the_shoulders(reference: RobotReference) -> None:
    op = HumanOperator(reference, 0, CLEAN)
    robot = build_robot(*_grasp_scene(op))
    teleop = CartesianTeleop(robot, op.true_calibration())
    cal = op.true_calibration()["right"]
    T = teleop.map_to_robot("right", cal.shoulder + np.array([0.0, 0.2, -0.1]), [0, 0, 0, 1.0])
    sh = teleop.shoulders["right"]
    expected = sh.position + np.array([0.2, 0.0, -0.1]) * sh.arm_length / cal.arm_length
    assert T[:3, 3] == pytest.approx(expected)
    p, _ = teleop.wrist_for("right", T)
    assert p == pytest.approx(cal.shoulder + np.array([0.0, 0.2, -0.1]))


def test_target_is_saturated_to_the_workspace_box(reference: RobotReference) -> None:
    op = HumanOperator(reference, 0, CLEAN)
    robot = build_robot(*_grasp_scene(op))
    teleop = CartesianTeleop(robot, op.true_calibration())
    cal = op.true_calibration()["right"]
    T = teleop.map_to_robot("right", cal.shoulder + np.array([0.0, 0.0, -0.55]), [0, 0, 0, 1.0])
    assert T[2, 3] == pytest.approx(-0.15)


def _grasp_scene(op: HumanOperator):  # type: ignore[no-untyped-def]
    _, scene, path = op.task_session("grasp_bottle")
    return "grasp_bottle", scene, path


@settings(
    max_examples=6,
    deadline=None,
    derandomize=True,  # the same examples on every run
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    seed=st.integers(0, 10_000),
    dropout_rate=st.floats(0.0, 3.0),
    jump_rate=st.floats(0.0, 3.0),
    task=st.sampled_from(["grasp_bottle", "reach_glass"]),
)
# found by hypothesis: a catch-up after dropouts reached the arm at 0.9 m/s before the limit
@example(seed=355, dropout_rate=3.0, jump_rate=1.0, task="reach_glass")
def test_dropouts_and_jumps_never_make_the_robot_jump_or_leave_its_limits(
    reference: RobotReference, seed: int, dropout_rate: float, jump_rate: float, task: str
) -> None:
    faults = dataclasses.replace(TrackerFaults(), dropout_rate=dropout_rate, jump_rate=jump_rate)
    robot, ee, _, qs = run(HumanOperator(reference, seed, OperatorConfig(faults=faults)), task)
    _, ee_clean, _, _ = run(
        HumanOperator(
            reference, seed, OperatorConfig(faults=TrackerFaults(dropout_rate=0.0, jump_rate=0.0))
        ),
        task,
    )
    arm = robot.arm("right")
    assert np.all(qs >= arm.lower) and np.all(qs <= arm.upper)
    assert np.all(np.abs(np.diff(qs, axis=0)) <= arm.velocity_limit * 0.02 + 1e-9)
    speed = np.linalg.norm(np.diff(ee[:, :3, 3], axis=0), axis=1) / 0.02
    # the target is rate-limited (CartesianConfig.max_speed, 0.8 m/s); tracking adds a little
    assert speed.max() < 1.25 * CartesianConfig().max_speed  # type: ignore[operator]
    n = min(len(ee), len(ee_clean))
    deviation = np.linalg.norm(ee[:n, :3, 3] - ee_clean[:n, :3, 3], axis=1)
    # it follows the operator: lags only while the tracker is blind, and ends where the
    # clean run ends
    assert np.median(deviation) < 0.01
    assert deviation[-1] < 0.01
    assert deviation.max() < 0.15  # a misdetection that got through would be 0.25-0.5 m
