"""Pose skills (pose7): geodesic and thesis quaternion orientation, unit quaternions."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.pose import conjugate, from_rotvec, multiply, to_rotvec
from skills import GMRDMP, SkillError

VARIANTS = [
    (f, o) for f in ("modulated", "forcing") for o in ("geodesic", "quaternion")
]


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(to_rotvec(multiply(a, conjugate(b)))))


@pytest.fixture(scope="module", params=VARIANTS, ids=["-".join(v) for v in VARIANTS])
def prim(request: pytest.FixtureRequest, demos_pose) -> GMRDMP:
    T, Y = demos_pose
    formulation, orientation = request.param
    return GMRDMP(formulation=formulation, orientation=orientation).imitate(T, Y)


def test_pose_data_is_detected(prim: GMRDMP) -> None:
    assert prim.pose_ and prim.n_dims_ == 7


@pytest.mark.parametrize("rotvec", [[0.3, -0.2, 2.0], [0.0, 0.0, -2.5], [0.0, 0.0, 0.0]])
def test_reaches_new_position_and_orientation_goals(
    prim: GMRDMP, demos_pose, rotvec: list[float]
) -> None:
    _, Y = demos_pose
    goal = np.concatenate([Y[0, -1, :3] + [0.05, -0.05, 0.1], from_rotvec(np.array(rotvec))])
    prim.configure(start=Y[1, 0], goal=goal)
    _, out = prim.open_loop(dt=0.01)
    assert np.linalg.norm(out[-1, :3] - goal[:3]) < 2e-3
    assert _angle(out[-1, 3:], goal[3:]) < 0.02
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:], axis=1), 1.0, atol=1e-9)


def test_step_contract_for_the_orchestrator(prim: GMRDMP, demos_pose) -> None:
    _, Y = demos_pose
    prim.configure(start=Y[0, 0], goal=Y[0, -1])
    out = prim.step(dt=0.01)
    assert out.pose.shape == (7,) and out.twist.shape == (6,)
    out = prim.step(y=Y[0, 3], dt=0.01)  # measured pose fed back
    assert np.linalg.norm(out.pose[:3] - Y[0, 3, :3]) < 0.01
    prim.set_goal(Y[1, -1])
    for _ in range(600):
        out = prim.step(dt=0.01)
        if out.done:
            break
    assert out.done and prim.converged(tol_pos=2e-3, tol_rot=0.02)
    assert prim.conditional_covariance().shape == (6, 6)


def test_pose_goal_of_the_wrong_shape_says_what_was_expected(prim: GMRDMP) -> None:
    with pytest.raises(SkillError, match="expected goal with 7 elements, got 3"):
        prim.set_goal([0.1, 0.2, 0.3])
    with pytest.raises(SkillError, match="expected a unit quaternion in goal"):
        prim.set_goal([0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0])


_GEODESIC: dict[str, GMRDMP] = {}


@settings(max_examples=20, deadline=None)
@given(
    rv_start=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    rv_goal=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    formulation=st.sampled_from(["modulated", "forcing"]),
)
def test_orientation_stays_a_unit_quaternion_and_converges(
    demos_pose, rv_start: list[float], rv_goal: list[float], formulation: str
) -> None:
    T, Y = demos_pose
    if formulation not in _GEODESIC:
        _GEODESIC[formulation] = GMRDMP(formulation=formulation).imitate(T, Y)
    prim = _GEODESIC[formulation]
    start = np.concatenate([Y[0, 0, :3], from_rotvec(np.array(rv_start))])
    goal = np.concatenate([Y[0, -1, :3], from_rotvec(np.array(rv_goal))])
    prim.configure(start=start, goal=goal)
    _, out = prim.open_loop(dt=0.02)
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:], axis=1), 1.0, atol=1e-9)
    assert _angle(out[-1, 3:], goal[3:]) < 0.05


def test_position_only_three_d_skill_works(demos_pose) -> None:
    T, Y = demos_pose
    prim = GMRDMP(formulation="forcing").imitate(T, Y[:, :, :3])
    assert not prim.pose_
    prim.configure(start=Y[0, 0, :3], goal=Y[0, -1, :3] + 0.1)
    _, out = prim.open_loop(dt=0.01)
    assert np.linalg.norm(out[-1] - (Y[0, -1, :3] + 0.1)) < 1e-3


def test_the_float_step_of_a_pose_skill_gives_the_array_steps_numbers_bit_for_bit(
    demos_pose,
) -> None:
    T, Y = demos_pose
    fast = GMRDMP(formulation="modulated", orientation="geodesic").imitate(T, Y)
    slow = GMRDMP(formulation="modulated", orientation="geodesic").imitate(T, Y)
    goal = Y[1, -1].copy()
    for prim in (fast, slow):
        prim.configure(start=Y[0, 0], goal=Y[0, -1])
    for k in range(400):
        if k == 60:  # the goal moves during the motion
            fast.set_goal(goal)
            slow.set_goal(goal)
        a = fast.step(dt=0.01)  # the hot path
        b = slow._step_arrays(0.01)  # the generic numpy path
        assert np.array_equal(a.pose, b.pose) and np.array_equal(a.twist, b.twist)
        assert (a.phase, a.done) == (b.phase, b.done)


def test_a_prepared_skill_steps_the_numbers_of_the_mixture_from_its_table(demos_pose) -> None:
    T, Y = demos_pose
    plain = GMRDMP(formulation="modulated", orientation="geodesic").imitate(T, Y)
    tabled = GMRDMP(formulation="modulated", orientation="geodesic").imitate(T, Y)
    tabled.prepare(0.01)
    assert len(tabled._terms) >= int(tabled.tau_ / 0.01)  # every tick of the schedule
    queries: list[float] = []
    model = tabled.model_
    assert model is not None
    original = model.predict_one

    def counted(z: float) -> Any:
        queries.append(z)
        return original(z)

    model.predict_one = counted  # type: ignore[method-assign]
    for prim in (plain, tabled):
        prim.configure(start=Y[0, 0], goal=Y[0, -1])
    for k in range(400):
        if k == 100:  # a new goal mid-motion: the term depends on the phase only
            plain.set_goal(Y[1, -1])
            tabled.set_goal(Y[1, -1])
        a, b = plain.step(dt=0.01), tabled.step(dt=0.01)
        # the table is one batch query: the per-tick query's numbers but for rounding
        np.testing.assert_allclose(b.pose, a.pose, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(b.twist, a.twist, rtol=0.0, atol=1e-12)
    assert queries == []  # every term came from the table
    tabled.configure(start=Y[0, 0], goal=Y[0, -1])
    tabled.step(dt=0.013)  # another period: a phase not in the table, the mixture answers
    assert len(queries) == 1


def test_a_retrained_skill_does_not_use_its_old_table(demos_pose) -> None:
    T, Y = demos_pose
    prim = GMRDMP(formulation="modulated", orientation="geodesic").imitate(T, Y)
    prim.prepare(0.01)
    prim.imitate(T, Y[::-1, ::-1])  # other data: another mixture
    fresh = GMRDMP(formulation="modulated", orientation="geodesic").imitate(T, Y[::-1, ::-1])
    for p in (prim, fresh):
        p.configure(start=Y[0, -1], goal=Y[0, 0])
    for _ in range(50):
        assert np.array_equal(prim.step(dt=0.01).twist, fresh.step(dt=0.01).twist)
