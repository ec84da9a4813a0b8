"""The scene in Foxglove's 3-D panel: objects, container contents and the goal.

Each object has a frame of its own, ``<name>`` (``scene/<name>`` when a robot link has that
name), whose transform from ``base`` goes on ``/world/tf`` (``foxglove.FrameTransforms``:
the moved objects at each world sample, all of them once a robot second). Its shape goes on
``/scene`` (``foxglove.SceneUpdate``) once, locked to that frame, so an object moves in the
viewer without its geometry being sent again (a mesh's file is embedded in that one
message). A container's content is an entity of its own (``<name>/content``: a cylinder or
box filling the container's lower part in proportion to ``liquid_ml / capacity_ml``, locked
to the container, so it tilts with it; an indication, not the simulated surface), sent
again when the content changed by more than :data:`CONTENT_STEP` of the capacity. The goal
of the state's first motion is the entity ``goal`` (three arrows: x red, y green, z blue),
sent when it changes and deleted when no motion has one.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hal.pose import quat_to_matrix, to_pose7_s
from hal.world import World
from orchestrator.logging.messages import stamp

#: a content entity is sent again after a change of this fraction of its capacity
CONTENT_STEP = 0.005
#: length of the goal's arrows, m
GOAL_ARROW_M = 0.08
#: media types of mesh files, by suffix (those Foxglove's 3-D panel loads)
MESH_MEDIA_TYPES = {
    ".stl": "model/stl",
    ".obj": "model/obj",
    ".dae": "model/vnd.collada+xml",
    ".glb": "model/gltf-binary",
}
#: colours of objects whose scene gives none (r, g, b, a)
PALETTE = (
    (0.55, 0.55, 0.6, 1.0),
    (0.2, 0.6, 0.3, 0.9),
    (0.85, 0.55, 0.2, 0.9),
    (0.6, 0.3, 0.7, 0.9),
    (0.3, 0.5, 0.8, 0.9),
)
CONTENT_COLOR = (0.15, 0.45, 0.95, 0.65)
#: each goal arrow points along its pose's +x: rotations taking x onto x, y and z
_AXES = (
    np.eye(3),
    np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
)
_AXIS_COLORS = ((1.0, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0), (0.1, 0.3, 1.0, 1.0))


@dataclass(frozen=True)
class SceneObject:
    """What the viewer draws of one object (from the world's description of it).

    Attributes:
        name: the object; frame_id: its frame; shape: box, cylinder, sphere or mesh;
        size: its extents along its own x, y, z in m (a cylinder's ``2r, 2r, h``);
        color: r, g, b, a in [0, 1]; mesh: media type and bytes of a mesh file;
        scale: the mesh's scale; capacity_ml: a container's capacity (None: not one).
    """

    name: str
    frame_id: str
    shape: str
    size: tuple[float, float, float]
    color: tuple[float, float, float, float]
    mesh: tuple[str, bytes] | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    capacity_ml: float | None = None


def scene_objects(world: World, reserved: Sequence[str] = ()) -> tuple[SceneObject, ...]:
    """The objects of ``world`` as the viewer draws them (``reserved``: frame names taken,
    the robot's links)."""
    taken = set(reserved)
    out = []
    for k, name in enumerate(world.object_names):
        spec = world.spec(name)
        dims = world.dimensions(name)
        mesh = None
        if spec.shape == "box":
            assert spec.size is not None
            size = (float(spec.size[0]), float(spec.size[1]), float(spec.size[2]))
        elif spec.shape == "cylinder":
            size = (2 * dims["radius"], 2 * dims["radius"], dims["height"])
        elif spec.shape == "sphere":
            size = (2 * dims["radius"],) * 3
        else:
            path = world.mesh_file(name)
            size = (0.0, 0.0, 0.0)
            if path is not None:
                media = MESH_MEDIA_TYPES.get(path.suffix.lower(), "application/octet-stream")
                mesh = (media, path.read_bytes())
        color = tuple(spec.color) if spec.color is not None else PALETTE[k % len(PALETTE)]
        capacity = spec.container.capacity_ml if spec.container is not None else None
        out.append(
            SceneObject(
                name,
                f"scene/{name}" if name in taken else name,
                spec.shape,
                size,
                color,  # type: ignore[arg-type]
                mesh,
                tuple(float(v) for v in spec.scale),  # type: ignore[arg-type]
                capacity,
            )
        )
    return tuple(out)


def _stamp(ns: int) -> dict[str, int]:
    sec, nsec = stamp(ns)
    return {"sec": sec, "nsec": nsec}


def _rgba(c: Sequence[float]) -> dict[str, float]:
    return {"r": float(c[0]), "g": float(c[1]), "b": float(c[2]), "a": float(c[3])}


def _pose(pose7: Sequence[float]) -> dict[str, dict[str, float]]:
    x, y, z, qx, qy, qz, qw = pose7
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def _entity(ns: int, frame_id: str, eid: str, locked: bool, **primitives: list) -> dict:
    entity: dict = {
        "timestamp": _stamp(ns),
        "frame_id": frame_id,
        "id": eid,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": locked,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"):
        entity[kind] = primitives.get(kind, [])
    entity["models"] = primitives.get("models", [])
    return entity


def _vec(v: Sequence[float]) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


class SceneView:
    """Builds the ``/scene`` and ``/world/tf`` messages of a run.

    Args:
        objects: the scene's objects (:func:`scene_objects`).
    """

    def __init__(self, objects: Sequence[SceneObject]) -> None:
        self.objects = {o.name: o for o in objects}
        self._sent_shapes = False
        self._content: dict[str, float] = {}  # the fraction last sent per container
        self._goal: tuple[float, ...] | None = None
        self._last_pose: dict[str, bytes] = {}
        self._all_ns = -(10**18)

    # -- /world/tf -------------------------------------------------------------------------
    def transforms(self, ns: int, poses: dict[str, np.ndarray]) -> bytes | None:
        """``foxglove.FrameTransforms`` of the objects that moved since the last message
        (all of them once a second; None: none to send). ``poses``: (4, 4) per object."""
        everything = ns - self._all_ns >= 1_000_000_000
        if everything:
            self._all_ns = ns
        items = []
        stamp_ = _stamp(ns)
        for name, pose in poses.items():
            obj = self.objects.get(name)
            if obj is None:
                continue
            key = pose.tobytes()
            if not everything and self._last_pose.get(name) == key:
                continue
            self._last_pose[name] = key
            x, y, z, qx, qy, qz, qw = to_pose7_s(pose)
            items.append(
                {
                    "timestamp": stamp_,
                    "parent_frame_id": "base",
                    "child_frame_id": obj.frame_id,
                    "translation": {"x": x, "y": y, "z": z},
                    "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
                }
            )
        if not items:
            return None
        return json.dumps({"transforms": items}, separators=(",", ":")).encode()

    # -- /scene ----------------------------------------------------------------------------
    def update(
        self, ns: int, contents: dict[str, float], goal: tuple[float, ...] | None
    ) -> bytes | None:
        """``foxglove.SceneUpdate`` of what changed: the shapes the first time, the
        containers' contents (``liquid_ml`` per container) and the goal (pose7 in base, or
        None); None when nothing changed."""
        entities = []
        deletions = []
        if not self._sent_shapes:
            self._sent_shapes = True
            entities += [self._shape(ns, o) for o in self.objects.values()]
        for name, ml in contents.items():
            obj = self.objects.get(name)
            if obj is None or not obj.capacity_ml:
                continue
            fraction = min(max(ml / obj.capacity_ml, 0.0), 1.0)
            last = self._content.get(name)
            if (
                last is not None
                and abs(fraction - last) < CONTENT_STEP
                and (fraction > 0.0 or last == 0.0)
            ):
                continue
            self._content[name] = fraction
            entities.append(self._contents(ns, obj, fraction))
        if goal != self._goal:
            if goal is None:
                deletions.append({"timestamp": _stamp(ns), "type": 0, "id": "goal"})
            else:
                entities.append(self._goal_entity(ns, goal))
            self._goal = goal
        if not entities and not deletions:
            return None
        body = {"deletions": deletions, "entities": entities}
        return json.dumps(body, separators=(",", ":")).encode()

    @staticmethod
    def _shape(ns: int, obj: SceneObject) -> dict:
        identity = _pose((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
        color = _rgba(obj.color)
        prims: dict[str, list] = {}
        if obj.shape == "box":
            prims["cubes"] = [{"pose": identity, "size": _vec(obj.size), "color": color}]
        elif obj.shape == "cylinder":
            prims["cylinders"] = [
                {
                    "pose": identity,
                    "size": _vec(obj.size),
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": color,
                }
            ]
        elif obj.shape == "sphere":
            prims["spheres"] = [{"pose": identity, "size": _vec(obj.size), "color": color}]
        elif obj.mesh is not None:
            media, data = obj.mesh
            prims["models"] = [
                {
                    "pose": identity,
                    "scale": _vec(obj.scale),
                    "color": color,
                    "override_color": obj.color is not None,
                    "url": "",
                    "media_type": media,
                    "data": base64.b64encode(data).decode(),
                }
            ]
        entity = _entity(ns, obj.frame_id, obj.name, True, **prims)
        entity["metadata"] = [{"key": "shape", "value": obj.shape}]
        return entity

    @staticmethod
    def _contents(ns: int, obj: SceneObject, fraction: float) -> dict:
        """The content of a container, filling ``fraction`` of its inner height."""
        sx, sy, sz = obj.size
        prims: dict[str, list] = {}
        if fraction > 0.0 and sz > 0.0:
            wall = 0.05 * sz  # the bottom's thickness
            depth = fraction * 0.9 * sz
            size = {"x": 0.9 * sx, "y": 0.9 * sy, "z": depth}
            pose = _pose((0.0, 0.0, -0.5 * sz + wall + 0.5 * depth, 0.0, 0.0, 0.0, 1.0))
            color = _rgba(CONTENT_COLOR)
            if obj.shape == "box":
                prims["cubes"] = [{"pose": pose, "size": size, "color": color}]
            else:
                prims["cylinders"] = [
                    {
                        "pose": pose,
                        "size": size,
                        "bottom_scale": 1.0,
                        "top_scale": 1.0,
                        "color": color,
                    }
                ]
        entity = _entity(ns, obj.frame_id, f"{obj.name}/content", True, **prims)
        entity["metadata"] = [{"key": "fraction", "value": f"{fraction:.4f}"}]
        return entity

    @staticmethod
    def _goal_entity(ns: int, goal: tuple[float, ...]) -> dict:
        """Three arrows along the goal frame's x, y, z axes."""
        R = quat_to_matrix(goal[3:7])
        arrows = []
        for turn, color in zip(_AXES, _AXIS_COLORS):
            T = np.eye(4)
            T[:3, :3] = R @ turn
            T[:3, 3] = goal[:3]
            arrows.append(
                {
                    "pose": _pose(to_pose7_s(T)),
                    "shaft_length": 0.7 * GOAL_ARROW_M,
                    "shaft_diameter": 0.006,
                    "head_length": 0.3 * GOAL_ARROW_M,
                    "head_diameter": 0.014,
                    "color": _rgba(color),
                }
            )
        return _entity(ns, "base", "goal", False, arrows=arrows)
