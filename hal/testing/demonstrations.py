"""Small valid demonstrations of seeded noise, for tests of the code that reads, writes or
checks demonstration files.

The fields are random numbers, not motions: for stand-ins a skill can learn from, see
``orchestrator.testing.synthetic_demos``.
"""

from __future__ import annotations

import numpy as np

from hal.arm import side_joint_names
from hal.demonstration import Demonstration, FloatArray


def random_demonstration(
    n: int,
    *,
    seed: int = 0,
    orientation: FloatArray | None = None,
    metadata: dict[str, object] | None = None,
) -> Demonstration:
    """A valid demonstration of the right arm: ``n`` samples at 50 Hz of seeded noise.

    Args:
        n: number of samples.
        seed: seed of the generator (``numpy.random.default_rng``) that draws the fields
            from a standard normal, in this order: orientation (when not given, then
            normalised), position, linear and angular velocity, q, dq.
        orientation: (n, 4) unit quaternions ``[x, y, z, w]``, or None to draw them.
        metadata: the demonstration's metadata (copied; empty when None).
    """
    rng = np.random.default_rng(seed)
    if orientation is None:
        orientation = rng.normal(size=(n, 4))
        orientation /= np.linalg.norm(orientation, axis=1, keepdims=True)
    return Demonstration(
        t=np.arange(n, dtype=np.float64) * 0.02,
        position=rng.normal(size=(n, 3)),
        orientation=orientation,
        linear_velocity=rng.normal(size=(n, 3)),
        angular_velocity=rng.normal(size=(n, 3)),
        joint_names=list(side_joint_names("right")),
        q=rng.normal(size=(n, 7)),
        dq=rng.normal(size=(n, 7)),
        metadata=dict(metadata or {}),
    )
