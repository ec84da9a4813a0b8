"""Collision distance of one arm: how far it is from the scene and the other arm, and how
far along a joint step it can safely go.

One module for every user of the collision distance: the teleoperation's collision-aware
saturation (:mod:`hal.teleop.saturation`) and the skills' obstacle-aware execution. The
interface, :class:`CollisionDistance`, is robot-agnostic (arms by name, (7,) joint vectors);
:class:`~hal.checker_distance.CheckerDistance` implements it on a robot's
:class:`~hal.sim.collision_checker.CollisionChecker` (its coal geometry and its collision
pairs, nothing re-modelled), :func:`~hal.checker_distance.collision_distance` finds it for
a robot.

Two queries, and a step built on them:

* :meth:`CollisionDistance.proximities`: every geometry pair of arm ``A`` (its links, its
  fingers, what it holds) closer than an influence distance to the scene, the other arm or
  itself, with the distance (m) and its gradient (1/7 of a metre per rad) in ``A``'s joints;
* :meth:`CollisionDistance.safe_fraction`: the largest fraction of a joint step whose
  straight segment is free (checked as the robot checks its own steps);
* :meth:`CollisionDistance.constrained_step`: the step projected so that no pair comes
  closer than :data:`SAFETY_DISTANCE` (first-order: ``d + grad . step >= d_safe``, the
  velocity-damper constraint of Faverjon and Tournassoud), then shortened to its safe
  fraction. Along an obstacle the projection keeps the tangential part: the arm slides
  along the table instead of stopping at it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: pairs closer than this (m) constrain a step (the checker's clearance: beyond it the
#: checker proves a configuration free in one test)
INFLUENCE_DISTANCE = 0.02
#: no pair is brought closer than this (m) by a constrained step
SAFETY_DISTANCE = 0.002
#: bisection iterations of :meth:`CollisionDistance.safe_fraction` (2^-10 of the step)
BISECTIONS = 10
#: a step may not end closer than this (m) to anything it was farther from (a free
#: configuration at a hair's breadth from contact is one that coal's GJK may call either
#: way the next time, from another warm start)
CONTACT_EPSILON = 5e-4


@dataclass(frozen=True)
class Proximity:
    """One close geometry pair of an arm.

    Attributes:
        pair: the two geometry names (the arm's first when only one is on it).
        distance: m, beyond the contact the checker allows the pair (<= 0: in collision).
        gradient: (7,) d distance / d q of the arm's joints, m/rad (the other parts fixed).
    """

    pair: tuple[str, str]
    distance: float
    gradient: FloatArray


@dataclass(frozen=True)
class SafeStep:
    """What :meth:`CollisionDistance.constrained_step` made of a step.

    Attributes:
        step: (7,) the step to take, rad.
        fraction: the share of the projected step kept by the line search (1: all of it).
        constrained: a pair's distance changed the step (projection or line search).
        distance: the smallest distance (m) of a close pair at the start, or inf.
    """

    step: FloatArray
    fraction: float
    constrained: bool
    distance: float


class CollisionDistance(ABC):
    """Collision distance queries of a robot's arms (the rest of the robot where it is)."""

    @abstractmethod
    def proximities(
        self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None = None
    ) -> list[Proximity]:
        """The pairs of ``arm`` at configuration ``q`` (7,) rad closer than
        :data:`INFLUENCE_DISTANCE`; ``others``: other arms' configurations to assume
        instead of where they are (an arm already commanded this tick)."""

    @abstractmethod
    def in_collision(
        self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None = None
    ) -> bool:
        """Whether ``arm`` at ``q`` (7,) collides with anything."""

    @abstractmethod
    def motion_free(
        self,
        starts: Mapping[str, FloatArray],
        ends: Mapping[str, FloatArray],
        substeps: int = 1,
        substep_limits: Mapping[str, FloatArray] | None = None,
    ) -> bool:
        """Whether the arms moving together from ``starts`` (free) to ``ends`` (per arm,
        (7,) rad; the other arms where they are) is free, checked as the robot checks it
        in ``substeps`` steps: equal steps along the straight segment, or, for an arm in
        ``substep_limits`` ((7,) rad), each joint moving at most that far a step (a raw
        position command executed at the velocity limits)."""

    def near(self) -> bool:
        """Whether any arm may be within :data:`INFLUENCE_DISTANCE` of something now (False
        only when the robot has proven it is not: then no step needs constraining)."""
        return True

    def segment_free(
        self,
        arm: str,
        q0: FloatArray,
        q1: FloatArray,
        others: Mapping[str, FloatArray] | None = None,
        substeps: int = 1,
        substep_limit: FloatArray | None = None,
    ) -> bool:
        """Whether ``arm`` moving from ``q0`` (free) to ``q1`` (7,) is free (``others``
        still at the configurations given, the rest where it is): :meth:`motion_free`."""
        held = dict(others or {})
        starts = {**held, arm: q0}
        ends = {**held, arm: q1}
        limits = None if substep_limit is None else {arm: substep_limit}
        return self.motion_free(starts, ends, substeps, limits)

    def motion_fraction(
        self,
        starts: Mapping[str, FloatArray],
        ends: Mapping[str, FloatArray],
        substeps: int = 1,
        substep_limits: Mapping[str, FloatArray] | None = None,
    ) -> float:
        """The largest common fraction ``t`` in [0, 1] of every arm's step such that the
        motion is free (:meth:`motion_free`, bisection as :meth:`safe_fraction`)."""

        def free(t: float) -> bool:
            part = (  # the whole step exactly as given
                ends
                if t == 1.0
                else {a: starts[a] + t * (np.asarray(ends[a]) - starts[a]) for a in ends}
            )
            return self.motion_free(starts, part, substeps, substep_limits)

        return largest_free_fraction(free)

    def distance(
        self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None = None
    ) -> float:
        """The smallest distance (m) of ``arm`` at ``q`` to the scene, the other arm and
        itself, or inf beyond :data:`INFLUENCE_DISTANCE`."""
        close = self.proximities(arm, q, others)
        return min((p.distance for p in close), default=float("inf"))

    def safe_fraction(
        self,
        arm: str,
        q0: FloatArray,
        q1: FloatArray,
        others: Mapping[str, FloatArray] | None = None,
        substeps: int = 1,
        substep_limit: FloatArray | None = None,
    ) -> float:
        """The largest ``t`` in [0, 1] (to 2^-:data:`BISECTIONS`) such that the motion from
        ``q0`` to ``q0 + t (q1 - q0)`` is free (:meth:`segment_free`) and ends no closer
        than :data:`CONTACT_EPSILON` to anything it was farther from; 0 if none is."""
        near = self.distance(arm, q0, others)
        floor = min(CONTACT_EPSILON, near)

        delta = np.subtract(q1, q0)

        def free(t: float) -> bool:
            end = np.asarray(q1, dtype=float) if t == 1.0 else q0 + t * delta
            if not self.segment_free(arm, q0, end, others, substeps, substep_limit):
                return False
            return near == float("inf") or self.distance(arm, end, others) >= floor

        return largest_free_fraction(free)

    def constrained_step(
        self,
        arm: str,
        q: FloatArray,
        step: FloatArray,
        others: Mapping[str, FloatArray] | None = None,
        substeps: int = 1,
        substep_limit: FloatArray | None = None,
        iterations: int = 20,
    ) -> SafeStep:
        """``step`` (7,) rad from ``q`` (7,) made safe: projected onto the close pairs'
        constraints (:func:`project_step`: none comes closer than :data:`SAFETY_DISTANCE`,
        or closer at all inside it), then shortened to its :meth:`safe_fraction`."""
        close = self.proximities(arm, q, others)
        nearest = min((p.distance for p in close), default=float("inf"))
        s, constrained = project_step(step, close, iterations)
        fraction = self.safe_fraction(arm, q, q + s, others, substeps, substep_limit)
        if fraction < 1.0:
            constrained = True
            s = s * fraction
        return SafeStep(s, fraction, constrained, nearest)


def largest_free_fraction(free: Callable[[float], bool]) -> float:
    """The largest ``t`` in [0, 1] with ``free(t)`` (1 if ``free(1)``), by bisection to
    2^-:data:`BISECTIONS`, assuming ``free(0)``; 0 if no tested ``t`` is."""
    if free(1.0):
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if free(mid):
            lo = mid
        else:
            hi = mid
    return lo


def project_step(
    step: FloatArray, close: Sequence[Proximity], iterations: int = 20
) -> tuple[FloatArray, bool]:
    """``step`` (7,) rad projected onto ``grad_i . s >= b_i`` for the ``close`` pairs
    (alternating projections, at most ``iterations`` passes; first order: the pairs as
    measured where the step starts), and whether it changed. ``b_i = min(d_safe - d_i, 0)``
    (:data:`SAFETY_DISTANCE`): a pair farther than ``d_safe`` may come to it, one inside
    it may not come closer, one within ``2 CONTACT_EPSILON`` moves out to it (an object
    resting on its support stays: its distance counts from its allowed contact)."""
    s = np.array(step, dtype=float)
    rows = [(p.gradient, _bound(p.distance), float(p.gradient @ p.gradient)) for p in close]
    rows = [r for r in rows if r[2] > 1e-12]
    changed = False
    for _ in range(iterations if rows else 0):
        worst = 0.0
        for g, bound, gg in rows:
            gap = bound - float(g @ s)
            if gap > 1e-9:
                s += (gap / gg) * g
                worst = max(worst, gap)
        if worst == 0.0:
            break
        changed = True
    return s, changed


def _bound(distance: float) -> float:
    # within twice CONTACT_EPSILON: move out (a rim sliding on a surface comes closer at
    # second order; without this a step could only stall there)
    return max(min(SAFETY_DISTANCE - distance, 0.0), 2.0 * CONTACT_EPSILON - distance)
