"""The simulated Franka Panda: its description as data, its hand, and its first task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hal.arm import ControlMode
from hal.diff_ik import solve_ik
from hal.exceptions import CommandError, HalError
from hal.robot import ROBOTS
from hal.scene import read_scene
from hal.sim import SimPanda, SimRobotConfig
from hal.sim.robot_description import (
    ROBOTS_DIR,
    RobotDescriptionError,
    SimRobotDescription,
    read_description,
)
from hal.sim.robot_model import load_model
from hal.sim.sim_panda import PANDA
from hal.sim.sim_robot import SimRobot
from hal.sim.sim_robot_config import params_model
from hal.testing.contract import run

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "tasks" / "scenes" / "panda_table.yaml"
TASK = REPO / "tasks" / "panda_reach.yaml"


def _robot_of(description: SimRobotDescription) -> type[SimRobot]:
    """A robot type made from ``description`` (not registered)."""
    return type(
        "PandaVariant",
        (SimRobot,),
        {
            "description": description,
            "Params": params_model(description, "PandaVariantParams", "a variant"),
        },
    )


def _panda_with(**changes: object) -> SimRobotDescription:
    data = PANDA.model_dump(mode="json")
    for path, value in changes.items():
        node = data
        *parents, last = path.split("__")
        for key in parents:
            node = node[key]
        node[last] = value
    return SimRobotDescription.model_validate(data)


def test_the_panda_is_a_robot_type_with_one_arm_and_its_hand() -> None:
    assert ROBOTS.get("sim_panda") is SimPanda
    robot = SimPanda()
    assert tuple(robot.arms) == ("arm",) and tuple(robot.grippers) == ("arm",)
    arm = robot.arm("arm")
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert np.array_equal(arm.velocity_limit, [2.175] * 4 + [2.61] * 3)  # the URDF's
    assert np.array_equal(arm.q, PANDA.arms["arm"].home)
    assert robot.gripper("arm").max_width == 0.08


def test_the_gripper_frame_is_at_the_fingertip_centre() -> None:
    robot = SimPanda()
    robot.gripper("arm").close()
    run(robot, 0.5)  # fingers closed: the pads meet at the fingertip centre
    tcp = robot.frame_pose("panda_hand_tcp")
    assert np.allclose(robot.gripper_pose("arm"), tcp)
    hand = robot.frame_pose("panda_hand")
    # 0.1034 m along the hand's z (its approach axis), pointing down at home
    assert np.allclose(np.linalg.inv(hand)[:3, :3] @ (tcp[:3, 3] - hand[:3, 3]), [0, 0, 0.1034])
    assert tcp[2, 2] == pytest.approx(-1.0, abs=1e-3)
    # the rubber pads' centres (the URDF's collision boxes) lie either side of it
    pads = [
        robot.frame_pose(finger) @ np.array([0.0, sign * 7.58e-3, 45.25e-3, 1.0])
        for finger, sign in (("panda_leftfinger", 1.0), ("panda_rightfinger", -1.0))
    ]
    assert np.allclose((pads[0][:3] + pads[1][:3]) / 2, tcp[:3, 3], atol=1e-3)


def test_each_finger_travels_half_the_gripper_width() -> None:
    robot = SimPanda()
    gripper = robot.gripper("arm")
    gripper.close()
    run(robot, 0.2)
    assert 0.0 < gripper.width < 0.08
    robot.teleport("arm", robot.arm("arm").q)  # the kinematics at the fingers' width now
    model = robot.model
    q = robot.snapshot().configuration
    for joint in ("panda_finger_joint1", "panda_finger_joint2"):
        assert q[model.joints[model.getJointId(joint)].idx_q] == pytest.approx(gripper.width / 2)


def test_the_panda_grasps_the_bottle_on_its_table() -> None:
    robot = SimPanda(SimRobotConfig(), read_scene(SCENE).draw(None))
    arm = robot.sim_arm("arm")
    bottle = robot.world.pose("bottle")
    target = np.array(robot.gripper_pose("arm"))
    target[:3, 3] = bottle[:3, 3] + [0.0, 0.0, 0.03]  # between the fingers, 3 cm above centre
    q, residual = solve_ik(arm, target)
    assert residual < 1e-3
    arm.set_joint_positions(q)
    run(robot, 4.0)
    assert np.allclose(robot.gripper_pose("arm")[:3, 3], target[:3, 3], atol=1e-3)
    robot.gripper("arm").close()
    run(robot, 1.0)
    assert robot.gripper("arm").holding == "bottle"
    assert robot.world.held_by("bottle") == ("arm",)


def test_start_positions_name_the_pandas_arm() -> None:
    from pydantic import ValidationError

    from hal.exceptions import UnknownNameError
    from hal.sim import SimPandaParams

    with pytest.raises(UnknownNameError, match=r"unknown arm 'left'; valid arms: arm"):
        SimPanda(SimRobotConfig(initial={"left": PANDA.arms["arm"].home}))
    with pytest.raises(ValidationError, match=r"initial.left"):
        SimPandaParams.model_validate({"initial": {"left": [0.0] * 7}})
    q = (0.1, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8)
    robot = SimPanda.from_scene(
        SimPandaParams.model_validate({"initial": {"arm": q}}), read_scene(SCENE).draw(None)
    )
    assert np.array_equal(robot.arm("arm").q, q)


def test_a_base_pose_moves_the_whole_robot() -> None:
    shifted = _robot_of(_panda_with(base__position=[0.2, -0.1, 0.5], base__rpy_deg=[0, 0, 90]))()
    home = SimPanda().gripper_pose("arm")
    base = np.eye(4)
    base[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    base[:3, 3] = [0.2, -0.1, 0.5]
    assert np.allclose(shifted.gripper_pose("arm"), base @ home)
    assert np.allclose(shifted.link_tree().fixed["panda_link0"], base)


def test_limits_from_the_description_narrow_the_urdfs() -> None:
    slow = _robot_of(_panda_with(arms__arm__limits__velocity=[1.0] * 7))()
    assert np.array_equal(slow.arm("arm").velocity_limit, [1.0] * 7)
    arm = slow.arm("arm")
    arm.set_joint_velocities(np.full(7, 2.0))
    slow.step()
    assert np.allclose(arm.state().dq, 1.0)
    with pytest.raises(HalError, match=r"limits.velocity .* widen the URDF's"):
        load_model(_panda_with(arms__arm__limits__velocity=[3.0] * 7))


def test_a_control_mode_the_robot_does_not_declare_is_refused() -> None:
    robot = _robot_of(_panda_with(control__modes=["position"]))()
    arm = robot.arm("arm")
    with pytest.raises(
        CommandError, match=r"arm arm: the velocity control mode is not available \(allowed: "
    ):
        arm.set_joint_velocities(np.zeros(7))
    with pytest.raises(CommandError, match="raw_position control mode is not available"):
        arm.set_joint_positions(arm.q, raw=True)
    arm.set_joint_positions(arm.q)
    assert arm.mode is ControlMode.POSITION
    with pytest.raises(ValueError, match="modes must include position"):
        _panda_with(control__modes=["velocity"])


def test_a_description_naming_an_unknown_joint_is_refused() -> None:
    joints = list(PANDA.arms["arm"].joints)
    joints[6] = "panda_joint9"
    with pytest.raises(HalError, match=r"robot 'panda': arm arm: no joint 'panda_joint9'"):
        load_model(_panda_with(arms__arm__joints=joints))


def test_a_bad_description_file_is_refused_naming_the_file_and_field(tmp_path: Path) -> None:
    data = yaml.safe_load((ROBOTS_DIR / "panda.yaml").read_text())
    data["arms"]["arm"]["gripper"]["fingers"] = 2
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(
        RobotDescriptionError,
        match=r"bad.yaml: field arms.arm.gripper.fingers: Extra inputs are not permitted",
    ):
        read_description(path)
    data["arms"]["arm"]["gripper"].pop("fingers")
    data["arms"]["arm"]["home"] = [0.0] * 6
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotDescriptionError, match=r"field arms.arm.home.6: Field required"):
        read_description(path)


def test_the_shipped_descriptions_are_valid() -> None:
    names = sorted(p.stem for p in ROBOTS_DIR.glob("*.yaml"))
    assert names == ["baxter", "panda"]
    for name in names:
        assert read_description(ROBOTS_DIR / f"{name}.yaml").name == name


def test_the_panda_task_loads_builds_its_world_and_moves_the_arm_to_the_goal() -> None:
    from orchestrator.control_loop import ControlLoop
    from orchestrator.schema.loader import load_task_file
    from orchestrator.session import run_task
    from orchestrator.world_setup import build_robot

    loaded = load_task_file(TASK)
    assert loaded.task.robot.type == "sim_panda"
    robot = build_robot(loaded)
    assert isinstance(robot, SimPanda) and set(robot.world.object_names) == {"table", "bottle"}
    last = []

    def watch(loop: ControlLoop) -> None:
        loop.subscribe_tick(lambda loop: last.append(loop.snapshot))

    result, log = run_task(loaded, log_path="", on_loop=watch)
    assert log is None
    assert result.success and result.outcome == "done", result.reason
    assert result.states == ["above_bottle"]
    snap = last[-1]
    goal = snap.objects["bottle"].pose[:3, 3] + [0.0, 0.0, 0.25]
    start = robot.gripper_pose("arm")
    assert np.linalg.norm(snap.gripper_pose("arm")[:3, 3] - goal) < 0.01
    assert np.linalg.norm(start[:3, 3] - goal) > 0.2  # it moved there
    assert np.allclose(snap.gripper_pose("arm")[:3, :3], start[:3, :3], atol=0.06)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_panda_reaches_a_drawn_bottle(seed: int) -> None:
    from orchestrator.schema.loader import load_task_file
    from orchestrator.session import run_task

    result, _ = run_task(load_task_file(TASK), seed=seed, log_path="")
    assert result.success, result.reason


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("states.above_bottle.arm=right", r"unknown arm 'right' \(allowed: arm\)"),
        ("robot.initial={left: [0, 0, 0, 0, 0, 0, 0]}", r"robot.initial.left: expected 'arm'"),
        (
            "states.above_bottle.goal.offset=[0.3, 0.0, 0.25]",
            r"the arm arm cannot reach \[0.8, 0.1, 0.35\] m",
        ),
    ],
)
def test_the_panda_task_refuses_what_the_panda_cannot_do(override: str, message: str) -> None:
    from orchestrator.exceptions import TaskFileError
    from orchestrator.schema.loader import load_task_file

    with pytest.raises(TaskFileError, match=message):
        load_task_file(TASK, [override])
