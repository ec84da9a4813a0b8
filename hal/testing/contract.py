"""The HAL contract: what every robot backend must do, as pytest tests.

A backend's test module subclasses :class:`RobotContract` and provides a ``robot``
fixture returning a fresh robot with both arms away from their joint limits::

    class TestMyBackend(RobotContract):
        @pytest.fixture
        def robot(self):
            return MyRobot()

The tests only use the interfaces in ``hal.robot``, ``hal.arm``, ``hal.gripper`` and
``hal.world``, plus ``robot.step()``.
"""

from __future__ import annotations

import numpy as np
import pytest

from hal.arm import BAXTER_JOINTS, ControlMode
from hal.events import Event, EventKind
from hal.exceptions import CommandError, UnknownNameError
from hal.robot import Robot


def run(robot: Robot, seconds: float) -> None:
    """Step ``robot`` for ``seconds`` of robot time."""
    for _ in range(round(seconds * robot.rate_hz)):
        robot.step()


def collect(robot: Robot) -> list[Event]:
    """A list that fills with every event the robot emits from now on."""
    events: list[Event] = []
    robot.events.subscribe(events.append)
    return events


class RobotContract:
    """Behaviour every backend must show. Subclass and provide a ``robot`` fixture."""

    # -- names -----------------------------------------------------------------------
    def test_has_left_and_right_arms_with_baxter_joint_names(self, robot: Robot) -> None:
        assert set(robot.arms) == {"left", "right"}
        for side, arm in robot.arms.items():
            assert arm.joint_names == tuple(f"{side}_{j}" for j in BAXTER_JOINTS)

    def test_limits_are_consistent(self, robot: Robot) -> None:
        for arm in robot.arms.values():
            assert arm.lower.shape == arm.upper.shape == arm.velocity_limit.shape == (7,)
            assert np.all(arm.lower < arm.upper)
            assert np.all(arm.velocity_limit > 0)

    def test_unknown_arm_lists_valid_arms(self, robot: Robot) -> None:
        with pytest.raises(
            UnknownNameError, match=r"unknown arm 'middle'; valid arms: left, right"
        ):
            robot.arm("middle")

    def test_unknown_joint_lists_valid_joints(self, robot: Robot) -> None:
        arm = robot.arm("right")
        with pytest.raises(UnknownNameError, match=r"unknown joint 'right_e7'.*right_e1"):
            arm.set_joint_positions({"right_e7": 0.0})

    def test_unknown_frame_lists_valid_frames(self, robot: Robot) -> None:
        arm = robot.arm("left")
        with pytest.raises(UnknownNameError, match=r"unknown frame 'nose'.*left_gripper"):
            arm.forward_kinematics("nose")

    # -- state and time --------------------------------------------------------------
    def test_step_advances_time_by_one_period(self, robot: Robot) -> None:
        t0 = robot.time
        robot.step()
        assert robot.time == pytest.approx(t0 + 1.0 / robot.rate_hz)
        state = robot.arm("left").state()
        assert state.q.shape == state.dq.shape == (7,)
        assert state.time == pytest.approx(robot.time)

    # -- control modes ---------------------------------------------------------------
    def test_velocity_command_moves_at_commanded_speed(self, robot: Robot) -> None:
        arm = robot.arm("right")
        q0 = arm.state().q
        cmd = np.zeros(7)
        cmd[3] = 0.1
        for _ in range(10):
            arm.set_joint_velocities(cmd)
            robot.step()
        assert arm.mode is ControlMode.VELOCITY
        moved = arm.state().q - q0
        assert moved[3] == pytest.approx(0.1 * 10 / robot.rate_hz, rel=1e-6)
        assert np.allclose(np.delete(moved, 3), 0.0)

    def test_velocity_command_times_out_to_zero(self, robot: Robot) -> None:
        arm = robot.arm("right")
        events = collect(robot)
        cmd = np.zeros(7)
        cmd[1] = -0.2
        arm.set_joint_velocities(cmd)
        run(robot, 0.5)
        q_after = arm.state().q
        run(robot, 0.2)
        assert np.allclose(arm.state().q, q_after)
        assert np.allclose(arm.state().dq, 0.0)
        timeouts = [e for e in events if e.kind is EventKind.VELOCITY_TIMEOUT]
        assert len(timeouts) == 1 and timeouts[0].source == "right"
        assert 0.2 <= timeouts[0].time <= 0.2 + 2.0 / robot.rate_hz

    def test_velocity_above_limit_is_clipped_and_reported(self, robot: Robot) -> None:
        arm = robot.arm("left")
        events = collect(robot)
        cmd = np.zeros(7)
        cmd[0] = 100.0
        arm.set_joint_velocities(cmd)
        robot.step()
        assert arm.state().dq[0] == pytest.approx(arm.velocity_limit[0])
        clipped = [e for e in events if e.kind is EventKind.VELOCITY_CLIPPED]
        assert clipped and "left_s0" in clipped[0].message

    def test_position_target_outside_limits_is_clipped_and_reported(self, robot: Robot) -> None:
        arm = robot.arm("right")
        events = collect(robot)
        target = arm.state().q
        target[3] = arm.upper[3] + 1.0
        arm.set_joint_positions(target, raw=True)
        run(robot, 3.0)
        assert arm.state().q[3] == pytest.approx(arm.upper[3])
        assert any(e.kind is EventKind.POSITION_CLIPPED for e in events)

    def test_position_mode_reaches_target_within_speed_limit(self, robot: Robot) -> None:
        arm = robot.arm("left")
        target = arm.state().q
        middle = (arm.lower + arm.upper) / 2.0
        target += 0.3 * np.sign(middle - target)  # every joint, toward the middle of its range
        arm.set_joint_positions(target)
        peak = 0.0
        for _ in range(round(5 * robot.rate_hz)):
            robot.step()
            peak = max(peak, float(np.max(np.abs(arm.state().dq))))
        assert np.allclose(arm.state().q, target, atol=1e-6)
        assert peak <= float(np.max(arm.velocity_limit)) + 1e-9

    @pytest.mark.parametrize(
        "command",
        [np.zeros(6), np.zeros(8), np.full(7, np.nan), np.array([0, 0, 0, np.inf, 0, 0, 0.0])],
        ids=["short", "long", "nan", "inf"],
    )
    def test_bad_command_is_rejected_and_arm_holds(self, robot: Robot, command) -> None:
        arm = robot.arm("right")
        moving = np.zeros(7)
        moving[0] = 0.2
        arm.set_joint_velocities(moving)
        robot.step()
        q0 = arm.state().q
        with pytest.raises(CommandError, match=r"right arm: .*(7 elements|finite)"):
            arm.set_joint_velocities(command)
        with pytest.raises(CommandError):
            arm.set_joint_positions(command)
        run(robot, 0.1)
        assert np.allclose(arm.state().q, q0)

    # -- kinematics ------------------------------------------------------------------
    def test_jacobian_matches_finite_differences_of_forward_kinematics(self, robot: Robot) -> None:
        from scipy.spatial.transform import Rotation

        arm = robot.arm("right")
        q = arm.state().q
        J = arm.jacobian()
        eps = 1e-6
        T0 = arm.forward_kinematics(q=q)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = eps
            T1 = arm.forward_kinematics(q=q + dq)
            lin = (T1[:3, 3] - T0[:3, 3]) / eps
            ang = Rotation.from_matrix(T1[:3, :3] @ T0[:3, :3].T).as_rotvec() / eps
            assert np.allclose(J[:3, i], lin, atol=1e-4)
            assert np.allclose(J[3:, i], ang, atol=1e-4)

    # -- grippers and world ----------------------------------------------------------
    def test_gripper_closing_takes_time(self, robot: Robot) -> None:
        gripper = robot.gripper("right")
        gripper.open()
        run(robot, 2.0)
        width = gripper.width
        gripper.close()
        robot.step()
        assert gripper.is_moving and 0 < gripper.width < width
        run(robot, 3.0)
        assert not gripper.is_moving

    def test_world_names_its_objects_and_refuses_unknown_ones(self, robot: Robot) -> None:
        world = robot.world
        names = world.object_names
        with pytest.raises(UnknownNameError, match="valid objects: "):
            world.pose("no such object")
        for name in names:
            pose = world.pose(name)
            assert pose.shape == (4, 4)
            assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3))
            assert world.spec(name).shape in ("box", "cylinder", "sphere", "mesh")

    # -- snapshots -------------------------------------------------------------------
    def test_step_returns_an_immutable_snapshot_of_the_robot_and_world(self, robot: Robot) -> None:
        arm = robot.arm("right")
        arm.set_joint_velocities(np.full(7, 0.05))
        snap = robot.step()
        assert snap is robot.snapshot()
        assert snap.time == pytest.approx(robot.time)
        assert set(snap.arms) == set(robot.arms)
        assert set(snap.grippers) == set(robot.grippers)
        assert set(snap.objects) == set(robot.world.object_names)
        state = arm.state()
        assert np.array_equal(snap.arms["right"].q, state.q)
        assert np.allclose(snap.arms["right"].dq, state.dq)
        assert np.allclose(snap.gripper_pose("right"), arm.forward_kinematics())
        for name, obj in snap.objects.items():
            assert np.array_equal(obj.pose, robot.world.pose(name))
            assert obj.held_by == robot.world.held_by(name)
        for array in (snap.arms["right"].q, snap.arms["right"].dq, snap.gripper_pose("right")):
            with pytest.raises(ValueError):
                array[0] = 1.0
        q_before = snap.arms["right"].q.copy()
        run(robot, 0.2)
        assert np.array_equal(snap.arms["right"].q, q_before)  # an old snapshot stays

    def test_a_snapshot_carries_the_events_of_its_step(self, robot: Robot) -> None:
        arm = robot.arm("right")
        too_fast = arm.velocity_limit * 3.0
        arm.set_joint_velocities(too_fast)
        snap = robot.step()
        assert any(e.kind is EventKind.VELOCITY_CLIPPED for e in snap.events)
        arm.stop()
        assert not any(e.kind is EventKind.VELOCITY_CLIPPED for e in robot.step().events)

    def test_frames_include_every_gripper_and_resolve_to_poses(self, robot: Robot) -> None:
        for side in robot.grippers:
            assert f"{side}_gripper" in robot.frames
            assert np.allclose(
                robot.frame_pose(f"{side}_gripper"), robot.arm(side).forward_kinematics()
            )
        with pytest.raises(UnknownNameError, match="valid frames"):
            robot.frame_pose("no_such_frame")

    def test_link_tree_and_moving_links_give_the_link_poses(self, robot: Robot) -> None:
        tree = robot.link_tree()
        assert len(tree.names) == len(tree.parents)
        assert set(tree.moving) <= set(tree.names)
        assert set(tree.fixed) | set(tree.moving) == set(tree.names)
        T = robot.moving_link_transforms(robot.snapshot().configuration)
        assert T.shape == (len(tree.moving), 4, 4)
        assert np.allclose(T[:, 3, :], [0.0, 0.0, 0.0, 1.0])
