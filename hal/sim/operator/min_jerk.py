"""Minimum-jerk profiles (Flash and Hogan): the shape of human point-to-point motions."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def min_jerk(s: FloatArray) -> FloatArray:
    """``10 s^3 - 15 s^4 + 6 s^5`` for phase ``s`` (clipped to [0, 1]): 0 -> 1 at rest."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def segments(
    t: FloatArray,
    knots: FloatArray,
    durations: list[float],
    holds: list[float],
    arrive: list[FloatArray] | None = None,
) -> FloatArray:
    """Piecewise minimum-jerk path through ``knots`` (K, D), sampled at times ``t`` (T,) s.

    Before segment i the path holds ``knots[i]`` for ``holds[i]`` s, then moves to
    ``knots[i + 1]`` in ``durations[i]`` s; after the last segment it holds the last knot.
    ``arrive[i]`` (D,) in (0, 1] (default all 1) makes coordinate d of segment i arrive
    after that fraction of its duration (a hand that rises first: ``z`` at 0.6).
    Returns (T, D).
    """
    knots = np.asarray(knots, dtype=float)
    out = np.repeat(knots[:1], len(t), axis=0)
    ones = np.ones(knots.shape[1])
    start = 0.0
    for i, (dur, hold) in enumerate(zip(durations, holds)):
        start += hold
        frac = ones if arrive is None else arrive[i]
        s = min_jerk(((t - start) / dur)[:, None] / frac[None, :])
        after = t >= start
        out[after] = knots[i] + s[after] * (knots[i + 1] - knots[i])
        start += dur
    return out
