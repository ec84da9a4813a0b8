"""Gaussian mixture regression written for a control loop (METHOD §6).

``x(z) = sum_k h_k(z) (mu_x,k + S_xz,k S_zz,k^-1 (z - mu_z,k))`` with
``h_k(z) ∝ pi_k N(z; mu_z,k, S_zz,k)`` (the priors are ``pi_k``: METHOD erratum).

Everything that does not depend on the query is computed once in the constructor: the
regression gains ``S_xz S_zz^-1``, offsets, the log normalisers ``log pi_k - log|2 pi S_zz|/2``
and the per-component conditional covariances. For a one-dimensional input (the phase),
``S_zz^-1`` is a scalar per component and :meth:`GMR.predict_one` is a handful of
vectorised numpy operations over (K,) and (K, D) arrays - about 50 times faster than the
``gmr`` library for one query. Weights are normalised in log space (log-sum-exp), so a query
far from every component still gets finite weights. A singular input covariance (a
component over one input value) gives finite predictions, as in the gmr library: the
gains use the pseudo-inverse, the weights the covariance regularised by ``1e-3 I``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from skills.exceptions import SkillError
from skills.gmm import GMMParameters

FloatArray = NDArray[np.float64]
#: added to the diagonal of a singular input covariance for the weights (the gmr library's
#: fallback), in the input's units squared
SINGULAR_REGULARISATION = 1e-3


def _positive_definite(cov: FloatArray) -> FloatArray:
    """``cov`` (n, n) if Cholesky accepts it, else ``cov + 1e-3 I`` (as the gmr library)."""
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return cov + SINGULAR_REGULARISATION * np.eye(len(cov))  # type: ignore[no-any-return]
    return cov


class GMR:
    """Regression of the outputs on the first ``n_inputs`` columns of a GMM.

    Args:
        gmm: fitted mixture over ``[inputs, outputs]``, D = n_inputs + n_outputs.
        n_inputs: number of leading input columns (1 for phase -> outputs).
    """

    def __init__(self, gmm: GMMParameters, n_inputs: int = 1) -> None:
        means, covs, priors = gmm.means, gmm.covariances, gmm.priors
        d = means.shape[1]
        if not 1 <= n_inputs < d:
            raise SkillError(f"expected n_inputs between 1 and {d - 1}, got {n_inputs}")
        self.gmm = gmm
        self.n_inputs = n_inputs
        self.n_outputs = d - n_inputs
        i = slice(0, n_inputs)
        o = slice(n_inputs, d)
        self._mu_z = means[:, i]  # (K, nin)
        s_zz = covs[:, i, i]
        s_xz = covs[:, o, i]
        # the regression gains by the pseudo-inverse (finite for a singular S_zz, the
        # inverse otherwise); the weights by S_zz, regularised where it is singular
        pinv_zz = np.linalg.pinv(s_zz, hermitian=True)  # (K, nin, nin)
        self._gain = s_xz @ pinv_zz  # (K, nout, nin)
        self._offset = means[:, o] - np.einsum("koi,ki->ko", self._gain, self._mu_z)
        dens_zz = np.array([_positive_definite(c) for c in s_zz])
        self._inv_zz = np.linalg.inv(dens_zz)  # (K, nin, nin)
        _, logdet = np.linalg.slogdet(2.0 * np.pi * dens_zz)
        with np.errstate(divide="ignore"):
            self._logc = np.log(priors) - 0.5 * logdet  # (K,)
        self._cond_cov = covs[:, o, o] - self._gain @ np.swapaxes(s_xz, 1, 2)  # (K, no, no)
        # scalar-input fast path
        self._mu_z1 = self._mu_z[:, 0].copy()
        self._half_inv1 = 0.5 * self._inv_zz[:, 0, 0].copy()
        self._gain1 = self._gain[:, :, 0].copy()
        self._terms1 = list(
            zip(self._logc.tolist(), self._half_inv1.tolist(), self._mu_z1.tolist())
        )

    def weights(self, Z: FloatArray) -> FloatArray:
        """(n,) or (n, n_inputs) queries -> (n, K) responsibilities ``h_k``."""
        Z = np.asarray(Z, dtype=float).reshape(-1, self.n_inputs)
        dz = Z[:, None, :] - self._mu_z[None]  # (n, K, nin)
        maha = np.einsum("nki,kij,nkj->nk", dz, self._inv_zz, dz)
        logw = self._logc[None] - 0.5 * maha
        logw -= logw.max(axis=1, keepdims=True)
        w = np.exp(logw)
        return w / w.sum(axis=1, keepdims=True)

    def predict(self, Z: FloatArray) -> FloatArray:
        """Batch prediction: (n,) or (n, n_inputs) queries -> (n, n_outputs) means."""
        Z = np.asarray(Z, dtype=float).reshape(-1, self.n_inputs)
        h = self.weights(Z)
        comp = self._offset[None] + np.einsum("koi,ni->nko", self._gain, Z)
        return np.einsum("nk,nko->no", h, comp)

    def predict_one(self, z: float) -> FloatArray:
        """One scalar query (1-D input only) -> (n_outputs,) mean; the control-loop path.

        The K log-weights and their exponentials on plain floats (K is small: a list beats
        numpy's per-call cost), then one product with the components' means at ``z``;
        within 1e-15 of the array formula (:meth:`predict`), usually equal to the bit.
        """
        logw = [c - h * (z - u) * (z - u) for c, h, u in self._terms1]
        top = max(logw)
        exp = math.exp
        w = [exp(v - top) for v in logw]
        return np.dot(w, self._offset + z * self._gain1) / sum(w)  # type: ignore[no-any-return]

    def predict_with_covariance(self, Z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Means (n, n_outputs) and conditional covariances (n, n_outputs, n_outputs).

        The covariance is that of the conditional mixture ``p(x | z)`` (law of total
        variance): ``sum_k h_k (S_k + m_k m_k^T) - m m^T``, with ``S_k`` the k-th
        component's conditional covariance and ``m_k`` its conditional mean.
        """
        Z = np.asarray(Z, dtype=float).reshape(-1, self.n_inputs)
        h = self.weights(Z)
        comp = self._offset[None] + np.einsum("koi,ni->nko", self._gain, Z)
        mean = np.einsum("nk,nko->no", h, comp)
        second = np.einsum("nk,kab->nab", h, self._cond_cov) + np.einsum(
            "nk,nka,nkb->nab", h, comp, comp
        )
        return mean, second - np.einsum("na,nb->nab", mean, mean)


class PerComponentGMR:
    """The thesis's variant: one independent GMR per output component, outputs stacked.

    Loses the correlations between outputs and evaluates D sets of weights per query; kept
    for comparison with the joint model (:class:`GMR` with several outputs).
    """

    def __init__(self, models: list[GMR]) -> None:
        if any(m.n_inputs != 1 or m.n_outputs != 1 for m in models):
            raise SkillError("expected one-input, one-output GMRs for the per-component mode")
        self.models = models
        self.n_inputs = 1
        self.n_outputs = len(models)

    def predict(self, Z: FloatArray) -> FloatArray:
        """(n,) phases -> (n, D) means."""
        return np.hstack([m.predict(Z) for m in self.models])

    def predict_one(self, z: float) -> FloatArray:
        """One phase -> (D,) mean."""
        return np.concatenate([m.predict_one(z) for m in self.models])

    def predict_with_covariance(self, Z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Means (n, D) and diagonal covariances (n, D, D): the components are independent."""
        parts = [m.predict_with_covariance(Z) for m in self.models]
        mean = np.hstack([p[0] for p in parts])
        var = np.concatenate([p[1][:, 0, :] for p in parts], axis=1)
        cov = np.zeros((len(mean), mean.shape[1], mean.shape[1]))
        idx = np.arange(mean.shape[1])
        cov[:, idx, idx] = var
        return mean, cov
