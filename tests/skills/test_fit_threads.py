"""The fits' native thread pools: limited to one thread by default (BAXTER_PBD_THREADS),
with models bit-identical to the unlimited ones."""

from __future__ import annotations

import numpy as np
import pytest

from skills import GMRDMP, SkillError, fit_gmm
from skills.gmm import THREADS_ENV, fit_threads


def _pools_during_fits(monkeypatch: pytest.MonkeyPatch) -> list[list[tuple[str, int]]]:
    """Records every native pool's thread count at the start of each EM fit."""
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_info

    seen: list[list[tuple[str, int]]] = []
    real = GaussianMixture.fit

    def spy(self: GaussianMixture, X: np.ndarray, y: object = None) -> GaussianMixture:
        seen.append([(p["user_api"], p["num_threads"]) for p in threadpool_info()])
        return real(self, X, y)

    monkeypatch.setattr(GaussianMixture, "fit", spy)
    return seen


def _data() -> np.ndarray:
    rng = np.random.default_rng(3)
    s = np.repeat(np.linspace(0.0, 1.0, 200), 4)
    return np.column_stack([s, np.sin(6 * s) + 0.05 * rng.standard_normal(len(s)), s**2])


@pytest.mark.parametrize(("value", "threads"), [(None, 1), ("3", 3)])
def test_every_native_pool_is_limited_during_a_fit(
    value: str | None, threads: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    if value is None:
        monkeypatch.delenv(THREADS_ENV, raising=False)
    else:
        monkeypatch.setenv(THREADS_ENV, value)
    seen = _pools_during_fits(monkeypatch)
    fit_gmm(_data(), 5)
    assert len(seen) == 1 and seen[0], "no native pool seen"
    assert {n for _, n in seen[0]} == {threads}, seen


def test_the_limit_is_lifted_by_zero_and_a_bad_value_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(THREADS_ENV, "0")
    assert fit_threads() is None
    monkeypatch.setenv(THREADS_ENV, "two")
    with pytest.raises(
        SkillError,
        match=r"BAXTER_PBD_THREADS: expected a whole number of threads >= 0 \(0: no limit\), "
        r"got 'two'",
    ):
        fit_gmm(_data(), 3)


@pytest.mark.parametrize("n_components", [5, "bic"])
def test_limited_and_unlimited_fits_are_bit_identical(
    n_components: int | str, monkeypatch: pytest.MonkeyPatch
) -> None:
    X = _data()
    monkeypatch.delenv(THREADS_ENV, raising=False)
    limited = fit_gmm(X, n_components, bic_range=range(2, 8))
    monkeypatch.setenv(THREADS_ENV, "0")
    unlimited = fit_gmm(X, n_components, bic_range=range(2, 8))
    for name in ("priors", "means", "covariances"):
        np.testing.assert_array_equal(getattr(limited, name), getattr(unlimited, name))


def test_a_skill_trained_with_and_without_the_limit_is_bit_identical(
    demos_pose: tuple[np.ndarray, np.ndarray], monkeypatch: pytest.MonkeyPatch
) -> None:
    T, Y = demos_pose
    monkeypatch.delenv(THREADS_ENV, raising=False)
    limited = GMRDMP(n_components=6).imitate(T, Y).to_arrays()
    monkeypatch.setenv(THREADS_ENV, "0")
    unlimited = GMRDMP(n_components=6).imitate(T, Y).to_arrays()
    assert limited.keys() == unlimited.keys()
    for k, v in limited.items():
        np.testing.assert_array_equal(v, unlimited[k])
