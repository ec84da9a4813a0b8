"""GMR: equal to the gmr library, covariance against a hand conditioning, fast path."""

from __future__ import annotations

import numpy as np
import pytest
from gmr import GMM
from scipy.stats import multivariate_normal

from skills.exceptions import SkillError
from skills.gmm import GMMParameters, fit_gmm
from skills.gmr import GMR, PerComponentGMR


@pytest.fixture(scope="module")
def params() -> GMMParameters:
    rng = np.random.default_rng(0)
    s = np.tile(np.linspace(0, 1, 150), 5)
    Y = np.sin(2 * np.pi * s[:, None] + np.arange(6) * 0.5) + 0.05 * rng.standard_normal(
        (len(s), 6)
    )
    return fit_gmm(np.column_stack([s, Y]), 8, random_state=0)


def test_batch_and_single_predictions_equal_gmr_library(params: GMMParameters) -> None:
    ours = GMR(params)
    ref = GMM(8, priors=params.priors, means=params.means, covariances=params.covariances)
    Z = np.linspace(-0.3, 1.3, 97)
    expected = ref.predict([0], Z[:, None])
    np.testing.assert_allclose(ours.predict(Z), expected, atol=1e-9, rtol=0)
    for z, e in zip(Z, expected):
        np.testing.assert_allclose(ours.predict_one(float(z)), e, atol=1e-9, rtol=0)


def test_two_dimensional_input_equals_gmr_library(params: GMMParameters) -> None:
    ours = GMR(params, n_inputs=2)
    ref = GMM(8, priors=params.priors, means=params.means, covariances=params.covariances)
    Z = np.column_stack([np.linspace(0, 1, 20), np.linspace(-1, 1, 20)])
    np.testing.assert_allclose(ours.predict(Z), ref.predict([0, 1], Z), atol=1e-9, rtol=0)


def test_conditional_covariance_equals_conditioning_the_joint_gaussians_by_hand(
    params: GMMParameters,
) -> None:
    z = 0.42
    mean, cov = GMR(params).predict_with_covariance(np.array([z]))
    h, means, covs = [], [], []
    for k in range(params.n_components):
        mu, S = params.means[k], params.covariances[k]
        h.append(params.priors[k] * multivariate_normal.pdf(z, mu[0], S[0, 0]))
        means.append(mu[1:] + S[1:, 0] / S[0, 0] * (z - mu[0]))
        covs.append(S[1:, 1:] - np.outer(S[1:, 0], S[0, 1:]) / S[0, 0])
    w = np.array(h) / np.sum(h)
    m = sum(wk * mk for wk, mk in zip(w, means))
    c = sum(wk * (ck + np.outer(mk, mk)) for wk, ck, mk in zip(w, covs, means)) - np.outer(m, m)
    np.testing.assert_allclose(mean[0], m, atol=1e-10)
    np.testing.assert_allclose(cov[0], c, atol=1e-10)


def test_weights_stay_finite_far_from_every_component(params: GMMParameters) -> None:
    out = GMR(params).predict_one(1e4)
    assert np.isfinite(out).all()


def test_per_component_mode_equals_one_gmr_library_model_per_output(
    params: GMMParameters,
) -> None:
    rng = np.random.default_rng(1)
    s = rng.uniform(0, 1, 400)
    data = np.column_stack([s, np.sin(3 * s), np.cos(2 * s)])
    parts = [fit_gmm(data[:, [0, j]], 4, random_state=0) for j in (1, 2)]
    model = PerComponentGMR([GMR(p) for p in parts])
    Z = np.linspace(0, 1, 11)
    expected = np.hstack(
        [GMM(4, priors=p.priors, means=p.means, covariances=p.covariances).predict([0], Z[:, None])
         for p in parts]
    )
    np.testing.assert_allclose(model.predict(Z), expected, atol=1e-9)
    np.testing.assert_allclose(model.predict_one(0.3), model.predict(np.array([0.3]))[0])
    assert model.predict_with_covariance(Z)[1].shape == (11, 2, 2)


def test_gmr_rejects_a_model_without_outputs(params: GMMParameters) -> None:
    with pytest.raises(SkillError, match="expected n_inputs between 1 and 6, got 7"):
        GMR(params, n_inputs=7)


def test_parameters_given_as_lists_are_stored_as_arrays() -> None:
    p = GMMParameters([0.5, 0.5], [[0.0, 1.0], [1.0, 2.0]],
                      [[[1.0, 0.2], [0.2, 1.0]], [[1.0, 0.0], [0.0, 1.0]]])
    assert isinstance(p.priors, np.ndarray) and p.means.shape == (2, 2)
    assert p.n_components == 2
    assert np.isfinite(GMR(p).predict(np.array([0.3]))).all()


def test_parameters_of_mismatched_shapes_are_refused() -> None:
    expected = r"expected covariances of shape \(2, 2, 2\), got \(2, 3, 3\)"
    with pytest.raises(SkillError, match=expected):
        GMMParameters([0.5, 0.5], [[0.0, 1.0], [1.0, 2.0]], np.zeros((2, 3, 3)))


@pytest.mark.parametrize(
    ("means", "covs", "n_inputs", "Z"),
    [
        (  # one component over a single input value: S_zz = 0
            [[0.0, 1.0], [1.0, 2.0]],
            [[[0.0, 0.0], [0.0, 1.0]], [[1.0, 0.5], [0.5, 1.0]]],
            1,
            np.array([[0.0], [0.5], [1.0]]),
        ),
        (  # two inputs that are one: a rank-1 S_zz
            [[0.0, 0.0, 1.0], [1.0, 1.0, -1.0]],
            [[[1.0, 1.0, 0.5], [1.0, 1.0, 0.5], [0.5, 0.5, 1.0]], np.eye(3)],
            2,
            np.array([[0.2, 0.2], [0.5, 0.7], [1.0, 1.0]]),
        ),
    ],
)
def test_a_singular_input_covariance_gives_the_gmr_librarys_finite_answer(
    means: list, covs: list, n_inputs: int, Z: np.ndarray
) -> None:
    p = GMMParameters([0.5, 0.5], means, covs)
    ours = GMR(p, n_inputs=n_inputs)
    ref = GMM(2, priors=p.priors, means=p.means, covariances=p.covariances)
    expected = ref.predict(list(range(n_inputs)), Z)
    np.testing.assert_allclose(ours.predict(Z), expected, atol=1e-9)
    mean, cov = ours.predict_with_covariance(Z)
    assert np.isfinite(mean).all() and np.isfinite(cov).all()
    if n_inputs == 1:
        for z, e in zip(Z[:, 0], expected):
            np.testing.assert_allclose(ours.predict_one(float(z)), e, atol=1e-9)
