"""Training targets of the two formulations, computed from preprocessed demonstrations.

Both functions take demonstrations already resampled onto the phase grid
``s_j = j / (n - 1)``, each with its own duration ``tau_i`` [s], and return the rows
``[s, targets...]`` the GMM is fitted to.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hal.pose import angular_velocity, conjugate, multiply, to_rotvec
from skills.preprocessing import finite_difference

FloatArray = NDArray[np.float64]


def velocity_targets(
    lin: list[FloatArray], rot: list[FloatArray] | None, tau: float
) -> FloatArray:
    """Rows ``[s, v, w]`` for the modulated spring-damper (METHOD §5, §7).

    Velocities are METHOD §5's backward differences (``v_0 = 0``) on the phase grid,
    expressed at the common reproduction duration ``tau`` (so demonstrations of different
    lengths contribute the same shape).

    Args:
        lin: per demonstration, (n, d) linear channel (positions; for the thesis's orientation
            variant also ``qx, qy, qz``).
        rot: per demonstration (n, 4) unit quaternions for the geodesic variant, or None.
        tau: reproduction duration [s].
    """
    n = len(lin[0])
    s = np.linspace(0.0, 1.0, n)
    dt = tau / (n - 1)
    rows = []
    for i, y in enumerate(lin):
        parts = [s[:, None], finite_difference(y, dt)]
        if rot is not None:
            parts.append(angular_velocity(rot[i], dt))
        rows.append(np.hstack(parts))
    return np.vstack(rows)


def forcing_targets(
    lin: list[FloatArray],
    rot: list[FloatArray] | None,
    taus: list[float],
    alpha_z: float,
    beta_z: float,
    inverse_transforms: list[FloatArray],
    n_scaled: int,
) -> FloatArray:
    """Rows ``[s, f_lin, f_rot]`` of the DMP forcing term (METHOD §7b), every demonstration.

    ``f = tau^2 ydd - alpha_z (beta_z (g - y) - tau yd)`` per demonstration, with its own
    goal ``g`` (last sample) and duration; derivatives are central differences in real time.
    The first ``n_scaled`` linear columns are mapped by the demonstration's inverse goal
    transform (n_scaled, n_scaled), see :mod:`skills.goal_scaling`.
    Orientation (geodesic): ``f = tau^2 wd - alpha_z (beta_z log(g q^-1) - tau w)``.
    """
    n = len(lin[0])
    s = np.linspace(0.0, 1.0, n)
    rows = []
    for i, y in enumerate(lin):
        tau = taus[i]
        dt = tau / (n - 1)
        yd = finite_difference(y, dt, "central")
        ydd = finite_difference(yd, dt, "central")
        f = tau * tau * ydd - alpha_z * (beta_z * (y[-1] - y) - tau * yd)
        f[:, :n_scaled] = f[:, :n_scaled] @ inverse_transforms[i].T
        parts = [s[:, None], f]
        if rot is not None:
            q = rot[i]
            w = angular_velocity(q, dt, "central")
            wd = finite_difference(w, dt, "central")
            err = to_rotvec(multiply(q[-1][None], conjugate(q)))
            parts.append(tau * tau * wd - alpha_z * (beta_z * err - tau * w))
        rows.append(np.hstack(parts))
    return np.vstack(rows)
