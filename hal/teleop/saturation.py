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
distance as a constraint (:meth:`ArmSaturation._resume`). If ``q_ref``
reaches the target, the target is unchanged (``kind`` "none"); otherwise the *saturated
target* is where ``q_ref`` got: "reach" (joint limits, beyond the arm's length, or faster
than the arm can move this tick) or "collision" (an obstacle stopped it). The arm goes to
the saturated target, so it keeps going along the boundary and resumes tracking as soon
as the target is reachable again. Joint limits are never passed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from hal.arm import Arm
from hal.collision_distance import SAFETY_DISTANCE, CollisionDistance, Proximity, project_step
from hal.demonstration import SATURATION_KINDS
from hal.diff_ik import DifferentialIK, solve_ik
from hal.pose import from_pose7, pose_error, to_pose7_s
from hal.teleop.body_frame import FloatArray

KINDS = SATURATION_KINDS
#: m, how far toward the target's position a stuck reference looks for a configuration
#: with its orientation held (near enough for the straight way there to be free)
RESUME_REACH = 0.05
#: alternating projections of a stuck reference's translation onto the close pairs'
#: constraints and the joint limits
TRANSLATION_PASSES = 8


@dataclass(frozen=True)
class SaturationConfig:
    """Settings of the saturation.

    Attributes:
        iterations: reference iterations per tick.
        position_tolerance: m; rotation_tolerance: rad: the reference this close to the
            target counts as having reached it (the target is reachable).
        joint_tolerance: rad, the same in joint mapping.
        ik_period: s, the period of one reference IK iteration (its steps are at most the
            velocity limits times this).
        rotation_weight: when the target is out of reach, the reference continues for as
            many iterations again with its rotation error weighted by this (m/rad): the
            position comes first, the nearest reachable pose is near in position.
        resume_progress: m, a saturated tick whose reference removed less than this of
            the pose error (its norm, the rotation weighted by ``rotation_weight``) is
            stuck: the local reference stalls at a joint limit, at the stretched arm's
            singularity or at a contact it cannot slide off, or moves away; it then
            resumes (:meth:`ArmSaturation._resume`).
        resume_iterations: iterations of the IK that resumption solves
            (:func:`hal.diff_ik.solve_ik`).
    """

    iterations: int = 8
    position_tolerance: float = 1e-3
    rotation_tolerance: float = math.radians(1.0)
    joint_tolerance: float = 1e-3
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
        kind: "none", "reach" or "collision" (:data:`KINDS`).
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
        #: the IK solution a stuck reference is resuming toward (None: not resuming)
        self._resume_q: FloatArray | None = None

    def reset(self) -> None:
        """Start again from the arm's configuration at the next call."""
        self.q_ref = None
        self._last_kind = "none"
        self._resume_q = None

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
        """``q`` moved back toward ``start`` until the straight way there is free (and
        whether it was moved)."""
        assert self.distance is not None
        t = self.distance.safe_fraction(self.arm.name, start, q, others)
        return (q, False) if t == 1.0 else (start + t * (q - start), True)

    def _clip(self, q: FloatArray) -> FloatArray:
        return np.minimum(np.maximum(q, self.arm.lower), self.arm.upper)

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
        reference resumes (:meth:`_resume`)."""
        arm = self.arm
        start = np.array(start, dtype=float)
        # the close pairs where the arm is, once: the tick's motion is small (first order)
        close = self._close(start, others)
        lo = arm.lower if budget is None else np.maximum(arm.lower, start - budget)
        hi = arm.upper if budget is None else np.minimum(arm.upper, start + budget)
        goal = from_pose7(desired)
        q, hit, reached = self._reference(goal, start, close, lo, hi, others)
        if not reached:
            resumed = self._resume(goal, start, q, close, others, budget)
            if resumed is not None:
                q, hit, reached = resumed
        if reached:
            self._resume_q = None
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
        for k in range(2 * c.iterations + 1):
            e = pose_error(arm.forward_kinematics(None, q), goal)
            if (
                float(np.linalg.norm(e[:3])) < c.position_tolerance
                and float(np.linalg.norm(e[3:])) < c.rotation_tolerance
            ):
                reached = True
                break
            if k == c.iterations:  # not reached: the position first
                weight[3:] = c.rotation_weight
            if k == 2 * c.iterations:
                break
            qdot = self._ik.joint_velocities(
                e * weight * (0.5 / dt), dt, q=q, jacobian=arm.jacobian(None, q)
            )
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

    def _resume(
        self,
        goal: FloatArray,
        start: FloatArray,
        q_local: FloatArray,
        close: list[Proximity],
        others: Mapping[str, FloatArray] | None,
        budget: FloatArray | None,
    ) -> tuple[FloatArray, bool, bool] | None:
        """A stuck tick's way on from ``start`` (7,) rad, ``(q, hit, reached)``, or None:
        the local reference ``q_local`` (7,) stands. The reference is stuck when it
        removed less than :attr:`SaturationConfig.resume_progress` of the pose error
        (:meth:`_error`): it stalls at a joint limit, at the stretched arm's singularity or
        at a contact whose slide the orientation blocks, or it moves away.

        * A configuration reaching ``goal`` (4, 4) to which the straight joint-space way
          is free (:meth:`_solve`) is gone toward (:meth:`_toward`, each joint at most
          ``budget`` (7,) rad), and kept to on the next ticks (the IK warm-started from
          it, so that the arm keeps to one solution) until the target is reached or has
          no such configuration any more.
        * Otherwise the best of: a step along the obstacles toward a blocked solution; a
          step toward a configuration :data:`RESUME_REACH` closer to the target's
          position with the orientation held; a one-step translation lifted off the close
          pairs (:meth:`_translation`). It is taken if it is nearer the target than
          ``q_local`` (pose error), or else nearer in position (off a contact, the
          orientation comes after).
        """
        e_local = self._error(q_local, goal)
        resuming = self._resume_q is not None
        if not resuming and e_local <= self._error(start, goal) - self.config.resume_progress:
            return None
        candidates: list[tuple[float, FloatArray, bool]] = []
        solved = self._solve(goal, start, others, self._resume_q)
        self._resume_q = None
        if solved is not None:
            way = self._toward(solved, start, others, budget)
            if way is not None:
                q, constrained = way
                if solved[1]:  # a free way to the target: taken, and kept to
                    self._resume_q = solved[0]
                    return q, constrained, self._reaches(q, goal)
                candidates.append((self._error(q, goal), q, constrained))
        # the position first, the orientation held, a short way (RESUME_REACH) toward it
        current = self.arm.forward_kinematics(None, start)
        held = current.copy()
        offset = goal[:3, 3] - current[:3, 3]
        norm = float(np.linalg.norm(offset))
        held[:3, 3] += offset * min(1.0, RESUME_REACH / norm) if norm > 0.0 else 0.0
        way = self._toward(self._solve(held, start, others, None), start, others, budget)
        if way is not None:
            q, constrained = way
            candidates.append((self._error(q, goal), q, constrained))
        q, hit = self._translation(goal, start, close, others, budget)
        candidates.append((self._error(q, goal), q, hit))
        error, q, hit = min(candidates, key=lambda c: c[0])
        if error < e_local:
            return q, hit, False
        # none nearer in pose: the one nearest in position, if it is (off a contact, the
        # orientation comes after)
        distance = self._position_error(q_local, goal) - self.config.resume_progress
        ways = [(self._position_error(c[1], goal), c[1], c[2]) for c in candidates]
        error, q, hit = min(ways, key=lambda c: c[0])
        return (q, hit, False) if error < distance else None

    def _toward(
        self,
        solved: tuple[FloatArray, bool] | None,
        start: FloatArray,
        others: Mapping[str, FloatArray] | None,
        budget: FloatArray | None,
    ) -> tuple[FloatArray, bool] | None:
        """``(q, constrained)``: ``start`` (7,) rad moved toward the configuration of
        ``solved`` (:meth:`_solve`), each joint at most ``budget`` (7,) rad; along the
        obstacles in the way (:meth:`CollisionDistance.constrained_step`) if the straight
        segment there is not free; cut where it stops being free. None: no step."""
        if solved is None:
            return None
        solution, free = solved
        whole = solution - start
        step = whole if budget is None else np.clip(whole, -budget, budget)
        constrained = False
        if self.distance is not None:
            name = self.arm.name
            if not free:  # along what is in the way
                safe = self.distance.constrained_step(name, start, step, others)
                step, constrained = self._clip(start + safe.step) - start, safe.constrained
                if budget is not None:
                    step = np.clip(step, -budget, budget)
            if constrained or not np.array_equal(step, whole):
                # off the free segment (or moved by the projection): checked again
                t = self.distance.safe_fraction(name, start, start + step, others)
                step, constrained = step * t, constrained or t < 1.0
        if float(np.max(np.abs(step))) <= 1e-9:
            return None
        return start + step, constrained

    def _translation(
        self,
        goal: FloatArray,
        start: FloatArray,
        close: list[Proximity],
        others: Mapping[str, FloatArray] | None,
        budget: FloatArray | None,
    ) -> tuple[FloatArray, bool]:
        """``(q, hit)``: ``start`` (7,) rad moved by one differential-IK step toward the
        position of ``goal`` (4, 4), the orientation held (first order), scaled into
        ``budget`` (7,) rad, then projected along the ``close`` pairs and away from them
        (by :data:`~hal.collision_distance.SAFETY_DISTANCE`, first order) and into the
        joint limits and the budget (alternately), and cut where it stops being free."""
        arm = self.arm
        dt = self.config.ik_period
        twist = np.zeros(6)
        twist[:3] = (goal[:3, 3] - arm.forward_kinematics(None, start)[:3, 3]) / dt
        jacobian = arm.jacobian(None, start)
        step = self._ik.joint_velocities(twist, dt, q=start, jacobian=jacobian) * dt
        lo, hi = arm.lower - start, arm.upper - start
        if budget is not None:
            ratio = float(np.max(np.abs(step) / budget))
            step = step / ratio if ratio > 1.0 else step
            lo, hi = np.maximum(lo, -budget), np.minimum(hi, budget)
        hit = False
        if close:  # and off them: each pair counted SAFETY_DISTANCE closer than it is
            lifted = [replace(p, distance=p.distance - SAFETY_DISTANCE) for p in close]
            for _ in range(TRANSLATION_PASSES):
                step, changed = project_step(step, lifted)
                hit = hit or changed
                boxed = np.minimum(np.maximum(step, lo), hi)
                if np.array_equal(boxed, step):
                    break
                step = boxed
        q = start + np.minimum(np.maximum(step, lo), hi)
        if self.distance is not None:
            q, cut = self._straight(start, q, others)
            hit = hit or cut
        return q, hit

    def _solve(
        self,
        goal: FloatArray,
        start: FloatArray,
        others: Mapping[str, FloatArray] | None,
        resumed: FloatArray | None,
    ) -> tuple[FloatArray, bool] | None:
        """``(q, free)``: a collision-free configuration (7,) reaching ``goal`` (4, 4)
        (:func:`~hal.diff_ik.solve_ik`), one the straight segment from ``start`` reaches
        freely if any (``free``: :meth:`CollisionDistance.segment_free`); found from
        ``resumed`` (the configuration being resumed toward), from ``start``, and from
        halfway between ``start`` and the middle of the joint ranges (the differential IK
        hardly moves a joint off its limit: from a straight elbow it stays in the
        stretched arm's local minimum); None if none of them reaches it."""
        arm = self.arm
        seeds = [start] if resumed is None else [resumed, start]
        seeds.append(0.5 * start + 0.25 * (arm.lower + arm.upper))
        blocked = None
        for seed in seeds:
            q, _ = solve_ik(arm, goal, seed, iterations=self.config.resume_iterations)
            if not self._reaches(q, goal):
                continue
            if self.distance is None:
                return q, True
            if self.distance.in_collision(arm.name, q, others):
                continue
            if self.distance.segment_free(arm.name, start, q, others):
                return q, True
            if blocked is None:
                blocked = q
        return None if blocked is None else (blocked, False)

    def _reaches(self, q: FloatArray, goal: FloatArray) -> bool:
        """Whether the gripper at ``q`` (7,) is at ``goal`` (4, 4) within the tolerances."""
        c = self.config
        e = pose_error(self.arm.forward_kinematics(None, q), goal)
        return (
            float(np.linalg.norm(e[:3])) < c.position_tolerance
            and float(np.linalg.norm(e[3:])) < c.rotation_tolerance
        )

    def _position_error(self, q: FloatArray, goal: FloatArray) -> float:
        """m, how far the gripper at ``q`` (7,) is from the position of ``goal`` (4, 4)."""
        return float(np.linalg.norm(goal[:3, 3] - self.arm.forward_kinematics(None, q)[:3, 3]))

    def _error(self, q: FloatArray, goal: FloatArray) -> float:
        """m, the pose error of the gripper at ``q`` (7,) to ``goal`` (4, 4), its rotation
        weighted by :attr:`SaturationConfig.rotation_weight` (the position first, as the
        reference when the target is out of reach)."""
        e = pose_error(self.arm.forward_kinematics(None, q), goal)
        e[3:] *= self.config.rotation_weight
        return float(np.linalg.norm(e))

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
