"""The HAL contract: what every robot backend must do, as pytest tests.

A backend's test module subclasses :class:`RobotContract` and provides two fixtures: a
``robot`` returning a fresh robot with every arm away from its joint limits, and
``declared``, what the backend declares of itself (:class:`Declared`: arms, their joints
and limits, the arms with a gripper). The single-arm tests command the arm of the
``arm_name`` fixture (default: the first arm with a gripper); parametrise it to run them
on every arm::

    class TestMyBackend(RobotContract):
        @pytest.fixture
        def robot(self):
            return MyRobot()

        @pytest.fixture
        def declared(self):
            return Declared({"arm": DeclaredArm(("j1", ...), lower, upper, velocity)})

Nothing here names a particular robot: arms, joints and limits come from ``declared``.
The tests only use the interfaces in ``hal.robot``, ``hal.arm``, ``hal.gripper`` and
``hal.world``, plus ``robot.step()``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pytest

from hal.arm import ControlMode
from hal.events import Event, EventKind
from hal.exceptions import CommandError, UnknownNameError
from hal.robot import Robot


@dataclass(frozen=True)
class DeclaredArm:
    """One arm as its backend declares it.

    Attributes:
        joints: joint names, base to tip;
        lower, upper: joint limits in rad; velocity: speed limits in rad/s (each as many
            as joints);
        gripper: whether it has a gripper.
    """

    joints: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    gripper: bool = True


@dataclass(frozen=True)
class Declared:
    """What a backend declares: its arms by name, in order."""

    arms: Mapping[str, DeclaredArm]

    @property
    def grippers(self) -> tuple[str, ...]:
        return tuple(name for name, arm in self.arms.items() if arm.gripper)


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
    """Behaviour every backend must show. Subclass and provide the ``robot`` and
    ``declared`` fixtures (and, to test every arm, parametrise ``arm_name``)."""

    @pytest.fixture
    def arm_name(self, declared: Declared) -> str:
        """The arm the single-arm tests command."""
        return (declared.grippers or tuple(declared.arms))[0]

    # -- names and limits ------------------------------------------------------------
    def test_arms_joints_and_limits_are_the_declared_ones(
        self, robot: Robot, declared: Declared
    ) -> None:
        assert tuple(robot.arms) == tuple(declared.arms)
        assert set(robot.grippers) == set(declared.grippers)
        for name, arm in robot.arms.items():
            spec = declared.arms[name]
            assert arm.name == name
            assert arm.joint_names == spec.joints
            assert np.array_equal(arm.lower, spec.lower)
            assert np.array_equal(arm.upper, spec.upper)
            assert np.array_equal(arm.velocity_limit, spec.velocity)

    def test_describe_says_what_the_built_robot_has(self, robot: Robot) -> None:
        description = type(robot).describe(type(robot).Params())
        assert description.arms == tuple(robot.arms)
        assert set(description.grippers) == set(robot.grippers)
        assert set(description.frames) == set(robot.frames)

    def test_limits_are_consistent(self, robot: Robot) -> None:
        for arm in robot.arms.values():
            n = len(arm.joint_names)
            assert arm.lower.shape == arm.upper.shape == arm.velocity_limit.shape == (n,)
            assert np.all(arm.lower < arm.upper)
            assert np.all(arm.velocity_limit > 0)

    def test_unknown_arm_lists_valid_arms(self, robot: Robot, declared: Declared) -> None:
        valid = re.escape(", ".join(sorted(declared.arms)))
        with pytest.raises(UnknownNameError, match=rf"unknown arm 'middle'; valid arms: {valid}"):
            robot.arm("middle")

    def test_unknown_joint_lists_valid_joints(self, robot: Robot, arm_name: str) -> None:
        arm = robot.arm(arm_name)
        bogus = f"{arm.joint_names[0]}_nosuch"
        with pytest.raises(
            UnknownNameError,
            match=rf"unknown joint '{re.escape(bogus)}'.*{re.escape(arm.joint_names[-1])}",
        ):
            arm.set_joint_positions({bogus: 0.0})

    def test_unknown_frame_lists_valid_frames(self, robot: Robot, arm_name: str) -> None:
        arm = robot.arm(arm_name)
        with pytest.raises(
            UnknownNameError, match=rf"unknown frame 'nose'.*{re.escape(arm.default_frame)}"
        ):
            arm.forward_kinematics("nose")

    # -- state and time --------------------------------------------------------------
    def test_step_advances_time_by_one_period(self, robot: Robot, arm_name: str) -> None:
        t0 = robot.time
        robot.step()
        assert robot.time == pytest.approx(t0 + 1.0 / robot.rate_hz)
        state = robot.arm(arm_name).state()
        assert state.q.shape == state.dq.shape == (7,)
        assert state.time == pytest.approx(robot.time)

    # -- control modes ---------------------------------------------------------------
    def test_velocity_command_moves_at_commanded_speed(self, robot: Robot, arm_name: str) -> None:
        arm = robot.arm(arm_name)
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

    def test_velocity_command_times_out_to_zero(self, robot: Robot, arm_name: str) -> None:
        arm = robot.arm(arm_name)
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
        assert len(timeouts) == 1 and timeouts[0].source == arm_name
        assert 0.2 <= timeouts[0].time <= 0.2 + 2.0 / robot.rate_hz

    def test_velocity_above_limit_is_clipped_and_reported(
        self, robot: Robot, arm_name: str
    ) -> None:
        arm = robot.arm(arm_name)
        events = collect(robot)
        cmd = np.zeros(7)
        cmd[0] = 100.0
        arm.set_joint_velocities(cmd)
        robot.step()
        assert arm.state().dq[0] == pytest.approx(arm.velocity_limit[0])
        clipped = [e for e in events if e.kind is EventKind.VELOCITY_CLIPPED]
        assert clipped and arm.joint_names[0] in clipped[0].message

    def test_position_target_outside_limits_is_clipped_and_reported(
        self, robot: Robot, arm_name: str
    ) -> None:
        # the first joint limit the arm can reach without colliding (joint 3's upper
        # first): a target beyond it is clipped to it, reported, and reached exactly
        arm = robot.arm(arm_name)
        events = collect(robot)
        start = arm.state().q
        n = len(arm.joint_names)
        candidates = [(j, side) for j in (3, *range(n)) for side in ("upper", "lower")]
        reached = None
        for j, side in candidates:
            limit = float(getattr(arm, side)[j])
            target = start.copy()
            target[j] = limit + (1.0 if side == "upper" else -1.0)
            del events[:]
            arm.set_joint_positions(target, raw=True)
            run(robot, 3.0)
            assert arm.lower[j] <= arm.state().q[j] <= arm.upper[j]
            if arm.state().q[j] == pytest.approx(limit):
                reached = (j, side, events[:])
                break
            assert any(e.kind is EventKind.COLLISION_REFUSED for e in events), (
                f"{arm.joint_names[j]} stopped short of its {side} limit without a collision"
            )
            arm.set_joint_positions(start, raw=True)  # back along the free path
            run(robot, 3.0)
        assert reached is not None, "no joint limit reachable without a collision"
        assert any(e.kind is EventKind.POSITION_CLIPPED for e in reached[2])

    def test_position_mode_reaches_target_within_speed_limit(
        self, robot: Robot, arm_name: str
    ) -> None:
        arm = robot.arm(arm_name)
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
    def test_bad_command_is_rejected_and_arm_holds(
        self, robot: Robot, arm_name: str, command
    ) -> None:
        arm = robot.arm(arm_name)
        moving = np.zeros(7)
        moving[0] = 0.2
        arm.set_joint_velocities(moving)
        robot.step()
        q0 = arm.state().q
        with pytest.raises(CommandError, match=rf"{arm_name} arm: .*(7 elements|finite)"):
            arm.set_joint_velocities(command)
        with pytest.raises(CommandError):
            arm.set_joint_positions(command)
        run(robot, 0.1)
        assert np.allclose(arm.state().q, q0)

    # -- kinematics ------------------------------------------------------------------
    def test_jacobian_matches_finite_differences_of_forward_kinematics(
        self, robot: Robot, arm_name: str
    ) -> None:
        from scipy.spatial.transform import Rotation

        arm = robot.arm(arm_name)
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
    def test_gripper_closing_takes_time(self, robot: Robot, arm_name: str) -> None:
        if arm_name not in robot.grippers:
            pytest.skip(f"arm {arm_name} has no gripper")
        gripper = robot.gripper(arm_name)
        if gripper.holding is not None:
            pytest.skip(f"the {arm_name} gripper starts holding {gripper.holding}")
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
    def test_step_returns_an_immutable_snapshot_of_the_robot_and_world(
        self, robot: Robot, arm_name: str
    ) -> None:
        arm = robot.arm(arm_name)
        arm.set_joint_velocities(np.full(7, 0.05))
        snap = robot.step()
        assert snap is robot.snapshot()
        assert snap.time == pytest.approx(robot.time)
        assert set(snap.arms) == set(robot.arms)
        assert set(snap.grippers) == set(robot.grippers)
        assert set(snap.objects) == set(robot.world.object_names)
        state = arm.state()
        assert np.array_equal(snap.arms[arm_name].q, state.q)
        assert np.allclose(snap.arms[arm_name].dq, state.dq)
        assert np.allclose(snap.gripper_pose(arm_name), arm.forward_kinematics())
        for name, obj in snap.objects.items():
            assert np.array_equal(obj.pose, robot.world.pose(name))
            assert obj.held_by == robot.world.held_by(name)
        mine = snap.arms[arm_name]
        for array in (mine.q, mine.dq, snap.gripper_pose(arm_name)):
            with pytest.raises(ValueError):
                array[0] = 1.0
        q_before = snap.arms[arm_name].q.copy()
        run(robot, 0.2)
        assert np.array_equal(snap.arms[arm_name].q, q_before)  # an old snapshot stays

    def test_a_snapshot_carries_the_events_of_its_step(self, robot: Robot, arm_name: str) -> None:
        arm = robot.arm(arm_name)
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
