"""The simulated world: the objects of a scene, moved by grippers, acted on by plug-ins.

A released object that no other gripper holds settles at once
(:func:`hal.sim.settling.settle`): it drops straight down onto the highest support under
its centre of mass (the table, a coaster), upright with its yaw kept, or tips over when it
was let go tilted past its tipping angle, or falls to the floor (the lowest bottom of the
scene's objects) when nothing is under it. It never floats where it was let go.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from hal.exceptions import HalError, UnknownNameError
from hal.mesh import mesh_half_extents
from hal.scene import ObjectSpec, ResolvedScene, SceneObjectError, SceneSpec
from hal.sim.settling import Settling, Support, settle
from hal.sim.world_plugin import WORLD_PLUGINS, WorldPlugin
from hal.snapshot import ObjectSnapshot
from hal.snapshot import build as _new
from hal.world import FloatArray, World

_EMPTY: Mapping[str, float] = MappingProxyType({})


@dataclass
class _Object:
    name: str
    spec: ObjectSpec
    pose: FloatArray
    #: grippers holding it, in the order they took hold (the first one carries it)
    holders: list[str] = field(default_factory=list)
    #: its pose in each holder's gripper frame, taken when that gripper took hold
    grips: dict[str, FloatArray] = field(default_factory=dict)
    #: (gripper pose, grip) arrays ``pose`` was last computed from
    follows: tuple[FloatArray, FloatArray] | None = None
    snapshot: ObjectSnapshot | None = None


class SimWorld(World):
    """Kinematic world of a scene. Deterministic: nothing random happens after
    construction (the scene's random parts were drawn before).

    Args:
        scene: the scene with its start poses (objects held in grippers are put there by
            the robot with :meth:`place_in_gripper`).
        plugins: override the scene's plug-in list (None: the scene's own).
    """

    def __init__(
        self, scene: ResolvedScene | None = None, plugins: Sequence[WorldPlugin] | None = None
    ) -> None:
        if scene is None:
            scene = SceneSpec().draw(None)
        self.scene = scene
        #: counts changes of who holds what and of free objects' poses (the robot then
        #: updates its collision model)
        self.version = 0
        self._objects: dict[str, _Object] = {}
        for name, spec in scene.spec.objects.items():
            pose = np.array(scene.poses[name], dtype=float)
            pose.flags.writeable = False
            self._objects[name] = _Object(name, spec, pose)
        self.plugins: list[WorldPlugin] = (
            list(plugins)
            if plugins is not None
            else [
                WORLD_PLUGINS.get(p.plugin)(
                    WORLD_PLUGINS.get(p.plugin).Params.model_validate(p.model_extra or {}), self
                )
                for p in scene.spec.plugins
            ]
        )
        self._poses = {name: obj.pose for name, obj in self._objects.items()}
        self._poses_view: Mapping[str, FloatArray] = MappingProxyType(self._poses)
        self._figures: Mapping[str, float] = _EMPTY
        self._properties: dict[str, Mapping[str, float]] = {}
        self._snapshot: Mapping[str, ObjectSnapshot] | None = None
        #: every release that left an object free, in order: where it came to rest
        self.settlings: list[Settling] = []
        self._check_overlaps()
        self._take_plugin_state()

    def _check_overlaps(self, tolerance_m: float = 0.001) -> None:
        """Refuse a scene whose free objects start inside one another (their volumes
        overlapping by more than ``tolerance_m``; an object resting on another touches it).
        A mesh counts as its bounding box here.

        Raises:
            HalError: naming the two objects and the overlap.
        """
        import coal

        from hal.sim.collision_checker import object_shape

        free = [o for o in self._objects.values() if o.spec.held_in is None]
        shapes = {o.name: object_shape(self, o.name) for o in free}  # names a bad mesh
        for o in free:
            if o.spec.shape == "mesh":
                shapes[o.name] = coal.Box(*(2.0 * np.asarray(self.half_extents(o.name))))
        request = coal.CollisionRequest()
        request.security_margin = -tolerance_m
        request.enable_contact = True
        for i, a in enumerate(free):
            for b in free[i + 1 :]:
                result = coal.CollisionResult()
                ta = coal.Transform3s(a.pose[:3, :3], a.pose[:3, 3])
                tb = coal.Transform3s(b.pose[:3, :3], b.pose[:3, 3])
                if coal.collide(shapes[a.name], ta, shapes[b.name], tb, request, result):
                    depth = abs(result.getContact(0).penetration_depth)
                    raise SceneObjectError(
                        b.name,
                        f"scene: object {b.name!r} is placed inside {a.name!r} (their "
                        f"volumes overlap by {depth * 1000:.1f} mm at the start); move one",
                    )

    # -- queries -------------------------------------------------------------------------
    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(self._objects)

    def _get(self, name: str) -> _Object:
        try:
            return self._objects[name]
        except KeyError:
            raise UnknownNameError("object", name, self._objects) from None

    def pose(self, name: str) -> FloatArray:
        return self._get(name).pose.copy()

    def spec(self, name: str) -> ObjectSpec:
        return self._get(name).spec

    def held_by(self, name: str) -> tuple[str, ...]:
        return tuple(self._get(name).holders)

    def properties(self, name: str) -> Mapping[str, float]:
        self._get(name)
        return self._properties.get(name, _EMPTY)

    def figures(self) -> Mapping[str, float]:
        return self._figures

    def _take_plugin_state(self) -> None:
        props: dict[str, dict[str, float]] = {}
        figures: dict[str, float] = {}
        for plugin in self.plugins:
            for name in self._objects:
                values = plugin.properties(name)
                if values:
                    props.setdefault(name, {}).update(values)
            figures.update(plugin.figures())
        self._properties = {k: MappingProxyType(v) for k, v in props.items()}
        self._figures = MappingProxyType(figures)
        for obj in self._objects.values():
            self._changed(obj)

    def _changed(self, obj: _Object) -> None:
        """``obj`` moved, or who holds it or what plug-ins say of it changed."""
        obj.snapshot = None
        self._snapshot = None
        self._poses[obj.name] = obj.pose

    @property
    def poses(self) -> Mapping[str, FloatArray]:
        """Every object's (4, 4) pose by name, a live read-only view (each pose array
        read-only, replaced when the object moves): what plug-ins read each step."""
        return self._poses_view

    def snapshot(self) -> Mapping[str, ObjectSnapshot]:
        """Every object's :class:`ObjectSnapshot` (the same mapping while nothing changed;
        an unchanged object keeps its own)."""
        if self._snapshot is not None:
            return self._snapshot
        out = {}
        props = self._properties
        for name, obj in self._objects.items():
            snap = obj.snapshot
            if snap is None:
                snap = _new(ObjectSnapshot, (obj.pose, tuple(obj.holders), props.get(name, _EMPTY)))
                obj.snapshot = snap
            out[name] = snap
        snapshot: Mapping[str, ObjectSnapshot] = MappingProxyType(out)
        self._snapshot = snapshot
        return snapshot

    # -- changes (used by the simulated robot and by tests) ------------------------------
    def set_pose(self, name: str, pose: FloatArray) -> None:
        """Move a free object (e.g. someone moves the bottle during a grasp)."""
        obj = self._get(name)
        if obj.holders:
            raise HalError(f"object {name!r} is held by the {obj.holders[0]} gripper")
        obj.pose = np.array(pose, dtype=float)
        obj.pose.flags.writeable = False
        self._changed(obj)
        self.version += 1

    def attach(self, name: str, gripper: str, gripper_pose: FloatArray) -> None:
        obj = self._get(name)
        if gripper in obj.holders:
            return
        grip = np.linalg.inv(gripper_pose) @ obj.pose
        grip.flags.writeable = False
        obj.grips[gripper] = grip
        obj.holders.append(gripper)
        self._changed(obj)
        self.version += 1

    def place_in_gripper(self, name: str, gripper: str, gripper_pose: FloatArray) -> None:
        """Put object ``name`` upright at the gripper frame's origin plus the scene's
        ``offset`` (base axes), held by ``gripper``."""
        obj = self._get(name)
        pose = np.eye(4)
        pose[:3, 3] = gripper_pose[:3, 3] + np.asarray(obj.spec.offset)
        pose.flags.writeable = False
        obj.pose = pose
        self._changed(obj)
        self.attach(name, gripper, gripper_pose)

    def release(self, name: str, gripper: str) -> None:
        """``gripper`` lets go of ``name``. Held by another gripper, it stays in that one;
        with no holder left it settles at once onto the highest support below it, or tips
        over, or falls (:func:`~hal.sim.settling.settle`): :meth:`settling_of` says which
        (the world keeps every such record in :attr:`settlings`)."""
        obj = self._get(name)
        if gripper not in obj.holders:
            return
        obj.holders.remove(gripper)  # the next holder, if any, carries it from now on
        del obj.grips[gripper]
        if not obj.holders:
            supports = [
                Support(o.name, o.spec.shape, o.pose, self.half_extents(o.name))
                for o in self._objects.values()
                if o.name != name and not o.holders
            ]
            slack = self.scene.spec.support_slack_m
            settling = settle(name, obj.pose, self.half_extents(name), supports, slack)
            pose = settling.pose
            pose.flags.writeable = False
            obj.pose = pose
            obj.follows = None
            self.settlings.append(settling)
        self._changed(obj)
        self.version += 1

    def settling_of(self, name: str) -> Settling | None:
        """Where ``name`` came to rest when it was last let go (None: never let go)."""
        self._get(name)
        return next((s for s in reversed(self.settlings) if s.name == name), None)

    def graspable_at(self, grasp_point: FloatArray, radial_tolerance: float = 0.025) -> str | None:
        """A graspable object that a gripper closing at ``grasp_point`` (3,) takes: a
        cylinder whose axis passes within ``radial_tolerance`` of it and whose height spans
        it, a sphere whose centre is within the tolerance, a box containing the point
        (its x-y extent widened by the tolerance); None if there is none."""
        for name, obj in self._objects.items():
            spec = obj.spec
            if not spec.graspable:
                continue
            rel = grasp_point - obj.pose[:3, 3]
            if spec.shape == "cylinder":
                axis = obj.pose[:3, 2]
                along = float(rel @ axis)
                radial = float(np.linalg.norm(rel - along * axis))
                assert spec.height is not None
                if radial <= radial_tolerance and abs(along) <= spec.height / 2.0:
                    return name
            elif spec.shape == "sphere":
                if float(np.linalg.norm(rel)) <= radial_tolerance:
                    return name
            else:  # box or mesh: the bounding box in the object's frame
                local = obj.pose[:3, :3].T @ rel
                half = np.asarray(self.half_extents(name))
                if (
                    np.all(np.abs(local[:2]) <= half[:2] + radial_tolerance)
                    and abs(local[2]) <= half[2]
                ):
                    return name
        return None

    def half_extents(self, name: str) -> tuple[float, float, float]:
        """Half sizes of ``name``'s bounding box in its own frame, m."""
        spec = self._get(name).spec
        if spec.shape == "box":
            assert spec.size is not None
            return (spec.size[0] / 2, spec.size[1] / 2, spec.size[2] / 2)
        if spec.shape == "cylinder":
            assert spec.radius is not None and spec.height is not None
            return (spec.radius, spec.radius, spec.height / 2)
        if spec.shape == "sphere":
            assert spec.radius is not None
            return (spec.radius, spec.radius, spec.radius)
        assert spec.mesh is not None
        return mesh_half_extents(self.scene.mesh_path(name), spec.scale)

    def mesh_file(self, name: str) -> Path | None:
        if self.spec(name).shape != "mesh":
            return None
        return self.scene.mesh_path(name)

    def grasp_width(self, name: str) -> float:
        """Finger distance in m when closed on ``name`` (its diameter, a box's smaller
        horizontal side)."""
        hx, hy, _ = self.half_extents(name)
        return 2.0 * min(hx, hy)

    def update(self, dt: float, gripper_poses: dict[str, FloatArray]) -> None:
        """Move held objects with their (first) gripper, then run the plug-ins for
        ``dt`` s."""
        for obj in self._objects.values():
            if obj.holders:
                carrier = obj.holders[0]
                gripper = gripper_poses[carrier]
                grip = obj.grips[carrier]
                # a read-only pose array (the simulator's) is replaced, never changed, when
                # the gripper moves: the same arrays give the same pose
                last = obj.follows
                if (
                    last is None
                    or last[0] is not gripper
                    or last[1] is not grip
                    or gripper.flags.writeable
                ):
                    pose = gripper @ grip
                    pose.flags.writeable = False
                    obj.pose = pose
                    obj.follows = (gripper, grip)
                    self._changed(obj)
        if dt <= 0.0:  # set-up (teleports): nothing flows
            return
        changed = False
        for plugin in self.plugins:
            changed = plugin.update(dt) or changed
        if changed:
            self._take_plugin_state()
