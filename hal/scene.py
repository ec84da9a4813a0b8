"""Scenes as data: the objects a robot works with, where they are, how they vary.

A scene is plain data (a task file's ``scene:`` block, or a scene file it names): named
objects with a shape, dimensions, a pose and properties, plus the world plug-ins that
give objects behaviour (e.g. what flows between containers). :meth:`SceneSpec.draw` turns it
into a :class:`ResolvedScene`: every pose in the robot base frame, the random parts drawn
from a seed. Units: metres, degrees (``*_deg``), millilitres (``*_ml``), kilograms.

An object's pose is one of

* ``position`` (its centre) and an orientation (``rpy_deg`` or ``quaternion``);
* ``on: OTHER`` (resting on the top of another object, centred at ``xy`` or at the
  support's centre, rotated by ``yaw_deg``);
* ``in: GRIPPER`` (held by a gripper of the robot, e.g. ``left_gripper``: upright at the
  gripper frame's origin plus ``offset``; the robot closes that gripper on it).

``range`` randomises an object: ``position`` (+- m along x, y and optionally z; two or
three numbers) and ``yaw_deg`` (+-). For an object held ``in`` a gripper the position
range moves the gripper (the robot solves its arm's inverse kinematics). Draws are
uniform, from ``numpy.random.default_rng(seed)``, object by object in the order of the
file, position before yaw; only the components a range names are drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    PositiveFloat,
    model_validator,
)
from scipy.spatial.transform import Rotation

from hal.exceptions import HalError, did_you_mean
from hal.mesh import mesh_half_extents

FloatArray = NDArray[np.float64]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
Shape = Literal["box", "cylinder", "sphere", "mesh"]

#: the dimension fields each shape needs
SHAPE_FIELDS: dict[str, tuple[str, ...]] = {
    "box": ("size",),
    "cylinder": ("radius", "height"),
    "sphere": ("radius",),
    "mesh": ("mesh",),
}


class SceneError(HalError):
    """A scene that cannot be built (an unknown support or gripper, a cycle of ``on``)."""


class SceneObjectError(SceneError):
    """A scene that cannot be built because of one of its objects (``name``: placed inside
    another, out of its arm's reach): the task file's error points at that object."""

    def __init__(self, name: str, message: str):
        super().__init__(message)
        self.name = name


class SceneModel(BaseModel):
    """Base of the scene's models: immutable, unknown keys refused, numbers finite."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", populate_by_name=True, allow_inf_nan=False
    )


class ContainerSpec(SceneModel):
    """An object that holds something measured in ml (a world plug-in moves it)."""

    capacity_ml: PositiveFloat = Field(description="what the container holds, in ml")
    content_ml: NonNegativeFloat = Field(0.0, description="what is in it at the start, in ml")

    @model_validator(mode="after")
    def _fits(self) -> ContainerSpec:
        if self.content_ml > self.capacity_ml:
            raise ValueError(
                f"content_ml {self.content_ml} is more than capacity_ml {self.capacity_ml}"
            )
        return self


class RangeSpec(SceneModel):
    """Randomisation of an object, drawn with ``--seed`` (uniform within +- each value)."""

    position: (
        tuple[NonNegativeFloat, NonNegativeFloat]
        | tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat]
    ) = Field(
        (0.0, 0.0),
        description="+- m along x and y (and z if a third number is given); for an object "
        "held in a gripper, the gripper moves",
    )
    yaw_deg: NonNegativeFloat = Field(0.0, description="+- degrees about the vertical")


class ObjectSpec(SceneModel):
    """One object of the scene."""

    shape: Shape = Field(description="box, cylinder, sphere or mesh")
    size: tuple[PositiveFloat, PositiveFloat, PositiveFloat] | None = Field(
        None, description="box: x, y, z extent in m"
    )
    radius: PositiveFloat | None = Field(None, description="cylinder or sphere radius in m")
    height: PositiveFloat | None = Field(None, description="cylinder height in m (along z)")
    mesh: str | None = Field(
        None, description="mesh file (STL, OBJ, DAE), relative to the scene's file"
    )
    scale: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        (1.0, 1.0, 1.0), description="mesh scale per axis"
    )
    position: Vec3 | None = Field(None, description="centre in the base frame, m")
    rpy_deg: Vec3 | None = Field(None, description="roll, pitch, yaw in degrees (fixed axes)")
    quaternion: Vec4 | None = Field(None, description="orientation x, y, z, w")
    on: str | None = Field(None, description="rests on top of this object")
    xy: Vec2 | None = Field(
        None,
        description="with on: where on the support, base frame m (default: the support's centre)",
    )
    yaw_deg: float = Field(0.0, description="with on: rotation about the vertical, degrees")
    held_in: str | None = Field(
        None, alias="in", description="held by this gripper of the robot (e.g. left_gripper)"
    )
    offset: Vec3 = Field(
        (0.0, 0.0, 0.0), description="with in: centre relative to the gripper frame, m"
    )
    graspable: bool = Field(False, description="a gripper closing on it grasps it")
    mass: PositiveFloat | None = Field(None, description="kg (informative)")
    container: ContainerSpec | None = Field(None, description="holds a content (ml)")
    color: Vec4 | None = Field(None, description="r, g, b, a in [0, 1] (for viewers)")
    range: RangeSpec = Field(RangeSpec(), description="randomisation drawn with --seed")

    @model_validator(mode="after")
    def _consistent(self) -> ObjectSpec:
        for name in SHAPE_FIELDS[self.shape]:
            if getattr(self, name) is None:
                raise ValueError(f"a {self.shape} needs {name!r}")
        extra = [
            n
            for shape, fields in SHAPE_FIELDS.items()
            if shape != self.shape
            for n in fields
            if n not in SHAPE_FIELDS[self.shape] and getattr(self, n) is not None
        ]
        if extra:
            raise ValueError(f"a {self.shape} has no {extra[0]!r}")
        placed = [n for n in ("position", "on", "held_in") if getattr(self, n) is not None]
        if len(placed) != 1:
            raise ValueError(
                "give exactly one of position, on, in (got "
                f"{', '.join(placed).replace('held_in', 'in') or 'none'})"
            )
        if self.xy is not None and self.on is None:
            raise ValueError("xy goes with on")
        if self.rpy_deg is not None and self.quaternion is not None:
            raise ValueError("give rpy_deg or quaternion, not both")
        if self.quaternion is not None and not math.isclose(
            math.sqrt(sum(v * v for v in self.quaternion)), 1.0, abs_tol=1e-6
        ):
            raise ValueError(f"quaternion {list(self.quaternion)} is not a unit quaternion")
        return self

    def half_height(self) -> float:
        """Half the extent along the object's own z, m (meshes: from ``bounds``)."""
        if self.shape == "box":
            assert self.size is not None
            return self.size[2] / 2.0
        if self.shape == "cylinder":
            assert self.height is not None
            return self.height / 2.0
        if self.shape == "sphere":
            assert self.radius is not None
            return self.radius
        raise SceneError("a mesh's height is known once it is loaded")

    def dimensions(self) -> dict[str, float]:
        """Sizes in m by name (``radius``, ``height``, ``size_x`` ...)."""
        if self.shape == "box":
            assert self.size is not None
            return dict(zip(("size_x", "size_y", "size_z"), self.size))
        out = {"radius": self.radius} if self.radius is not None else {}
        if self.height is not None:
            out["height"] = self.height
        if self.shape == "mesh":
            out.update(zip(("scale_x", "scale_y", "scale_z"), self.scale))
        return {k: float(v) for k, v in out.items() if v is not None}


class PluginSpec(SceneModel):
    """A world plug-in the scene needs (by name), with its parameters."""

    model_config = ConfigDict(frozen=True, extra="allow")
    plugin: str = Field(description="a registered world plug-in")


class SceneSpec(SceneModel):
    """A scene: objects by name and the world plug-ins that act on them."""

    objects: Annotated[dict[str, ObjectSpec], Field(description="objects by name")] = {}
    plugins: list[PluginSpec] = Field([], description="world plug-ins: [{plugin: NAME, ...}]")
    support_slack_m: NonNegativeFloat = Field(
        0.015,
        description="how far a held object may be pressed into the object it rested on "
        "before it counts as a collision, m (teleoperated grasps press a few mm)",
    )
    allowed_contacts: list[tuple[str, str]] = Field(
        [],
        description="pairs of objects whose contact is not a collision (an allowed-"
        "collision matrix: e.g. one container held over another's rim); one of a pair may "
        "be a gripper, <arm>_gripper: its hand may touch the object even while another "
        "gripper holds it (a handover)",
    )

    @model_validator(mode="after")
    def _one_object_per_gripper(self) -> SceneSpec:
        held: dict[str, str] = {}
        for name, obj in self.objects.items():
            if obj.held_in is not None:
                if obj.held_in in held:
                    raise ValueError(
                        f"objects {held[obj.held_in]!r} and {name!r} are both in "
                        f"{obj.held_in!r}: a gripper holds one object"
                    )
                held[obj.held_in] = name
        return self

    @model_validator(mode="after")
    def _known_contacts(self) -> SceneSpec:
        for pair in self.allowed_contacts:
            hands = [n for n in pair if n not in self.objects and n.endswith("_gripper")]
            if len(hands) == 2:
                raise ValueError(f"allowed_contacts: {list(pair)} names two grippers, no object")
            for name in pair:
                if name not in self.objects and name not in hands:
                    raise ValueError(
                        f"allowed_contacts: unknown object {name!r} (objects: "
                        f"{', '.join(self.objects) or 'none'}, or a gripper <arm>_gripper)"
                        f"{did_you_mean(name, self.objects)}"
                    )
        return self

    def allowed(self, name: str) -> frozenset[str]:
        """The objects ``name`` may touch without a collision."""
        return frozenset(b if a == name else a for a, b in self.allowed_contacts if name in (a, b))

    def draw(self, seed: int | None, base_dir: Path | None = None) -> ResolvedScene:
        """Every object's start pose, the random parts drawn from ``seed`` (None: nominal).

        Args:
            base_dir: folder relative paths (meshes) are resolved against.

        Raises:
            SceneError: an ``on`` names no object, or ``on`` makes a cycle, or a mesh
                cannot be read.
        """
        base = base_dir or Path(".")
        rng = np.random.default_rng(seed) if seed is not None else None
        draws: dict[str, tuple[FloatArray, float]] = {}
        for name, obj in self.objects.items():
            shift, yaw = np.zeros(3), 0.0
            rng_pos = np.asarray(obj.range.position, dtype=float)
            if rng is not None and rng_pos.any():
                shift[: len(rng_pos)] = rng.uniform(-1.0, 1.0, len(rng_pos)) * rng_pos
            if rng is not None and obj.range.yaw_deg > 0:
                yaw = float(rng.uniform(-1.0, 1.0) * obj.range.yaw_deg)
            draws[name] = (shift, yaw)
        poses: dict[str, FloatArray] = {}
        held: dict[str, tuple[str, FloatArray]] = {}

        def half(name: str) -> float:
            obj = self.objects[name]
            if obj.shape == "mesh":
                assert obj.mesh is not None
                return mesh_half_extents(_resolve(base, obj.mesh), obj.scale)[2]
            return obj.half_height()

        def place(name: str, chain: tuple[str, ...]) -> FloatArray:
            if name in poses:
                return poses[name]
            obj = self.objects[name]
            shift, yaw = draws[name]
            pose = np.eye(4)
            if obj.on is not None:
                if obj.on not in self.objects:
                    raise SceneError(
                        f"object {name!r}: on {obj.on!r}: no such object; objects: "
                        f"{', '.join(self.objects)}{did_you_mean(obj.on, self.objects)}"
                    )
                if obj.on in chain:
                    raise SceneError(f"objects rest on each other: {' -> '.join(chain)}")
                if self.objects[obj.on].held_in is not None:
                    raise SceneError(f"object {name!r} cannot rest on held {obj.on!r}")
                support = place(obj.on, (*chain, obj.on))
                top = support[2, 3] + half(obj.on)
                xy = obj.xy if obj.xy is not None else (support[0, 3], support[1, 3])
                pose[:3, :3] = Rotation.from_euler("z", obj.yaw_deg + yaw, degrees=True).as_matrix()
                pose[:3, 3] = (xy[0] + shift[0], xy[1] + shift[1], top + half(name) + shift[2])
            elif obj.position is not None:
                pose[:3, :3] = (
                    _orientation(obj) @ Rotation.from_euler("z", yaw, degrees=True).as_matrix()
                )
                pose[:3, 3] = np.asarray(obj.position) + shift
            else:
                assert obj.held_in is not None
                held[name] = (obj.held_in, shift)
                pose[:3, 3] = obj.offset
            poses[name] = pose
            return pose

        for name in self.objects:
            place(name, (name,))
        return ResolvedScene(self, poses, held, base, seed)

    def randomised(self) -> dict[str, dict[str, Any]]:
        """The ranges of the objects that vary: name -> ``{"position": ..., "yaw_deg": ...}``."""
        return {
            name: obj.range.model_dump()
            for name, obj in self.objects.items()
            if any(obj.range.position) or obj.range.yaw_deg
        }


def _orientation(obj: ObjectSpec) -> FloatArray:
    if obj.quaternion is not None:
        return Rotation.from_quat(obj.quaternion).as_matrix()
    if obj.rpy_deg is not None:
        return Rotation.from_euler("xyz", obj.rpy_deg, degrees=True).as_matrix()
    return np.eye(3)


@dataclass(frozen=True)
class ResolvedScene:
    """A scene with its start poses: what a robot backend builds its world from.

    Attributes:
        spec: the scene.
        poses: (4, 4) start pose of every free object (base frame, m); for an object held
            in a gripper, its centre relative to the gripper frame's origin (base axes).
        held: object -> (gripper frame name, (3,) drawn shift of that gripper in m).
        base_dir: folder of the scene's file (meshes are relative to it).
        seed: the seed it was drawn with (None: nominal).
    """

    spec: SceneSpec
    poses: dict[str, FloatArray]
    held: dict[str, tuple[str, FloatArray]]
    base_dir: Path
    seed: int | None

    def draw_record(self) -> dict[str, Any]:
        """What the seed chose, JSON-able: every free object's position and yaw, every
        held object's gripper shift (for logs and sweep summaries)."""
        out: dict[str, Any] = {"seed": self.seed, "objects": {}}
        for name, pose in self.poses.items():
            if name in self.held:
                gripper, shift = self.held[name]
                out["objects"][name] = {"in": gripper, "shift": _rounded(shift)}
            else:
                yaw = math.degrees(math.atan2(pose[1, 0], pose[0, 0]))
                out["objects"][name] = {"position": _rounded(pose[:3, 3]), "yaw_deg": round(yaw, 6)}
        return out

    def with_record(self, record: Mapping[str, Any]) -> ResolvedScene:
        """This scene with the start poses a :meth:`draw_record` chose (another run's
        world, e.g. a logged one replayed with another task file): every object of both
        takes the record's position and yaw (its other rotation kept), or a held one its
        gripper shift; the others stay as drawn here.

        Raises:
            SceneError: the record is not a draw record (names the object and the key).
        """
        objects = record.get("objects")
        if not isinstance(objects, Mapping):
            raise SceneError(f"expected a draw record with 'objects', got {record!r:.80}")
        poses = {k: v.copy() for k, v in self.poses.items()}
        held = dict(self.held)
        for name, entry in objects.items():
            if name not in poses:
                continue
            try:
                if name in held and "shift" in entry:
                    held[name] = (held[name][0], np.asarray(entry["shift"], dtype=float))
                elif name not in held and "position" in entry:
                    pose = poses[name]
                    drawn = math.degrees(math.atan2(pose[1, 0], pose[0, 0]))
                    turn = Rotation.from_euler("z", float(entry["yaw_deg"]) - drawn, degrees=True)
                    pose[:3, :3] = turn.as_matrix() @ pose[:3, :3]
                    pose[:3, 3] = np.asarray(entry["position"], dtype=float)
            except (KeyError, TypeError, ValueError) as err:
                raise SceneError(f"draw record of object {name!r}: {err}") from err
        return ResolvedScene(self.spec, poses, held, self.base_dir, record.get("seed", self.seed))

    def mesh_path(self, name: str) -> Path:
        """The mesh file of object ``name``, resolved against the scene's folder."""
        mesh = self.spec.objects[name].mesh
        if mesh is None:
            raise SceneError(f"object {name!r} is not a mesh")
        return _resolve(self.base_dir, mesh)


def _resolve(base: Path, name: str) -> Path:
    path = Path(name)
    return path if path.is_absolute() else base / path


def _rounded(values: FloatArray) -> list[float]:
    return [round(float(v), 9) for v in values]


def read_scene(path: str | Path) -> SceneSpec:
    """A scene file (YAML, safe loader), validated.

    Only a regular file of at most :data:`hal.yaml_loader.MAX_FILE_BYTES` is read, with
    the loader's bounds on aliases and nesting (:mod:`hal.yaml_loader`).

    Raises:
        SceneError: the file is missing, not a regular file, too large, not YAML, or not
            a valid scene.
    """
    import yaml
    from pydantic import ValidationError

    from hal.yaml_loader import InputFileError, load_yaml, read_limited

    path = Path(path)
    try:  # the safe loader, YAML 1.2 booleans: an ``on:`` key stays a string
        data = load_yaml(read_limited(path, what="scene file").decode("utf-8"))
        return SceneSpec.model_validate(data)
    except InputFileError as err:
        raise SceneError(f"{path}: {err}") from err
    except UnicodeDecodeError as err:
        raise SceneError(f"{path}: the scene file is not UTF-8 text ({err.reason})") from err
    except OSError as err:
        raise SceneError(f"{path}: cannot read the scene file: {err}") from err
    except yaml.YAMLError as err:
        raise SceneError(f"{path}: not YAML: {err}") from err
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise SceneError(f"{path}: field {where}: {first['msg']}") from err
