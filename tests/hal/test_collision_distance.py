"""The collision distance itself (hal/collision_distance.py, hal/checker_distance.py): the
bisection of the safe fractions, the projection of a step onto the close pairs'
constraints, and the queries on a real robot's checker (distances and their gradients,
safe fractions, constrained steps)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hal.checker_distance import CheckerDistance, collision_distance
from hal.collision_broad_phase import BroadPhase
from hal.collision_distance import (
    BISECTIONS,
    CONTACT_EPSILON,
    INFLUENCE_DISTANCE,
    SAFETY_DISTANCE,
    Proximity,
    largest_free_fraction,
    project_step,
)
from hal.sim.operator.scene import pour_world
from hal.sim.sim_baxter import SimBaxter, SimBaxterConfig

#: the right arm (S0, S1, E0, E1, W0, W1, W2), rad: the gripper above the table ...
ABOVE = np.array([0.3, -0.3, 0.0, 0.5, 0.0, 0.0, 0.0])
#: ... and the wrist in it (the joint mapping tests' poses)
IN_TABLE = np.array([0.3, 0.4, 0.0, 0.5, 0.0, 0.0, 0.0])


def robot(**config: object) -> SimBaxter:
    return SimBaxter(
        SimBaxterConfig(q_right=ABOVE.tolist(), **config),  # type: ignore[arg-type]
        scene=pour_world().draw(None),
    )


def _unit(i: int) -> np.ndarray:
    e = np.zeros(7)
    e[i] = 1.0
    return e


# -- the bisection -------------------------------------------------------------------------


@pytest.mark.parametrize("edge", [0.0, 0.3, 0.61, 0.999])
def test_the_largest_free_fraction_is_below_the_edge_within_the_bisection_step(
    edge: float,
) -> None:
    calls: list[float] = []

    def free(t: float) -> bool:
        calls.append(t)
        return t <= edge

    t = largest_free_fraction(free)
    assert t <= edge < t + 2.0**-BISECTIONS
    assert free(t)
    assert len(calls) == 1 + BISECTIONS + 1  # the whole step, the bisections, the check


def test_a_free_step_is_kept_whole_after_one_test() -> None:
    calls: list[float] = []

    def free(t: float) -> bool:
        calls.append(t)
        return True

    assert largest_free_fraction(free) == 1.0
    assert calls == [1.0]


# -- the projection ------------------------------------------------------------------------


def test_a_step_toward_a_far_pair_is_cut_where_it_would_come_within_the_safety_distance() -> None:
    pair = Proximity(("a", "b"), 0.01, _unit(0) * 0.5)  # 0.5 m/rad on joint 0
    step = np.array([-0.05, 0.02, 0.0, 0.0, 0.0, 0.0, 0.03])
    s, changed = project_step(step, [pair])
    assert changed
    # first order, the pair ends at the safety distance: 0.01 + 0.5 s0 = SAFETY_DISTANCE
    assert 0.01 + 0.5 * s[0] == pytest.approx(SAFETY_DISTANCE)
    np.testing.assert_array_equal(s[1:], step[1:])  # the tangential part is kept: a slide


def test_a_step_away_from_the_pairs_is_unchanged() -> None:
    pairs = [
        Proximity(("a", "b"), 0.001, _unit(0)),
        Proximity(("a", "c"), 0.004, _unit(1) - _unit(2)),
    ]
    step = np.array([0.01, 0.02, -0.01, 0.0, 0.0, 0.0, 0.0])
    s, changed = project_step(step, pairs)
    assert not changed
    np.testing.assert_array_equal(s, step)


def test_a_pair_inside_the_safety_distance_may_not_come_closer() -> None:
    pair = Proximity(("a", "b"), 0.0015, _unit(3))
    s, changed = project_step(-0.02 * _unit(3) + 0.01 * _unit(4), [pair])
    assert changed
    assert s[3] == pytest.approx(0.0, abs=1e-12) and s[4] == pytest.approx(0.01)


def test_a_pair_at_contact_is_moved_out_to_twice_the_contact_epsilon() -> None:
    d = 0.2 * CONTACT_EPSILON
    pair = Proximity(("a", "b"), d, _unit(2))
    s, changed = project_step(np.zeros(7), [pair])
    assert changed
    assert d + s[2] == pytest.approx(2.0 * CONTACT_EPSILON)


def test_two_pairs_constrain_a_step_together() -> None:
    g1, g2 = _unit(0) + _unit(1), _unit(1) - _unit(0)
    pairs = [Proximity(("a", "b"), 0.01, g1), Proximity(("a", "c"), 0.01, g2)]
    s, changed = project_step(np.array([0.0, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0]), pairs)
    assert changed
    for p in pairs:  # both within a hair of their bound (alternating projections)
        assert p.distance + p.gradient @ s >= SAFETY_DISTANCE - 1e-6


def test_a_pair_without_gradient_is_ignored() -> None:
    step = -0.1 * _unit(0)
    s, changed = project_step(step, [Proximity(("a", "b"), 0.0, np.zeros(7))])
    assert not changed
    np.testing.assert_array_equal(s, step)


# -- the queries on a robot ----------------------------------------------------------------


def test_a_robot_without_collision_checks_has_no_collision_distance() -> None:
    assert collision_distance(robot(check_collisions=False)) is None
    assert collision_distance(robot()) is not None


def _near_table(distance: object) -> np.ndarray:
    """The right arm's configuration on the way from ABOVE into the table where its
    smallest distance is between the safety and the influence distance."""
    for t in np.linspace(0.0, 1.0, 401):
        q = ABOVE + t * (IN_TABLE - ABOVE)
        d = distance.distance("right", q)  # type: ignore[attr-defined]
        if 2.0 * SAFETY_DISTANCE < d < INFLUENCE_DISTANCE:
            return q
    raise AssertionError("no configuration near the table on the way")


def test_the_distances_are_inf_far_away_finite_near_and_collisions_are_seen() -> None:
    distance = collision_distance(robot())
    assert distance is not None
    assert distance.distance("right", ABOVE) == float("inf")
    assert distance.proximities("right", ABOVE) == []
    q = _near_table(distance)
    close = distance.proximities("right", q)
    assert close and all(p.pair[1] == "table" for p in close if "table" in p.pair)
    assert min(p.distance for p in close) == pytest.approx(distance.distance("right", q))
    assert not distance.in_collision("right", q)
    assert distance.in_collision("right", IN_TABLE)


def test_the_gradient_of_a_distance_predicts_its_change() -> None:
    distance = collision_distance(robot())
    assert distance is not None
    q = _near_table(distance)
    nearest = min(distance.proximities("right", q), key=lambda p: p.distance)
    h = 1e-4
    for j in range(7):
        moved = {p.pair: p.distance for p in distance.proximities("right", q + h * _unit(j))}
        assert nearest.pair in moved
        finite = (moved[nearest.pair] - nearest.distance) / h
        assert finite == pytest.approx(nearest.gradient[j], abs=0.02)
    assert np.linalg.norm(nearest.gradient) > 0.05  # the arm's joints do move it


def test_the_safe_fraction_stops_a_step_into_the_table_at_its_surface() -> None:
    distance = collision_distance(robot())
    assert distance is not None
    assert distance.safe_fraction("right", ABOVE, ABOVE + 0.01 * _unit(6)) == 1.0
    t = distance.safe_fraction("right", ABOVE, IN_TABLE)
    assert 0.0 < t < 1.0
    delta = IN_TABLE - ABOVE
    assert distance.segment_free("right", ABOVE, ABOVE + t * delta)
    beyond = ABOVE + min(t + 2.0 * 2.0**-BISECTIONS, 1.0) * delta
    assert not distance.segment_free("right", ABOVE, beyond) or (
        distance.distance("right", beyond) < CONTACT_EPSILON
    )
    # from near the table, the step also ends no closer than the contact epsilon (from
    # beyond the influence distance only the segment is checked: one test when free)
    q = _near_table(distance)
    t = distance.safe_fraction("right", q, IN_TABLE)
    assert 0.0 < t < 1.0
    assert distance.distance("right", q + t * (IN_TABLE - q)) >= CONTACT_EPSILON


def test_a_constrained_step_into_the_table_slides_instead_of_stopping() -> None:
    distance = collision_distance(robot())
    assert distance is not None
    q = _near_table(distance)
    step = 0.05 * (IN_TABLE - ABOVE) / np.linalg.norm(IN_TABLE - ABOVE) + 0.05 * _unit(0)
    safe = distance.constrained_step("right", q, step)
    assert safe.constrained
    assert safe.distance == pytest.approx(distance.distance("right", q))
    end = q + safe.step
    assert not distance.in_collision("right", end)
    assert distance.segment_free("right", q, end)
    assert distance.distance("right", end) >= min(CONTACT_EPSILON, safe.distance)
    assert np.linalg.norm(safe.step) > 0.01  # it moved on (along the table), not stopped


def test_a_free_step_away_from_everything_is_not_constrained() -> None:
    distance = collision_distance(robot())
    assert distance is not None
    step = 0.02 * _unit(6)
    safe = distance.constrained_step("right", ABOVE, step)
    assert not safe.constrained and safe.fraction == 1.0
    assert safe.distance == float("inf")
    np.testing.assert_array_equal(safe.step, step)


# -- the broad phase: the same decisions as the exact tests --------------------------------


def _configurations(n: int, seed: int) -> list[np.ndarray]:
    """``n`` full configurations of the pour scene's Baxter: both arms anywhere in their
    limits, and as many on the way from ABOVE into the table (close to it)."""
    r = robot()
    distance = collision_distance(r)
    assert isinstance(distance, CheckerDistance)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        right = (
            rng.uniform(r.arm("right").lower, r.arm("right").upper)
            if i % 2
            else ABOVE + rng.uniform(0.6, 1.0) * (IN_TABLE - ABOVE) + rng.normal(0.0, 0.05, 7)
        )
        left = rng.uniform(r.arm("left").lower, r.arm("left").upper)
        out.append(distance.full("right", right, {"left": left}))
    return out


def _brute_close(checker: object, full: np.ndarray) -> set[int]:
    """The pairs within the influence distance by coal's test of every active pair."""
    c = checker
    gd = pin.GeometryData(c.geom)  # type: ignore[attr-defined]
    for request, own in zip(gd.collisionRequests, c.geom_data.collisionRequests):  # type: ignore[attr-defined]
        request.security_margin = INFLUENCE_DISTANCE + own.security_margin
    pin.updateGeometryPlacements(c.model, c.model.createData(), c.geom, gd, full)  # type: ignore[attr-defined]
    active = c.geom_data.activeCollisionPairs  # type: ignore[attr-defined]
    return {
        k
        for k in range(len(c.geom.collisionPairs))  # type: ignore[attr-defined]
        if active[k] and pin.computeCollision(c.geom, gd, k)  # type: ignore[attr-defined]
    }


def test_the_broad_phase_keeps_every_pair_within_the_influence_distance() -> None:
    r = robot()
    c = r.collisions
    assert c is not None
    active = [k for k in range(len(c.geom.collisionPairs)) if c.geom_data.activeCollisionPairs[k]]
    broad = BroadPhase(c, {"all": active}, INFLUENCE_DISTANCE)
    skipped = 0
    for full in _configurations(60, seed=1):
        kept = broad.close_candidates("all", full)
        assert kept == sorted(kept)
        assert _brute_close(c, full) <= set(kept)
        skipped += len(active) - len(kept)
    assert skipped > 0.9 * 60 * len(active)  # it does skip: the far pairs are most


def test_the_certificate_only_proves_what_the_checker_finds() -> None:
    r = robot()
    c = r.collisions
    assert c is not None
    broad = BroadPhase(c, {}, INFLUENCE_DISTANCE)
    rng = np.random.default_rng(2)
    proved = {0.0: [0, 0], broad.clearance: [0, 0]}  # per margin: proven, not proven
    for qc in _configurations(20, seed=3):
        broad.certify(qc, c.reach, (0.0, broad.clearance))
        for scale in (0.0, 1e-3, 1e-2, 5e-2):
            q = qc + rng.normal(0.0, scale, qc.shape)
            moved = broad.moved((q,))
            assert moved is not None
            if broad.proves(moved, 0.0):
                assert not c.in_collision(q)
            if broad.proves(moved, broad.clearance):
                assert c.is_clear(q)
            for margin, counts in proved.items():
                counts[0 if broad.proves(moved, margin) else 1] += 1
            # a segment: every configuration between its ends is covered
            q1 = qc + rng.normal(0.0, scale, qc.shape)
            both = broad.moved((q, q1))
            assert both is not None
            if broad.proves(both, 0.0):
                for t in np.linspace(0.0, 1.0, 11):
                    assert not c.in_collision(q + t * (q1 - q))
    for proven, not_proven in proved.values():  # neither vacuous nor always true
        assert proven > 0 and not_proven > 0


def test_the_collision_distance_decides_as_without_its_broad_phase() -> None:
    class Exact(CheckerDistance):
        def _proves(self, ends: object, clear: bool) -> bool:
            return False

    r = robot()
    assert r.collisions is not None
    fast = collision_distance(r)
    assert isinstance(fast, CheckerDistance)
    joints = {name: tuple(arm.joint_names) for name, arm in r.arms.items()}
    exact = Exact(r.collisions, lambda: r.q, joints)
    # the checker's own tests asked by each (the broad phase must spare some)
    asked = {fast: 0, exact: 0}
    checker = r.collisions
    for name in ("is_clear", "in_collision", "first_collision"):
        test = getattr(checker, name)

        def counted(*args: object, _test: object = test) -> object:
            asked[current[0]] += 1
            return _test(*args)  # type: ignore[operator]

        setattr(checker, name, counted)
    current: list[CheckerDistance] = [fast]

    def ask(d: CheckerDistance, query: str, *args: object) -> object:
        current[0] = d
        return getattr(d, query)(*args)

    rng = np.random.default_rng(4)
    outcomes: set[tuple[str, bool]] = set()
    here = {arm: r.arm(arm).state().q for arm in ("left", "right")}
    for i, full in enumerate(_configurations(40, seed=5)):
        if i % 2:  # anywhere (the checker decides), or near where the robot is (proven)
            right = full[fast._idx_q["right"]]
            left = {"left": full[fast._idx_q["left"]]}
        else:  # (a tick's motion: a few mrad)
            right = here["right"] + rng.normal(0.0, 0.002, 7)
            left = {"left": here["left"] + rng.normal(0.0, 0.001, 7)}
        step = rng.normal(0.0, 0.02 if i % 2 else 0.003, 7)
        for d in (fast, exact):
            ask(d, "distance", "right", right, left)  # the same calls (coal's warm starts)
        collide = [ask(d, "in_collision", "right", right, left) for d in (fast, exact)]
        assert collide[0] == collide[1]
        a, b = (ask(d, "distance", "right", right, left) for d in (fast, exact))
        assert a == pytest.approx(b, abs=1e-9) or a == b == float("inf")
        pa, pb = (ask(d, "proximities", "right", right, left) for d in (fast, exact))
        assert [p.pair for p in pa] == [p.pair for p in pb]  # type: ignore[attr-defined]
        for substeps, limit in ((1, None), (2, None), (2, np.full(7, 0.004))):
            args = ("right", right, right + step, left, substeps, limit)
            free = ask(fast, "segment_free", *args)
            assert free == ask(exact, "segment_free", *args)
            outcomes.add(("segment", bool(free)))
        both = ({"right": right, **left}, {"right": right + step, "left": left["left"] - step})
        free = ask(fast, "motion_free", *both, 2)
        assert free == ask(exact, "motion_free", *both, 2)
        outcomes.add(("motion", bool(free)))
        outcomes.add(("close", bool(pa)))
    # every answer both ways (the comparison is not vacuous)
    assert outcomes == {(q, a) for q in ("segment", "motion", "close") for a in (True, False)}
    assert asked[fast] < 0.75 * asked[exact]
