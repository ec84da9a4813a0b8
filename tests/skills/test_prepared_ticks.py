"""The control loop's step of a pose skill: its tabulated ticks and its float state."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from skills import GMRDMP, SkillStep


def _pair(
    demos_pose: tuple[np.ndarray, np.ndarray], schedule: str = "parabolic"
) -> tuple[GMRDMP, GMRDMP]:
    T, Y = demos_pose
    return (
        GMRDMP(formulation="modulated", orientation="geodesic", schedule=schedule).imitate(T, Y),
        GMRDMP(formulation="modulated", orientation="geodesic", schedule=schedule).imitate(T, Y),
    )


@pytest.mark.parametrize(
    "schedule, execution_time",
    [("parabolic", None), ("parabolic", 2.25), ("second_order", 2.25), ("exponential", 1.7)],
)
def test_a_tabulated_tick_is_the_per_tick_one_bit_for_bit_given_the_same_term(
    demos_pose, schedule: str, execution_time: float | None
) -> None:
    # the table's GMR terms are one batch query (equal to ~1e-15); the plain skill's
    # mixture answers the table's terms, so whatever differs is the table's weights
    _, Y = demos_pose
    tabled, plain = _pair(demos_pose, schedule)
    dt = 0.01
    for prim in (tabled, plain):
        prim.execution_time_ = execution_time
    tabled.prepare(dt)
    tau = tabled.execution_time_
    rate = tabled.tau_ / tau
    phases = [(t + dt) / tau for t in tabled._terms]
    assert len(phases) >= int(tau / dt)
    model = plain.model_
    assert model is not None
    terms = dict(zip(phases, model.predict(np.array(phases))))  # the table's batch query
    # the weights: the blend at the tick's start, and at the time after it less dt
    for t, (gam, c, *_, c_w, _, _, _) in tabled._terms.items():
        assert (gam, c) == (tabled._blend(t / tau, rate), 1.0 - gam)
        assert c_w == 1.0 - tabled._blend(((t + dt) - dt) / tau, rate)
    if schedule == "second_order":  # where the two phases' gammas differ, at a few ticks
        assert any(c_w != c for _, c, *_, c_w, _, _, _ in tabled._terms.values())
    asked: list[float] = []

    def from_table(z: float) -> Any:
        asked.append(z)
        return np.array(terms[z])

    model.predict_one = from_table  # type: ignore[method-assign]
    for prim in (tabled, plain):
        prim.configure(start=Y[0, 0], goal=Y[0, -1])
    for k in range(int(2 * tau / dt)):
        if k == 40:  # a new goal mid-motion: the tabulated part does not depend on it
            tabled.set_goal(Y[1, -1])
            plain.set_goal(Y[1, -1])
        a, b = tabled.step(dt=dt), plain.step(dt=dt)
        assert np.array_equal(a.pose, b.pose) and np.array_equal(a.twist, b.twist)
        assert (a.phase, a.done) == (b.phase, b.done)
    assert len(asked) == len(terms)  # the plain skill asked every tabulated tick's term


def test_the_float_step_with_measured_poses_gives_the_array_steps_numbers(demos_pose) -> None:
    _, Y = demos_pose
    fast, slow = _pair(demos_pose)
    rng = np.random.default_rng(3)
    for prim in (fast, slow):
        prim.configure(start=Y[0, 0], goal=Y[0, -1])
    for k in range(300):
        y = None
        if k % 7 == 3:  # a measured pose now and then, near the skill's own
            y = fast.state() + np.r_[rng.normal(0.0, 1e-3, 3), 0.0, 0.0, 0.0, 0.0]
        a = fast.step(y=y, dt=0.01)  # the float step
        if y is not None:  # what step(y=...) does before the tick
            slow._x, slow._q = slow._split(y, "y")
        b = slow._step_arrays(0.01)  # the generic numpy path
        assert np.array_equal(a.pose, b.pose) and np.array_equal(a.twist, b.twist)
        assert (a.phase, a.done) == (b.phase, b.done)
        if k % 50 == 0:  # reading the state between float steps changes nothing
            assert np.array_equal(fast.state(), slow.state())
            assert fast.converged() == slow.converged()


def test_a_skill_step_is_immutable(demos_pose) -> None:
    _, Y = demos_pose
    prim, _ = _pair(demos_pose)
    prim.configure(start=Y[0, 0], goal=Y[0, -1])
    out = prim.step(dt=0.01)
    assert isinstance(out, SkillStep)
    with pytest.raises(AttributeError):
        out.phase = 2.0  # type: ignore[misc]
