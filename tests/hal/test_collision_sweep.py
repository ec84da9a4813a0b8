"""The collision check covers every step whole: skipped checks never let a colliding
configuration stand (``collision_every``), and large steps are swept, not sampled at their
ends (low ``rate_hz``, raw position targets)."""

from __future__ import annotations

from functools import lru_cache
from itertools import pairwise

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.events import Event, EventKind
from hal.sim import SimBaxter, SimBaxterConfig
from hal.sim.collision_checker import (
    CLEARANCE,
    RESOLUTION,
    WIDE_CLEARANCE,
    CollisionChecker,
    CollisionObject,
    shape_radius,
)
from hal.sim.operator.scene import pour_world
from hal.testing.contract import collect

#: right-arm configurations in the head (and nothing else), from the start pose
INTO_THE_HEAD = {
    "elbow": (0.27, -1.53, 0.16, 1.35, -2.51, 2.03, 0.44),
    "forearm": (0.78, -1.59, 2.22, 1.39, -1.23, -0.02, -2.89),
}


def _events(events: list[Event]) -> list[tuple[float, EventKind, str, str]]:
    return [(e.time, e.kind, e.source, e.message) for e in events]


def _drive(robot: SimBaxter, target: tuple[float, ...], mode: str, steps: int) -> int:
    """Command the right arm to ``target`` (``mode``: position, raw or velocity, the
    velocity renewed each step), step; the number of steps that end in collision (the
    full pairwise check)."""
    arm = robot.arm("right")
    assert robot.collisions is not None
    velocity = (np.asarray(target) - arm.positions()) / 3.0  # there in 3 s
    if mode != "velocity":
        arm.set_joint_positions(target, raw=mode == "raw")
    in_collision = 0
    for _ in range(steps):
        if mode == "velocity":
            arm.set_joint_velocities(velocity)
        robot.step()
        in_collision += bool(robot.collisions.colliding_pairs(robot.q))
    return in_collision


@lru_cache(maxsize=8)
def _checked_every_step(target: str, mode: str) -> tuple[list, np.ndarray]:
    """The events and the final configuration of driving into the head with
    ``collision_every=1``."""
    q = INTO_THE_HEAD[target]
    robot = SimBaxter()
    full = robot.q.copy()
    full[robot.sim_arm("right").sl] = q
    assert robot.collisions is not None
    pairs = robot.collisions.colliding_pairs(full)
    assert pairs and all("head" in a for a, _ in pairs)  # the target is in the head
    events = collect(robot)
    assert _drive(robot, q, mode, 400) == 0
    return _events(events), robot.q.copy()


@pytest.mark.parametrize("target", sorted(INTO_THE_HEAD))
@pytest.mark.parametrize("mode", ["position", "raw", "velocity"])
@pytest.mark.parametrize("every", [2, 3, 5, 10])
def test_an_arm_driven_into_the_head_never_rests_there_whatever_collision_every(
    target: str, mode: str, every: int
) -> None:
    expected, held = _checked_every_step(target, mode)
    robot = SimBaxter(SimBaxterConfig(collision_every=every))
    events = collect(robot)
    assert _drive(robot, INTO_THE_HEAD[target], mode, 400) == 0  # not one step in collision
    refused = [e for e in events if e.kind is EventKind.COLLISION_REFUSED]
    assert refused and refused[0].source == "right"
    assert refused[0].message.startswith("right arm: command refused, it would collide (")
    assert "collision_head_link" in refused[0].message
    assert _events(events) == expected  # the same events as checking every step
    assert np.array_equal(robot.q, held)  # held where checking every step holds it


# -- large steps ---------------------------------------------------------------------------
def _blocks(pair: tuple[str, str]) -> bool:
    """Whether a colliding pair is the right arm against the table or the other arm."""
    return any(n == "table" or n == "glass" or n.startswith(("left_", "l_gripper")) for n in pair)


def _first_hit(
    checker: CollisionChecker, ends: list[np.ndarray], spacing: float
) -> np.ndarray | None:
    """The first configuration in collision along the polyline through ``ends``, sampled
    so that no point moves more than ``spacing`` m between samples (by the bound)."""
    for a, b in pairwise(ends):
        k = max(1, int(np.ceil(checker.displacement_bound(a, b) / spacing)))
        for i in range(1, k + 1):
            q = a + (b - a) * (i / k)
            if checker.in_collision(q):
                return q
    return None


@lru_cache(maxsize=4)
def _targets_behind_an_obstacle(rate_hz: float, n: int = 36) -> tuple[tuple[float, ...], ...]:
    """``n`` free right-arm targets (drawn with a fixed seed) whose raw position motion at
    ``rate_hz``, unchecked, passes through the table or the left arm (holding the glass)
    between its step ends."""
    robot = SimBaxter(scene=pour_world().draw(None))
    checker, arm = robot.collisions, robot.sim_arm("right")
    assert checker is not None
    step = arm.velocity_limit / rate_hz  # raw position mode: the limits, each step
    rng = np.random.default_rng(0)
    out: list[tuple[float, ...]] = []
    while len(out) < n:
        target = rng.uniform(arm.lower, arm.upper)
        q = robot.q.copy()
        q[arm.sl] = target
        if checker.in_collision(q):
            continue
        ends = [robot.q.copy()]
        while not np.array_equal(ends[-1][arm.sl], target):  # the steps, unchecked
            q = ends[-1].copy()
            q[arm.sl] += np.clip(target - q[arm.sl], -step, step)
            ends.append(q)
        hit = _first_hit(checker, ends, 2 * RESOLUTION)  # coarse: what it finds is real
        if hit is not None and all(_blocks(p) for p in checker.colliding_pairs(hit)):
            out.append(tuple(target.tolist()))
    return tuple(out)


@pytest.mark.parametrize("rate_hz", [2.0, 5.0])
def test_a_target_behind_an_obstacle_is_refused_not_jumped_through(rate_hz: float) -> None:
    targets = _targets_behind_an_obstacle(rate_hz)
    assert len(targets) == 36
    for target in targets:
        robot = SimBaxter(SimBaxterConfig(rate_hz=rate_hz), scene=pour_world().draw(None))
        assert robot.collisions is not None
        events = collect(robot)
        arm = robot.arm("right")
        arm.set_joint_positions(target, raw=True)
        ends = [robot.q.copy()]
        for _ in range(round(4 * rate_hz)):  # time to get anywhere at the limits
            robot.step()
            ends.append(robot.q.copy())
            assert not robot.collisions.colliding_pairs(robot.q)
        refused = [e for e in events if e.kind is EventKind.COLLISION_REFUSED]
        assert refused and refused[0].source == "right", target
        assert "right arm: command refused, it would collide (" in refused[0].message
        assert not np.allclose(arm.positions(), target)  # never got there
        assert _first_hit(robot.collisions, ends, RESOLUTION / 2) is None, target


def test_one_large_step_through_a_thin_wall_is_caught_between_its_ends() -> None:
    """The checker's subdivision itself: one step whose ends are free, on either side of
    a wall as thin as the resolution."""
    robot = SimBaxter()
    checker, arm = robot.collisions, robot.sim_arm("right")
    assert checker is not None
    a = robot.q.copy()
    b = a.copy()
    b[arm.sl.start] -= 0.6  # the shoulder swings the arm outwards in one step
    data = robot.model.createData()
    gripper = []
    for q in (a, b):
        pin.framesForwardKinematics(robot.model, data, q)
        gripper.append(data.oMf[robot.model.getFrameId("right_gripper")].translation.copy())
    chord = gripper[1] - gripper[0]
    pose = np.eye(4)  # across the gripper's way, halfway
    pose[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), chord).matrix()
    pose[:3, 3] = (gripper[0] + gripper[1]) / 2
    checker.set_objects([CollisionObject("wall", coal.Box(0.2, 0.2, RESOLUTION), pose)])
    assert not checker.in_collision(a) and not checker.in_collision(b)
    hit = checker.first_collision(a, b, checker.displacement_bound(a, b))
    assert hit is not None
    assert any("wall" in pair for pair in checker.colliding_pairs(hit))


# -- the bounds behind the guarantees ------------------------------------------------------
def _corners(checker: CollisionChecker, q: np.ndarray) -> np.ndarray:
    """World positions of the corners of every robot geometry's bounding box at ``q``."""
    model, geom = checker.model, checker.geom
    data, gdata = model.createData(), pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, data, geom, gdata, q)
    points = []
    for k, g in enumerate(geom.geometryObjects[: checker.n_robot]):
        g.geometry.computeLocalAABB()
        box = g.geometry.aabb_local
        lo, hi = np.asarray(box.min_), np.asarray(box.max_)
        M = gdata.oMg[k]
        for x in (lo[0], hi[0]):
            for y in (lo[1], hi[1]):
                for z in (lo[2], hi[2]):
                    points.append(M.act(np.array([x, y, z])))
    return np.array(points)


@lru_cache(maxsize=2)
def _robot(pour: bool) -> SimBaxter:
    """A robot for tests that only ask its collision checker (shared, never stepped)."""
    return SimBaxter(scene=pour_world().draw(None)) if pour else SimBaxter()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(0.001, 1.0))
def test_no_point_of_the_robot_moves_farther_than_the_displacement_bound(
    seed: int, scale: float
) -> None:
    robot = _robot(pour=False)
    checker = robot.collisions
    assert checker is not None
    rng = np.random.default_rng(seed)
    a, b = robot.q.copy(), robot.q.copy()
    for side in ("left", "right"):
        arm = robot.sim_arm(side)
        a[arm.sl] = rng.uniform(arm.lower, arm.upper)
        b[arm.sl] = np.clip(a[arm.sl] + scale * rng.normal(size=7), arm.lower, arm.upper)
    fingers = [8, 9, 17, 18]  # the fingers too, within their travel
    b[fingers] = rng.uniform(
        robot.model.lowerPositionLimit[fingers], robot.model.upperPositionLimit[fingers]
    )
    moved = np.linalg.norm(_corners(checker, b) - _corners(checker, a), axis=1)
    assert moved.max() <= checker.displacement_bound(a, b) + 1e-12


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fraction=st.floats(0.0, 0.999))
def test_a_configuration_within_the_clearance_of_a_clear_one_is_free(
    seed: int, fraction: float
) -> None:
    robot = _robot(pour=True)
    checker = robot.collisions
    assert checker is not None
    rng = np.random.default_rng(seed)
    arms = [robot.sim_arm(side) for side in ("left", "right")]
    while True:  # a clear configuration near the start pose
        q = robot.q.copy()
        for arm in arms:
            q[arm.sl] = np.clip(q[arm.sl] + rng.normal(0.0, 0.3, 7), arm.lower, arm.upper)
        if checker.is_clear(q):
            break
    direction = np.zeros_like(q)  # the arms' joints
    for arm in arms:
        direction[arm.sl] = rng.normal(size=7)
    near = q + direction * (fraction * CLEARANCE / checker.displacement_bound(q, q + direction))
    assert not checker.colliding_pairs(near)


def _step_of_bound(
    checker: CollisionChecker, q: np.ndarray, direction: np.ndarray, bound: float
) -> np.ndarray:
    """``q`` moved along ``direction`` by a step of displacement bound ``bound`` (m)."""
    return q + direction * (bound / checker.displacement_bound(q, q + direction))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fraction=st.floats(0.0, 0.999))
def test_a_step_between_the_clearances_is_free_all_along_when_found_free(
    seed: int, fraction: float
) -> None:
    """Steps whose bound lies between CLEARANCE and WIDE_CLEARANCE (the wide check's
    range), from free configurations near the start of the pour world, in a random
    direction or (even seeds) toward a colliding configuration from just before it: found
    free, every configuration along them is free; one that collides on the way is found."""
    robot = _robot(pour=True)
    checker = robot.collisions
    assert checker is not None
    rng = np.random.default_rng(seed)
    arms = [robot.sim_arm(side) for side in ("left", "right")]

    def draw(spread: float, colliding: bool) -> np.ndarray:
        while True:
            q = robot.q.copy()
            for arm in arms:
                q[arm.sl] = np.clip(q[arm.sl] + rng.normal(0.0, spread, 7), arm.lower, arm.upper)
            if bool(checker.colliding_pairs(q)) == colliding:
                return q

    q = draw(0.3, colliding=False)
    if seed % 2:
        direction = np.zeros_like(q)
        for arm in arms:
            direction[arm.sl] = rng.normal(size=7)
    else:  # bisect to the last free configuration on the way to a colliding one
        into = draw(1.0, colliding=True)
        for _ in range(30):
            mid = (q + into) / 2
            if checker.colliding_pairs(mid):
                into = mid
            else:
                q = mid
        direction = into - q
    bound = CLEARANCE + fraction * (WIDE_CLEARANCE - CLEARANCE)
    end = _step_of_bound(checker, q, direction, bound)
    along = [q + (end - q) * t for t in np.linspace(0.0, 1.0, 41)[1:]]
    collides = any(checker.colliding_pairs(p) for p in along)
    hit = checker.first_collision(q, end, checker.displacement_bound(q, end))
    if hit is None:
        assert not collides
    else:
        assert checker.colliding_pairs(hit)


def test_a_free_step_between_the_clearances_costs_one_check_unless_the_fingers_move() -> None:
    robot = SimBaxter()  # no objects: far from everything
    checker = robot.collisions
    assert checker is not None
    counter = _Counting(checker)
    q = robot.q.copy()
    direction = np.zeros_like(q)
    direction[robot.sim_arm("right").sl.start + 3] = 1.0  # the right elbow
    end = _step_of_bound(checker, q, direction, 0.5 * (CLEARANCE + WIDE_CLEARANCE))
    assert checker.first_collision(q, end, checker.displacement_bound(q, end)) is None
    assert counter.checks == 1
    counter.checks = 0
    end[8] += 0.001  # a finger too: the fingers' pairs are no longer fixed along the step
    bound = checker.displacement_bound(q, end)
    assert bound < WIDE_CLEARANCE
    assert checker.first_collision(q, end, bound) is None
    # the wide check declines (counted once), then the subdivision's checks
    assert counter.checks == 1 + int(np.ceil(bound / RESOLUTION))


def test_a_held_object_counts_in_the_reach_of_its_arm() -> None:
    robot = SimBaxter(scene=pour_world().draw(None))  # the glass in the left gripper
    checker = robot.collisions
    assert checker is not None
    empty = SimBaxter().collisions
    assert empty is not None
    left_w2 = robot.sim_arm("left").sl.stop - 1
    assert checker.reach[left_w2] > empty.reach[left_w2]
    glass = robot.world.pose("glass")[:3, 3] - robot.gripper_pose("left")[:3, 3]
    assert checker.reach[left_w2] >= np.linalg.norm(glass)
    index = [g.name for g in checker.geom.geometryObjects].index("glass")
    assert shape_radius(checker.geom.geometryObjects[index].geometry) > 0.05


# -- never in collision ----------------------------------------------------------------------
velocity_command = st.tuples(
    st.sampled_from(["left", "right", "both"]),
    st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    st.integers(min_value=1, max_value=40),
)


@settings(max_examples=40, deadline=None)
@given(
    every=st.integers(1, 8),
    rate_hz=st.sampled_from([10.0, 100.0]),
    commands=st.lists(velocity_command, min_size=1, max_size=6),
)
def test_no_step_ever_ends_in_collision(every: int, rate_hz: float, commands) -> None:
    robot = SimBaxter(
        SimBaxterConfig(rate_hz=rate_hz, collision_every=every), scene=pour_world().draw(None)
    )
    assert robot.collisions is not None
    for side, fraction, steps in commands:
        sides = ["left", "right"] if side == "both" else [side]
        for _ in range(steps):
            for s in sides:  # a fraction of each joint's velocity limit, renewed
                arm = robot.arm(s)
                arm.set_joint_velocities(np.asarray(fraction) * arm.velocity_limit)
            robot.step()
            assert not robot.collisions.colliding_pairs(robot.q)


class _Counting:
    """Counts the checks of a collision checker (wraps its two checking methods)."""

    def __init__(self, checker: CollisionChecker) -> None:
        self.checks = 0
        for name in ("in_collision", "is_clear", "_is_wide_clear"):
            method = getattr(checker, name)

            def counted(*q, method=method):
                self.checks += 1
                return method(*q)

            setattr(checker, name, counted)


def test_collision_every_skips_checks_far_from_everything_and_none_near_an_obstacle() -> None:
    robot = SimBaxter(SimBaxterConfig(collision_every=5))  # no objects
    assert robot.collisions is not None
    counter = _Counting(robot.collisions)
    arm = robot.arm("right")
    slow = np.zeros(7)
    slow[3] = 0.05  # the elbow, slowly, in free space
    for _ in range(100):
        arm.set_joint_velocities(slow)
        robot.step()
    assert counter.checks <= 100 / 5 + 2  # about one in five steps
    counter.checks = 0
    q = INTO_THE_HEAD["elbow"]
    _drive(robot, q, "raw", 300)  # fast, then pushing against the head: every step checked
    assert counter.checks >= 300


def test_a_step_of_the_normal_case_costs_one_check() -> None:
    """With every step checked (``collision_every=1``; the default 10 skips some of them
    where a clearance proves them free)."""
    robot = SimBaxter(SimBaxterConfig(collision_every=1), scene=pour_world().draw(None))
    assert robot.collisions is not None
    counter = _Counting(robot.collisions)
    left, right = robot.arm("left"), robot.arm("right")
    rng = np.random.default_rng(0)
    for _ in range(200):  # as benchmarks/hal_step.py: small steps at 100 Hz
        left.set_joint_velocities(rng.uniform(-0.05, 0.05, 7))
        right.set_joint_velocities(rng.uniform(-0.05, 0.05, 7))
        robot.step()
    assert counter.checks == 200
