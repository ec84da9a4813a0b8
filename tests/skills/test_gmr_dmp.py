"""GMRDMP scenarios of METHOD §7 (thesis Fig. 5.8-5.17) on a 1-D motion 0 -> 8, both
formulations, plus gains, the step contract and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills import GMRDMP, SkillError, SkillStep

FORMULATIONS = ["modulated", "forcing"]
TOL = 0.01  # dataset units (extent 8): 1e-3 of the extent is the default tolerance


@pytest.fixture(scope="module", params=FORMULATIONS)
def prim(request: pytest.FixtureRequest, demos_1d) -> GMRDMP:
    T, Y = demos_1d
    return GMRDMP(formulation=request.param, schedule="parabolic").imitate(T, Y)


def _run(prim: GMRDMP, start: float, goal: float) -> tuple[np.ndarray, np.ndarray]:
    prim.configure(start=[start], goal=[goal])
    return prim.open_loop(dt=0.01)


@pytest.mark.parametrize("start", [0.0, 2.0, -3.0, 6.0])
def test_converges_from_new_starts(prim: GMRDMP, start: float) -> None:
    T, Y = _run(prim, start, 8.0)
    assert abs(Y[-1, 0] - 8.0) < TOL
    assert prim.converged()
    assert T[-1] < 5 * prim.tau_


@pytest.mark.parametrize("goal", [8.0, 12.0, 4.0, 20.0])
def test_converges_to_new_goals(prim: GMRDMP, goal: float) -> None:
    _, Y = _run(prim, 0.0, goal)
    assert abs(Y[-1, 0] - goal) < TOL


def test_converges_to_a_goal_opposite_to_the_learned_motion(prim: GMRDMP) -> None:
    _, Y = _run(prim, 0.0, -8.0)
    assert abs(Y[-1, 0] + 8.0) < TOL


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("new_goal", [12.0, 4.0])
def test_goal_changed_online_is_reached(demos_1d, formulation: str, new_goal: float) -> None:
    T, Y = demos_1d
    prim = GMRDMP(formulation=formulation, schedule="exponential").imitate(T, Y)
    prim.configure(start=[0.0], goal=[8.0])
    for _ in range(80):  # 0.8 s of a 2 s motion, then the obstacle appears
        prim.step(dt=0.01)
    prim.set_goal([new_goal])
    out = [prim.step(dt=0.01) for _ in range(400)]
    done = [o.done for o in out]
    assert any(done)
    assert abs(out[done.index(True)].pose[0] - new_goal) < TOL


@pytest.mark.parametrize("schedule", ["linear", "parabolic", "exponential", "second_order", "pd"])
def test_every_schedule_converges(demos_1d, schedule: str) -> None:
    T, Y = demos_1d
    prim = GMRDMP(schedule=schedule).imitate(T, Y)
    _, out = _run(prim, 1.0, 10.0)
    assert abs(out[-1, 0] - 10.0) < TOL


def test_gains_100_20_converge_without_overshoot_and_20_10_do_not_in_time(demos_1d) -> None:
    T, Y = demos_1d
    results = {}
    for kp, kd in ((100.0, 20.0), (20.0, 10.0)):
        prim = GMRDMP(kp=kp, kd=kd).imitate(T, Y)
        prim.configure(start=[0.0], goal=[8.0])
        times, out = prim.open_loop(dt=0.01, run_t=1.25 * prim.tau_)
        results[(kp, kd)] = abs(out[-1, 0] - 8.0)
        # once gamma is 0 (s >= 1) the spring-damper approaches the goal from one side:
        # no oscillation about it (the thesis's "without overshoot", Fig. 5.10)
        err = out[times >= prim.tau_, 0] - 8.0
        assert np.all(np.sign(err) == np.sign(err[0]))
    assert results[(100.0, 20.0)] < TOL
    assert results[(20.0, 10.0)] > TOL


@settings(max_examples=25, deadline=None)
@given(
    start=st.floats(-20.0, 20.0),
    goal=st.floats(-20.0, 20.0),
    formulation=st.sampled_from(FORMULATIONS),
)
def test_primitive_always_converges(demos_1d, start: float, goal: float, formulation: str) -> None:
    T, Y = demos_1d
    prim = _trained(formulation, T, Y)
    prim.configure(start=[start], goal=[goal])
    _, out = prim.open_loop(dt=0.02)
    assert abs(out[-1, 0] - goal) < 0.05


_CACHE: dict[str, GMRDMP] = {}


def _trained(formulation: str, T, Y) -> GMRDMP:
    if formulation not in _CACHE:
        _CACHE[formulation] = GMRDMP(formulation=formulation).imitate(T, Y)
    return _CACHE[formulation]


def test_step_returns_pose_twist_phase_done(prim: GMRDMP) -> None:
    prim.configure(start=[0.0], goal=[8.0])
    out = prim.step(dt=0.01)
    assert isinstance(out, SkillStep)
    assert out.pose.shape == (1,) and out.twist.shape == (1,)
    assert out.phase == pytest.approx(0.01 / prim.tau_)
    assert not out.done


def test_step_with_a_measured_state_continues_from_it(prim: GMRDMP) -> None:
    prim.configure(start=[0.0], goal=[8.0])
    prim.step(dt=0.01)
    out = prim.step(y=[3.0], dt=0.01)
    assert abs(out.pose[0] - 3.0) < 0.5


def test_reset_replays_the_same_motion(prim: GMRDMP) -> None:
    prim.configure(start=[1.0], goal=[8.0])
    a = [prim.step(dt=0.01).pose[0] for _ in range(50)]
    prim.reset()
    b = [prim.step(dt=0.01).pose[0] for _ in range(50)]
    assert a == b


def test_conditional_covariance_is_exposed_per_phase(prim: GMRDMP) -> None:
    cov = prim.conditional_covariance(0.5)
    assert cov.shape == (1, 1) and cov[0, 0] > 0
    mean, covs = prim.predict(np.linspace(0, 1, 5))
    assert mean.shape == (5, 1) and covs.shape == (5, 1, 1)


def test_training_is_deterministic_for_a_seed(demos_1d) -> None:
    T, Y = demos_1d
    a = GMRDMP(random_state=4, n_components=5).imitate(T, Y).to_arrays()
    b = GMRDMP(random_state=4, n_components=5).imitate(T, Y).to_arrays()
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_demonstrations_of_different_lengths_are_accepted(demos_1d) -> None:
    T, Y = demos_1d
    Ts = [T, np.linspace(0, 2.5, 150)]
    Ys = [Y[0], np.interp(np.linspace(0, 1, 150), np.linspace(0, 1, len(T)), Y[1, :, 0])[:, None]]
    prim = GMRDMP(formulation="forcing", n_components=4).imitate(Ts, Ys)
    assert prim.tau_ == pytest.approx(2.25)


def test_per_component_gmr_mode_converges(demos_1d) -> None:
    T, Y = demos_1d
    prim = GMRDMP(gmr_mode="per_component", n_components=5).imitate(T, Y)
    _, out = _run(prim, 0.0, 8.0)
    assert abs(out[-1, 0] - 8.0) < TOL


def test_goal_of_the_wrong_shape_says_what_was_expected(prim: GMRDMP) -> None:
    with pytest.raises(SkillError, match="expected goal with 1 elements, got 3"):
        prim.configure(goal=[1.0, 2.0, 3.0])
    with pytest.raises(SkillError, match="expected a finite start"):
        prim.configure(start=[np.nan])


def test_more_components_than_samples_is_refused(demos_1d) -> None:
    T, Y = demos_1d
    with pytest.raises(SkillError, match=r"number of training samples \(1200\), got 5000"):
        GMRDMP(n_components=5000).imitate(T, Y)


def test_too_few_demonstrations_is_refused(demos_1d) -> None:
    T, Y = demos_1d
    with pytest.raises(SkillError, match="expected at least 2 demonstrations, got 1"):
        GMRDMP().imitate(T, Y[:1])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"schedule": "cubic"}, "unknown schedule 'cubic'; valid schedules: linear, parabolic"),
        ({"formulation": "spline"}, "unknown formulation 'spline'; valid: forcing, modulated"),
        ({"kp": -1.0}, "expected kp > 0, got -1.0"),
        ({"n_components": "many"}, "expected n_components >= 1, 'bic' or 'auto', got 'many'"),
    ],
)
def test_bad_parameters_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(SkillError, match=message):
        GMRDMP(**kwargs)


def test_stepping_an_untrained_skill_is_refused() -> None:
    with pytest.raises(SkillError, match="expected a trained skill"):
        GMRDMP().configure(start=[0.0])
