"""Safety of the simulated Baxter's motor controller: limits, clipping, collisions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.diff_ik import DifferentialIK
from hal.events import EventKind
from hal.exceptions import CommandError, HalError
from hal.sim import SimBaxter, SimBaxterConfig, SimBaxterParams
from hal.sim.collision_checker import CollisionChecker
from hal.sim.operator.scene import pour_world
from hal.testing.contract import collect, run

wild = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
command = st.tuples(
    st.sampled_from(["velocity", "position", "raw", "stop", "bad"]),
    st.sampled_from(["left", "right"]),
    st.lists(wild, min_size=7, max_size=7),
    st.integers(min_value=1, max_value=40),
)


@settings(max_examples=60, deadline=None)
@given(commands=st.lists(command, min_size=1, max_size=12))
def test_no_command_sequence_drives_a_joint_past_its_limits(commands) -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    for mode, side, values, steps in commands:
        arm = robot.arm(side)
        try:
            if mode == "velocity":
                arm.set_joint_velocities(values)
            elif mode in ("position", "raw"):
                arm.set_joint_positions(values, raw=mode == "raw")
            elif mode == "stop":
                arm.stop()
            else:
                arm.set_joint_velocities([*values[:3], float("nan"), *values[4:]])
        except HalError:
            pass
        for _ in range(steps):
            robot.step()
            for a in robot.arms.values():
                state = a.state()
                assert np.all(state.q >= a.lower - 1e-12)
                assert np.all(state.q <= a.upper + 1e-12)
                assert np.all(np.abs(state.dq) <= a.velocity_limit * (1 + 1e-9))


@pytest.mark.parametrize("how", ["stop", "timeout"])
def test_an_arm_that_stops_holds_still_while_the_other_keeps_moving(how: str) -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    left, right = robot.arm("left"), robot.arm("right")
    for _ in range(5):  # both move
        left.set_joint_velocities(np.full(7, 0.1))
        right.set_joint_velocities(np.full(7, -0.1))
        robot.step()
    if how == "stop":
        left.stop()
    held = left.positions()
    for _ in range(40):  # the left arm's command stops (or times out): it holds
        right.set_joint_velocities(np.full(7, -0.1))
        robot.step()
    after = left.positions()
    if how == "timeout":  # moving until its command was older than the timeout
        assert not np.array_equal(after, held)
        held = after
        for _ in range(5):
            right.set_joint_velocities(np.full(7, -0.1))
            robot.step()
        after = left.positions()
    assert np.array_equal(after, held)
    assert np.array_equal(robot.snapshot().arms["left"].dq, np.zeros(7))
    left.set_joint_velocities(np.full(7, 0.1))  # and moves again when told
    robot.step()
    assert np.allclose(left.positions() - held, 0.1 / robot.rate_hz)


def test_joint_limit_reached_under_velocity_is_reported_once_per_second() -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    events = collect(robot)
    arm = robot.arm("right")
    cmd = np.zeros(7)
    cmd[3] = 1.5
    for _ in range(300):  # 3 s: the elbow hits its limit after about 1 s
        arm.set_joint_velocities(cmd)
        robot.step()
    hits = [e for e in events if e.kind is EventKind.POSITION_CLIPPED]
    assert arm.state().q[3] == pytest.approx(arm.upper[3])
    assert 2 <= len(hits) <= 3
    assert "right_e1" in hits[0].message


CROSSED = {"left": [-1.2, 0, 0, 0.5, 0, 0, 0], "right": [1.2, 0, 0, 0.5, 0, 0, 0]}


def test_arms_crossing_are_detected_as_a_collision() -> None:
    robot = SimBaxter(SimBaxterConfig())  # no objects
    assert robot.collisions is not None
    q = robot.q.copy()
    q[robot.sim_arm("left").sl] = CROSSED["left"]
    q[robot.sim_arm("right").sl] = CROSSED["right"]
    pairs = robot.collisions.colliding_pairs(q)
    assert any(a.startswith("left_") and b.startswith("right_") for a, b in pairs)


def test_a_command_that_would_collide_is_refused_and_the_arm_holds() -> None:
    robot = SimBaxter(SimBaxterConfig())  # no objects
    robot.teleport("left", CROSSED["left"])
    robot.teleport("right", [0.6, 0, 0, 0.5, 0, 0, 0])
    events = collect(robot)
    right = robot.arm("right")
    right.set_joint_positions(CROSSED["right"], raw=True)
    run(robot, 2.0)
    refused = [e for e in events if e.kind is EventKind.COLLISION_REFUSED]
    assert refused and refused[0].source == "right"
    assert "would collide" in refused[0].message
    assert robot.collisions is not None
    assert not robot.collisions.in_collision(robot.q)
    held = right.state().q
    run(robot, 0.5)
    assert np.allclose(right.state().q, held)
    assert len(refused) <= 3  # reported when it starts and once a second, not every step
    assert right.state().q[0] < 1.2  # never got there


def test_an_arm_driven_into_the_table_is_stopped_above_it() -> None:
    robot = SimBaxter(scene=pour_world().draw(None))
    events = collect(robot)
    right = robot.arm("right")
    ik = DifferentialIK(right)
    down = np.array([0.0, 0.0, -0.15, 0.0, 0.0, 0.0])  # straight down, 15 cm/s
    for _ in range(400):
        right.set_joint_velocities(ik.joint_velocities(down, robot.dt))
        robot.step()
    refused = [e for e in events if e.kind is EventKind.COLLISION_REFUSED]
    assert refused and "table" in refused[0].message
    assert robot.gripper_pose("right")[2, 3] > robot.world.pose("table")[2, 3] - 0.05


def test_initial_configuration_in_collision_is_an_error() -> None:
    with pytest.raises(HalError, match="initial configuration collides"):
        SimBaxter(
            SimBaxterConfig(q_left=CROSSED["left"], q_right=CROSSED["right"])
        )


def test_a_held_object_drawn_out_of_reach_is_an_error() -> None:
    nominal = pour_world().draw(None)
    far = replace(nominal, held={"glass": ("left_gripper", np.array([2.0, 0.0, 0.0]))})
    with pytest.raises(HalError, match="left gripper cannot reach the drawn shift"):
        SimBaxter.from_scene(SimBaxterParams(), far)


def test_broad_phase_gives_the_same_answers_as_the_pairwise_check() -> None:
    robot = SimBaxter(SimBaxterConfig())  # no objects
    checker = robot.collisions
    assert checker is not None
    rng = np.random.default_rng(3)
    left, right = robot.sim_arm("left"), robot.sim_arm("right")
    answers = []
    for _ in range(400):
        q = robot.q.copy()
        q[left.sl] = rng.uniform(left.lower, left.upper)
        q[right.sl] = rng.uniform(right.lower, right.upper)
        answers.append((checker.in_collision(q), checker.in_collision_pairwise(q)))
    assert all(a == b for a, b in answers)
    assert 50 < sum(a for a, _ in answers) < 390  # both outcomes are exercised


@pytest.mark.parametrize("joint", range(7))
def test_a_nan_joint_position_gives_a_velocity_the_arm_refuses(joint: int) -> None:
    robot = SimBaxter()
    arm = robot.arm("right")
    ik = DifferentialIK(arm)
    q = arm.positions()
    J = arm.jacobian()  # as the control loop passes it: from the last good state
    q[joint] = np.nan  # a broken measurement, wherever it sits in the vector
    twist = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    qdot = ik.joint_velocities(twist, robot.dt, q=q, jacobian=J)
    assert not np.isfinite(qdot).all()  # never a finite command that skipped a limit
    with pytest.raises(CommandError):
        arm.set_joint_velocities(qdot)


def _closest_distance(checker: CollisionChecker, q: np.ndarray) -> float:
    """The smallest |signed distance| of a checked pair at ``q``, m."""
    pin.computeDistances(checker.model, checker.data, checker.geom, checker.geom_data, q)
    return min(abs(r.min_distance) for r in checker.geom_data.distanceResults)


def test_broad_phase_agrees_near_contact_and_on_the_table() -> None:
    """Configurations on both sides of first contact (halving the way from a free
    configuration to a colliding one), and arm links against the table only."""
    robot = SimBaxter(scene=pour_world().draw(None))
    checker = robot.collisions
    assert checker is not None
    rng = np.random.default_rng(5)
    arms = [robot.sim_arm("left"), robot.sim_arm("right")]
    free, hit = robot.q.copy(), None
    table_only = near = 0
    while near < 60:
        q = robot.q.copy()
        for arm in arms:
            q[arm.sl] = rng.uniform(arm.lower, arm.upper)
        if not checker.in_collision_pairwise(q):
            free = q
            continue
        hit = q
        a, b = free, hit
        for _ in range(12):  # bisect toward the first contact
            mid = 0.5 * (a + b)
            pairwise = checker.in_collision_pairwise(mid)
            if checker.in_collision(mid) != pairwise:  # only at contact, to within 10 um
                assert _closest_distance(checker, mid) < 1e-5
            a, b = (a, mid) if pairwise else (mid, b)
        near += 1
        pairs = checker.colliding_pairs(b)
        table_only += bool(pairs) and all("table" in (x, y) for x, y in pairs)
    assert table_only > 0  # the table's box is among what the broad phase sees alone
