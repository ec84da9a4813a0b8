"""Self- and object-collision checking on the robot's URDF collision geometry (coal)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hal.exceptions import HalError
from hal.mesh import MeshError, load_mesh
from hal.sim.baxter_model import load_collision_model, remove_disabled_pairs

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

    Args:
        model: the robot's Pinocchio model.
        objects: the scene's objects (:meth:`set_objects` replaces them).
    """

    def __init__(self, model: pin.Model, objects: Sequence[CollisionObject] = ()) -> None:
        self.model = model
        robot = load_collision_model(model)
        robot.addAllCollisionPairs()
        remove_disabled_pairs(model, robot)
        # the robot's own pairs, once: those on one body never move relative to each
        # other; those among the torso, head and pedestal (joints 0 and head_pan) are
        # static relative to the arms' concerns (the head pan is never commanded here)
        self._robot_pairs = [
            (i, j)
            for i, j in _pair_indices(robot)
            if robot.geometryObjects[i].parentJoint != robot.geometryObjects[j].parentJoint
            and not {robot.geometryObjects[i].parentJoint, robot.geometryObjects[j].parentJoint}
            <= {0, 1}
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
        datas = (self.geom_data, self._broad_geom_data)
        for index, i, j in self._object_pairs:  # i < j, j an object
            obj = objects[j - n_robot]
            if i < n_robot:  # against the robot: not what it may touch, not its own body
                active = not (
                    joints[i] == obj.joint
                    or names[i] in obj.touch
                    or (obj.joint == 0 and joints[i] == 1)  # a free object, the head: static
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
                for gd in datas:
                    gd.collisionRequests[index].security_margin = margin
            for gd in datas:
                if gd.activeCollisionPairs[index] != active:
                    if active:
                        gd.activateCollisionPair(index)
                    else:
                        gd.deactivateCollisionPair(index)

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
        return bool(pin.computeCollisions(self.model, self._broad_data, self._broad, q, True))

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
