"""Grippers, grasping, the world model and the pour model of the simulation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hal.diff_ik import solve_ik
from hal.events import EventKind
from hal.sim import PourModel, SimBaxter, SimBaxterConfig, WorldConfig
from hal.testing.contract import collect, run

#: the right gripper's grasp orientation: z forward (+x), x up
R_GRASP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _put_right_gripper_at(robot: SimBaxter, position) -> None:
    arm = robot.arm("right")
    q, residual = solve_ik(arm, _pose(R_GRASP, position))
    assert residual < 1e-3
    robot.teleport("right", q)


def test_closing_at_the_bottle_grasps_it_and_it_follows_the_gripper() -> None:
    robot = SimBaxter()
    events = collect(robot)
    bottle = robot.world.bottle_position()
    _put_right_gripper_at(robot, bottle)
    gripper = robot.gripper("right")
    gripper.close()
    run(robot, 0.1)
    assert gripper.holding is None  # closing takes time
    run(robot, 1.5)
    assert gripper.holding == "bottle" and gripper.is_holding()
    assert gripper.width == pytest.approx(2 * robot.world.dimensions("bottle")["radius"])
    assert robot.world.attached_to("bottle") == "right"
    assert any(e.kind is EventKind.GRASP for e in events)
    offset = robot.world.locate("bottle") - robot.gripper_pose("right")[:3, 3]
    _put_right_gripper_at(robot, bottle + [0.0, 0.05, 0.15])
    moved = robot.world.locate("bottle") - robot.gripper_pose("right")[:3, 3]
    assert np.allclose(offset, moved, atol=1e-9)
    assert robot.world.locate("bottle")[2] == pytest.approx(bottle[2] + 0.15, abs=1e-3)


def test_opening_releases_the_bottle_where_it_is() -> None:
    robot = SimBaxter()
    _put_right_gripper_at(robot, robot.world.bottle_position())
    robot.gripper("right").close()
    run(robot, 1.5)
    robot.gripper("right").open()
    assert robot.world.attached_to("bottle") is None
    where = robot.world.locate("bottle")
    _put_right_gripper_at(robot, where + [0.0, 0.0, 0.1])
    assert np.allclose(robot.world.locate("bottle"), where)


def test_closing_on_nothing_closes_fully_and_holds_nothing() -> None:
    robot = SimBaxter()
    events = collect(robot)
    _put_right_gripper_at(robot, robot.world.bottle_position() + [0.0, 0.08, 0.0])
    robot.gripper("right").close()
    run(robot, 2.0)
    assert robot.gripper("right").holding is None
    assert robot.gripper("right").width == 0.0
    assert any(e.data.get("action") == "closed_empty" for e in events)


def test_glass_starts_upright_in_the_left_gripper_and_follows_it() -> None:
    robot = SimBaxter()
    glass = robot.world.pose("glass")
    assert robot.world.attached_to("glass") == "left"
    assert glass[2, 2] == pytest.approx(1.0)
    q = robot.arm("left").state().q
    q[0] += 0.1
    robot.teleport("left", q)
    assert not np.allclose(robot.world.pose("glass"), glass)


def test_world_is_drawn_from_ranges_deterministically() -> None:
    a = WorldConfig().sampled(7)
    b = WorldConfig().sampled(7)
    c = WorldConfig().sampled(8)
    assert a == b and a != c
    dx = a.bottle_xy[0] - WorldConfig().bottle_xy[0]
    assert abs(dx) <= 0.10 and all(abs(o) <= 0.05 for o in a.glass_offset)
    robot = SimBaxter(SimBaxterConfig(world=a))
    assert robot.world.bottle_position()[:2] == pytest.approx(a.bottle_xy)


# -- the pour model --------------------------------------------------------------------


def _bottle(tilt_deg: float, center=(0.7, 0.0, 0.2), toward=(0.0, 1.0)) -> np.ndarray:
    axis = np.cross([0.0, 0.0, 1.0], [*toward, 0.0])  # tilt the mouth toward `toward`
    R = Rotation.from_rotvec(np.asarray(axis) / np.linalg.norm(axis) * math.radians(tilt_deg))
    return _pose(R.as_matrix(), center)


GLASS = _pose(np.eye(3), (0.7, 0.11, 0.05))


def test_no_flow_below_the_threshold() -> None:
    pour = PourModel(initial_ml=200)
    out, _ = pour.update(0.1, _bottle(30.0), 0.22, GLASS, 0.045, 0.1)
    assert out == 0.0 and pour.in_bottle == 200


def test_flow_grows_with_tilt() -> None:
    rates = [PourModel().flow_rate(_bottle(a)) for a in (50, 70, 90, 120)]
    assert rates[0] > 0 and all(b > a for a, b in itertools.pairwise(rates))


def test_stream_over_the_glass_opening_is_poured_elsewhere_spilled() -> None:
    over = PourModel()
    bottle = _bottle(90.0)
    mouth = bottle[:3, 3] + bottle[:3, 2] * 0.11
    assert mouth[1] == pytest.approx(0.11)  # mouth right above the glass centre
    for _ in range(100):
        over.update(0.02, bottle, 0.22, GLASS, 0.045, 0.1)
    assert over.poured > 100 and over.spilled == 0.0
    away = PourModel()
    for _ in range(100):
        away.update(0.02, _bottle(90.0, toward=(0.0, -1.0)), 0.22, GLASS, 0.045, 0.1)
    assert away.spilled > 100 and away.poured == 0.0


def test_a_full_glass_overflows_into_spill() -> None:
    pour = PourModel(initial_ml=200, glass_capacity_ml=50)
    for _ in range(200):
        pour.update(0.02, _bottle(120.0), 0.22, GLASS, 0.045, 0.1)
    assert pour.poured == pytest.approx(50.0) and pour.spilled > 0


@settings(max_examples=100, deadline=None)
@given(
    moves=st.lists(
        st.tuples(
            st.floats(0, 180), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(0.001, 0.5)
        ),
        min_size=1,
        max_size=40,
    ),
    initial=st.floats(1.0, 1000.0),
)
def test_volume_is_conserved(moves, initial) -> None:
    pour = PourModel(initial_ml=initial, glass_capacity_ml=initial / 2)
    for tilt, dx, dy, dt in moves:
        pour.update(dt, _bottle(tilt, center=(0.7 + dx, dy, 0.2)), 0.22, GLASS, 0.045, 0.1)
        assert pour.in_bottle >= 0 and pour.poured >= 0 and pour.spilled >= 0
        assert pour.in_bottle + pour.poured + pour.spilled == pytest.approx(initial, rel=1e-12)
