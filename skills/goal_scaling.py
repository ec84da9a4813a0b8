"""Goal adaptation of the forcing term: how ``f`` learned from demonstrations is mapped to a
new start-goal pair (forcing formulation, METHOD §7b).

With ``d = g - x0`` the new displacement, ``D`` the demonstrations' mean displacement norm
and ``u_ref`` the unit mean displacement direction, the learned (normalised) forcing term
``f'`` is applied as ``f = M f'`` with

* ``"none"``: ``M = I`` - the forcing term as learned, no adaptation;
* ``"amplitude"``: ``M = (|d| / D) I`` - uniform scaling by a norm ratio;
* ``"similarity"``: ``M = (|d| / D) R(u_ref -> d / |d|)`` - scaling and the minimal rotation
  turning the mean demonstrated direction into the new one, so a shape is drawn rotated
  towards a goal in another direction.

All three are robust where Ijspeert's per-dimension ``(g_i - x0_i) / (g_demo,i - x0_demo,i)``
is not: no division by a per-dimension difference that may vanish. ``D`` is a training
constant checked to be non-zero; when ``|d| -> 0`` ``M -> 0`` and the skill simply holds.
The rotation is undefined for a direction opposite to ``u_ref``; within 1e-6 of that, the
plane of rotation is chosen deterministically (with the axis least parallel to ``u_ref``);
in 1-D the opposite direction mirrors ``f``.
In training, demonstration i's target is mapped by ``M_i^-1``, its own transform's inverse.
"""

from __future__ import annotations

import numpy as np

from skills.skill import FloatArray

GOAL_SCALINGS = ("amplitude", "none", "similarity")


def minimal_rotation(a: FloatArray, b: FloatArray) -> FloatArray:
    """(n, n) rotation taking unit vector ``a`` to unit vector ``b`` in their common plane."""
    n = len(a)
    c = float(a @ b)
    if n == 1:  # the only "rotations" of a line are the identity and the mirror
        return np.array([[1.0 if c >= 0.0 else -1.0]])
    if c < -1.0 + 1e-6:  # opposite: rotate by pi in a plane containing a
        axis = np.eye(n)[int(np.argmin(np.abs(a)))]
        p = axis - (axis @ a) * a
        p /= np.linalg.norm(p)
        return np.eye(n) - 2.0 * np.outer(a, a) - 2.0 * np.outer(p, p)
    K = np.outer(b, a) - np.outer(a, b)
    return np.eye(n) + K + (K @ K) / (1.0 + c)


def goal_transform(d: FloatArray, u_ref: FloatArray, mean_norm: float, mode: str) -> FloatArray:
    """(n, n) matrix M mapping the learned forcing term to displacement ``d`` (n,)."""
    n = len(d)
    if mode == "none" or mean_norm < 1e-12:
        return np.eye(n)
    norm = float(np.linalg.norm(d))
    scale = norm / mean_norm
    if mode == "amplitude" or norm < 1e-12:
        return scale * np.eye(n)
    return scale * minimal_rotation(u_ref, d / norm)
