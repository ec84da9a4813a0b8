"""GMR models as named float arrays, for NPZ files (``allow_pickle=False`` round trip)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from skills.exceptions import SkillError
from skills.gmm import GMMParameters
from skills.gmr import GMR, PerComponentGMR

FloatArray = NDArray[np.float64]


def gmr_to_arrays(model: GMR | PerComponentGMR) -> dict[str, FloatArray]:
    """``gmm{i}_priors`` (K,), ``gmm{i}_means`` (K, D), ``gmm{i}_covariances`` (K, D, D),
    one ``i`` per model (one for the joint GMR, one per output otherwise), plus
    ``gmr_layout = [per_component, n_models]``."""
    models = model.models if isinstance(model, PerComponentGMR) else [model]
    out: dict[str, FloatArray] = {
        "gmr_layout": np.array([float(isinstance(model, PerComponentGMR)), len(models)])
    }
    for i, m in enumerate(models):
        out[f"gmm{i}_priors"] = m.gmm.priors
        out[f"gmm{i}_means"] = m.gmm.means
        out[f"gmm{i}_covariances"] = m.gmm.covariances
    return out


def gmr_from_arrays(arrays: dict[str, FloatArray]) -> GMR | PerComponentGMR:
    """Inverse of :func:`gmr_to_arrays`.

    Raises:
        SkillError: a missing array, a layout that is not ``[0 or 1, n >= 1]``, shapes that
            do not agree (K, D), priors that are not a distribution, NaN or inf.
    """
    layout = _get(arrays, "gmr_layout")
    if (
        layout.shape != (2,)
        or layout[0] not in (0.0, 1.0)
        or not (layout[1] == int(layout[1]) >= 1)
    ):
        raise SkillError(f"expected gmr_layout [0 or 1, n_models >= 1], got {layout.tolist()}")
    per_component, n = bool(layout[0]), int(layout[1])
    models = []
    for i in range(n):
        priors = _get(arrays, f"gmm{i}_priors")
        means = _get(arrays, f"gmm{i}_means")
        covs = _get(arrays, f"gmm{i}_covariances")
        k = len(priors)
        d = means.shape[1] if means.ndim == 2 else -1
        if priors.ndim != 1 or k < 1 or means.shape != (k, d) or covs.shape != (k, d, d):
            raise SkillError(
                f"expected gmm{i} arrays of shapes (K,), (K, D), (K, D, D), got "
                f"{priors.shape}, {means.shape}, {covs.shape}"
            )
        if d < 2 or (per_component and d != 2):
            raise SkillError(f"expected gmm{i} over [phase, outputs], got D = {d}")
        if np.any(priors < 0.0) or not np.isclose(priors.sum(), 1.0, atol=1e-6):
            raise SkillError(f"expected gmm{i}_priors >= 0 summing to 1, got {priors.tolist()}")
        models.append(GMR(GMMParameters(priors, means, covs)))
    return PerComponentGMR(models) if per_component else _only(models)


def _get(arrays: dict[str, FloatArray], name: str) -> FloatArray:
    if name not in arrays:
        raise SkillError(f"model arrays lack {name!r}")
    a = np.asarray(arrays[name], dtype=float)
    if not np.isfinite(a).all():
        raise SkillError(f"model array {name!r} holds NaN or inf")
    return a


def _only(models: list[GMR]) -> GMR:
    if len(models) != 1:
        raise SkillError(f"expected one mixture for the joint GMR, got {len(models)}")
    return models[0]
