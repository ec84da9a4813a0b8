"""Joint-space reproduction of a Cartesian GMRDMP (METHOD §7, Calinon; thesis §5.1.2).

The learned Cartesian velocity ``xdot_m = F(s)`` and a joint-space spring-damper towards
a joint goal are blended by weighted least squares::

    thetaddot_s = a (-thetadot + b (theta_g - theta))
    thetadot    = (W_t + J^T W_x J)^-1 (W_t thetadot_s + J^T W_x xdot_m)
    W_t = (1 - gamma) Wbar_t,   W_x = gamma Wbar_x

so the arm follows the demonstrated Cartesian motion early (gamma ~ 1) and ends at the
joint goal (gamma = 0 from phase 1 on, pure joint spring-damper: convergence). The robot
enters only through ``jacobian(q) -> (m, n)`` (m = 6 for a pose skill, rows
``[v; w]`` in the world frame, or 3 for a position skill), so ``skills`` stays independent of
the kinematics library. A small damping ``lambda I`` keeps the solve regular when gamma = 1
and the arm is redundant (``J^T J`` has rank m < n).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from skills.exceptions import SkillError
from skills.gmr_dmp import GMRDMP
from skills.skill import FloatArray, SkillStep

Jacobian = Callable[[FloatArray], FloatArray]


class JointSpaceGMRDMP:
    """Steps joint positions [rad] from a trained *modulated* Cartesian GMRDMP.

    Args:
        primitive: trained GMRDMP (``formulation="modulated"``); its GMR gives ``xdot_m`` and
            its schedule gamma.
        jacobian: ``jacobian(q) -> (m, n)``, m = the primitive's learned outputs (6 or 3).
        a, b: joint spring-damper gains (``a b`` ~ Kp, ``a`` ~ Kd); defaults 20 and 5.
        w_joint, w_task: (n, n) and (m, m) weights Wbar_t, Wbar_x (default identities).
        damping: lambda added to the normal matrix.
    """

    def __init__(
        self,
        primitive: GMRDMP,
        jacobian: Jacobian,
        a: float = 20.0,
        b: float = 5.0,
        w_joint: FloatArray | None = None,
        w_task: FloatArray | None = None,
        damping: float = 1e-6,
    ) -> None:
        if primitive.model_ is None or primitive.formulation != "modulated":
            raise SkillError("expected a trained GMRDMP with formulation 'modulated'")
        self.primitive = primitive
        self.jacobian = jacobian
        self.a, self.b, self.damping = float(a), float(b), float(damping)
        self.w_joint = w_joint
        self.w_task = w_task
        self._m = primitive.model_.n_outputs

    def configure(self, start: Any = None, goal: Any = None) -> None:
        """Joint start (n,) [rad] (resets, time 0) and/or joint goal (n,) [rad]."""
        if start is not None:
            self._q0 = np.asarray(start, dtype=float).reshape(-1).copy()
        if goal is not None:
            self.set_goal(goal)
        if start is not None:
            self.reset()

    def set_goal(self, goal: Any) -> None:
        """Change the joint goal, also mid-motion."""
        g = np.asarray(goal, dtype=float).reshape(-1)
        if hasattr(self, "_q0") and g.shape != self._q0.shape:
            raise SkillError(f"expected goal with {self._q0.size} elements, got {g.size}")
        self._g = g.copy()

    def reset(self) -> None:
        self._t = 0.0
        self._q = self._q0.copy()
        self._dq = np.zeros_like(self._q0)

    @property
    def phase(self) -> float:
        return self._t / self.primitive.tau_

    def step(self, y: Any = None, dt: float = 0.01) -> SkillStep:
        """One tick: ``y`` optional measured joints (n,); returns joints and joint velocities
        as ``SkillStep.pose`` / ``SkillStep.twist``."""
        if y is not None:
            self._q = np.asarray(y, dtype=float).reshape(-1).copy()
        n = len(self._q)
        J = np.asarray(self.jacobian(self._q), dtype=float)
        if J.shape != (self._m, n):
            raise SkillError(f"expected a jacobian of shape ({self._m}, {n}), got {J.shape}")
        prim = self.primitive
        s = self._t / prim.tau_
        gam = prim._gamma(s)
        dq_s = self._dq + dt * self.a * (-self._dq + self.b * (self._g - self._q))
        if gam > 0.0:
            xdot = prim.model_.predict_one((self._t + dt) / prim.tau_)  # type: ignore[union-attr]
            wt = (1.0 - gam) * (np.eye(n) if self.w_joint is None else self.w_joint)
            wx = gam * (np.eye(self._m) if self.w_task is None else self.w_task)
            lhs = wt + J.T @ wx @ J + self.damping * np.eye(n)
            dq = np.linalg.solve(lhs, wt @ dq_s + J.T @ wx @ xdot)
        else:
            dq = dq_s
        self._dq = dq
        self._q = self._q + dt * dq
        self._t += dt
        s_new = self._t / prim.tau_
        done = s_new >= 1.0 and float(np.linalg.norm(self._g - self._q)) < 1e-3
        return SkillStep(self._q.copy(), dq.copy(), s_new, done)
