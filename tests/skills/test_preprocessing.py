"""Preprocessing: rates, smoothing, phase resampling, input validation."""

from __future__ import annotations

import numpy as np
import pytest

from skills.exceptions import SkillError
from skills.preprocessing import (
    finite_difference,
    resample_phase,
    smooth,
    unwrap_rpy,
    validate_demonstrations,
)


def test_backward_difference_starts_at_zero_velocity() -> None:
    y = np.array([[0.0], [0.02], [0.06]])
    np.testing.assert_allclose(finite_difference(y, 0.02), [[0.0], [1.0], [2.0]])


def test_central_difference_is_exact_for_a_parabola() -> None:
    t = np.linspace(0, 1, 11)
    v = finite_difference((t**2)[:, None], 0.1, "central")
    np.testing.assert_allclose(v[1:-1, 0], 2 * t[1:-1])


def test_smoothing_reduces_noise_and_zero_sigma_is_identity() -> None:
    rng = np.random.default_rng(0)
    y = rng.standard_normal((500, 2))
    assert smooth(y, 3.0).std() < 0.5 * y.std()
    np.testing.assert_array_equal(smooth(y, 0.0), y)


def test_demonstrations_of_different_lengths_resample_to_the_same_phase_grid() -> None:
    a = resample_phase(np.linspace(0, 1, 50), np.linspace(0, 2, 50)[:, None], 200)
    b = resample_phase(np.linspace(0, 3, 300), np.linspace(0, 2, 300)[:, None], 200)
    assert a.shape == b.shape == (200, 1)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_rpy_jumps_of_two_pi_are_removed() -> None:
    yaw = np.array([3.0, 3.1, -3.1, -3.0])
    out = unwrap_rpy(np.column_stack([np.zeros(4), np.zeros(4), yaw]))
    assert np.all(np.diff(out[:, 2]) > 0)


T = np.linspace(0, 1, 10)


@pytest.mark.parametrize(
    ("Y", "message"),
    [
        ([np.zeros((10, 2))], "expected at least 2 demonstrations, got 1"),
        ([np.zeros((10, 2)), np.zeros((10, 3))],
         "expected every demonstration to have 2 dimensions like the first, got 3 in "
         "demonstration 1"),
        ([np.zeros((10, 2)), np.full((10, 2), np.nan)],
         "expected finite values, got NaN or inf in demonstration 1 at sample 0"),
        ([np.zeros((10, 2)), np.full((10, 2), np.inf)], "got NaN or inf"),
        ([np.zeros((10, 2)), np.zeros(10)], r"expected demonstration 1 as a \(n_steps, n_dims\)"),
        ([np.zeros((10, 2)), np.zeros((9, 2))], r"expected times of shape \(9,\)"),
    ],
)
def test_bad_demonstrations_are_refused_with_what_was_expected(Y: list, message: str) -> None:
    with pytest.raises(SkillError, match=message):
        validate_demonstrations(T, Y)


def test_per_demonstration_times_must_increase() -> None:
    with pytest.raises(SkillError, match="expected strictly increasing times in demonstration 0"):
        validate_demonstrations([T[::-1], T], [np.zeros((10, 1))] * 2)
