"""Broad phase of the collision distance (:mod:`hal.collision_distance`): which geometry
pairs of a :class:`~hal.sim.collision_checker.CollisionChecker` are certainly far, so that
the exact tests of the pairs (coal's) only run where they can answer differently.

Two facilities, both exact (the same answers as the checker's tests, never a guess):

* :meth:`BroadPhase.close_candidates`: the pairs of an arm whose bounding boxes, grown by
  the pair's influence margin, overlap (Pinocchio's broad-phase manager with its collect
  callback): a pair outside cannot be within the margin, so coal's test of it is false;
* :meth:`BroadPhase.proves`: a *clearance certificate*. At a configuration ``q_c`` the
  distances of the pairs within :data:`CERTIFIED_RANGE` are measured (the others are
  farther, by their grown boxes); at a configuration ``q`` a pair's distance is then at
  least its distance at ``q_c`` less how far its two geometries can have moved relative to
  each other, ``sum_j |q_j - q_c,j| r_kj`` over the joints ``j`` between them in the
  kinematic tree (``r_kj``: the farthest point of the pair's geometry on that side from
  joint ``j``, :func:`~hal.sim.collision_checker.farthest_points`; 1 for a prismatic
  joint). Where that bound is :data:`PROOF_MARGIN` beyond a test's margin for every
  pair, the checker's test answers "no pair within it" (free, or clear) for certain.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hal.sim.collision_checker import BROAD_PHASE, CLEARANCE, farthest_points, shape_radius

if TYPE_CHECKING:
    from hal.sim.collision_checker import CollisionChecker

FloatArray = NDArray[np.float64]

#: m: a clearance certificate measures the pairs closer than this (beyond their margin);
#: the farther ones count as this far
CERTIFIED_RANGE = 0.1
#: m: a bound must clear a test's margin by this much to decide the test (far above coal's
#: tolerances: the test at the margin cannot answer otherwise)
PROOF_MARGIN = 1e-3

_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def _pair_weights(model: pin.Model, geom: pin.GeometryModel) -> FloatArray:
    """(pairs, nq) per collision pair, how far (m) a unit motion of each configuration
    coordinate can move its two geometries relative to each other: for a joint between
    them in the kinematic tree, the farthest point of the geometry on its side from it
    (m/rad; 1 for a prismatic joint), 0 for the others (they move both alike)."""
    objects = geom.geometryObjects
    n = model.njoints
    # ancestors[j, i]: joint i is joint j or above it (the world, 0, moves nothing)
    ancestors = np.zeros((n, n), dtype=bool)
    for j in range(1, n):
        i = j
        while i > 0:
            ancestors[j, i] = True
            i = model.parents[i]
    far = np.array(
        [
            farthest_points(
                model,
                [
                    (
                        obj.parentJoint,
                        float(np.linalg.norm(obj.placement.translation))
                        + shape_radius(obj.geometry),
                    )
                ],
            )
            for obj in objects
        ]
    )
    prismatic = np.array([model.joints[j].shortname() in _PRISMATIC for j in range(n)])
    first = np.array([p.first for p in geom.collisionPairs], dtype=int)
    second = np.array([p.second for p in geom.collisionPairs], dtype=int)
    joint = np.array([o.parentJoint for o in objects], dtype=int)
    a, b = ancestors[joint[first]], ancestors[joint[second]]
    side_a, side_b = a & ~b, b & ~a
    per_joint = np.where(side_a, far[first], 0.0) + np.where(side_b, far[second], 0.0)
    per_joint[:, prismatic] = (side_a | side_b)[:, prismatic]
    weights = np.zeros((len(first), model.nq))
    for j in range(1, n):
        weights[:, model.joints[j].idx_q] = per_joint[:, j]
    return weights


def _geometry_data(
    geom: pin.GeometryModel, margins: FloatArray, active: NDArray[np.bool_]
) -> pin.GeometryData:
    """Geometry data of ``geom`` with each pair's security margin ``margins`` (pairs,) m
    and only the ``active`` (pairs,) pairs on."""
    gd = pin.GeometryData(geom)
    n = len(geom.geometryObjects)
    first = np.array([p.first for p in geom.collisionPairs], dtype=int)
    second = np.array([p.second for p in geom.collisionPairs], dtype=int)
    lo, hi = np.minimum(first, second), np.maximum(first, second)
    margin_map = np.zeros((n, n))
    margin_map[lo, hi] = margins
    gd.setSecurityMargins(geom, margin_map, True, False)
    active_map = np.zeros((n, n), dtype=bool)
    active_map[lo[active], hi[active]] = True
    gd.setActiveCollisionPairs(geom, active_map, True)
    return gd


class BroadPhase:
    """The broad phase of one checker's pairs (rebuilt by :meth:`sync` when its objects
    change).

    Args:
        checker: the robot's collision checker.
        arm_pairs: per arm, the indices of the pairs it moves (ascending).
        influence: m, the margin of the close pairs beyond the checker's own.
    """

    def __init__(
        self,
        checker: CollisionChecker,
        arm_pairs: dict[str, list[int]],
        influence: float,
    ) -> None:
        c = checker
        model, geom = c.model, c.geom
        self.checker = checker
        #: m, the clearance of :meth:`CollisionChecker.is_clear`
        self.clearance = CLEARANCE
        self.model = model
        self.geom = geom
        self.version = c.version
        margins = [float(r.security_margin) for r in c.geom_data.collisionRequests]
        active = c.geom_data.activeCollisionPairs
        self.margins = np.array(margins)
        objects = geom.geometryObjects
        pairs = geom.collisionPairs
        self.weights = _pair_weights(model, geom)
        # every geometry with a box of volume: the broad-phase managers skip a degenerate one
        self.complete = all(float(obj.geometry.aabb_local.volume()) > 0.0 for obj in objects)
        # the certificate's pairs: every active pair, margins grown by CERTIFIED_RANGE
        is_active = np.array([bool(a) for a in active])
        self._cert_gd = _geometry_data(geom, self.margins + CERTIFIED_RANGE, is_active)
        self._cert_data = model.createData()
        self._cert_manager = BROAD_PHASE(model, geom, self._cert_gd)
        self._cert_collect = pin.CollisionCallBackCollect(geom, self._cert_gd)
        self._cert_q: FloatArray | None = None
        # the certified pairs' rows of ``weights`` and, last, the checker's reach (every
        # pair beyond the range); per test margin, the bound each row must stay below
        self._cert_rows = np.zeros((0, model.nq))
        self._cert_limit: dict[float, FloatArray] = {}
        # per pair, its distance (m, beyond its margin) at least, at the certificate
        self._cert_pair_lower = np.full(len(pairs), CERTIFIED_RANGE)
        self.influence = influence
        # the measured distances (m, beyond the pair's margin) by pair, and where
        self._lower = np.full(len(pairs), np.nan)
        self._measured_at = np.full(model.nq, np.nan)
        # per arm: its pairs alone, margins grown by the influence distance
        # (the geometry data kept alive with the managers that point to it)
        self._arm_gd: dict[str, pin.GeometryData] = {}
        self._arm_managers = {}
        self._arm_collect = {}
        self._arm_data = model.createData()
        for arm, ks in arm_pairs.items():
            mine = np.zeros(len(pairs), dtype=bool)
            mine[ks] = True
            gd = _geometry_data(geom, self.margins + influence, mine)
            self._arm_gd[arm] = gd
            self._arm_managers[arm] = BROAD_PHASE(model, geom, gd)
            self._arm_collect[arm] = pin.CollisionCallBackCollect(geom, gd)

    # -- the close pairs of an arm -------------------------------------------------------
    def close_candidates(self, arm: str, full: FloatArray) -> Sequence[int]:
        """The pairs of ``arm`` (ascending) that may be within the influence margin at the
        configuration ``full`` (nq,): those whose grown boxes overlap there, less those
        the certificate (:meth:`certify`) proves farther (a gripper's fingers from its
        wrist: they do not move relative to each other while the gripper holds)."""
        collect = self._arm_collect[arm]
        pin.computeCollisions(self.model, self._arm_data, self._arm_managers[arm], collect, full)
        ks = np.array(collect.pair_indexes, dtype=int)
        qc = self._cert_q
        if qc is not None and ks.size:
            bound = self.weights[ks] @ np.abs(full - qc)
            ks = ks[self._cert_pair_lower[ks] - bound <= self.influence + PROOF_MARGIN]
        ks.sort()
        return ks.tolist()

    # -- the clearance certificate -------------------------------------------------------
    def certify(self, full: FloatArray, reach: FloatArray, margins: Sequence[float]) -> None:
        """Measure the pairs within :data:`CERTIFIED_RANGE` at ``full`` (nq,) and how far
        each coordinate may move from there with every pair farther than each of
        ``margins`` (m); ``reach`` (nq,): the checker's displacement bound per coordinate.
        A pair whose joints between its geometries are where they were at the last
        measurement keeps its distance (its geometries have not moved relative to each
        other)."""
        collect = self._cert_collect
        gd = self._cert_gd
        pin.computeCollisions(self.model, self._cert_data, self._cert_manager, collect, full)
        ks = np.array(collect.pair_indexes, dtype=int)
        q = np.array(full, dtype=float)
        rows = self.weights[ks]
        # the last certificate's measurements hold where none of the pair's coordinates
        # moved since; only its pairs' (another pair's is older)
        lower = np.full(len(self._lower), np.nan)
        lower[ks] = self._lower[ks]
        if ks.size:
            moved = np.not_equal(q, self._measured_at)
            stale = np.flatnonzero((rows[:, moved] != 0.0).any(axis=1) | np.isnan(lower[ks]))
            geom, own = self.geom, self.margins
            for k in ks[stale].tolist():
                lower[k] = pin.computeDistance(geom, gd, k).min_distance - own[k]
        self._lower, self._measured_at = lower, q.copy()
        # a pair moves at most sum_j |dq_j| w_kj toward the other; beyond the range, at
        # most sum_j |dq_j| reach_j
        self._cert_rows = np.vstack([rows, reach])
        bounds = np.append(lower[ks], CERTIFIED_RANGE)
        self._cert_limit = {m: bounds - (m + PROOF_MARGIN) for m in margins}
        self._cert_pair_lower = np.full(len(lower), CERTIFIED_RANGE)
        self._cert_pair_lower[ks] = lower[ks]
        self._cert_q = q

    @property
    def useful(self) -> bool:
        """Whether the certificate proves anything (no pair within contact at its own
        configuration)."""
        limit = self._cert_limit.get(0.0)
        return self._cert_q is not None and limit is not None and bool(np.all(limit > 0.0))

    def moved(self, ends: Sequence[FloatArray]) -> FloatArray | None:
        """(nq,) how far each coordinate lies from the certificate's configuration at
        most, over the configurations whose coordinates each lie between their values in
        ``ends`` ((nq,) each: a point, or the two ends of a segment); None: no certificate."""
        qc = self._cert_q
        if qc is None or not self.complete:
            return None
        moved = np.abs(ends[0] - qc)
        for end in ends[1:]:
            np.maximum(moved, np.abs(end - qc), out=moved)
        return moved

    def proves(self, moved: FloatArray, margin: float) -> bool:
        """Whether every pair is certainly farther than ``margin`` (m, beyond the checker's
        own margin of the pair; one of those :meth:`certify` was given) at every
        configuration whose coordinates are at most ``moved`` (nq,) from the
        certificate's (:meth:`moved`; the bound grows with each coordinate's motion)."""
        return bool((self._cert_rows @ moved < self._cert_limit[margin]).all())
