"""Self- and object-collision checking on the robot's URDF collision geometry (coal).

Configurations are checked one at a time (:meth:`CollisionChecker.in_collision`), and the
straight joint-space segment between two configurations by subdivision
(:meth:`CollisionChecker.first_collision`), with a bound on how far any point of the
robot moves along it (:attr:`CollisionChecker.reach`). What the swept check guarantees
is stated there.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hal.exceptions import HalError
from hal.mesh import MeshError, load_mesh

if TYPE_CHECKING:
    from hal.sim.sim_world import SimWorld

FloatArray = NDArray[np.float64]

#: the broad phase of :meth:`CollisionChecker.in_collision`
BROAD_PHASE = pin.BroadPhaseManager_NaiveCollisionManager


def _pair_indices(geom: pin.GeometryModel) -> list[tuple[int, int]]:
    """The collision pairs as index tuples (the bound vector's items are views into it:
    removing pairs while holding them would skip some)."""
    return [(pair.first, pair.second) for pair in geom.collisionPairs]


#: object-object pairs count as colliding only past this penetration (m): an object
#: resting on another touches it without colliding
CONTACT_SLACK = 1e-3

#: Resolution of the swept check (m): along a checked segment, no point of the robot or of
#: a held object moves more than this between two checked configurations. Chosen below
#: the thinnest moving part of Baxter's collision model (the 6 mm plate of a finger tip;
#: the links are 0.06-0.12 m across), so no part of Baxter can pass through an obstacle
#: between two checked configurations (a held object thinner than this could); a 100 Hz
#: step of the pour job moves at most 25 mm by the bound (median 1.3 mm, 72 % of the
#: steps below this), and a step below WIDE_CLEARANCE takes one check where it is clear.
RESOLUTION = 0.005

#: Clearance (m) that :meth:`CollisionChecker.is_clear` asks for: every checked pair at
#: least this much farther apart than it needs to be. Any configuration whose
#: displacement bound from a clear one is below it is free.
CLEARANCE = 0.02

#: Clearance (m) of the wide check of :meth:`CollisionChecker.first_collision`: a step whose
#: displacement bound is between :data:`CLEARANCE` and this (the fast steps of a held
#: object's transport) takes one check where it is clear, instead of up to
#: ``WIDE_CLEARANCE / RESOLUTION`` checks. Pairs that only prismatic joints separate (a
#: gripper's two fingers) keep their own margin in it: they do not move relative to each
#: other along a segment that leaves those joints where they are, the only segments it
#: is used for.
WIDE_CLEARANCE = 0.04

_PRISMATIC = frozenset(
    ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
)
_REVOLUTE = frozenset(
    ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
)


def _prismatic_only(model: pin.Model, a: int, b: int) -> tuple[int, ...] | None:
    """The configuration indices of the joints between joints ``a`` and ``b`` of the
    kinematic tree when every one of them is prismatic, else None."""
    chains = []
    for joint in (a, b):
        chain = [joint]
        while chain[-1] != 0:
            chain.append(model.parents[chain[-1]])
        chains.append(chain)
    path = set(chains[0]).symmetric_difference(chains[1])
    if any(model.joints[j].shortname() not in _PRISMATIC for j in path):
        return None
    return tuple(sorted(model.joints[j].idx_q for j in path))


def shape_radius(shape: coal.CollisionGeometry) -> float:
    """The largest distance (m) from a shape's own origin to any of its points (a bound:
    the farthest corner of its local bounding box)."""
    shape.computeLocalAABB()
    box = shape.aabb_local
    lo, hi = np.asarray(box.min_), np.asarray(box.max_)
    return float(np.linalg.norm(np.maximum(np.abs(lo), np.abs(hi))))


def farthest_points(
    model: pin.Model, parts: Iterable[tuple[int, float]], far: FloatArray | None = None
) -> FloatArray:
    """(njoints,) for each joint, a bound (m) on the distance from its origin to any point
    it carries, in every configuration: the parts on its subtree (the links after it, their
    fingers, held objects), given as (joint a part is fixed to, largest distance in m from
    that joint's origin to a point of the part), carried up the chain by the triangle
    inequality; ``far``: bounds to extend (a copy is returned)."""
    out = np.zeros(model.njoints) if far is None else np.array(far)
    for joint, distance in parts:
        j = joint
        while j > 0:
            out[j] = max(out[j], distance)
            distance += float(np.linalg.norm(model.jointPlacements[j].translation))
            jm = model.joints[j]
            if jm.shortname() in _PRISMATIC:
                lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
                distance += max(abs(float(lo)), abs(float(hi)))
            j = model.parents[j]
    return out


def configuration_reach(model: pin.Model, far: FloatArray) -> FloatArray:
    """(nq,) how far a unit of each configuration coordinate can move a point: for a
    revolute joint the bound ``far`` (:func:`farthest_points`) of its distance to what it
    carries (m/rad), for a prismatic joint 1 (m/m). Along a straight joint-space segment
    from ``q0`` to ``q1`` every point then moves at most ``sum(|q1 - q0| * reach)`` m (its
    speed is at most the sum of the joints' terms).

    Raises:
        HalError: the model has a joint that is neither revolute nor prismatic.
    """
    reach = np.zeros(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = jm.shortname()
        if kind not in _PRISMATIC and kind not in _REVOLUTE:
            raise HalError(
                f"joint {model.names[j]!r} is a {kind}; the swept collision check takes "
                "revolute and prismatic joints"
            )
        reach[jm.idx_q] = 1.0 if kind in _PRISMATIC else far[j]
    reach.flags.writeable = False
    return reach


@dataclass(frozen=True)
class CollisionObject:
    """A scene object in the collision model.

    Attributes:
        name: the object's name; shape: its coal geometry (centred on the object's frame);
        pose: (4, 4) pose in the base frame (free objects) or in the holder's joint frame;
        joint: the Pinocchio joint it is fixed to (0: the world);
        touch: robot geometry names it may touch (a graspable object: the grippers).
    """

    name: str
    shape: coal.CollisionGeometry
    pose: FloatArray
    joint: int = 0
    touch: frozenset[str] = frozenset()


class CollisionChecker:
    """Checks a full configuration of the robot for collisions between its links and
    with the scene's objects.

    Robot pairs come from every geometry pair of the URDF, minus those the package's SRDF
    disables (adjacent links), minus pairs fixed to the same body (they can never change).
    Each object is checked against every robot geometry but those it may ``touch``, and
    against the other objects when one of the two is held (free objects do not move in a
    kinematic world); an object held by a joint is never checked against that arm's
    hand and fingers. Object pairs allow :data:`CONTACT_SLACK` of contact.

    Besides the check of one configuration (:meth:`in_collision`, the pairs by name:
    :meth:`colliding_pairs`), the straight joint-space segment between two configurations
    is checked by subdivision (:meth:`first_collision`), and a configuration can be checked
    with a clearance (:meth:`is_clear`).

    Args:
        model: the robot's Pinocchio model.
        geometry: the robot's collision geometry with its pairs (every pair but the
            SRDF's disabled ones: :func:`hal.sim.robot_model.collision_model`); kept.
        objects: the scene's objects (:meth:`set_objects` replaces them).
        static_joints: joints whose geometry never moves (the world, 0, and joints never
            commanded, e.g. Baxter's head pan).
    """

    def __init__(
        self,
        model: pin.Model,
        geometry: pin.GeometryModel,
        objects: Sequence[CollisionObject] = (),
        static_joints: frozenset[int] = frozenset({0}),
    ) -> None:
        self.model = model
        robot = geometry
        self._static_joints = static_joints
        # the robot's own pairs, once: those on one body never move relative to each
        # other; those among the static joints' links (Baxter's torso, head and pedestal)
        # are static relative to the arms' concerns (never commanded)
        self._robot_pairs = [
            (i, j)
            for i, j in _pair_indices(robot)
            if robot.geometryObjects[i].parentJoint != robot.geometryObjects[j].parentJoint
            and not {robot.geometryObjects[i].parentJoint, robot.geometryObjects[j].parentJoint}
            <= static_joints
        ]
        robot.removeAllCollisionPairs()
        self._robot_geom = robot
        self.n_robot = len(robot.geometryObjects)
        self._robot_map = np.zeros((self.n_robot, self.n_robot), dtype=bool)
        for i, j in self._robot_pairs:
            self._robot_map[min(i, j), max(i, j)] = True
        # the kinematics scratch of the two checks (independent of the geometry)
        self.data = model.createData()
        self._broad_data = model.createData()
        self._robot_joints = [g.parentJoint for g in robot.geometryObjects]
        self._robot_far = farthest_points(
            model,
            [
                (
                    g.parentJoint,
                    float(np.linalg.norm(g.placement.translation)) + shape_radius(g.geometry),
                )
                for g in robot.geometryObjects
            ],
        )
        #: (nq,) displacement bound per configuration coordinate (:func:`configuration_reach`)
        #: of the robot and the objects it holds (updated by :meth:`set_objects`)
        self.reach = configuration_reach(model, self._robot_far)
        #: counts the changes of the objects (a configuration found free before a change
        #: may collide after it)
        self.version = 0
        #: the last configuration found free (its bytes), the version it was found at and
        #: whether it was also found clear: a motion's own check and the motor
        #: controller's ask the same configuration in one step (the answer depends on the
        #: configuration and the objects alone)
        self._known: tuple[bytes, int, bool] = (b"", -1, False)
        self._clear_data = model.createData()
        self._prismatic_paths: dict[tuple[int, int], tuple[int, ...] | None] = {}
        self._object_names: list[str] | None = None
        self._object_shapes: list[object] = []
        self.set_objects(objects)

    def set_objects(
        self,
        objects: Sequence[CollisionObject],
        slack: Mapping[frozenset[str], float] | None = None,
    ) -> None:
        """Put ``objects`` into the collision model where they are now (after a grasp, a
        release, an object moved by hand); ``slack``: the contact slack (m) of particular
        object pairs (by their names), instead of :data:`CONTACT_SLACK`.

        The same objects as before (names and shapes) are updated in place: their joint
        and placement set, their pairs switched on or off (a grasp costs a fraction of a
        millisecond); other objects rebuild the model with every pair an object can take
        part in.
        """
        if [o.name for o in objects] != self._object_names or any(
            o.shape is not shape for o, shape in zip(objects, self._object_shapes)
        ):
            self._build(objects)
        geom = self.geom
        n_robot = self.n_robot
        for k, obj in enumerate(objects):
            placed = geom.geometryObjects[n_robot + k]
            placed.parentJoint = obj.joint
            placed.placement = pin.SE3(np.array(obj.pose))
        joints = self._robot_joints + [o.joint for o in objects]
        names = self.names
        slack = slack or {}
        datas = (
            self.geom_data,
            self._broad_geom_data,
            self._clear_geom_data,
            self._wide_geom_data,
        )
        wide = self._wide_geom_data.collisionRequests
        for index, i, j in self._object_pairs:  # i < j, j an object
            obj = objects[j - n_robot]
            margin = 0.0  # against the robot: exact contact
            if i < n_robot:  # against the robot: not what it may touch, not its own body
                active = not (
                    joints[i] == obj.joint
                    or names[i] in obj.touch
                    # a free object and a static link (Baxter's head): both static
                    or (obj.joint == 0 and joints[i] in self._static_joints)
                )
            else:  # two objects: when one of them moves (a free object does not)
                other = objects[i - n_robot]
                active = not (
                    {obj.joint, other.joint} <= {0}
                    or obj.joint == other.joint
                    or other.name in obj.touch
                    or obj.name in other.touch
                )
                margin = -slack.get(frozenset((obj.name, other.name)), CONTACT_SLACK)
                if isinstance(obj.shape, coal.BVHModelBase) or isinstance(
                    other.shape, coal.BVHModelBase
                ):
                    margin = 0.0  # coal takes no negative margin for a mesh: exact contact
                for gd in datas[:2]:
                    gd.collisionRequests[index].security_margin = margin
                self._clear_geom_data.collisionRequests[index].security_margin = margin + CLEARANCE
            fixed = self._prismatic_path(joints[i], obj.joint)
            wide[index].security_margin = margin + (WIDE_CLEARANCE if fixed is None else 0.0)
            if fixed is not None and active:
                self._wide_fixed[index] = fixed
            else:
                self._wide_fixed.pop(index, None)
            for gd in datas:
                if gd.activeCollisionPairs[index] != active:
                    if active:
                        gd.activateCollisionPair(index)
                    else:
                        gd.deactivateCollisionPair(index)

        fixed_q = sorted({i for fixed in self._wide_fixed.values() for i in fixed})
        self._wide_fixed_q = np.array(fixed_q, dtype=int)
        held = [
            (o.joint, float(np.linalg.norm(o.pose[:3, 3])) + shape_radius(o.shape))
            for o in objects
            if o.joint != 0
        ]
        self.reach = configuration_reach(
            self.model, farthest_points(self.model, held, self._robot_far)
        )
        self.version += 1

    def _build(self, objects: Sequence[CollisionObject]) -> None:
        """The collision model with ``objects`` and every pair they can take part in."""
        model = self.model
        geom = self._robot_geom.copy()
        n_robot = self.n_robot
        for obj in objects:
            geom.addGeometryObject(
                pin.GeometryObject(obj.name, obj.joint, pin.SE3(np.array(obj.pose)), obj.shape)
            )
        n = n_robot + len(objects)
        pairs = np.zeros((n, n), dtype=bool)
        pairs[:n_robot, :n_robot] = self._robot_map
        pairs[:, n_robot:] = True  # every object against everything before it
        pairs[np.tril_indices(n)] = False
        geom.setCollisionPairs(pairs)
        self.geom = geom
        self.names = [g.name for g in geom.geometryObjects]
        self._object_names = [o.name for o in objects]
        self._object_shapes = [o.shape for o in objects]
        self._object_pairs = [
            (index, pair.first, pair.second)
            for index, pair in enumerate(geom.collisionPairs)
            if pair.second >= n_robot
        ]
        self.geom_data = pin.GeometryData(geom)
        # Broad phase in front of the narrow phase: only pairs whose bounding boxes overlap
        # reach coal's exact test; the active pairs above still filter what counts. Same
        # answers as the pair-by-pair loop. Of coal's managers the naive one (every pair
        # of the boxes, nothing to rebuild when they move) is the fastest here: about
        # 8 us on the pour job's configurations, where the dynamic AABB tree (updated each
        # step) takes 15 and the pair-by-pair loop 105 (benchmarks/hal_step.py).
        self._broad_geom_data = pin.GeometryData(geom)
        self._broad = BROAD_PHASE(model, geom, self._broad_geom_data)
        # the same with every pair's margin grown by CLEARANCE (set_objects sets the
        # objects' pairs): a pair closer than that counts as colliding
        self._clear_geom_data = pin.GeometryData(geom)
        for request in self._clear_geom_data.collisionRequests:
            request.security_margin = CLEARANCE
        self._clear_broad = BROAD_PHASE(model, geom, self._clear_geom_data)
        # the wide check (first_collision): margins grown by WIDE_CLEARANCE but for the
        # pairs only prismatic joints separate, which keep theirs (set_objects: the
        # objects' pairs); their joints' indices by pair index
        self._wide_geom_data = pin.GeometryData(geom)
        self._wide_fixed: dict[int, tuple[int, ...]] = {}
        for index, pair in enumerate(geom.collisionPairs):
            if pair.second >= n_robot:
                continue
            fixed = self._prismatic_path(
                geom.geometryObjects[pair.first].parentJoint,
                geom.geometryObjects[pair.second].parentJoint,
            )
            if fixed is None:
                self._wide_geom_data.collisionRequests[index].security_margin = WIDE_CLEARANCE
            else:
                self._wide_fixed[index] = fixed
        self._wide_broad = BROAD_PHASE(model, geom, self._wide_geom_data)
        self._wide_data = model.createData()

    def _prismatic_path(self, a: int, b: int) -> tuple[int, ...] | None:
        """:func:`_prismatic_only` of joints ``a`` and ``b``, computed once."""
        key = (a, b) if a <= b else (b, a)
        try:
            return self._prismatic_paths[key]
        except KeyError:
            path = self._prismatic_paths[key] = _prismatic_only(self.model, a, b)
            return path

    def geometry_names_on(self, joints: set[int]) -> frozenset[str]:
        """Names of the robot geometries fixed to any of ``joints``."""
        return frozenset(
            g.name for g in self._robot_geom.geometryObjects if g.parentJoint in joints
        )

    def active_pairs(self) -> list[tuple[str, str]]:
        """The geometry pairs checked now, by name."""
        active = self.geom_data.activeCollisionPairs
        return [
            (self.names[p.first], self.names[p.second])
            for k, p in enumerate(self.geom.collisionPairs)
            if active[k]
        ]

    @property
    def n_pairs(self) -> int:
        """Number of geometry pairs checked (the active ones)."""
        return sum(self.geom_data.activeCollisionPairs)

    def in_collision(self, q: FloatArray) -> bool:
        """Whether configuration ``q`` (the model's full nq vector) collides anywhere."""
        key = q.tobytes()
        known, version, _ = self._known
        if key == known and version == self.version:  # found free (or clear) just before
            return False
        hit = bool(pin.computeCollisions(self.model, self._broad_data, self._broad, q, True))
        if not hit:
            self._known = (key, self.version, False)
        return hit

    def is_clear(self, q: FloatArray) -> bool:
        """Whether every checked pair at ``q`` is at least :data:`CLEARANCE` farther apart
        than it needs to be (then so is nothing at a configuration whose
        :meth:`displacement_bound` from ``q`` is below :data:`CLEARANCE`: it is free)."""
        key = q.tobytes()
        known, version, clear = self._known
        if clear and key == known and version == self.version:
            return True
        clear = not pin.computeCollisions(self.model, self._clear_data, self._clear_broad, q, True)
        if clear:  # clear is free too
            self._known = (key, self.version, True)
        return clear

    def displacement_bound(self, q0: FloatArray, q1: FloatArray) -> float:
        """Bound (m) on how far any point of the robot or of a held object moves, relative
        to any other, along the straight joint-space segment from ``q0`` to ``q1``:
        ``sum(|q1 - q0| * reach)`` (:func:`configuration_reach`)."""
        return float(np.abs(np.subtract(q1, q0)) @ self.reach)

    def first_collision(self, q0: FloatArray, q1: FloatArray, bound: float) -> FloatArray | None:
        """The first configuration found in collision on the straight joint-space segment
        from ``q0`` (free, not checked again) to ``q1`` (nq,), or None: the segment is free
        to the resolution below. ``bound``: its :meth:`displacement_bound`.

        The segment is cut into ``k = ceil(bound / RESOLUTION)`` equal steps and the
        configuration at the end of each is checked, ``q1`` last; when ``k > 1`` and
        ``bound < CLEARANCE``, first ``q1`` with the clearance (:meth:`is_clear`): if it
        is clear, the whole segment is free (one check instead of ``k``); the same with
        :data:`WIDE_CLEARANCE` when ``CLEARANCE <= bound < WIDE_CLEARANCE`` and the
        segment leaves the joints of the pairs it exempts where they are.

        Guaranteed: between two checked configurations no point of the robot or of a held
        object moves more than :data:`RESOLUTION` relative to any other, so a collision on
        the segment is missed only if, at a checked configuration found free, the two parts
        were within ``RESOLUTION / 2`` of each other, and no part thicker than
        :data:`RESOLUTION` (every moving part of Baxter) passes through an obstacle
        unseen. A segment found free through the clearance is free everywhere (no
        resolution). The bound is conservative: it sums every joint's worst case.
        """
        k = math.ceil(bound / RESOLUTION)
        if k <= 1:
            return q1 if self.in_collision(q1) else None
        if bound < CLEARANCE:
            if self.is_clear(q1):
                return None
        elif bound < WIDE_CLEARANCE and self._is_wide_clear(q0, q1):
            return None
        step = np.subtract(q1, q0) * (1.0 / k)
        for i in range(1, k + 1):
            q = q1 if i == k else q0 + step * i
            if self.in_collision(q):
                return q
        return None

    def _is_wide_clear(self, q0: FloatArray, q1: FloatArray) -> bool:
        """Whether the segment from ``q0`` to ``q1`` (displacement bound below
        :data:`WIDE_CLEARANCE`) is free by the wide check at ``q1``: every pair that much
        farther apart than it must be, but those only prismatic joints separate, which
        must be free, and whose joints the segment does not move (else False)."""
        fixed = self._wide_fixed_q
        if fixed.size and np.not_equal(q0[fixed], q1[fixed]).any():
            return False
        return not pin.computeCollisions(self.model, self._wide_data, self._wide_broad, q1, True)

    def in_collision_pairwise(self, q: FloatArray) -> bool:
        """:meth:`in_collision` by testing every pair in turn (no broad phase)."""
        return bool(
            pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, q, True)
        )

    def colliding_pairs(self, q: FloatArray) -> list[tuple[str, str]]:
        """All colliding geometry pairs at ``q``, by geometry name."""
        pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, q, False)
        out = []
        active = self.geom_data.activeCollisionPairs
        for k, result in enumerate(self.geom_data.collisionResults):
            if active[k] and result.isCollision():
                pair = self.geom.collisionPairs[k]
                out.append((self.names[pair.first], self.names[pair.second]))
        return out


def object_shape(world: SimWorld, name: str) -> coal.CollisionGeometry:
    """The coal geometry of a scene object (centred on its frame; meshes from their file).

    Raises:
        HalError: a mesh file is missing or unreadable (naming the object).
    """
    spec = world.spec(name)
    if spec.shape == "box":
        assert spec.size is not None
        return coal.Box(*spec.size)
    if spec.shape == "cylinder":
        assert spec.radius is not None and spec.height is not None
        return coal.Cylinder(spec.radius, spec.height)
    if spec.shape == "sphere":
        assert spec.radius is not None
        return coal.Sphere(spec.radius)
    try:
        return load_mesh(world.scene.mesh_path(name), spec.scale)
    except MeshError as err:
        raise HalError(f"object {name!r}: {err}") from err
