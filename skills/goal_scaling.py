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
is not: no division by a per-dimension difference that may vanish. When ``|d| -> 0``
``M -> 0`` and the skill simply holds. Demonstrations whose start and goal nearly coincide
(``D`` below a tenth of their extent ``E``: a gesture, :func:`is_gesture`) are not divided
by their small ``D`` (1 mm demonstrations and a goal 0.5 away would scale ``f`` by 500):
``M = max(1, |d| / E) I``, so the shape keeps its size until the displacement exceeds it,
and its excursion is then proportional to ``|d|``. The modulated formulation's learned
velocity is weighted by :func:`velocity_gain` (1 but near ``d = 0``, so start = goal holds).
The rotation is computed in the plane of the two directions by an angle (no division by
``1 + cos``), exact to rounding up to the exactly opposite direction, for which the plane is
chosen deterministically (with the axis least parallel to ``u_ref``); in 1-D the opposite
direction mirrors ``f``.
In training, demonstration i's target is mapped by ``M_i^-1``, its own transform's inverse.
"""

from __future__ import annotations

import math

import numpy as np

from skills.skill import FloatArray

GOAL_SCALINGS = ("amplitude", "none", "similarity")
#: demonstrations whose mean start-to-goal distance is below this fraction of their extent
#: are a gesture (:func:`is_gesture`); also the fraction of the demonstrated distance below
#: which the modulated formulation fades its learned velocity (:func:`velocity_gain`).
#: LASA's shapes lie at 0.23 and above, the pour skill (start = goal) at 0.06
GESTURE_RATIO = 0.1


def minimal_rotation(a: FloatArray, b: FloatArray) -> FloatArray:
    """(n, n) rotation taking unit vector ``a`` to unit vector ``b`` in their common plane.

    The rotation by ``theta = atan2(|b_perp|, a.b)`` in the plane of ``a`` and
    ``b_perp = b - (a.b) a``: ``R = I + (cos theta - 1)(a a^T + w w^T) + sin theta (w a^T -
    a w^T)`` with ``w = b_perp / |b_perp|``. Unlike Rodrigues' ``I + K + K^2 / (1 + a.b)``
    it divides by nothing that vanishes near ``b = -a``: ``R a = b`` to rounding for every
    pair not exactly opposite (``|b_perp| < 1e-12``; then the plane is chosen with the axis
    least parallel to ``a``). In 1-D the opposite direction is the mirror.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = len(a)
    c = float(a @ b)
    if n == 1:  # the only "rotations" of a line are the identity and the mirror
        return np.array([[1.0 if c >= 0.0 else -1.0]])
    w = b - c * a
    w -= (w @ a) * a  # once more: orthogonal to a to rounding
    s = float(np.linalg.norm(w))
    if s < 1e-12:  # (anti)parallel: any plane through a; the deterministic one
        axis = np.eye(n)[int(np.argmin(np.abs(a)))]
        w = axis - (axis @ a) * a
        w /= np.linalg.norm(w)
    else:
        w /= s
    theta = math.atan2(s, c)
    ct, st = math.cos(theta), math.sin(theta)
    return (  # type: ignore[no-any-return]
        np.eye(n)
        + (ct - 1.0) * (np.outer(a, a) + np.outer(w, w))
        + st * (np.outer(w, a) - np.outer(a, w))
    )


def is_gesture(mean_norm: float, extent: float) -> bool:
    """Whether demonstrations are a gesture: their mean start-to-goal distance ``mean_norm``
    below :data:`GESTURE_RATIO` of their ``extent`` (both in the data's units), so that the
    displacement says nothing about the shape's size or direction (a loop, a wave, a pour
    that ends where it began)."""
    return mean_norm < GESTURE_RATIO * extent or mean_norm < 1e-12


def goal_transform(
    d: FloatArray, u_ref: FloatArray, mean_norm: float, mode: str, extent: float = 0.0
) -> FloatArray:
    """(n, n) matrix M mapping the learned forcing term to displacement ``d`` (n,).

    Args:
        d: (n,) new start-to-goal displacement.
        u_ref: (n,) unit mean demonstrated direction.
        mean_norm: the demonstrations' mean start-to-goal distance D (> 0 when not a
            gesture).
        mode: one of :data:`GOAL_SCALINGS`.
        extent: the demonstrations' extent E (largest range of a coordinate); with
            ``mean_norm`` it tells a gesture (:func:`is_gesture`), whose ``M`` is
            ``max(1, |d| / E) I``: the shape at its demonstrated size, grown with the
            displacement once that exceeds it, never divided by the tiny D.
    """
    n = len(d)
    if mode == "none":
        return np.eye(n)
    norm = float(np.linalg.norm(d))
    if is_gesture(mean_norm, extent):
        return max(1.0, norm / extent if extent > 0.0 else 1.0) * np.eye(n)
    scale = norm / mean_norm
    if mode == "amplitude" or norm < 1e-12:
        return scale * np.eye(n)
    return scale * minimal_rotation(u_ref, d / norm)


def velocity_gain(d: FloatArray, mean_norm: float, extent: float) -> float:
    """The modulated formulation's weight of the learned velocity for displacement ``d``.

    ``min(1, |d| / (GESTURE_RATIO D))``: 1 (the thesis's law unchanged) for any new
    displacement of at least a tenth of the demonstrated one ``D``, fading linearly to 0
    as the goal approaches the start, so a motion whose start is its goal holds still
    instead of replaying a profile that travels ``D``. A gesture (:func:`is_gesture`)
    keeps weight 1: its profile does not travel, it is the motion.
    """
    if is_gesture(mean_norm, extent):
        return 1.0
    return min(1.0, float(np.linalg.norm(d)) / (GESTURE_RATIO * mean_norm))
