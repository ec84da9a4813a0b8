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
    """Inverse of :func:`gmr_to_arrays`."""
    try:
        per_component, n = (int(v) for v in arrays["gmr_layout"])
        models = [
            GMR(
                GMMParameters(
                    np.asarray(arrays[f"gmm{i}_priors"], dtype=float),
                    np.asarray(arrays[f"gmm{i}_means"], dtype=float),
                    np.asarray(arrays[f"gmm{i}_covariances"], dtype=float),
                )
            )
            for i in range(n)
        ]
    except KeyError as err:
        raise SkillError(f"model arrays lack {err.args[0]!r}") from err
    return PerComponentGMR(models) if per_component else models[0]
