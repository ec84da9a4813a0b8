"""Shared demonstrations for the skills tests: small, synthetic, seeded."""

from __future__ import annotations

import numpy as np
import pytest

from hal.pose import from_rotvec


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def one_d_demos(n_demos: int = 6, n: int = 200, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """1-D motions 0 -> 8 over 2 s with a bump, like the thesis's Fig. 5.8-5.17 example."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, n)
    s = t / t[-1]
    Y = []
    for _ in range(n_demos):
        amp = rng.uniform(0.8, 1.2)
        bump = amp * np.sin(np.pi * s) ** 2 * (1.0 - s)
        y = 8.0 * minimum_jerk(s) + bump + 0.01 * rng.standard_normal(n)
        y[0], y[-1] = 0.0, 8.0
        Y.append(y[:, None])
    return t, np.stack(Y)


def pose_demos(n_demos: int = 6, n: int = 120, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """pose7 reaches with a 90-degree turn about z, 50 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.02
    s = minimum_jerk(t / t[-1])
    demos = []
    for _ in range(n_demos):
        p0 = rng.uniform(-0.05, 0.05, 3) + [0.6, -0.3, 0.2]
        p1 = rng.uniform(-0.02, 0.02, 3) + [0.7, 0.0, 0.0]
        pos = p0 + s[:, None] * (p1 - p0)
        rv = np.outer(s, [0.0, 0.0, np.pi / 2]) + rng.normal(0.0, 0.05, 3)
        demos.append(np.hstack([pos, from_rotvec(rv)]))
    return t, np.stack(demos)


@pytest.fixture(scope="session")
def demos_1d() -> tuple[np.ndarray, np.ndarray]:
    return one_d_demos()


@pytest.fixture(scope="session")
def demos_pose() -> tuple[np.ndarray, np.ndarray]:
    return pose_demos()
