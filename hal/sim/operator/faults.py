"""Tracker faults of a Vicon-like system: noise, dropouts, misdetection jumps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackerFaults:
    """What the simulated tracker does wrong.

    Attributes:
        position_noise: standard deviation per axis, m (about 1 mm).
        rotation_noise: RMS angle of the orientation error, rad (a rotation vector with
            ``rotation_noise / sqrt(3)`` standard deviation per axis).
        dropout_rate: dropouts per object per second; each lasts 1 to ``dropout_max``
            frames.
        jump_rate: misdetections per object per second; each lasts 1 to ``jump_max``
            frames and displaces the object by ``jump_size`` m (random direction; at 0.25 m or more
            some element always moves more than the 0.10 m rejection threshold).
        sign_flip_rate: fraction of frames whose quaternion is reported as ``-q``.
        clean_start: frames at the start left untouched (the operator stands still).
    """

    position_noise: float = 0.001
    rotation_noise: float = 0.01
    dropout_rate: float = 0.3
    dropout_max: int = 12
    jump_rate: float = 0.15
    jump_max: int = 4
    jump_size: tuple[float, float] = (0.25, 0.50)
    sign_flip_rate: float = 0.02
    clean_start: int = 10

    @classmethod
    def none(cls) -> TrackerFaults:
        """A perfect tracker (for tests with noise-free data)."""
        return cls(0.0, 0.0, 0.0, 1, 0.0, 1, (0.0, 0.0), 0.0, 0)


def apply_faults(
    poses: FloatArray, faults: TrackerFaults, rate_hz: float, rng: np.random.Generator
) -> FloatArray:
    """A copy of ``poses`` (T, 7) as the faulty tracker reports them (NaN rows: lost)."""
    out = np.array(poses, dtype=float, copy=True)
    n = len(out)
    if faults.position_noise > 0:
        out[:, :3] += rng.normal(0.0, faults.position_noise, (n, 3))
    if faults.rotation_noise > 0:
        noise = Rotation.from_rotvec(rng.normal(0.0, faults.rotation_noise / np.sqrt(3.0), (n, 3)))
        out[:, 3:] = (noise * Rotation.from_quat(out[:, 3:])).as_quat()
    flips = rng.random(n) < faults.sign_flip_rate
    out[flips, 3:] *= -1.0
    c = faults.clean_start
    jumped = np.zeros(n + 1, dtype=bool)  # jumps do not overlap (two could cancel out)
    for _ in range(rng.poisson(faults.jump_rate * n / rate_hz)):
        k = int(rng.integers(c, n)) if n > c else n
        length = int(rng.integers(1, faults.jump_max + 1))
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        size = rng.uniform(*faults.jump_size)
        if jumped[max(k - 1, 0) : k + length + 1].any():
            continue
        jumped[k : k + length] = True
        out[k : k + length, :3] += direction * size
    for _ in range(rng.poisson(faults.dropout_rate * n / rate_hz)):
        k = int(rng.integers(c, n)) if n > c else n
        out[k : k + int(rng.integers(1, faults.dropout_max + 1))] = np.nan
    return out
