"""GMM fitting: seeded determinism, BIC, bad K."""

from __future__ import annotations

import numpy as np
import pytest

from skills.exceptions import SkillError
from skills.gmm import fit_gmm


def _data(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = rng.uniform(0, 1, 300)
    return np.column_stack([s, np.sin(4 * s) + 0.05 * rng.standard_normal(300)])


@pytest.mark.parametrize("init", ["phase", "kmeans"])
def test_same_seed_gives_identical_parameters(init: str) -> None:
    a = fit_gmm(_data(), 5, random_state=3, init=init)
    b = fit_gmm(_data(), 5, random_state=3, init=init)
    for x, y in zip((a.priors, a.means, a.covariances), (b.priors, b.means, b.covariances)):
        np.testing.assert_array_equal(x, y)


def test_bic_picks_a_number_of_components_in_range() -> None:
    p = fit_gmm(_data(), "bic", bic_range=range(1, 7))
    assert 2 <= p.n_components <= 6
    assert p.priors.sum() == pytest.approx(1.0)


def test_more_components_than_samples_is_refused() -> None:
    with pytest.raises(SkillError, match=r"expected n_components between 1 and .*\(300\), got 301"):
        fit_gmm(_data(), 301)


def test_unknown_init_lists_the_valid_ones() -> None:
    with pytest.raises(SkillError, match="valid: kmeans, phase"):
        fit_gmm(_data(), 3, init="random")


def _two_lines() -> np.ndarray:
    """The gmr library's regression test data: y = 3x + 1 then y = -3x + 7, noise 0.01."""
    rng = np.random.RandomState(0)
    x = np.linspace(0.0, 2.0, 200)[:, None]
    y = np.vstack((3 * x[:100] + 1, -3 * x[100:] + 7)) + 0.01 * rng.randn(200, 1)
    return np.hstack((x, y))


@pytest.mark.parametrize("seed", range(10))
def test_kmeans_init_finds_the_two_lines_for_every_seed(seed: int) -> None:
    from skills.gmr import GMR

    X = _two_lines()
    p = fit_gmm(X, 2, init="kmeans", random_state=seed)
    pred = GMR(p).predict(X[:, 0])
    assert np.mean((X[:, 1:] - pred) ** 2) < 0.01  # gmr's own bound; one k-means start: 0.29
    np.testing.assert_allclose(np.sort(p.means[:, 0]), [0.5, 1.5], atol=0.02)


def test_a_non_positive_number_of_initialisations_is_refused() -> None:
    with pytest.raises(SkillError, match="expected n_init as a whole number >= 1, got 0"):
        fit_gmm(_data(), 3, init="kmeans", n_init=0)
