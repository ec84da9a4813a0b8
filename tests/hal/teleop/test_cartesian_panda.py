"""Cartesian teleoperation of the Panda: the robot's teleoperation as data (which hand
steers which arm, the shoulder the wrist is scaled about, the workspace box), the
simulated operator performing on it, joint mapping refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hal.exceptions import HalError, UnknownNameError
from hal.mocap import ReplaySource
from hal.pose import relative_pose_s
from hal.sim import SimBaxter, SimPanda
from hal.sim.human_operator import HumanOperator, OperatorConfig
from hal.sim.operator.faults import TrackerFaults
from hal.sim.operator.scene import build_robot
from hal.sim.robot_description import ROBOTS_DIR, RobotDescriptionError, read_description
from hal.teleop import CartesianTeleop
from hal.teleop.body_frame import elbow_object, wrist_object
from hal.teleop.cartesian import teleop_arms
from hal.teleop.simulated import robot_reference
from hal.teleop.teach import align, hands, make_teleop

CLEAN = OperatorConfig(faults=TrackerFaults.none())
GRASP = "panda_grasp_bottle"


@pytest.fixture(scope="module")
def operator() -> HumanOperator:
    return HumanOperator(robot_reference(GRASP), 1, CLEAN)


def test_the_right_hand_steers_the_pandas_arm_and_baxters_arms_their_sides() -> None:
    panda, baxter = teleop_arms(SimPanda()), teleop_arms(SimBaxter())
    assert {a: s.hand for a, s in panda.items()} == {"arm": "right"}
    assert {a: s.hand for a, s in baxter.items()} == {"left": "left", "right": "right"}
    assert hands(SimPanda()) == ("right",) and hands(SimBaxter()) == ("left", "right")
    assert panda["arm"].shoulder == "panda_joint2" and not panda["arm"].joint_mapping
    assert baxter["right"].shoulder == "right_s1" and baxter["right"].joint_mapping


def test_the_wrist_is_scaled_about_the_pandas_shoulder_joint(operator: HumanOperator) -> None:
    robot = SimPanda()
    cal = operator.true_calibration()
    teleop = CartesianTeleop(robot, cal)
    assert teleop.sides == ("arm",) and teleop.hands == {"arm": "right"}
    sh = teleop.shoulders["arm"]
    assert sh.position == pytest.approx([0.0, 0.0, 0.333]) and sh.arm_length == 0.933
    right = cal["right"]
    T = teleop.map_to_robot("arm", right.shoulder + np.array([0.0, 0.2, -0.1]), [0, 0, 0, 1.0])
    expected = sh.position + np.array([0.2, 0.0, -0.1]) * sh.arm_length / right.arm_length
    assert T[:3, 3] == pytest.approx(expected)
    p, _ = teleop.wrist_for("arm", T)
    assert p == pytest.approx(right.shoulder + np.array([0.0, 0.2, -0.1]))
    # only the steering hand's objects are tracked: the left hand is no input
    assert set(teleop.filters.filters) == {"body", elbow_object("right"), wrist_object("right")}


def test_the_target_is_saturated_to_the_pandas_workspace_box(operator: HumanOperator) -> None:
    teleop = CartesianTeleop(SimPanda(), operator.true_calibration())
    right = operator.true_calibration()["right"]
    low = teleop.map_to_robot("arm", right.shoulder + np.array([0.0, 0.3, -0.6]), [0, 0, 0, 1.0])
    assert low[2, 3] == pytest.approx(0.02)  # the box's floor, above the table top
    far = teleop.map_to_robot("arm", right.shoulder + np.array([0.0, 0.9, 0.0]), [0, 0, 0, 1.0])
    assert far[0, 3] == pytest.approx(0.80)


def test_an_arm_that_is_not_teleoperated_is_refused_by_name(operator: HumanOperator) -> None:
    with pytest.raises(UnknownNameError, match=r"unknown teleoperated arm 'right'.*arm"):
        CartesianTeleop(SimPanda(), operator.true_calibration(), sides=("right",))


def test_joint_mapping_is_refused_on_the_panda(operator: HumanOperator) -> None:
    with pytest.raises(
        HalError, match=r"joint_mapping .* onto Baxter's S/E/W joints; the SimPanda arm 'arm'"
    ):
        make_teleop(SimPanda(), operator.true_calibration(), "joint_mapping")


def test_the_operator_steers_the_panda_within_5_mm_rms_the_left_hand_at_rest(
    operator: HumanOperator,
) -> None:
    session, scene, path = operator.task_session(GRASP)
    left = session.poses[wrist_object("left")]
    body = session.poses["body"]
    # the left hand steers no arm: it hangs at rest, still relative to the body
    rel = np.array([relative_pose_s(list(b), list(w))[:3] for b, w in zip(body, left, strict=True)])
    assert np.ptp(rel, axis=0).max() < 1e-9
    robot = build_robot(GRASP, scene, path)
    teleop = CartesianTeleop(robot, operator.true_calibration())
    source = ReplaySource(session)
    align(robot, teleop, source)
    errors = []
    while True:
        frames = [source.next_frame(), source.next_frame()]
        if frames[-1] is None:
            break
        for f in frames:
            teleop.feed(f)  # type: ignore[arg-type]
        teleop.tick()
        robot.step()
        robot.step()
        ee = robot.arm("arm").forward_kinematics()[:3, 3]
        errors.append(np.linalg.norm(ee - teleop.last_targets["arm"][:3, 3]))
    err = np.array(errors)
    assert np.sqrt(np.mean(err**2)) < 0.005 and err[-1] < 0.001
    final = robot.arm("arm").forward_kinematics()[:3, 3]
    assert np.linalg.norm(final - path.goal) < 0.01


def test_two_arms_steered_by_one_hand_are_refused(tmp_path: Path) -> None:
    data = yaml.safe_load((ROBOTS_DIR / "baxter.yaml").read_text())
    data["arms"]["left"]["teleop"]["hand"] = "right"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotDescriptionError, match="arms left and right are both steered by"):
        read_description(path)


def test_an_empty_workspace_box_is_refused_naming_the_axis(tmp_path: Path) -> None:
    data = yaml.safe_load((ROBOTS_DIR / "panda.yaml").read_text())
    data["arms"]["arm"]["teleop"]["workspace"][2] = [0.5, 0.2]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(
        RobotDescriptionError, match=r"field arms.arm.teleop: .*workspace z: expected \[min, max\]"
    ):
        read_description(path)


def test_recording_every_task_by_joint_mapping_is_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hal.teleop.cli import main

    out = tmp_path / "demos"
    assert main(["record", "--task", "all", "--mode", "joint_mapping", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the SimPanda arm 'arm' does not take it" in err and len(err.splitlines()) == 1
    assert not out.exists()  # not even Baxter's tasks, recorded before the Panda's
