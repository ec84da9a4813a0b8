"""Collision-aware saturation of the teleoperation target: the nearest safe pose along the
way when the operator's scaled target is out of reach, across the other arm or in the
table.

Every tick, per arm, a *reference configuration* ``q_ref`` starts from the arm's
configuration and moves toward the operator's target within what the arm can do in one
tick (its velocity limits times the period): a few iterations of the differential IK
(Cartesian mode; the position first once the pose is out of reach) or the rate-limited
joint step (joint mapping), projected along the close obstacles (first order,
:func:`hal.collision_distance.project_step`) and cut where the straight way there stops
being free (:meth:`hal.collision_distance.CollisionDistance.safe_fraction`). A reference
that is stuck (at a joint limit, at the stretched arm's singularity, wedged at a contact)
resumes through the IK solved again from the arm's configuration with the collision
distance as a constraint (:mod:`hal.teleop.resume`). If ``q_ref``
reaches the target, the target is unchanged (``kind`` "none"); otherwise the *saturated
target* is where ``q_ref`` got: "reach" (joint limits, beyond the arm's length, or faster
than the arm can move this tick) or "collision" (an obstacle stopped it). The arm goes to
the saturated target, so it keeps going along the boundary and resumes tracking as soon
as the target is reachable again. Joint limits are never passed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hal.arm import Arm
from hal.collision_distance import CollisionDistance, Proximity, project_step
from hal.diff_ik import DifferentialIK
from hal.pose import from_pose7, pose_error, to_pose7_s
from hal.teleop.body_frame import FloatArray
from hal.teleop.resume import StuckResume, free_part, within_limits


def _norm(v: FloatArray) -> float:
    """The Euclidean norm of the vector ``v`` as ``np.linalg.norm`` computes it (the
    square root of its dot product with itself), without its argument handling."""
    return math.sqrt(float(v.dot(v)))


@dataclass(frozen=True)
class SaturationConfig:
    """Settings of the saturation.

    Attributes:
        iterations: reference iterations per tick.
        position_tolerance: m; rotation_tolerance: rad: the reference this close to the
            target counts as having reached it (the target is reachable).
        ik_period: s, the period of one reference IK iteration (its steps are at most the
            velocity limits times this).
        rotation_weight: when the target is out of reach, the reference continues for as
            many iterations again with its rotation error weighted by this (m/rad): the
            position comes first, the nearest reachable pose is near in position.
        resume_progress: m, a saturated tick whose reference removed less than this of
            the pose error (its norm, the rotation weighted by ``rotation_weight``) is
            stuck: the local reference stalls at a joint limit, at the stretched arm's
            singularity or at a contact it cannot slide off, or moves away; it then
            resumes (:mod:`hal.teleop.resume`).
        resume_iterations: iterations of the IK that resumption solves
            (:func:`hal.diff_ik.solve_ik`).
    """

    iterations: int = 8
    position_tolerance: float = 1e-3
    rotation_tolerance: float = math.radians(1.0)
    ik_period: float = 0.05
    rotation_weight: float = 0.1
    resume_progress: float = 1e-3
    resume_iterations: int = 100


@dataclass(frozen=True)
class TickTarget:
    """One arm's target of one tick.

    Attributes:
        desired: (7,) the scaled target ``[x, y, z, qx, qy, qz, qw]`` (m), before saturation.
        target: (7,) the target after saturation (what the robot tracks).
        kind: "none", "reach" or "collision" (:data:`hal.demonstration.SATURATION_KINDS`).
        q_ref: (7,) the reference configuration reaching ``target`` (rad).
    """

    desired: tuple[float, ...]
    target: tuple[float, ...]
    kind: str
    q_ref: FloatArray

    @property
    def saturated(self) -> bool:
        return self.kind != "none"


class ArmSaturation:
    """The saturation of one arm (its reference configuration across ticks).

    Args:
        arm: the arm.
        distance: the robot's collision distance (None: reach saturation only).
        config: settings.
    """

    def __init__(
        self,
        arm: Arm,
        distance: CollisionDistance | None,
        config: SaturationConfig | None = None,
    ) -> None:
        self.arm = arm
        self.distance = distance
        self.config = config or SaturationConfig()
        self._ik = DifferentialIK(arm)
        self.q_ref: FloatArray | None = None
        self._last_kind = "none"
        #: the way on of a stuck reference (:mod:`hal.teleop.resume`)
        self.resume = StuckResume(arm, distance, self.config, self._ik)

    def reset(self) -> None:
        """Start again from the arm's configuration at the next call."""
        self.q_ref = None
        self._last_kind = "none"
        self.resume.reset()

    def safe_step(
        self,
        q: FloatArray,
        step: FloatArray,
        period: float,
        substeps: int = 1,
        others: Mapping[str, FloatArray] | None = None,
        raw: bool = False,
    ) -> tuple[FloatArray, bool]:
        """The command step ``step`` (7,) rad from ``q`` made safe (``True``) or as it was
        (``False``: nothing was in the way): constrained by the collision distance, then
        within the velocity limits over ``period`` s (scaled down) and the joint limits
        (clipped, and then cut to its safe fraction again). ``substeps``: the robot steps
        it is executed in (each is checked as the robot checks it); ``raw``: executed as a
        raw position command (each joint at its velocity limit, not along a straight
        segment)."""
        if self.distance is None:
            return step, False
        name = self.arm.name
        limit = self.arm.velocity_limit * (period / max(substeps, 1)) if raw else None
        safe = self.distance.constrained_step(name, q, step, others, substeps, limit)
        if not safe.constrained:
            return step, False
        s = safe.step
        ratio = float(np.max(np.abs(s) / (self.arm.velocity_limit * period)))
        if ratio > 1.0:  # a part of a free segment is free
            s = s / ratio
        clipped = self._clip(q + s) - q
        if not np.array_equal(clipped, s):
            s = clipped * self.distance.safe_fraction(name, q, q + clipped, others, substeps, limit)
        return s, True

    def _close(self, q: FloatArray, others: Mapping[str, FloatArray] | None) -> list[Proximity]:
        return [] if self.distance is None else self.distance.proximities(self.arm.name, q, others)

    def _straight(
        self, start: FloatArray, q: FloatArray, others: Mapping[str, FloatArray] | None
    ) -> tuple[FloatArray, bool]:
        assert self.distance is not None
        return free_part(self.distance, self.arm.name, start, q, others)

    def _clip(self, q: FloatArray) -> FloatArray:
        return within_limits(self.arm, q)

    def pose(
        self,
        desired: list[float],
        start: FloatArray,
        others: Mapping[str, FloatArray] | None = None,
        budget: FloatArray | None = None,
    ) -> TickTarget:
        """Saturate the Cartesian target ``desired`` (7,) (m, unit quaternion) from the
        configuration ``start`` (7,) rad (the arm's: the reference is where the arm can
        get from where it is); ``budget`` (7,) rad: how far each joint can move in the
        tick (the velocity limits times the period; None: no bound). A target farther
        than the budget allows is saturated ("reach": out of reach this tick). A stuck
        reference resumes (:class:`~hal.teleop.resume.StuckResume`)."""
        arm = self.arm
        start = np.array(start, dtype=float)
        # the close pairs where the arm is, once: the tick's motion is small (first order)
        close = self._close(start, others)
        lo = arm.lower if budget is None else np.maximum(arm.lower, start - budget)
        hi = arm.upper if budget is None else np.minimum(arm.upper, start + budget)
        goal = from_pose7(desired)
        q, hit, reached = self._reference(goal, start, close, lo, hi, others)
        if not reached:
            resumed = self.resume.way_on(goal, start, q, close, others, budget)
            if resumed is not None:
                q, hit, reached = resumed
        if reached:
            self.resume.reset()
        self.q_ref = q
        if reached:
            self._last_kind = "none"
            return TickTarget(tuple(desired), tuple(desired), "none", q)
        target = to_pose7_s(arm.forward_kinematics(None, q))
        self._last_kind = "collision" if hit else "reach"
        return TickTarget(tuple(desired), target, self._last_kind, q)

    def _reference(
        self,
        goal: FloatArray,
        start: FloatArray,
        close: list[Proximity],
        lo: FloatArray,
        hi: FloatArray,
        others: Mapping[str, FloatArray] | None,
    ) -> tuple[FloatArray, bool, bool]:
        """The local reference ``(q, hit, reached)``: twice :attr:`SaturationConfig.
        iterations` differential-IK iterations from ``start`` toward ``goal`` (4, 4)
        within ``lo``..``hi`` (7,) rad, projected along the ``close`` pairs, the rotation
        weighted by :attr:`SaturationConfig.rotation_weight` after the first half (the
        position first), cut where the straight way there stops being free."""
        c = self.config
        arm = self.arm
        q = start
        dt = c.ik_period
        hit = False
        reached = False
        weight = np.ones(6)
        # the arm's own configuration: its pose and Jacobian as the robot has them (the
        # same numbers, without building and checking a configuration)
        here = np.array_equal(start, arm.state().q)
        for k in range(2 * c.iterations + 1):
            now = here and k == 0
            e = pose_error(
                arm.forward_kinematics() if now else arm.forward_kinematics(None, q), goal
            )
            if _norm(e[:3]) < c.position_tolerance and _norm(e[3:]) < c.rotation_tolerance:
                reached = True
                break
            if k == c.iterations:  # not reached: the position first
                weight[3:] = c.rotation_weight
            if k == 2 * c.iterations:
                break
            jacobian = arm.jacobian() if now else arm.jacobian(None, q)
            # (a weight of ones leaves the error as it is, to the bit)
            twist = (e * weight if k >= c.iterations else e) * (0.5 / dt)
            qdot = self._ik.joint_velocities(twist, dt, q=q, jacobian=jacobian)
            q = np.minimum(np.maximum(q + qdot * dt, lo), hi)
            if close:
                moved, constrained = project_step(q - start, close)
                hit = hit or constrained
                q = np.minimum(np.maximum(start + moved, lo), hi)
        if self.distance is not None:
            q, cut = self._straight(start, q, others)
            hit = hit or cut
            reached = reached and not cut
        return q, hit, reached

    def joints(
        self,
        desired_q: FloatArray,
        start: FloatArray,
        others: Mapping[str, FloatArray] | None = None,
        budget: FloatArray | None = None,
    ) -> TickTarget:
        """Saturate the joint target ``desired_q`` (7,) rad (within the limits) from the
        configuration ``start`` (7,) rad (the arm's); ``budget`` (7,) rad: how far each
        joint can move in the tick (None: no bound). A target beyond the budget is
        saturated ("reach": out of reach this tick), one whose way collides at the
        obstacle ("collision")."""
        arm = self.arm
        start = np.array(start, dtype=float)
        close = self._close(start, others)
        lo = arm.lower if budget is None else np.maximum(arm.lower, start - budget)
        hi = arm.upper if budget is None else np.minimum(arm.upper, start + budget)
        goal = np.minimum(np.maximum(desired_q, lo), hi)
        desired = to_pose7_s(arm.forward_kinematics(None, desired_q))
        free = self.distance is None or self.distance.segment_free(arm.name, start, goal, others)
        if free and np.array_equal(goal, desired_q):
            self.q_ref = np.array(desired_q, dtype=float)
            return TickTarget(desired, desired, "none", self.q_ref)
        q = goal
        hit = not free
        if not free:  # toward the goal, along what is in the way
            moved, _ = project_step(goal - start, close)
            q, _ = self._straight(start, np.minimum(np.maximum(start + moved, lo), hi), others)
        self.q_ref = q
        target = to_pose7_s(arm.forward_kinematics(None, q))
        return TickTarget(desired, target, "collision" if hit else "reach", q)
