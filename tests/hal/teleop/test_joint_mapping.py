"""Joint mapping recovers the operator's joint angles and maps them (METHOD §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.mocap_source import MocapFrame
from hal.sim import SimBaxter, SimBaxterConfig
from hal.sim.human_operator import HumanOperator, OperatorConfig, RobotReference
from hal.sim.operator.faults import TrackerFaults
from hal.teleop import JointMappingConfig, JointMappingTeleop
from hal.teleop.joint_mapping import remap, shoulder_angles, xzy_angles

BODY = np.array([1.0, 2.0, 1.3, *Rotation.from_euler("z", 0.7).as_quat()])


def frame_for(op: HumanOperator, q: dict[str, np.ndarray], index: int = 0) -> MocapFrame:
    return op.frame_for_angles(q, BODY, index)


def test_euler_extractions_match_scipy() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1.4, 1.4, 3)
        assert shoulder_angles(Rotation.from_euler("ZXY", a).as_matrix()) == pytest.approx(a)
        assert xzy_angles(Rotation.from_euler("XZY", a).as_matrix()) == pytest.approx(a)


def test_remap_is_linear_between_the_intervals() -> None:
    assert remap(0.5, (0.0, 1.0), (-2.0, 2.0)) == pytest.approx(0.0)
    assert remap(1.0, (0.0, 1.0), (2.0, -2.0)) == pytest.approx(-2.0)


def test_recovers_operator_joint_angles_to_1e_6(reference: RobotReference) -> None:
    op = HumanOperator(reference, 3, OperatorConfig(faults=TrackerFaults.none()))
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    teleop = JointMappingTeleop(robot, op.true_calibration())
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(25):
        q = {
            s: np.r_[
                rng.uniform(-1.2, 1.2, 3),
                rng.uniform(0.1, 2.0),
                rng.uniform(-1.2, 1.2),
                rng.uniform(-0.8, 0.8),
                0.0,
            ]
            for s in ("left", "right")
        }
        teleop.reset()
        teleop.feed(frame_for(op, q))
        for side in ("left", "right"):
            got = teleop.human_angles(side)
            assert got is not None
            worst = max(worst, float(np.max(np.abs(np.asarray(got) - q[side][:5]))))
    assert worst < 1e-6


def test_targets_are_remapped_and_saturated_to_the_joint_limits(reference: RobotReference) -> None:
    op = HumanOperator(reference, 3, OperatorConfig(faults=TrackerFaults.none()))
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    human = ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0), (-1.0, 1.0))
    robot_iv = ((-3.0, 3.0), (-0.5, 0.5), (0.0, 1.0), (0.0, 2.0), (1.0, -1.0))
    cfg = JointMappingConfig(
        human_intervals={"left": human, "right": human},
        robot_intervals={"left": robot_iv, "right": robot_iv},
    )
    teleop = JointMappingTeleop(robot, op.true_calibration(), cfg)
    q = {s: np.array([0.9, 0.2, -0.4, 0.5, 0.3, 0.0, 0.0]) for s in ("left", "right")}
    teleop.feed(frame_for(op, q))
    target = teleop.joint_targets("right")
    arm = robot.arm("right")
    assert target is not None
    expected = [min(2.7, arm.upper[0]), 0.1, 0.3, 1.0, -0.3]
    assert target[:5] == pytest.approx(expected, abs=1e-6)
    assert np.all(target >= arm.lower) and np.all(target <= arm.upper)


@pytest.mark.parametrize(("rule", "sign"), [("coherent", 1.0), ("opposed", -1.0)])
def test_w1_follows_or_opposes_the_wrist_motion(
    reference: RobotReference, rule: str, sign: float
) -> None:
    op = HumanOperator(reference, 3, OperatorConfig(faults=TrackerFaults.none()))
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    cfg = JointMappingConfig(w1_rule=rule, w1_gain=0.05)
    teleop = JointMappingTeleop(robot, op.true_calibration(), cfg, sides=("right",))
    w1 = []
    for k in range(10):  # shoulder flexion raises the wrist forward and up
        q = {s: np.array([0.0, 0.3 + 0.02 * k, 0.0, 1.0, 0.0, 0.0, 0.0]) for s in op.arms}
        teleop.feed(frame_for(op, q, k))
        target = teleop.joint_targets("right")
        assert target is not None
        w1.append(target[5])
    assert w1[0] == 0.0
    assert sign * w1[-1] > 0.05


def test_w1_guards_a_vertical_motion(reference: RobotReference) -> None:
    op = HumanOperator(reference, 3, OperatorConfig(faults=TrackerFaults.none()))
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    teleop = JointMappingTeleop(robot, op.true_calibration(), sides=("right",))
    teleop.feed(frame_for(op, {s: np.zeros(7) for s in op.arms}))
    teleop.joint_targets("right")
    teleop._prev_wrist["right"] = [*teleop._prev_wrist["right"][:2], -0.1]  # type: ignore[index]
    target = teleop.joint_targets("right")
    assert target is not None and math.isfinite(target[5])


def test_unknown_w1_rule_lists_the_allowed_ones(reference: RobotReference) -> None:
    op = HumanOperator(reference, 3)
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    with pytest.raises(ValueError, match="allowed: coherent, opposed"):
        JointMappingTeleop(robot, op.true_calibration(), JointMappingConfig(w1_rule="up"))
