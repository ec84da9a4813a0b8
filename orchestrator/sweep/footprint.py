"""What a sweep's failure plot draws of the scene: the fixed objects seen from above, and
the objects that vary with the seed, with their ranges.

Built from the task's scene (:mod:`hal.scene`) alone, whatever its objects are: the
nominal draw gives every free object's pose; the robot in the nominal scene (the sweep's
one, :func:`orchestrator.contracts.validate_world`'s) gives where an object held in a
gripper starts (its drawn position is that plus the gripper's drawn shift). Base frame, m.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hal.exceptions import FrameworkError
from hal.scene import ResolvedScene

if TYPE_CHECKING:
    from hal.robot import Robot
    from orchestrator.schema.loader import LoadedTask

XY = tuple[float, float]


@dataclass(frozen=True)
class Outline:
    """A fixed object seen from above.

    Attributes:
        name: the object; shape: its scene shape (``box``, ``cylinder``, ``sphere``,
            ``mesh``).
        centre: (2,) its centre's x, y, m.
        corners: a box's outline (its corners projected on the floor, convex hull, in
            order), m; empty for the other shapes.
        radius: a cylinder's or sphere's radius, m (None for a box or a mesh: a mesh is
            drawn as a cross at its centre).
    """

    name: str
    shape: str
    centre: XY
    corners: tuple[XY, ...] = ()
    radius: float | None = None


@dataclass(frozen=True)
class Varied:
    """An object whose start the seed draws.

    Attributes:
        name: the object.
        centre: (2,) its nominal x, y, m (None: a held object the robot could not place).
        range_xy: (2,) +- m of the draw along x and y (for a held object: of its gripper's
            shift); zero for an object that moves only with its support.
        held_in: the gripper holding it (None: a free object).
    """

    name: str
    centre: XY | None
    range_xy: XY
    held_in: str | None = None

    def drawn_xy(self, world: Mapping[str, Any]) -> XY | None:
        """Where a world (a record's ``world``) put the object's centre (None: unknown)."""
        entry = world.get("objects", {}).get(self.name)
        if entry is None:
            return None
        if "position" in entry:
            return float(entry["position"][0]), float(entry["position"][1])
        shift = self.shift_xy(world)
        if shift is None or self.centre is None:
            return None
        return self.centre[0] + shift[0], self.centre[1] + shift[1]

    def shift_xy(self, world: Mapping[str, Any]) -> XY | None:
        """A held object's drawn gripper shift along x, y in m (None: not held there)."""
        entry = world.get("objects", {}).get(self.name)
        if entry is None or "shift" not in entry:
            return None
        return float(entry["shift"][0]), float(entry["shift"][1])


@dataclass(frozen=True)
class Footprint:
    """The scene as the failure plot draws it: fixed outlines, varied objects (in the
    scene's order)."""

    outlines: tuple[Outline, ...]
    varied: tuple[Varied, ...]

    @property
    def held(self) -> tuple[Varied, ...]:
        """The varied objects held in a gripper (each gets a panel of its shifts)."""
        return tuple(v for v in self.varied if v.held_in is not None)


def _box_corners(pose: np.ndarray, size: tuple[float, float, float]) -> tuple[XY, ...]:
    from scipy.spatial import ConvexHull

    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    points = (pose[:3, :3] @ (signs * np.asarray(size) / 2.0).T).T[:, :2] + pose[:2, 3]
    hull = ConvexHull(points)
    return tuple((float(points[i, 0]), float(points[i, 1])) for i in hull.vertices)


def footprint(nominal: ResolvedScene, held_xy: Mapping[str, XY] | None = None) -> Footprint:
    """The :class:`Footprint` of a scene's nominal draw.

    Args:
        nominal: the scene drawn without a seed.
        held_xy: where the objects held in grippers start, x, y in m (by name; those
            missing have no centre).
    """
    spec = nominal.spec
    ranges = spec.randomised()
    moving: set[str] = set(ranges) | set(nominal.held)
    changed = True
    while changed:  # an object on a support that moves moves too
        changed = False
        for name, obj in spec.objects.items():
            if name not in moving and obj.on in moving:
                moving.add(name)
                changed = True
    outlines: list[Outline] = []
    varied: list[Varied] = []
    for name, obj in spec.objects.items():
        pose = nominal.poses[name]
        centre = (float(pose[0, 3]), float(pose[1, 3]))
        if name in nominal.held and name not in ranges:
            continue  # where the robot holds it, never drawn: nothing to show from above
        if name in moving:
            at: XY | None = centre
            if name in nominal.held:
                held = (held_xy or {}).get(name)
                at = None if held is None else (float(held[0]), float(held[1]))
            rng = ranges.get(name, {}).get("position", (0.0, 0.0))
            varied.append(Varied(name, at, (float(rng[0]), float(rng[1])), obj.held_in))
        elif obj.shape == "box":
            assert obj.size is not None
            outlines.append(Outline(name, obj.shape, centre, _box_corners(pose, obj.size)))
        else:
            outlines.append(Outline(name, obj.shape, centre, radius=obj.radius))
    return Footprint(tuple(outlines), tuple(varied))


def scene_footprint(loaded: LoadedTask, robot: Robot | None = None) -> Footprint:
    """The :class:`Footprint` of a task's scene.

    Args:
        robot: the task's robot built in the nominal scene, which says where a drawn
            held object starts (None: built here, once, when an object held in a gripper
            is drawn; a robot that cannot be built leaves those objects without a centre).
    """
    from orchestrator.world_setup import build_robot_in, draw_scene

    nominal = draw_scene(loaded, None)
    held_xy: dict[str, XY] = {}
    drawn_held = [n for n in loaded.task.scene.randomised() if n in nominal.held]
    if drawn_held:
        try:
            world = (robot if robot is not None else build_robot_in(loaded, nominal)).world
            for name in drawn_held:
                pose = world.pose(name)
                held_xy[name] = (float(pose[0, 3]), float(pose[1, 3]))
        except FrameworkError:  # the plot then shows only the held objects' shifts
            pass
    return footprint(nominal, held_xy)
