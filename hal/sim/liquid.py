"""Liquid in open cylindrical containers: when it pours, how fast, and where it lands.

Every container (:class:`Vessel`) is an upright cylinder in its own frame: radius ``r``,
height ``H``, axis ``a`` (the frame's z), origin at its geometric centre, rim at
``z = H/2``. It holds ``V`` of liquid, a fill height ``h = V / (pi r^2)`` when upright.
Any vessel can pour into any other; :class:`LiquidModel` advances them all together.

**Fill and tilt.** The free surface is normal to ``n`` (the vertical, or its sloshing
deviation, below); the tilt is ``theta = angle(a, n)``. A vessel pours once the surface
reaches the lowest point of the rim. The most a vessel holds at tilt ``theta``, its
critical volume, is, with ``t = tan(theta)``:

* surface still clear of the bottom (``t <= H / 2r``): ``Vc = pi r^2 (H - r t)``
  (the surface pivots about the axis: ``h = H - r t``);
* surface across the bottom (``H / 2r < t``, ``theta < 90 deg``): the liquid is a
  cylindrical wedge, ``Vc = r^3 t (sin b - sin^3 b / 3 - b cos b)`` with
  ``cos b = 1 - H / (r t)`` (``b``: half the angle of the wetted bottom segment);
* ``theta >= 90 deg``: ``Vc = 0``.

The critical tilt ``theta_c(V)`` inverts it: ``atan((H - h) / r)`` for ``h >= H/2``, the
wedge formula solved numerically below (:func:`critical_tilt`). A full vessel pours at a
small tilt, an almost empty one near 90 deg (the bottle of the pour job: 78.5 deg at
250 ml, 80.2 at 200, 88.0 at 20).

**Outflow.** Past ``theta_c`` the surface stands ``s`` above the lip. Tilting by
``delta = theta - theta_c(V)`` turns the surface about its centroid (the volume is kept
to first order), so ``s = l sin(min(delta, 90 deg))``, ``l`` the distance from the lip to
the centroid of the free surface at the critical level (``r / cos(theta_c)`` above the
bottom; ``(r - xb) / cos(theta_c)`` on it, ``xb = 2 r sin^3 b / (3 (b - sin b cos b))``
the centroid of the wetted segment). The lip is a weir of width ``w`` (the chord of the
rim at depth ``s / sin(theta)`` below the surface, at most ``2 r``):
``Q = Cd (2/3) sqrt(2 g) w s^(3/2)`` (m^3/s), and no step takes the content below
``Vc(theta)`` nor below zero.

**Sloshing.** The first sloshing mode of a cylinder is a pendulum of length
``L = g / wn^2``, ``wn^2 = (g k / r) tanh(k h / r)``, ``k = 1.8412``, hung at the centre of
the free surface; its horizontal displacement ``q`` obeys
``q'' = -wn^2 q - 2 zeta wn q' - A`` (``A``: the hinge's horizontal acceleration, from
successive poses) and tilts the surface normal to ``n = normalize(-q / L, 1)``. A tilt
that starts and stops fast, or a shaking vessel, thus sends a surge over the lip (extra
outflow, even below the static critical tilt) and a stronger, faster stream.

**The stream.** It leaves the lip (the rim's lowest point) at ``v0 = u e + v_lip``:
``u = Cd (2/3) sqrt(2 g s)`` the mean weir velocity, ``e`` the horizontal direction of the
axis (out of the mouth), ``v_lip`` the lip's own velocity as a point of the vessel. It
falls ballistically to the rim plane of each other vessel,
``t_f = (v0z + sqrt(v0z^2 + 2 g dz)) / g`` (``dz``: lip height above that rim; a lip
below it pours into that vessel only from inside it, ``t_f = 0``), lands at
``x = x_lip + v0xy t_f``, as a disc of radius
``rho = rho0 + sqrt(Q / (pi |v_land|)) + t_f (c_fan u + c_shake |w_perp| |x_lip - c|)``:
the compact jet (continuity), a fan growing with the exit speed, and the smear of a
turning or shaking mouth (``w_perp``: the axis' angular velocity). A receiver catches the
fraction of that disc inside its opening (a disc of radius ``R sqrt(cos tilt)``, the
projected opening's area), the circles' overlap: smooth in the offset. A receiver tipped
more than ``max_receiver_tilt_deg`` catches nothing; higher rims catch first; what no
receiver catches, and what overflows a receiver's capacity, is spilled.

The model moves volume only between vessels and the spill, so
``sum(volumes) + spilled == initial`` to float rounding. Simplifications: the sloshing
pendulum is the upright cylinder's whatever the tilt, and ignores turning about the hinge
itself; a pose that jumps (a teleport) kicks it, up to ``max_slosh_deg``; no splashing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from hal.exceptions import HalError, UnknownNameError
from hal.sim.vessel import LiquidParams, Vessel, VesselState
from hal.sim.vessel_geometry import ML, critical_volume, disc_overlap


class LiquidModel:
    """Liquid flowing between vessels as they move (see the module for the equations).

    Args:
        vessels: the containers (unique names); their ``volume_ml`` is the start.
        params: the model's constants.

    Raises:
        HalError: a duplicate name, or a vessel with an impossible size or volume.
    """

    def __init__(self, vessels: Sequence[Vessel], params: LiquidParams | None = None) -> None:
        params = params if params is not None else LiquidParams()
        self.params = params
        self._states: list[VesselState] = []
        self._by_name: dict[str, VesselState] = {}
        for vessel in vessels:
            vessel.validate()
            if vessel.name in self._by_name:
                raise HalError(f"duplicate vessel name {vessel.name!r}")
            state = VesselState(vessel)
            state.refresh(params.gravity)
            self._states.append(state)
            self._by_name[vessel.name] = state
        self._initial = math.fsum(s.volume for s in self._states)
        self._spilled = 0.0
        self._cos_receiver = math.cos(math.radians(params.max_receiver_tilt_deg))
        self._tan_slosh = math.tan(math.radians(params.max_slosh_deg))
        self._two_zeta = 2.0 * params.slosh_damping
        self._rated = False  # whether the last update left some vessel's rate non-zero

    # -- queries ---------------------------------------------------------------------------
    def _get(self, name: str) -> VesselState:
        try:
            return self._by_name[name]
        except KeyError:
            raise UnknownNameError("vessel", name, self._by_name) from None

    def volume(self, name: str) -> float:
        """ml now in vessel ``name``."""
        return self._get(name).volume

    def received(self, name: str) -> float:
        """ml that entered vessel ``name`` from other vessels since the start (and stayed:
        an overflow counts as spilled)."""
        return self._get(name).received

    def flow_rate(self, name: str) -> float:
        """ml/s that left vessel ``name`` in the last update."""
        return self._get(name).rate

    def tilt(self, name: str) -> float:
        """Angle, rad, between vessel ``name``'s axis and its liquid's surface normal at the
        last update (the sloshing included)."""
        s = self._get(name)
        return math.acos(max(-1.0, min(1.0, s.ax * s.nx + s.ay * s.ny + s.az * s.nz)))

    def critical_tilt(self, name: str) -> float:
        """Tilt, rad, past which vessel ``name`` pours with its current content."""
        s = self._get(name)
        if s.volume != s.cached:
            s.refresh(self.params.gravity)
        return s.theta_c

    @property
    def spilled_ml(self) -> float:
        """ml that ended outside every vessel."""
        return self._spilled

    @property
    def initial_ml(self) -> float:
        """Total liquid at the start, ml."""
        return self._initial

    # -- the step --------------------------------------------------------------------------
    def update(
        self, dt: float, poses: Mapping[str, NDArray[np.float64]], trusted: bool = False
    ) -> bool:
        """Advance ``dt`` s with every vessel at its (4, 4) pose in ``poses`` (base frame,
        m): sloshing, outflow, streams, catches and spill. Returns whether any volume
        changed.

        Args:
            trusted: the poses are a world's own (finite (4, 4) arrays, replaced and never
                changed in place when an object moves): they are not checked, and a vessel
                whose pose array and state did not change is not computed again.

        Raises:
            HalError: ``dt`` not positive, or a pose missing, of the wrong shape or not
                finite.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise HalError(f"dt must be a positive finite number of seconds, got {dt}")
        flowing: list[VesselState] = []
        for s in self._states:
            try:
                pose = poses[s.name]
            except KeyError:
                raise HalError(
                    f"no pose for vessel {s.name!r}; update needs one for every vessel: "
                    f"{', '.join(self._by_name)}"
                ) from None
            if pose is s.pose and s.at_rest:
                # the same read-only array, nothing swinging, nothing in or out since its
                # last step: nothing changes, and it pours nothing (it poured nothing then:
                # what leaves changes the volume, and a changed volume ends the rest)
                continue
            if self._move(s, dt, pose, trusted):
                flowing.append(s)
        if not flowing:  # most steps: nothing tilted past its critical angle
            if self._rated:  # the rates are all zero already otherwise
                for s in self._states:
                    s.rate = 0.0
                self._rated = False
            return False
        g = self.params.gravity
        outs: list[tuple[VesselState, float]] = []
        deliveries: list[tuple[VesselState, float]] = []
        spilled = 0.0
        for s in self._states:
            s.rate = 0.0
        for s in flowing:
            out, caught = self._pour(s, dt, g)
            if out <= 0.0:
                continue
            outs.append((s, out))
            s.rate = out / dt
            kept = 0.0
            for receiver, amount in caught:
                deliveries.append((receiver, amount))
                kept += amount
            spilled += out - kept
        for s, out in outs:
            s.volume = max(s.volume - out, 0.0)
            s.at_rest = False  # its next step refreshes what depends on the volume
        for receiver, amount in deliveries:
            full = receiver.volume + amount
            if full > receiver.cap:
                spilled += full - receiver.cap
                amount -= full - receiver.cap
                full = receiver.cap
            receiver.volume = full
            receiver.received += amount
            receiver.at_rest = False
        self._spilled += spilled
        self._rated = bool(outs)
        return self._rated

    def _move(self, s: VesselState, dt: float, pose: NDArray[np.float64], trusted: bool) -> bool:
        """Take vessel ``s``'s new (4, 4) ``pose``: axis, centre, sloshing, surface normal.
        Returns whether the surface is now past the critical tilt (it pours)."""
        if not trusted:
            pose = np.asarray(pose, dtype=float)
            if pose.shape != (4, 4):
                raise HalError(
                    f"pose of vessel {s.name!r}: expected a (4, 4) array, got shape {pose.shape}"
                )
        rows = pose.tolist()[:3]
        if not trusted:
            r0, r1, r2 = rows
            if not math.isfinite(sum(r0) + sum(r1) + sum(r2)):
                raise HalError(f"pose of vessel {s.name!r} is not finite: {r0}, {r1}, {r2}")
        (_, _, ax, cx), (_, _, ay, cy), (_, _, az, cz) = rows  # the axis and the centre
        if s.volume != s.cached:
            s.refresh(self.params.gravity)
        hinge = s.hinge
        acc_x = acc_y = 0.0
        seen = s.n_seen
        if seen:  # the horizontal velocity of the pendulum's hinge, a point of the vessel
            vx = (cx - s.cx + (ax - s.ax) * hinge) / dt
            vy = (cy - s.cy + (ay - s.ay) * hinge) / dt
            if seen > 1:
                acc_x, acc_y = (vx - s.hvx) / dt, (vy - s.hvy) / dt
            s.hvx = vx
            s.hvy = vy
            s.n_seen = 2
        else:
            s.n_seen = 1
        s.pose = pose if trusted else None
        last = s.prev_rot = s.rot
        s.rot = rows
        s.ax = ax
        s.ay = ay
        s.az = az
        s.cx = cx
        s.cy = cy
        s.cz = cz
        # at rest: still (the rotation and centre of the last pose: the hinge stood too) and
        # unswung, so the next step from the same pose changes nothing
        if s.volume <= 0.0:
            s.qx = s.qy = s.qdx = s.qdy = 0.0
            s.nx = s.ny = 0.0
            s.nz = 1.0
            s.at_rest = seen > 0 and rows == last
            return False
        # the sloshing pendulum, semi-implicit Euler (sub-steps keep wn h <= 0.25)
        wn = s.wn
        n_sub = 1 + int(wn * dt * 4.0)
        h = dt / n_sub
        k2, c = wn * wn, self._two_zeta * wn
        qx, qy, qdx, qdy = s.qx, s.qy, s.qdx, s.qdy
        for _ in range(n_sub):
            qdx += h * (-k2 * qx - c * qdx - acc_x)
            qdy += h * (-k2 * qy - c * qdy - acc_y)
            qx += h * qdx
            qy += h * qdy
        pend = s.pend
        limit = pend * self._tan_slosh
        reach = math.hypot(qx, qy)
        if reach > limit:  # the surface breaks up: keep the largest tilt, stop the swing
            qx, qy = qx * limit / reach, qy * limit / reach
            qdx = qdy = 0.0
        s.qx = qx
        s.qy = qy
        s.qdx = qdx
        s.qdy = qdy
        s.at_rest = (
            qx == 0.0 and qy == 0.0 and qdx == 0.0 and qdy == 0.0 and seen > 0 and rows == last
        )
        nx, ny = -qx / pend, -qy / pend
        norm = math.sqrt(nx * nx + ny * ny + 1.0)
        nx, ny, nz = nx / norm, ny / norm, 1.0 / norm
        s.nx = nx
        s.ny = ny
        s.nz = nz
        return ax * nx + ay * ny + az * nz < s.cos_c

    def _pour(
        self, s: VesselState, dt: float, g: float
    ) -> tuple[float, list[tuple[VesselState, float]]]:
        """ml leaving vessel ``s`` this step and how much of it each receiver catches."""
        p = self.params
        r, H = s.radius, s.height
        cos_t = max(-1.0, min(1.0, s.ax * s.nx + s.ay * s.ny + s.az * s.nz))
        theta = math.acos(cos_t)
        sin_t = math.sqrt(max(1.0 - cos_t * cos_t, 0.0))
        if sin_t < 1e-9:  # a vessel full to the brim, upright: it overflows along its x
            r0, r1, r2 = s.rot
            dx, dy, dz = r0[0], r1[0], r2[0]
        else:  # down the mouth: the component of -n normal to the axis
            dx = (cos_t * s.ax - s.nx) / sin_t
            dy = (cos_t * s.ay - s.ny) / sin_t
            dz = (cos_t * s.az - s.nz) / sin_t
        head = s.lever * math.sin(min(theta - s.theta_c, 0.5 * math.pi))
        depth = head / max(sin_t, 1e-9)
        width = 2.0 * math.sqrt(depth * (2.0 * r - depth)) if depth < r else 2.0 * r
        weir = p.discharge_coefficient * (2.0 / 3.0) * math.sqrt(2.0 * g)
        q = weir * width * head**1.5 * ML  # ml/s
        out = min(q * dt, s.volume - critical_volume(r, H, theta), s.volume)
        if out <= 0.0:
            return 0.0, []
        # the lip, and its velocity as a point of the vessel
        lx = s.cx + 0.5 * H * s.ax + r * dx
        ly = s.cy + 0.5 * H * s.ay + r * dy
        lz = s.cz + 0.5 * H * s.az + r * dz
        vlx = vly = vlz = omega = 0.0
        if s.n_seen > 1:
            (r0, r1, r2), (p0, p1, p2) = s.rot, s.prev_rot
            # the axis' angular speed, from its last two directions (w_perp of the module)
            wx = p1[2] * s.az - p2[2] * s.ay
            wy = p2[2] * s.ax - p0[2] * s.az
            wz = p0[2] * s.ay - p1[2] * s.ax
            omega = math.sqrt(wx * wx + wy * wy + wz * wz) / dt
            ex, ey, ez = lx - s.cx, ly - s.cy, lz - s.cz
            bx = r0[0] * ex + r1[0] * ey + r2[0] * ez  # R^T (lip - c): the lip in the vessel
            by = r0[1] * ex + r1[1] * ey + r2[1] * ez
            bz = r0[2] * ex + r1[2] * ey + r2[2] * ez
            # the same point at the last pose, P b + c0 (c0: the last centre, column 3)
            vlx = (lx - p0[3] - (p0[0] * bx + p0[1] * by + p0[2] * bz)) / dt
            vly = (ly - p1[3] - (p1[0] * bx + p1[1] * by + p1[2] * bz)) / dt
            vlz = (lz - p2[3] - (p2[0] * bx + p2[1] * by + p2[2] * bz)) / dt
        u = p.discharge_coefficient * (2.0 / 3.0) * math.sqrt(2.0 * g * head)
        horiz = math.hypot(s.ax, s.ay)  # the stream leaves along the axis, out of the mouth
        if horiz > 1e-9:
            vx, vy = u * s.ax / horiz + vlx, u * s.ay / horiz + vly
        else:
            vx, vy = vlx, vly
        vz = vlz
        spread = p.fan * u + p.shake * omega * s.rim_dist
        jet = out / dt / ML / math.pi  # m^3/s / pi
        hits: list[tuple[float, float, VesselState]] = []
        for k in self._states:
            if k is s or k.az < self._cos_receiver:
                continue
            rim_z = k.cz + 0.5 * k.height * k.az
            drop = lz - rim_z
            if drop >= 0.0:
                t_f = (vz + math.sqrt(vz * vz + 2.0 * g * drop)) / g
            elif drop > -k.height * k.az:
                t_f = 0.0  # the lip is down inside that vessel's height
            else:
                continue
            dist = math.hypot(
                lx + vx * t_f - (k.cx + 0.5 * k.height * k.ax),
                ly + vy * t_f - (k.cy + 0.5 * k.height * k.ay),
            )
            v_land = max(math.sqrt(vx * vx + vy * vy + (vz - g * t_f) ** 2), 1e-3)
            rho = p.stream_min_radius + math.sqrt(jet / v_land) + t_f * spread
            fraction = disc_overlap(rho, k.radius * math.sqrt(k.az), dist)
            if fraction > 0.0:
                hits.append((rim_z, fraction, k))
        caught: list[tuple[VesselState, float]] = []
        left = 1.0
        for _, fraction, k in sorted(hits, key=lambda hit: -hit[0]):
            share = min(fraction, left)
            left -= share
            caught.append((k, out * share))
        return out, caught
