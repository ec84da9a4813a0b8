"""Demonstration preprocessing (METHOD §5): validation, smoothing, phase resampling, rates.

The pipeline the primitives use, per demonstration ``(t_i, y_i)``:

1. :func:`validate_demonstrations` - shapes, count, finite values, increasing time;
2. on pose data, the quaternions sign-flipped into one continuous hemisphere and
   renormalised (:func:`hal.pose.align_hemisphere`, :func:`hal.pose.normalize`: q and -q
   are the same rotation);
3. :func:`smooth` - ``scipy.ndimage.gaussian_filter1d`` along time, sigma in samples;
4. :func:`resample_phase` - onto the normalised phase ``s in [0, 1]`` with a fixed number
   of samples (thesis: 200), so demonstrations of different lengths line up;
5. :func:`finite_difference` - velocities ``v_k = (p_k - p_{k-1}) / dT``, ``v_0 = 0``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from skills.exceptions import SkillError

FloatArray = NDArray[np.float64]

MIN_DEMONSTRATIONS = 2
MIN_SAMPLES = 3


def validate_demonstrations(
    T: FloatArray | Sequence[FloatArray], Y: FloatArray | Sequence[FloatArray]
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Check and normalise ``imitate``'s input into lists of ``(n_i,)`` and ``(n_i, d)``.

    Args:
        T: (n_steps,) sample times in s shared by all demonstrations, or one (n_i,) array per
            demonstration.
        Y: (n_demos, n_steps, n_dims) array, or a sequence of (n_i, n_dims) arrays.

    Raises:
        SkillError: fewer than 2 demonstrations or 3 samples, differing dimensions, NaN or
            inf, times not strictly increasing, or T and Y of different lengths.
    """
    ys = [np.asarray(y, dtype=float) for y in Y]
    if len(ys) < MIN_DEMONSTRATIONS:
        raise SkillError(f"expected at least {MIN_DEMONSTRATIONS} demonstrations, got {len(ys)}")
    t_arr = T if not isinstance(T, np.ndarray) or T.ndim != 1 else None
    ts = (
        [np.asarray(T, dtype=float)] * len(ys)
        if t_arr is None
        else [np.asarray(t, dtype=float) for t in T]
    )
    if len(ts) != len(ys):
        raise SkillError(f"expected {len(ys)} time arrays (one per demonstration), got {len(ts)}")
    n_dims = ys[0].shape[-1] if ys[0].ndim == 2 else None
    for i, (t, y) in enumerate(zip(ts, ys)):
        if y.ndim != 2:
            raise SkillError(
                f"expected demonstration {i} as a (n_steps, n_dims) array, got shape {y.shape}"
            )
        if y.shape[1] != n_dims:
            raise SkillError(
                f"expected every demonstration to have {n_dims} dimensions like the first, "
                f"got {y.shape[1]} in demonstration {i}"
            )
        if t.shape != (len(y),):
            raise SkillError(
                f"expected times of shape ({len(y)},) for demonstration {i}, got {t.shape}"
            )
        if len(y) < MIN_SAMPLES:
            raise SkillError(
                f"expected at least {MIN_SAMPLES} samples in demonstration {i}, got {len(y)}"
            )
        bad = ~np.isfinite(y).all(axis=1) | ~np.isfinite(t)
        if bad.any():
            raise SkillError(
                f"expected finite values, got NaN or inf in demonstration {i} "
                f"at sample {int(np.argmax(bad))}"
            )
        if np.any(np.diff(t) <= 0.0):
            raise SkillError(f"expected strictly increasing times in demonstration {i}")
    return ts, ys


def smooth(y: FloatArray, sigma: float) -> FloatArray:
    """Gaussian smoothing along time of an (n, d) array; ``sigma`` in samples, 0 = none."""
    if sigma <= 0.0:
        return np.array(y, dtype=float)
    # imported here: scipy.ndimage takes ~0.2 s to import, and a run whose skills come
    # from the model cache never smooths
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(np.asarray(y, dtype=float), sigma, axis=0, mode="nearest")


def resample_phase(t: FloatArray, y: FloatArray, n_samples: int = 200) -> FloatArray:
    """Linear resampling of (n, d) samples at times ``t`` onto ``n_samples`` equal phases.

    Returns:
        (n_samples, d) array; row j is the demonstration at phase ``s = j / (n_samples-1)``.
    """
    s = (t - t[0]) / (t[-1] - t[0])
    grid = np.linspace(0.0, 1.0, n_samples)
    return np.column_stack([np.interp(grid, s, y[:, j]) for j in range(y.shape[1])])


def finite_difference(y: FloatArray, dt: float, scheme: str = "backward") -> FloatArray:
    """Time derivative of (n, d) samples spaced ``dt`` s apart.

    ``"backward"`` is METHOD §5 (``v_k = (p_k - p_{k-1}) / dT``, ``v_0 = 0``);
    ``"central"`` is second-order accurate (``numpy.gradient``) and is what the forcing-term
    formulation uses for its accelerations.
    """
    y = np.asarray(y, dtype=float)
    if scheme == "central":
        return np.gradient(y, dt, axis=0)
    v = np.zeros_like(y)
    v[1:] = np.diff(y, axis=0) / dt
    return v


def unwrap_rpy(rpy: FloatArray) -> FloatArray:
    """(n, 3) roll-pitch-yaw angles [rad] without the 2 pi jumps (``numpy.unwrap``)."""
    return np.unwrap(np.asarray(rpy, dtype=float), axis=0)
