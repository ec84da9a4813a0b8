"""The way on of a stuck teleoperation reference (collision-aware saturation, Cartesian).

A saturated tick whose local reference (:meth:`hal.teleop.saturation.ArmSaturation.pose`)
removed less than :attr:`~hal.teleop.saturation.SaturationConfig.resume_progress` of the
pose error is stuck: the differential IK stalls at a joint limit, at the stretched arm's
singularity or at a contact whose slide the orientation blocks. :class:`StuckResume`
solves the IK again from the arm's configuration with the collision distance as a
constraint and takes a free way toward the solution, or the best of three local moves
(see :meth:`StuckResume.way_on`); wedged (the target reachable, collision-free, but no
free way there nor a local move that gets nearer) it backs off along the way it came in by
(the configurations it went through since it last reached its target) until a free way
opens. The reference only changes on stuck ticks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from hal.arm import Arm
from hal.collision_distance import SAFETY_DISTANCE, CollisionDistance, Proximity, project_step
from hal.diff_ik import DifferentialIK, solve_ik
from hal.pose import pose_error
from hal.teleop.body_frame import FloatArray

if TYPE_CHECKING:
    from hal.teleop.saturation import SaturationConfig

#: m, how far toward the target's position a stuck reference looks for a configuration
#: with its orientation held (near enough for the straight way there to be free)
RESUME_REACH = 0.05
#: alternating projections of a stuck reference's translation onto the close pairs'
#: constraints and the joint limits
TRANSLATION_PASSES = 8
#: rad, a configuration of the way in within this (every joint) of an earlier one closes a
#: loop, which is cut out (the way back does not go round it again)
WAY_IN_TOLERANCE = 1e-2
#: the way in keeps at most this many configurations (the oldest, where the arm last
#: reached its target, is always kept)
WAY_IN_LENGTH = 2000
#: stuck ticks in a row at a contact (0.2 s at 50 Hz) before a reference whose target is
#: reachable backs off the way in: a moving target often frees it sooner
WEDGED_TICKS = 10
#: m, a wedged reference backs off only this far or farther from its target's position
#: (nearer, the pose it holds is worth more than the time a way round would take)
WEDGED_DISTANCE = 0.05


def within_limits(arm: Arm, q: FloatArray) -> FloatArray:
    """``q`` (7,) rad clipped into the arm's joint limits."""
    return np.minimum(np.maximum(q, arm.lower), arm.upper)


def free_part(
    distance: CollisionDistance,
    arm: str,
    start: FloatArray,
    q: FloatArray,
    others: Mapping[str, FloatArray] | None,
) -> tuple[FloatArray, bool]:
    """``q`` (7,) rad moved back toward ``start`` until the straight way there is free
    (and whether it was moved)."""
    t = distance.safe_fraction(arm, start, q, others)
    return (q, False) if t == 1.0 else (start + t * (q - start), True)


class StuckResume:
    """One arm's resumption of a stuck reference (the solution it keeps to across ticks).

    Args:
        arm: the arm.
        distance: the robot's collision distance (None: no obstacles).
        config: the saturation's settings.
        ik: the saturation's differential IK of the arm.
    """

    def __init__(
        self,
        arm: Arm,
        distance: CollisionDistance | None,
        config: SaturationConfig,
        ik: DifferentialIK,
    ) -> None:
        self.arm = arm
        self.distance = distance
        self.config = config
        self._ik = ik
        #: the IK solution a stuck reference is resuming toward (None: not resuming)
        self.toward_q: FloatArray | None = None
        #: the arm's configurations (7,) rad on the saturated ticks since it last reached
        #: its target, oldest first, loops cut out (:data:`WAY_IN_TOLERANCE`)
        self.way_in: list[FloatArray] = []
        #: backing off along :attr:`way_in` (wedged), until a free way opens
        self.retreating = False
        #: stuck ticks in a row at a contact with a reachable target (:data:`WEDGED_TICKS`)
        self.wedged_ticks = 0

    @property
    def catching_up(self) -> bool:
        """Whether the reference is on a free way to a configuration reaching the target
        (or backing off toward one): the arm goes at its joint velocity limits, the
        target's speed limit does not apply."""
        return self.toward_q is not None or self.retreating

    def reset(self) -> None:
        """Not resuming (the target was reached, or tracking starts again)."""
        self.toward_q = None
        self.way_in = []
        self.retreating = False
        self.wedged_ticks = 0

    def _record(self, q: FloatArray) -> None:
        """Add ``q`` (7,) rad to the way in, cutting out the loop it closes (if any)."""
        way = self.way_in
        if way:
            gaps = np.max(np.abs(np.array(way) - q), axis=1)
            near = np.flatnonzero(gaps <= WAY_IN_TOLERANCE)
            if near.size:  # back where it was: the way since then is a loop
                del way[int(near[0]) + 1 :]
                return
        way.append(np.array(q, dtype=float))
        if len(way) > WAY_IN_LENGTH:
            del way[1]

    def _clip(self, q: FloatArray) -> FloatArray:
        return within_limits(self.arm, q)

    def _straight(
        self, start: FloatArray, q: FloatArray, others: Mapping[str, FloatArray] | None
    ) -> tuple[FloatArray, bool]:
        assert self.distance is not None
        return free_part(self.distance, self.arm.name, start, q, others)

    def way_on(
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
        * Wedged: at a contact (``close`` pairs), :data:`WEDGED_DISTANCE` or more from
          the target's position, a collision-free solution exists but its way is blocked
          and no move gets nearer by
          :attr:`SaturationConfig.resume_progress`, :data:`WEDGED_TICKS` ticks in a row:
          the arm backs off along the way it came in by (:meth:`_retreat`), on the next
          ticks too, until a free way to a solution opens or it is back where it last
          reached its target.
        """
        self._record(start)
        e_start = self._error(start, goal)
        e_local = self._error(q_local, goal)
        progress = self.config.resume_progress
        resuming = self.catching_up
        if not resuming and e_local <= e_start - progress:
            return None
        candidates: list[tuple[float, FloatArray, bool]] = []
        solved = self._solve(goal, start, others, self.toward_q)
        self.toward_q = None
        if solved is not None:
            way = self._toward(solved, start, others, budget)
            if way is not None:
                q, constrained = way
                if solved[1]:  # a free way to the target: taken, and kept to
                    self.toward_q = solved[0]
                    self.retreating = False
                    return q, constrained, self._reaches(q, goal)
                candidates.append((self._error(q, goal), q, constrained))
        if solved is None or not self.retreating:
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
        best = min(candidates, key=lambda c: c[0], default=None)
        wedged = (
            solved is not None
            and bool(close)
            and (best is None or best[0] > e_start - progress)
            and self._position_error(start, goal) >= WEDGED_DISTANCE
        )
        self.wedged_ticks = self.wedged_ticks + 1 if wedged else 0
        if solved is not None and (self.retreating or self.wedged_ticks >= WEDGED_TICKS):
            # reachable, but not from here: back off the way it came in by
            back = self._retreat(start, others, budget)
            self.retreating = back is not None
            if back is not None:
                return back, True, False
        self.retreating = False
        if best is None:
            return None
        error, q, hit = best
        if error < e_local:
            return q, hit, False
        # none nearer in pose: the one nearest in position, if it is (off a contact, the
        # orientation comes after)
        distance = self._position_error(q_local, goal) - progress
        ways = [(self._position_error(c[1], goal), c[1], c[2]) for c in candidates]
        error, q, hit = min(ways, key=lambda c: c[0])
        return (q, hit, False) if error < distance else None

    def _retreat(
        self,
        start: FloatArray,
        others: Mapping[str, FloatArray] | None,
        budget: FloatArray | None,
    ) -> FloatArray | None:
        """``start`` (7,) rad moved back along :attr:`way_in` (the configurations it went
        through, free when it was there), each joint at most ``budget`` (7,) rad (None:
        the velocity limits over :attr:`SaturationConfig.ik_period`), cut where the
        straight way there stops being free; the configurations passed are dropped.
        None: no way back (at its start, or blocked)."""
        limit = self.arm.velocity_limit * self.config.ik_period if budget is None else budget
        way = self.way_in
        q = np.array(start, dtype=float)
        left = 1.0  # of the budget
        k = len(way) - 1
        while k >= 0 and left > 0.0:
            delta = way[k] - q
            need = float(np.max(np.abs(delta) / limit))
            if need <= left:
                q, left, k = way[k].copy(), left - need, k - 1
            else:
                q, left = q + delta * (left / need), 0.0
        if float(np.max(np.abs(q - start))) <= 1e-9:
            return None
        if self.distance is not None:
            q, cut = self._straight(start, q, others)
            if cut:  # short of the configurations it aimed at: they stay on the way
                return None if float(np.max(np.abs(q - start))) <= 1e-9 else q
        del way[max(k, 0) + 1 :]
        return q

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
        freely if any (``free``: :meth:`CollisionDistance.segment_free`), the nearest of
        those at the velocity limits (the target moves: the solution resumed toward may
        not stay the nearest); found from ``resumed`` (the configuration being resumed
        toward), from ``start``, from where the arm last reached its target (the start of
        :attr:`way_in`: the operator often comes back), and from halfway between ``start``
        and the middle of the joint ranges (the differential IK hardly moves a joint off
        its limit: from a straight elbow it stays in the stretched arm's local minimum);
        None if none of them reaches it."""
        arm = self.arm
        seeds = [] if resumed is None else [resumed]
        seeds += [start, *self.way_in[:1], 0.5 * start + 0.25 * (arm.lower + arm.upper)]
        blocked = None
        best: tuple[float, FloatArray] | None = None
        for seed in seeds:
            q, _ = solve_ik(arm, goal, seed, iterations=self.config.resume_iterations)
            if not self._reaches(q, goal):
                continue
            if self.distance is not None:
                if self.distance.in_collision(arm.name, q, others):
                    continue
                if not self.distance.segment_free(arm.name, start, q, others):
                    blocked = q if blocked is None else blocked
                    continue
            time = float(np.max(np.abs(q - start) / arm.velocity_limit))
            if best is None or time < best[0]:
                best = (time, q)
        if best is not None:
            return best[1], True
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
