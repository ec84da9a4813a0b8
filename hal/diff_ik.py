"""Inverse differential kinematics for a redundant arm (METHOD.md §3).

``qdot = W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1 v_e``: the weighted pseudo-inverse, damped
near singular configurations (damped least squares, the damping rising smoothly as the
smallest singular value of ``J`` falls below a threshold), with joint-limit awareness (the
weight of a joint moving toward a nearby limit grows, so the redundancy moves the others)
and hard guarantees: the returned velocity never exceeds the velocity limits and never
carries a joint past its position limit within one period.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import get_lapack_funcs

from hal.arm import Arm
from hal.pose import pose_error

FloatArray = NDArray[np.float64]

_EYE6 = np.eye(6)
_potrf = get_lapack_funcs("potrf", (_EYE6,))
_solve: Callable[[FloatArray, FloatArray], FloatArray]
try:  # numpy.linalg.solve's own kernel without its wrapper (5 us less, the same bits)
    from numpy.linalg import _umath_linalg

    _solve = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _solve = np.linalg.solve  # type: ignore[assignment]


@dataclass
class DifferentialIK:
    """Maps an end-effector twist to joint velocities for one arm.

    Attributes:
        arm: the arm (its Jacobian, limits and state are used).
        weights: (7,) diagonal of W (default ones).
        singular_threshold: below this smallest singular value of J W^-1/2, damping starts.
        max_damping: lambda at a singular configuration.
        limit_margin: in rad; inside it, a joint moving toward its limit is penalised.
        frame: the controlled frame (default the arm's gripper frame).
    """

    arm: Arm
    weights: FloatArray | None = None
    singular_threshold: float = 0.04
    max_damping: float = 0.04
    limit_margin: float = 0.15
    frame: str | None = None

    def __post_init__(self) -> None:
        w = np.ones(7) if self.weights is None else np.asarray(self.weights, dtype=float)
        if w.shape != (7,) or np.any(w <= 0):
            raise ValueError(f"weights: expected 7 positive numbers, got {w}")
        self._w = w
        self._w_inv = 1.0 / w
        self._thr2_eye = (self.singular_threshold * self.singular_threshold) * _EYE6
        # the arm's limits, read once (its description; each call needs all three)
        self._lower, self._upper = self.arm.lower, self.arm.upper
        self._vmax = self.arm.velocity_limit

    def joint_velocities(
        self,
        twist: FloatArray,
        dt: float,
        q: FloatArray | None = None,
        jacobian: FloatArray | None = None,
    ) -> FloatArray:
        """(7,) joint velocities in rad/s realising ``twist`` (6,) = [v (m/s), w (rad/s)].

        The result respects the velocity limits (scaled uniformly, keeping the direction)
        and stops each joint at its position limit within one period ``dt``.

        Hot path (about 10 us): the 6x6 system is solved by numpy's LAPACK kernel called
        directly (the same numbers as ``np.linalg.solve``), and the smallest singular value
        is only computed when a Cholesky factorisation of ``J W^-1 J^T - threshold^2 I``
        fails, i.e. when it is below the threshold (otherwise the damping is 0 and its exact
        value does not matter).
        """
        arm = self.arm
        q = arm.positions() if q is None else q
        J = arm.jacobian(self.frame, q) if jacobian is None else jacobian
        # joint-limit awareness: penalise joints close to a limit (weighted least norm)
        room_low = q - self._lower
        room_up = self._upper - q
        near = np.minimum(room_low, room_up)
        margin = self.limit_margin
        # min/max of 7 numbers: on a list, in a third of an array reduction's time; a NaN
        # (a broken measurement) must not be skipped by min(): it makes nearest NaN, so
        # the result is NaN and the arm refuses it, as with numpy's reductions
        nears = near.tolist()
        nearest = min(nears) if math.isfinite(sum(nears)) else math.nan
        if nearest < margin:
            penalty = np.minimum(np.maximum((margin - near) / margin, 0.0), 1.0)
            w_inv = 1.0 / (self._w * (1.0 + 50.0 * penalty**2))
        else:  # no joint near a limit: W as configured
            w_inv = self._w_inv
        JW = J * w_inv  # J W^-1
        A = JW @ J.T
        # damping from the smallest singular value of J W^-1/2 (eigenvalues of A = sigma^2)
        thr = self.singular_threshold
        lam2 = 0.0
        if _potrf(A - self._thr2_eye, overwrite_a=True)[1] != 0:  # sigma_min < threshold
            sigma_min = math.sqrt(max(float(np.linalg.eigvalsh(A)[0]), 0.0))
            if sigma_min < thr:
                lam2 = (1.0 - (sigma_min / thr) ** 2) * self.max_damping**2
        diagonal = A.reshape(36)[::7]  # a view (A is contiguous): no flat iterator's copy
        diagonal += lam2 + 1e-10
        qdot = JW.T @ _solve(A, twist)
        # hard limits: speed, then position within one period
        speed = np.abs(qdot)
        ratios, speeds = (speed / self._vmax).tolist(), speed.tolist()
        ratio, fastest = max(ratios), max(speeds)
        if not math.isfinite(sum(speeds)):  # a NaN twist or Jacobian: NaN out, refused
            return qdot * math.nan
        if ratio > 1.0:
            qdot = qdot / ratio
            fastest /= ratio
        if fastest * dt < 0.5 * nearest:  # no joint gets near a limit: the clip is a no-op
            return qdot
        return np.minimum(np.maximum(qdot, -room_low / dt), room_up / dt)


def solve_ik(
    arm: Arm,
    target: FloatArray,
    q0: FloatArray | None = None,
    iterations: int = 400,
    tolerance: float = 1e-4,
    frame: str | None = None,
) -> tuple[FloatArray, float]:
    """Joint positions reaching pose ``target`` (4, 4), by iterating :class:`DifferentialIK`.

    For set-up and validation, not the control loop. Returns ``(q, residual)`` where the
    residual is the norm of the final 6-D pose error (m and rad mixed).
    """
    ik = DifferentialIK(arm, frame=frame)
    q = np.array(arm.state().q if q0 is None else q0, dtype=float)
    dt = 0.05
    err = np.inf
    for _ in range(iterations):
        current = arm.forward_kinematics(frame, q)
        e = pose_error(current, target)
        err = float(np.linalg.norm(e))
        if err < tolerance:
            break
        qdot = ik.joint_velocities(e / dt * 0.5, dt, q=q, jacobian=arm.jacobian(frame, q))
        q = np.clip(q + qdot * dt, arm.lower, arm.upper)
    return q, err
