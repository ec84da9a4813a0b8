"""Temporal scaling (``execution_time``): both formulations draw the same path in scaled
time, for 1-D and pose skills; the duration reported and the phase follow it."""

from __future__ import annotations

import numpy as np
import pytest

from skills import GMRDMP, SkillError


@pytest.mark.parametrize("formulation", ["forcing", "modulated"])
@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_scaled_execution_time_draws_the_same_path_in_scaled_time(
    demos_1d, formulation: str, factor: float
) -> None:
    T, Y = demos_1d
    prim = GMRDMP(formulation=formulation).imitate(T, Y)
    prim.configure(start=[0.0], goal=[8.0])
    t1, y1 = prim.open_loop(dt=0.01, run_t=2 * prim.tau_)
    prim.configure(start=[0.0], goal=[8.0], execution_time=factor * prim.tau_)
    assert prim.duration == pytest.approx(factor * prim.tau_)
    t2, y2 = prim.open_loop(dt=0.01, run_t=2 * factor * prim.tau_)
    assert t2[-1] == pytest.approx(factor * t1[-1])
    same_phase = np.interp(factor * t1, t2, y2[:, 0])
    # 8 units travelled; the thesis's law unscaled (tau_ set by hand) misses by 1.39
    assert np.abs(same_phase - y1[:, 0]).max() < 0.03
    assert abs(y2[-1, 0] - 8.0) < 1e-2


@pytest.mark.parametrize("formulation", ["forcing", "modulated"])
def test_a_pose_skill_slowed_down_keeps_its_path_and_orientation(
    demos_pose, formulation: str
) -> None:
    T, Y = demos_pose
    prim = GMRDMP(formulation=formulation).imitate(T, Y)
    prim.configure(start=Y[0, 0], goal=Y[0, -1])
    _, y1 = prim.open_loop(dt=0.01, run_t=2 * prim.tau_)
    prim.configure(start=Y[0, 0], goal=Y[0, -1], execution_time=2 * prim.tau_)
    _, y2 = prim.open_loop(dt=0.01, run_t=4 * prim.tau_)
    y2 = y2[::2][: len(y1)]
    assert np.abs(y2[:, :3] - y1[:, :3]).max() < 2e-3  # metres
    dots = np.abs(np.sum(y2[:, 3:] * y1[:, 3:], axis=1))
    assert np.arccos(np.clip(dots, -1, 1)).max() < 0.01  # rad


def test_the_phase_runs_at_the_execution_time(demos_1d) -> None:
    T, Y = demos_1d
    prim = GMRDMP().imitate(T, Y)
    prim.configure(start=[0.0], goal=[8.0], execution_time=4.0)
    out = prim.step(dt=0.01)
    assert out.phase == pytest.approx(0.01 / 4.0)
    prim.execution_time_ = None  # back to the demonstrations' mean
    assert prim.duration == pytest.approx(prim.tau_)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_non_positive_execution_time_is_refused(demos_1d, bad: float) -> None:
    T, Y = demos_1d
    prim = GMRDMP().imitate(T, Y)
    with pytest.raises(SkillError, match="expected execution_time > 0 s, got"):
        prim.configure(execution_time=bad)
