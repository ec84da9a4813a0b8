"""Gaussian mixture models fitted by EM (METHOD §6).

:func:`fit_gmm` wraps ``sklearn.mixture.GaussianMixture`` (full covariances, seeded,
regularised). Two choices a robotics user would expect and sklearn does not make:

* the data are standardised per column before EM and the parameters mapped back exactly
  afterwards, so ``reg_covar`` is relative to each column's spread (metres, rad/s and the
  unitless phase live side by side);
* the default initialisation splits the samples into K equal slices of the first column
  (the phase), the classic time-based init for GMR: deterministic and free of k-means'
  tendency to cluster by the output with the largest magnitude;
* ``init="kmeans"`` runs EM from ``n_init`` (10) seeded k-means starts and keeps the most
  likely fit (sklearn's ``n_init``), not from one start.

Threads: every fit runs with the native thread pools (OpenMP of scikit-learn's k-means,
BLAS) limited to one thread (:func:`threadpoolctl.threadpool_limits`): the mixtures are
small, and the pools' start-up and synchronisation cost more than they save (a cold
``run-task`` of the pour job twice as fast; the models bit-identical). The environment
variable ``BAXTER_PBD_THREADS`` sets the limit: a whole number of threads, ``0`` for no
limit (the libraries' defaults, e.g. one thread per core).
"""

from __future__ import annotations

import logging
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from skills.exceptions import SkillError

if TYPE_CHECKING:
    from sklearn.mixture import GaussianMixture

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)
#: the environment variable limiting the fits' native threads (0: no limit)
THREADS_ENV = "BAXTER_PBD_THREADS"


def fit_threads() -> int | None:
    """The fits' thread limit from ``BAXTER_PBD_THREADS``: 1 when unset, None for ``0``.

    Raises:
        SkillError: a value that is not a whole number >= 0.
    """
    text = os.environ.get(THREADS_ENV, "").strip()
    if not text:
        return 1
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise SkillError(
            f"{THREADS_ENV}: expected a whole number of threads >= 0 (0: no limit), got {text!r}"
        )
    return n or None


@dataclass(frozen=True)
class GMMParameters:
    """A fitted mixture: ``priors`` (K,), ``means`` (K, D), ``covariances`` (K, D, D).

    Any array-like (lists, tuples) is accepted and stored as float arrays.

    Raises:
        SkillError: shapes that do not fit one another, or NaN/inf.
    """

    priors: FloatArray
    means: FloatArray
    covariances: FloatArray

    def __post_init__(self) -> None:
        priors = np.asarray(self.priors, dtype=float).reshape(-1)
        means = np.asarray(self.means, dtype=float)
        covs = np.asarray(self.covariances, dtype=float)
        k = len(priors)
        if means.ndim != 2 or len(means) != k:
            raise SkillError(
                f"expected means of shape ({k}, D) for {k} priors, got {means.shape}"
            )
        d = means.shape[1]
        if covs.shape != (k, d, d):
            raise SkillError(
                f"expected covariances of shape ({k}, {d}, {d}), got {covs.shape}"
            )
        for name, a in (("priors", priors), ("means", means), ("covariances", covs)):
            if not np.isfinite(a).all():
                raise SkillError(f"expected finite GMM {name}, got NaN or inf")
        object.__setattr__(self, "priors", priors)
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "covariances", covs)

    @property
    def n_components(self) -> int:
        return len(self.priors)


def _fit_one(
    X: FloatArray,
    k: int,
    reg_covar: float,
    random_state: int,
    init: str,
    max_iter: int,
    n_init: int,
) -> tuple[GaussianMixture, float]:
    # imported here: scikit-learn takes ~0.7 s and ~30 MB to import, and a run whose
    # skills come from the model cache never fits a mixture
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_limits

    kwargs: dict[str, object] = {}
    if init == "phase":
        order = np.argsort(X[:, 0], kind="stable")
        chunks = np.array_split(order, k)
        kwargs["means_init"] = np.array([X[c].mean(axis=0) for c in chunks])
        kwargs["weights_init"] = np.array([len(c) for c in chunks], dtype=float) / len(X)
    gm = GaussianMixture(
        n_components=k,
        covariance_type="full",
        reg_covar=reg_covar,
        random_state=random_state,
        max_iter=max_iter,
        init_params="kmeans",
        # the phase init is deterministic: one run; k-means' seeds: the best of n_init
        n_init=1 if init == "phase" else n_init,
        **kwargs,  # type: ignore[arg-type]
    )
    # small (D, D) matrices: the native pools' threads (k-means' OpenMP, BLAS) only add
    # start-up and synchronisation (seconds under load); every pool, not only BLAS
    with warnings.catch_warnings(record=True) as caught, threadpool_limits(fit_threads()):
        warnings.simplefilter("always", ConvergenceWarning)
        gm.fit(X)
    if any(issubclass(w.category, ConvergenceWarning) for w in caught):
        log.warning("EM did not converge in %d iterations (K=%d)", max_iter, k)
    return gm, float(gm.bic(X))


def fit_gmm(
    X: FloatArray,
    n_components: int | str = 8,
    *,
    reg_covar: float = 1e-6,
    random_state: int = 0,
    init: str = "phase",
    max_iter: int = 200,
    bic_range: Sequence[int] = range(2, 16),
    n_init: int = 10,
) -> GMMParameters:
    """Fit a full-covariance GMM to (n_samples, D) data.

    Args:
        X: (n_samples, D) training data, first column the input (phase).
        n_components: K, or ``"bic"`` (or ``"auto"``) to choose K in ``bic_range`` by the Bayesian
            information criterion.
        reg_covar: added to the diagonal of every covariance, relative to each column's
            variance (the data are standardised first).
        random_state: seed of EM's initialisation; same seed, same model.
        init: ``"phase"`` (K equal slices of column 0) or ``"kmeans"``.
        n_init: ``"kmeans"`` only: EM is run from this many k-means initialisations (all
            drawn from ``random_state``) and the one of highest likelihood bound is kept.
            One k-means start lands in a poor local optimum often (gmr's two-line
            regression data: 4 of 10 seeds, MSE 0.29 instead of 0.0033).

    Raises:
        SkillError: K below 1 or above the number of samples, unknown ``init``,
            ``n_init`` below 1.
    """
    X = np.asarray(X, dtype=float)
    if init not in ("phase", "kmeans"):
        raise SkillError(f"unknown GMM init {init!r}; valid: kmeans, phase")
    if isinstance(n_init, bool) or not isinstance(n_init, int) or n_init < 1:
        raise SkillError(f"expected n_init as a whole number >= 1, got {n_init!r}")
    if isinstance(n_components, str):
        if n_components not in ("bic", "auto"):
            raise SkillError(
                f"expected n_components as an integer, 'bic' or 'auto', got {n_components!r}"
            )
        candidates = [k for k in bic_range if 1 <= k <= len(X)]
    else:
        candidates = [int(n_components)]
    for k in candidates:
        if k < 1 or k > len(X):
            raise SkillError(
                f"expected n_components between 1 and the number of training samples "
                f"({len(X)}), got {k}"
            )
    offset = X.mean(axis=0)
    scale = X.std(axis=0)
    scale[scale < 1e-12] = 1.0
    Xs = (X - offset) / scale
    best: GaussianMixture | None = None
    best_bic = np.inf
    for k in candidates:
        gm, bic = _fit_one(Xs, k, reg_covar, random_state, init, max_iter, n_init)
        if bic < best_bic:
            best, best_bic = gm, bic
    assert best is not None
    means = best.means_ * scale + offset
    covs = best.covariances_ * np.outer(scale, scale)[None]
    return GMMParameters(np.array(best.weights_), means, covs)
