"""Skill contracts: the demonstrated region and distances from it in spreads."""

from __future__ import annotations

import numpy as np
import pytest

from skills import SkillError
from skills.contract import SPREAD_FLOOR_M, SkillContract


def _contract(seed: int = 0, n: int = 14, spread: float = 0.1) -> SkillContract:
    rng = np.random.default_rng(seed)
    times, paths = [], []
    for _ in range(n):
        start = np.array([0.6, -0.3, 0.1]) + rng.uniform(-0.01, 0.01, 3)
        goal = np.array([0.75, -0.4, -0.05]) + np.r_[rng.uniform(-spread, spread), 0.0, 0.0]
        t = np.linspace(0.0, rng.uniform(4.0, 5.0), 50)
        paths.append(np.linspace(start, goal, 50))
        times.append(t)
    return SkillContract.from_demonstrations(times, paths)


def test_a_request_at_the_demonstrations_mean_is_inside() -> None:
    c = _contract()
    d = c.distance(c.starts.mean(axis=0), c.goals.mean(axis=0))
    assert d.start < 1e-9 and d.goal < 1e-9 and d.worst < 1e-9


def test_the_distance_grows_with_the_offset_in_units_of_the_spread() -> None:
    c = _contract()
    mean_goal = c.goals.mean(axis=0)
    sd_x = np.sqrt(c.goals[:, 0].var() + SPREAD_FLOOR_M**2)
    for k in (1.0, 3.0, 6.0):
        d = c.distance(c.starts.mean(axis=0), mean_goal + [k * sd_x, 0.0, 0.0])
        assert d.goal == pytest.approx(k, rel=1e-9)  # the goals vary along x only


def test_an_axis_the_demonstrations_never_varied_counts_in_floors() -> None:
    c = _contract()  # every goal at the same height
    d = c.distance(c.starts.mean(axis=0), c.goals.mean(axis=0) + [0.0, 0.0, 2 * SPREAD_FLOOR_M])
    assert d.goal == pytest.approx(2.0, rel=1e-6)


def test_a_duration_outside_the_demonstrated_ones_is_measured() -> None:
    c = _contract()
    inside = c.distance(c.starts.mean(axis=0), c.goals.mean(axis=0), float(c.durations.mean()))
    assert inside.duration == 0.0
    longer = c.distance(c.starts.mean(axis=0), c.goals.mean(axis=0), float(c.durations.max()) + 2)
    assert longer.duration > 0 and longer.worst == longer.duration


def test_contracts_round_trip_through_plain_data() -> None:
    c = _contract()
    back = SkillContract.from_dict(c.to_dict())
    np.testing.assert_allclose(back.starts, c.starts, atol=1e-9)
    np.testing.assert_allclose(back.goals, c.goals, atol=1e-9)
    np.testing.assert_allclose(back.durations, c.durations, atol=1e-9)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"starts": [[0, 0, 0]], "goals": [[0, 0, 0]]}, "starts, goals, durations"),
        ({"starts": [[0, 0, 0]], "goals": [], "durations": [1.0]}, "as many starts, goals"),
    ],
)
def test_a_malformed_contract_is_a_skill_error(data: dict, match: str) -> None:
    with pytest.raises(SkillError, match=match):
        SkillContract.from_dict(data)
