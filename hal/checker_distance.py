"""The collision distance on a robot's own collision checker.

:class:`CheckerDistance` implements :class:`~hal.collision_distance.CollisionDistance` on a
robot's :class:`~hal.sim.collision_checker.CollisionChecker` (its coal geometry and its
collision pairs, nothing re-modelled), with an exact broad phase in front of it
(:class:`~hal.collision_broad_phase.BroadPhase`) where the queries are many;
:func:`collision_distance` finds it for a robot.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from hal.collision_distance import (
    INFLUENCE_DISTANCE,
    CollisionDistance,
    FloatArray,
    Proximity,
    SafeStep,
)
from hal.robot import Robot

if TYPE_CHECKING:
    from hal.collision_broad_phase import BroadPhase
    from hal.sim.collision_checker import CollisionChecker

#: exact answers of the checker kept per configuration (the same configuration is asked
#: again within a tick: the start of a step, then its safe fraction)
_MEMO_SIZE = 256
#: the broad phase (:class:`~hal.collision_broad_phase.BroadPhase`) is built (again after
#: the objects changed) once this many certificate queries were made with the robot at one
#: configuration: teleoperation's saturation asks dozens a tick and repays its ~10 ms build
#: at once; the control loop asks one every few ticks, where the exact checker alone is
#: cheaper (the same answers either way)
BROAD_PHASE_AFTER = 8
#: after a clearance certificate that can prove nothing (a pair at contact), this many of
#: the robot's next configurations go without one (its cost, for no answer)
_IDLE_CERTIFICATES = 3


@runtime_checkable
class CheckedRobot(Protocol):
    """A robot that checks its motion with a :class:`CollisionChecker` (the simulated
    Baxter): its checker (None: collisions not checked) and full configuration."""

    collisions: CollisionChecker | None
    q: FloatArray


class CheckerDistance(CollisionDistance):
    """:class:`CollisionDistance` on a :class:`CollisionChecker`'s geometry and pairs.

    The close pairs are found by coal's collision test with every pair's margin grown by
    :data:`INFLUENCE_DISTANCE` (one pass over the active pairs), then measured by coal's
    distance, less the checker's margin of the pair (an object may rest on its support);
    the gradient is ``n . (J_2(p_2) - J_1(p_1))`` with ``p_1, p_2`` the nearest
    points, ``n`` the unit normal from 1 to 2 and ``J_k`` the linear Jacobian of the point
    on its body in the arm's joints. The segment test is the checker's swept test
    (:meth:`CollisionChecker.first_collision`), the robot's own.

    Args:
        checker: the robot's collision checker (objects kept current by the robot).
        configuration: returns the robot's full configuration now (nq,).
        arm_joints: per arm, the names of its 7 joints in the model (in joint order).
        near: returns whether the arms may be near something now (default: always).
    """

    def __init__(
        self,
        checker: CollisionChecker,
        configuration: Callable[[], FloatArray],
        arm_joints: Mapping[str, Sequence[str]],
        near: Callable[[], bool] | None = None,
    ) -> None:
        self.checker = checker
        self.configuration = configuration
        self._near = near
        model = checker.model
        self._model = model
        self._data = model.createData()
        self._idx_q = {}
        self._idx_v = {}
        self._moved: dict[str, set[int]] = {}
        for arm, names in arm_joints.items():
            ids = [model.getJointId(n) for n in names]
            self._idx_q[arm] = np.array([model.joints[j].idx_q for j in ids])
            self._idx_v[arm] = np.array([model.joints[j].idx_v for j in ids])
            first = set(ids)
            self._moved[arm] = {
                j for j in range(model.njoints) if first & set(model.supports[j].tolist())
            }
        self._version = -1
        self._geom: pin.GeometryModel | None = None
        #: the checker's objects the answers below are of (its version and geometry)
        self._seen_version = -1
        self._seen_geom: pin.GeometryModel | None = None
        self._gd: pin.GeometryData | None = None
        self._pairs: dict[str, list[tuple[int, int, int]]] = {}
        self._margins: list[float] = []
        self._broad: BroadPhase | None = None
        # certificate queries at one configuration of the robot (before a broad phase)
        self._asked, self._asked_at = 0, b""
        #: the checker's answers by configuration (bytes of the (nq,) vector), per query
        self._memo: dict[tuple[str, bytes], Any] = {}
        self._certified_at: bytes | None = None
        #: robot configurations left without a certificate (after one that proved nothing)
        self._idle = 0

    def _fresh(self) -> None:
        """Forget the answers, the certificate and the broad phase of other objects (the
        checker's objects changed since they were made): cheap, for every query."""
        c = self.checker
        if c.version == self._seen_version and c.geom is self._seen_geom:
            return
        self._seen_version, self._seen_geom = c.version, c.geom
        self._broad = None  # built again once these objects have been asked enough
        self._asked = 0
        self._memo.clear()
        self._certified_at = None
        self._idle = 0

    def _sync(self) -> pin.GeometryData:
        """Own geometry data with the checker's active pairs, margins grown (built for
        the queries that measure distances, when the objects changed)."""
        self._fresh()
        c = self.checker
        if c.version == self._version and c.geom is self._geom and self._gd is not None:
            return self._gd
        geom = c.geom
        gd = pin.GeometryData(geom)
        # a pair's margin in the checker: 0, or minus the contact it allows (an object on
        # its support, CONTACT_SLACK between objects); distances are measured from it
        self._margins = [float(r.security_margin) for r in c.geom_data.collisionRequests]
        for request, margin in zip(gd.collisionRequests, self._margins):
            request.security_margin = INFLUENCE_DISTANCE + margin
        active = c.geom_data.activeCollisionPairs
        for k in range(len(geom.collisionPairs)):
            if not active[k]:
                gd.deactivateCollisionPair(k)
        joints = [g.parentJoint for g in geom.geometryObjects]
        self._pairs = {
            arm: [
                (k, p.first, p.second)
                for k, p in enumerate(geom.collisionPairs)
                if active[k] and (joints[p.first] in moved or joints[p.second] in moved)
            ]
            for arm, moved in self._moved.items()
        }
        self._geom, self._gd, self._version = geom, gd, c.version
        return gd

    def _remember(self, key: tuple[str, bytes], value: Any) -> Any:
        memo = self._memo
        if len(memo) >= _MEMO_SIZE:
            memo.clear()
        memo[key] = value
        return value

    def _proves(self, ends: Sequence[FloatArray], clear: bool) -> bool:
        """Whether every pair is certainly farther than the checker's clearance (``clear``;
        else than contact) beyond its allowed contact at every configuration (nq,) whose
        coordinates each lie between their values in ``ends`` (a segment, or a point):
        :meth:`BroadPhase.proves`, the certificate made where the robot is now if the
        last one does not prove it."""
        self._fresh()
        broad = self._broad
        if broad is None:  # its build (~10 ms) pays off over many queries, not a few
            here = self.configuration().tobytes()
            self._asked = self._asked + 1 if here == self._asked_at else 1
            self._asked_at = here
            if self._asked < BROAD_PHASE_AFTER:
                return False
            from hal.collision_broad_phase import BroadPhase  # (hal.sim imports this module)

            self._sync()  # the arms' pairs
            broad = self._broad = BroadPhase(
                self.checker,
                {arm: [k for k, _, _ in pairs] for arm, pairs in self._pairs.items()},
                INFLUENCE_DISTANCE,
            )
        margin = broad.clearance if clear else 0.0
        for attempt in (0, 1):
            if attempt:
                now = np.asarray(self.configuration(), dtype=float)
                key = now.tobytes()
                if key == self._certified_at:
                    return False
                if self._idle:  # the last one proved nothing: not at every configuration
                    self._idle -= 1
                    self._certified_at = key
                    return False
                broad.certify(now, self.checker.reach, (0.0, broad.clearance))
                self._certified_at = key
                self._idle = 0 if broad.useful else _IDLE_CERTIFICATES
            moved = broad.moved(ends)
            if moved is None:
                if not broad.complete:
                    return False
                continue
            if broad.proves(moved, margin):
                return True
        return False

    def _is_clear(self, full: FloatArray) -> bool:
        """:meth:`CollisionChecker.is_clear` of ``full`` (nq,): by the certificate, or
        asked once per configuration."""
        self._fresh()  # (a memo of other objects is gone)
        key = ("clear", full.tobytes())
        hit = self._memo.get(key)
        if hit is None:
            clear = self._proves((full,), True) or self.checker.is_clear(full)
            hit = self._remember(key, clear)
        return bool(hit)

    def _in_collision(self, full: FloatArray) -> bool:
        """:meth:`CollisionChecker.in_collision` of ``full`` (nq,), as :meth:`_is_clear`."""
        self._fresh()
        key = ("collision", full.tobytes())
        hit = self._memo.get(key)
        if hit is None:
            collides = not self._proves((full,), False) and self.checker.in_collision(full)
            hit = self._remember(key, collides)
        return bool(hit)

    def near(self) -> bool:
        return True if self._near is None else self._near()

    def _far_step(
        self, arm: str, q0: FloatArray, q1: FloatArray, others: Mapping[str, FloatArray] | None
    ) -> bool:
        """Whether nothing is within the clearance of ``arm`` at ``q0`` (7,) and its motion to
        ``q1`` (7,) (``others`` where given) is certainly free, however it is executed (every
        coordinate moves between its two values): the step is whole, the answers of
        :meth:`safe_fraction` and :meth:`constrained_step` without their calls."""
        start = self.full(arm, q0, others)
        if not self._is_clear(start):
            return False
        end = start.copy()
        end[self._idx_q[arm]] = q1
        return self._proves((start, end), False)

    def safe_fraction(
        self,
        arm: str,
        q0: FloatArray,
        q1: FloatArray,
        others: Mapping[str, FloatArray] | None = None,
        substeps: int = 1,
        substep_limit: FloatArray | None = None,
    ) -> float:
        if self._far_step(arm, q0, np.asarray(q1, dtype=float), others):
            return 1.0
        return super().safe_fraction(arm, q0, q1, others, substeps, substep_limit)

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
        s = np.array(step, dtype=float)
        if self._far_step(arm, q, q + s, others):
            return SafeStep(s, 1.0, False, float("inf"))
        return super().constrained_step(arm, q, step, others, substeps, substep_limit, iterations)

    def full(self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None) -> FloatArray:
        """(nq,) the robot's configuration with ``arm`` at ``q`` and ``others`` where given."""
        full = np.array(self.configuration(), dtype=float)
        for name, value in (others or {}).items():
            full[self._idx_q[name]] = value
        full[self._idx_q[arm]] = q
        return full

    def distance(
        self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None = None
    ) -> float:
        # the pairs' distances alone: no gradient (a bisection asks this at every step)
        full = self.full(arm, q, others)
        if self._is_clear(full):
            return float("inf")
        return min((c[2] for c in self._close_pairs(arm, full)), default=float("inf"))

    def proximities(
        self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None = None
    ) -> list[Proximity]:
        full = self.full(arm, q, others)
        if self._is_clear(full):  # nothing within the clearance: no close pair
            return []
        self._sync()
        model, data, geom = self._model, self._data, self._geom
        assert geom is not None
        objects = geom.geometryObjects
        moved = self._moved[arm]
        names = self.checker.names
        out: list[Proximity] = []
        jacobians: dict[int, FloatArray] = {}
        for i, j, d, n, p1, p2 in self._close_pairs(arm, full):
            if not jacobians:
                pin.computeJointJacobians(model, data, full)
            grad = np.zeros(7)
            for g, point, sign in ((i, p1, -1.0), (j, p2, 1.0)):
                joint = objects[g].parentJoint
                if joint in moved:
                    grad += sign * (n @ self._point_jacobian(arm, joint, point, jacobians))
            first, second = (i, j) if objects[i].parentJoint in moved else (j, i)
            out.append(Proximity((names[first], names[second]), d, grad))
        return out

    def _close_pairs(
        self, arm: str, full: FloatArray
    ) -> list[tuple[int, int, float, FloatArray, FloatArray, FloatArray]]:
        """The arm's pairs within :data:`INFLUENCE_DISTANCE` at the configuration ``full``
        (nq,): ``(first, second, distance (m) from the pair's allowed contact, unit normal,
        nearest point on first, on second)`` (the other arm's own pairs cannot change with
        this one; a pair without a normal is left out). Coal's test runs on the pairs the
        broad phase leaves (:meth:`BroadPhase.close_candidates`: the others are farther),
        in the order of the pairs, on one geometry data for both arms: coal's distance of a
        pair starts from where its last one ended, so the same calls give the same bits."""
        gd = self._sync()
        broad, geom = self._broad, self._geom
        assert geom is not None
        if broad is not None and broad.complete:
            pairs = geom.collisionPairs
            candidates = [
                (k, pairs[k].first, pairs[k].second) for k in broad.close_candidates(arm, full)
            ]
        else:  # no broad phase yet, or a geometry it skips: every pair
            candidates = self._pairs[arm]
        pin.updateGeometryPlacements(self._model, self._data, geom, gd, full)
        out = []
        for k, i, j in candidates:
            if not pin.computeCollision(geom, gd, k):
                continue
            result = pin.computeDistance(geom, gd, k)
            n = np.array(result.normal)
            norm = float(np.linalg.norm(n))
            if not norm > 0.0:
                continue
            out.append(
                (
                    i,
                    j,
                    float(result.min_distance) - self._margins[k],
                    n / norm,
                    np.array(result.getNearestPoint1()),
                    np.array(result.getNearestPoint2()),
                )
            )
        return out

    def _point_jacobian(
        self, arm: str, joint: int, point: FloatArray, cache: dict[int, FloatArray]
    ) -> FloatArray:
        """(3, 7) linear Jacobian in the arm's joints of ``point`` (3,) m fixed to ``joint``."""
        J = cache.get(joint)
        if J is None:
            J = pin.getJointJacobian(
                self._model, self._data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )[:, self._idx_v[arm]]
            cache[joint] = J
        r = point - self._data.oMi[joint].translation
        # the linear part less r x w column by column: np.cross's operations and layout
        # (the product with a normal then sums in the same order)
        w = J[3:]
        r0, r1, r2 = r
        cross = np.empty((w.shape[1], 3))
        cross[:, 0] = r1 * w[2] - r2 * w[1]
        cross[:, 1] = r2 * w[0] - r0 * w[2]
        cross[:, 2] = r0 * w[1] - r1 * w[0]
        return np.asarray(J[:3] - cross.T)

    def in_collision(
        self, arm: str, q: FloatArray, others: Mapping[str, FloatArray] | None = None
    ) -> bool:
        return self._in_collision(self.full(arm, q, others))

    def motion_free(
        self,
        starts: Mapping[str, FloatArray],
        ends: Mapping[str, FloatArray],
        substeps: int = 1,
        substep_limits: Mapping[str, FloatArray] | None = None,
    ) -> bool:
        c = self.checker
        n = max(int(substeps), 1)
        limits = substep_limits or {}
        s0 = np.array(self.configuration(), dtype=float)
        for arm, q in starts.items():
            s0[self._idx_q[arm]] = q
        end = s0.copy()
        for arm, q1 in ends.items():
            end[self._idx_q[arm]] = q1
        # certainly free: every configuration checked below has each coordinate between
        # its values at the two ends (a straight or a clipped step), and all of those are
        if self._proves((s0, end), False):
            return True
        deltas = {arm: np.subtract(q1, starts[arm]) for arm, q1 in ends.items()}
        for k in range(1, n + 1):
            s1 = s0.copy()
            for arm, delta in deltas.items():
                limit = limits.get(arm)
                if k == n:
                    point = np.asarray(ends[arm], dtype=float)
                elif limit is None:
                    point = starts[arm] + delta * (k / n)
                else:
                    point = starts[arm] + np.clip(delta, -k * limit, k * limit)
                s1[self._idx_q[arm]] = point
            if c.first_collision(s0, s1, c.displacement_bound(s0, s1)) is not None:
                return False
            s0 = s1
        return True


def collision_distance(robot: Robot) -> CollisionDistance | None:
    """The collision distance of ``robot``'s arms, or None if it checks no collisions
    (a robot without a checker, or one built with ``check_collisions`` off)."""
    if not isinstance(robot, CheckedRobot) or robot.collisions is None:
        return None
    checked: CheckedRobot = robot
    joints = {name: tuple(arm.joint_names) for name, arm in robot.arms.items()}
    controller = getattr(robot, "controller", None)
    near = None if controller is None else lambda: bool(controller.near_obstacle)
    return CheckerDistance(robot.collisions, lambda: checked.q, joints, near)
