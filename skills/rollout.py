"""Execution of a trained :class:`skills.gmr_dmp.GMRDMP`: configure, step, open loop.

Kept apart from learning so the control-loop code is short and easy to audit. The hot
path (:meth:`RolloutMixin.step` of a modulated geodesic pose skill) looks its tick's
schedule weights and GMR term up in the table :meth:`RolloutMixin.prepare` made (else one
GMR query) and steps on plain floats, ``math`` on the quaternion (no numpy operations on
(3,) arrays, no ``scipy`` ``Rotation`` objects).

Internal state: a linear channel ``x, v`` (positions; for the thesis's orientation variant
also ``qx, qy, qz``; plain floats after a float step, arrays when read) and, for geodesic
pose skills, a quaternion ``q`` and angular velocity ``w`` (world frame, rad/s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from hal.pose import Quat, error_rotvec_s, integrate_s
from skills.exceptions import SkillError
from skills.gmr import GMR, PerComponentGMR
from skills.goal_scaling import goal_transform, velocity_gain
from skills.schedule import Schedule
from skills.skill import FloatArray, SkillStep

#: what a modulated pose tick takes from the schedule and the mixture (``RolloutMixin._tick``)
_Tick = tuple[float, float, float, float, float, float, float, float, float]


class RolloutMixin:
    """Configure/step/open-loop part of GMRDMP; relies on the attributes declared here."""

    formulation: str
    orientation: str
    goal_scaling: str
    kp: float
    kd: float
    alpha_z: float
    tol_pos: float | None
    tol_rot: float
    model_: GMR | PerComponentGMR | None
    _gamma: Schedule
    n_dims_: int
    pose_: bool
    tau_: float
    dt_: float
    extent_: float
    amplitude_: float
    direction_: FloatArray
    #: the ticks a motion steps (:meth:`prepare`), by the time each starts at: what
    #: :meth:`_tick` gives for it
    _terms: Mapping[float, _Tick] = MappingProxyType({})
    #: what ``_terms`` holds the ticks of: (model, duration [s], period [s]); compared as a
    #: tuple (a model compares by identity)
    _terms_for: tuple[object, float, float] = (None, 0.0, 0.0)
    #: the motion's duration [s] when set (:attr:`execution_time_`); None: ``tau_``
    _execution_time: float | None = None
    #: learned velocity's weight of the modulated formulation (:func:`velocity_gain`)
    _vgain: float = 1.0
    #: the linear channel as floats ``(x0, x1, x2, v0, v1, v2)`` after a float step (None:
    #: the arrays ``_xa``, ``_va`` hold it): the float step builds no arrays a tick, they
    #: are built when read (:attr:`_x`, :attr:`_v`)
    _lin: tuple[float, float, float, float, float, float] | None = None
    _xa: FloatArray
    _va: FloatArray

    @property
    def _x(self) -> FloatArray:
        """(n,) position of the linear channel (pose skills: metres, then qv for the
        quaternion variant)."""
        self._arrays()
        return self._xa

    @_x.setter
    def _x(self, value: FloatArray) -> None:
        self._arrays()
        self._xa = value

    @property
    def _v(self) -> FloatArray:
        """(n,) velocity of the linear channel, per second."""
        self._arrays()
        return self._va

    @_v.setter
    def _v(self, value: FloatArray) -> None:
        self._arrays()
        self._va = value

    def _arrays(self) -> None:
        """Move a float step's linear channel, if any, into the arrays ``_xa``, ``_va``."""
        lin = self._lin
        if lin is not None:
            self._xa, self._va, self._lin = np.array(lin[:3]), np.array(lin[3:]), None

    def _split(self, y: Any, what: str) -> tuple[FloatArray, Quat]:
        """pose or position -> (linear channel, quaternion); validates the shape."""
        if self.model_ is None:
            raise SkillError("expected a trained skill (call imitate first), got an untrained one")
        arr = np.asarray(y, dtype=float).reshape(-1)
        if arr.shape != (self.n_dims_,):
            raise SkillError(f"expected {what} with {self.n_dims_} elements, got {arr.size}")
        if not np.isfinite(arr).all():
            raise SkillError(f"expected a finite {what}, got {arr.tolist()}")
        if not self.pose_:
            return arr.copy(), (0.0, 0.0, 0.0, 1.0)
        n = float(np.linalg.norm(arr[3:]))
        if n < 1e-9:
            raise SkillError(f"expected a unit quaternion in {what}, got norm {n:.3g}")
        q = arr[3:] / n
        if self.orientation == "quaternion":
            if q[3] < 0.0:
                q = -q
            return np.concatenate([arr[:3], q[:3]]), (q[0], q[1], q[2], q[3])
        return arr[:3].copy(), (q[0], q[1], q[2], q[3])

    @property
    def _geodesic(self) -> bool:
        return self.pose_ and self.orientation == "geodesic"

    @property
    def execution_time_(self) -> float:
        """The motion's duration [s]: the demonstrations' mean ``tau_`` unless set.

        Temporal scaling (movement_primitives' ``execution_time_``): the same path in scaled
        time. The forcing formulation runs its DMP with ``tau`` = this duration; the
        modulated one reads its profile at ``s = t / T``, scaled by ``tau_ / T`` (a
        velocity), and its spring-damper's gains by ``(tau_ / T)^2`` and ``tau_ / T``, so
        both laws are the learned ones in the time ``t tau_ / T``. Set it between motions.
        """
        return self._execution_time if self._execution_time is not None else self.tau_

    @execution_time_.setter
    def execution_time_(self, value: float | None) -> None:
        if value is not None:
            value = float(value)
            if not (math.isfinite(value) and value > 0.0):
                raise SkillError(f"expected execution_time > 0 s, got {value!r}")
        self._execution_time = value

    def configure(
        self, start: Any = None, goal: Any = None, execution_time: float | None = None
    ) -> None:
        """Set the start (resets the state to it, time 0), the goal and/or the duration.

        Args:
            start: (n_dims,) start; pose7 ``[x, y, z, qx, qy, qz, qw]`` for a pose skill.
            goal: (n_dims,) goal, same layout. May be called mid-run with only ``goal``.
            execution_time: the motion's duration [s] (:attr:`execution_time_`); None
                keeps the current one (initially the demonstrations' mean).

        Raises:
            SkillError: wrong number of elements ("expected goal with 7 elements, got 3"),
                NaN/inf, a zero quaternion, a duration <= 0, or an untrained skill.
        """
        if execution_time is not None:
            self.execution_time_ = execution_time
        if start is not None:
            self._x0, self._q0 = self._split(start, "start")
            if goal is None and not hasattr(self, "_g"):
                goal = start
        if goal is not None:
            self.set_goal(goal)
        if start is not None:
            self.reset()

    def prepare(self, dt: float) -> None:
        """Tabulate the ticks of a motion stepped every ``dt`` s, from its start until the
        schedule ends it (modulated geodesic pose skills, the control loop's case; others
        are left as they are): each tick's schedule weights and GMR term.

        Each tick of such a motion then looks them up instead of evaluating the schedule
        twice and querying the mixture (about 9 us less a tick); the table itself is one
        batch query of the mixture (:meth:`GMR.predict`, ~0.5 ms for a 5 s motion at
        100 Hz), whose numbers are those of the per-tick query to ~1e-15 (a different
        summation order); the weights are the schedule's, bit for bit. The ticks start at
        the times summed in the order :meth:`step` sums them, so every tick finds its own;
        a step at any other time or period (another ``dt``, a motion past its schedule)
        evaluates them. The table is for the current model (its ``tau_``) and duration
        :attr:`execution_time_`; ``dt`` is the robot's fixed control period, known before
        the first motion.
        """
        tau = self.execution_time_
        key = (self.model_, tau, dt)
        if key == self._terms_for:
            return  # ready
        terms: dict[float, _Tick] = {}
        self._terms, self._terms_for = terms, key
        if (
            self.model_ is None
            or self.formulation != "modulated"
            or not self._geodesic
            or not (dt > 0.0 and math.isfinite(dt))
        ):
            return
        steps = int(tau / dt) + 2
        if steps > 100_000:  # a period far below the skill's timescale: not worth a table
            return
        rate = self.tau_ / tau
        weight = self._gamma if rate == 1.0 else lambda z: self._blend(z, rate)
        # the times the ticks end at, summed as step sums them (an accumulation adds in
        # sequence: the bits of t += dt tick by tick), and the phases, in numpy: the same
        # IEEE operations, without a Python loop over the ticks
        ends = np.add.accumulate(np.full(steps, dt))
        starts = np.concatenate(([0.0], ends[:-1]))
        s_lin = starts / tau
        gams = np.array(list(map(weight, s_lin.tolist())))
        zeros = np.flatnonzero(gams <= 0.0)
        n = int(zeros[0]) if zeros.size else steps  # the schedule ends the motion there
        if n == 0:
            return
        gam = gams[:n]
        # the rotation's phase ((t + dt) - dt) / tau is mostly t / tau: its gamma then too
        gam_w = gam.copy()
        s_rot = (ends[:n] - dt) / tau
        for k in np.flatnonzero(s_rot != s_lin[:n]).tolist():
            gam_w[k] = weight(float(s_rot[k]))
        F = self.model_.predict(ends[:n] / tau)
        # _tick's operations, elementwise: one row of the table per element of the tick
        rows = [gam, 1.0 - gam, *F[:, :3].T, 1.0 - gam_w, *(gam_w * (rate * F[:, 3:6]).T)]
        terms.update(zip(starts[:n].tolist(), zip(*np.array(rows).tolist())))

    def set_goal(self, goal: Any) -> None:
        """Change the goal, at any time (also during a motion); same layout as ``configure``."""
        self._g, self._gq = self._split(goal, "goal")
        self._g_floats: list[float] = self._g.tolist()  # for the float step
        self._update_scale()

    def _update_scale(self) -> None:
        """The forcing term's goal transform (forcing) or the learned velocity's weight
        (modulated) for the current start and goal."""
        self._fmat: FloatArray | None = None
        self._vgain = 1.0
        if not hasattr(self, "_x0"):
            return
        n_pos = 3 if self.pose_ else self.n_dims_
        d = self._g[:n_pos] - self._x0[:n_pos]
        if self.formulation == "modulated":
            self._vgain = velocity_gain(d, self.amplitude_, self.extent_)
        elif self.goal_scaling != "none":
            m = goal_transform(d, self.direction_, self.amplitude_, self.goal_scaling, self.extent_)
            full = np.eye(self.model_.n_outputs)  # type: ignore[union-attr]
            full[:n_pos, :n_pos] = m
            self._fmat = full

    def reset(self) -> None:
        """Back to the configured start at rest, time 0 (goal kept)."""
        self._t = 0.0
        self._x = self._x0.copy()
        self._v = np.zeros_like(self._x0)
        self._q = self._q0
        self._w = (0.0, 0.0, 0.0)
        self._update_scale()

    @property
    def phase(self) -> float:
        """``t / T``: 0 at the start, 1 at the motion's duration :attr:`execution_time_`."""
        return self._t / self.execution_time_

    def _blend(self, s: float, rate: float) -> float:
        """The modulated formulation's per-tick weight of the learned velocity at phase
        ``s``: the schedule's gamma, or at a scaled duration (``rate = tau_ / T != 1``)
        ``gamma rate / (gamma rate + 1 - gamma)``.

        The thesis's blend acts per tick: while gamma > 0 the velocity lags the profile by
        ``(1 - gamma) / gamma`` ticks' worth of the spring-damper's pull, a lag that is a
        number of ticks, not a time. This weight keeps that lag the same time-scaled one
        when a motion covers its phase in ``1 / rate`` times as many ticks."""
        gam = self._gamma(s)
        if rate == 1.0 or gam <= 0.0:
            return gam
        return gam * rate / (gam * rate + 1.0 - gam)

    def _tick(self, t: float, dt: float, tau: float, rate: float) -> _Tick:
        """What the modulated pose tick of ``dt`` s from time ``t`` takes from the schedule
        and the mixture, the same at every goal (:meth:`prepare` tabulates it):
        ``(gam, 1 - gam, F0, F1, F2, 1 - gam_w, ax, ay, az)``, with ``gam`` the blend at
        its start (``t / tau``), ``F`` the GMR term at its end, ``gam_w`` the blend at its
        rotation's phase (``(t + dt) - dt``, the time after the tick less ``dt``, as
        :meth:`_step_rotation` reads it) and ``a = gam_w (rate F_rot)`` the learned angular
        velocity's part. When ``gam`` is not > 0 nothing but ``gam`` is read (no term)."""
        gam = self._blend(t / tau, rate)
        if not gam > 0.0:
            return (gam, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        F = self.model_.predict_one((t + dt) / tau).tolist()  # type: ignore[union-attr]
        gam_w = self._blend(((t + dt) - dt) / tau, rate)
        return (
            gam,
            1.0 - gam,
            F[0],
            F[1],
            F[2],
            1.0 - gam_w,
            gam_w * (rate * F[3]),
            gam_w * (rate * F[4]),
            gam_w * (rate * F[5]),
        )

    def _timing(self) -> tuple[float, float, float, float]:
        """``(T, rate, kp, kd)``: the duration, ``tau_ / T`` and the modulated gains at it."""
        tau = self.execution_time_
        rate = self.tau_ / tau
        return tau, rate, self.kp * rate * rate, self.kd * rate

    def state(self) -> FloatArray:
        """(n_dims,) current state in the data's layout (pose7 for pose skills)."""
        if not self.pose_:
            return self._x.copy()
        return np.array([*self._x[:3].tolist(), *self._q])

    def step(self, y: Any = None, dt: float | None = None) -> SkillStep:
        """Advance one control tick of ``dt`` seconds (default: the demonstrations' period).

        Args:
            y: optional measured (n_dims,) state (pose7 for a pose skill); replaces the
                skill's position/orientation before the tick, its velocity is kept. None =
                open loop on the skill's own state.
            dt: tick period [s], e.g. 0.01 at 100 Hz.

        Returns:
            :class:`SkillStep` with the desired next pose, twist (linear, angular), the phase
            after the tick and ``done``.
        """
        dt = self.dt_ if dt is None else float(dt)
        if y is not None:
            self._x, q = self._split(y, "y")
            if self.pose_:
                self._q = q
        # the control loop's case (:attr:`_geodesic` inline: no property call a tick)
        if self.formulation == "modulated" and self.pose_ and self.orientation == "geodesic":
            return self._step_pose_modulated(dt)
        return self._step_arrays(dt)

    def _step_arrays(self, dt: float) -> SkillStep:
        """:meth:`step` after the measured state is taken in, for every variant."""
        tau, rate, kp, kd = self._timing()
        s = self._t / tau
        model = self.model_
        x, v = self._x, self._v
        nl = len(x)
        if self.formulation == "modulated":
            gam = self._blend(s, rate)
            v = v + dt * (kp * (self._g - x) - kd * v)
            if gam > 0.0:
                F = model.predict_one((self._t + dt) / tau)  # type: ignore[union-attr]
                Fl = rate * F[:nl]
                Fl[: 3 if self.pose_ else nl] *= self._vgain
                v = gam * Fl + (1.0 - gam) * v
            else:
                F = None
        else:
            F = model.predict_one(s) if s < 1.0 else None  # type: ignore[union-attr]
            if F is not None and self._fmat is not None:
                F = self._fmat @ F
            a, b = self.alpha_z, 0.25 * self.alpha_z
            acc = a * (b * (self._g - x) - tau * v)
            if F is not None:
                acc = acc + F[:nl]
            v = v + (dt / (tau * tau)) * acc
        x = x + dt * v
        self._t += dt
        if self._geodesic:
            self._step_rotation(F, nl, dt)
            twist = np.array([*v.tolist(), *self._w])
        elif self.pose_:
            x, w = self._recover_qw(x, dt)
            twist = np.concatenate([v[:3], w])
        else:
            twist = v.copy()
        self._x, self._v = x, v
        s_new = self._t / tau
        done = s_new >= 1.0 and self.converged()
        return SkillStep(self.state(), twist, s_new, done)

    def _step_pose_modulated(self, dt: float) -> SkillStep:
        """:meth:`step` of a geodesic pose skill, modulated formulation (the control loop's
        case): the same arithmetic in the same order on plain floats, so the same numbers
        bit for bit, in a quarter of the time (no numpy operations on (3,) arrays); the
        schedule's weights and the GMR term come from the table of :meth:`prepare`."""
        # _timing, inline (no call to it or to the execution_time_ property a tick)
        T = self._execution_time
        tau = self.tau_ if T is None else T
        rate = self.tau_ / tau
        kp, kd = self.kp * rate * rate, self.kd * rate
        gl = rate * self._vgain  # the learned linear velocity's weight
        t = self._t
        tick = self._terms.get(t) if (self.model_, tau, dt) == self._terms_for else None
        if tick is None:  # not tabulated
            tick = self._tick(t, dt, tau, rate)
        gam, c, f0, f1, f2, c_w, ax, ay, az = tick
        lin = self._lin
        if lin is None:  # the arrays hold it (the motion's first tick, a measured y)
            x0, x1, x2 = self._xa.tolist()
            v0, v1, v2 = self._va.tolist()
        else:
            x0, x1, x2, v0, v1, v2 = lin
        g0, g1, g2 = self._g_floats
        v0 = v0 + dt * (kp * (g0 - x0) - kd * v0)
        v1 = v1 + dt * (kp * (g1 - x1) - kd * v1)
        v2 = v2 + dt * (kp * (g2 - x2) - kd * v2)
        learned = gam > 0.0  # the learned velocity's term (else the spring-damper only)
        if learned:
            v0 = gam * (gl * f0) + c * v0
            v1 = gam * (gl * f1) + c * v1
            v2 = gam * (gl * f2) + c * v2
        x0, x1, x2 = x0 + dt * v0, x1 + dt * v1, x2 + dt * v2
        t += dt
        self._t = t
        # orientation: as _step_rotation (modulated)
        ex, ey, ez = error_rotvec_s(self._gq, self._q)
        wx, wy, wz = self._w
        wx = wx + dt * (kp * ex - kd * wx)
        wy = wy + dt * (kp * ey - kd * wy)
        wz = wz + dt * (kp * ez - kd * wz)
        if learned:
            wx = ax + c_w * wx
            wy = ay + c_w * wy
            wz = az + c_w * wz
        self._w = (wx, wy, wz)
        q = self._q = integrate_s(self._q, wx, wy, wz, dt)
        self._lin = (x0, x1, x2, v0, v1, v2)
        s_new = t / tau
        done = s_new >= 1.0 and self.converged()
        return SkillStep(
            np.array([x0, x1, x2, *q]), np.array([v0, v1, v2, wx, wy, wz]), s_new, done
        )

    def _step_rotation(self, F: FloatArray | None, nl: int, dt: float) -> None:
        ex, ey, ez = error_rotvec_s(self._gq, self._q)
        wx, wy, wz = self._w
        tau, rate, kp, kd = self._timing()
        if self.formulation == "modulated":
            gam = self._blend((self._t - dt) / tau, rate)
            wx, wy, wz = (
                wx + dt * (kp * ex - kd * wx),
                wy + dt * (kp * ey - kd * wy),
                wz + dt * (kp * ez - kd * wz),
            )
            if F is not None:
                c = 1.0 - gam
                wx, wy, wz = (
                    gam * (rate * F[nl]) + c * wx,
                    gam * (rate * F[nl + 1]) + c * wy,
                    gam * (rate * F[nl + 2]) + c * wz,
                )
        else:
            a, b = self.alpha_z, 0.25 * self.alpha_z
            fx, fy, fz = (F[nl], F[nl + 1], F[nl + 2]) if F is not None else (0.0, 0.0, 0.0)
            k = dt / (tau * tau)
            wx += k * (a * (b * ex - tau * wx) + fx)
            wy += k * (a * (b * ey - tau * wy) + fy)
            wz += k * (a * (b * ez - tau * wz) + fz)
        self._w = (wx, wy, wz)
        self._q = integrate_s(self._q, wx, wy, wz, dt)

    def _recover_qw(self, x: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """Thesis variant: recover ``qw = sqrt(1 - |qv|^2)`` (erratum fixed) after the step."""
        qv = x[3:6]
        n2 = float(qv @ qv)
        if n2 > 1.0:
            qv = qv / math.sqrt(n2)
            qw = 0.0
        else:
            qw = math.sqrt(1.0 - n2)
        x = np.concatenate([x[:3], qv])
        q_new = (float(qv[0]), float(qv[1]), float(qv[2]), qw)
        w = np.array(error_rotvec_s(q_new, self._q)) / dt
        self._q = q_new
        return x, w

    def converged(self, tol_pos: float | None = None, tol_rot: float | None = None) -> bool:
        """True when at the goal and nearly still.

        Position error <= ``tol_pos`` (default: the constructor's, else 1e-3 of the data's
        extent) and speed <= 10 ``tol_pos`` per second; for pose skills also the rotation
        angle to the goal <= ``tol_rot`` [rad] and angular speed <= 10 ``tol_rot`` rad/s.
        """
        tp = tol_pos if tol_pos is not None else self.tol_pos
        tp = 1e-3 * self.extent_ if tp is None else tp
        tr = self.tol_rot if tol_rot is None else tol_rot
        n_pos = 3 if self.pose_ else self.n_dims_
        if float(np.linalg.norm(self._g[:n_pos] - self._x[:n_pos])) > tp:
            return False
        if float(np.linalg.norm(self._v[:n_pos])) > 10.0 * tp:
            return False
        if not self.pose_:
            return True
        e = error_rotvec_s(self._gq, self._q)
        if math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2) > tr:
            return False
        if self._geodesic:
            return math.sqrt(self._w[0] ** 2 + self._w[1] ** 2 + self._w[2] ** 2) <= 10.0 * tr
        return float(np.linalg.norm(self._v[3:6])) <= 5.0 * tr  # qv rates ~ half the angular

    def open_loop(
        self, dt: float | None = None, max_time: float | None = None, run_t: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Roll out from the configured start until done (or ``max_time``, default 5 T, T the
        duration :attr:`execution_time_`).

        Args:
            dt: tick [s], default the demonstrations' sampling period.
            run_t: if given, run exactly this long [s] instead of stopping when done.

        Returns:
            T (n,) times [s] from 0 and Y (n, n_dims) states, the start included.
        """
        dt = self.dt_ if dt is None else float(dt)
        self.reset()
        limit = run_t if run_t is not None else (max_time or 5.0 * self.execution_time_)
        n_max = round(limit / dt)
        ys = [self.state()]
        for _ in range(n_max):
            out = self.step(dt=dt)
            ys.append(out.pose)
            if run_t is None and out.done:
                break
        Y = np.array(ys)
        T: FloatArray = dt * np.arange(len(Y), dtype=float)
        return T, Y
