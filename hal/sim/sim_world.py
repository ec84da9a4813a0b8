"""The simulated world: a table, a bottle on it, a glass in the left gripper, liquid."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import HalError, UnknownNameError
from hal.sim.pour_model import PourModel
from hal.world import FloatArray, LiquidState, World


@dataclass(frozen=True)
class WorldConfig:
    """Where things are at the start, in the robot base frame (m, ml).

    Attributes:
        table_center: (3,) centre of the table's top face.
        table_size: (x, y, thickness) of the table in m.
        bottle_xy: (2,) the bottle's position on the table.
        bottle_yaw_deg: the bottle's rotation about the vertical.
        bottle_radius, bottle_height: the bottle's cylinder in m.
        glass_radius, glass_height: the glass's cylinder in m.
        glass_in_gripper: (3,) glass centre relative to the left gripper frame origin,
            in base-frame axes at the start (the glass is upright at the start).
        glass_offset: (3,) displacement in m of the glass (and the left gripper holding it)
            from where the left arm's configured pose puts it; the simulated robot finds
            the left arm's joint positions by inverse kinematics.
        liquid_ml: liquid in the bottle at the start.
        glass_capacity_ml: what the glass holds.
    """

    table_center: tuple[float, float, float] = (0.80, 0.0, -0.20)
    table_size: tuple[float, float, float] = (0.70, 1.40, 0.05)
    bottle_xy: tuple[float, float] = (0.75, -0.40)
    bottle_yaw_deg: float = 0.0
    bottle_radius: float = 0.035
    bottle_height: float = 0.22
    glass_radius: float = 0.045
    glass_height: float = 0.10
    glass_in_gripper: tuple[float, float, float] = (0.0, 0.0, 0.0)
    glass_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    liquid_ml: float = 200.0
    glass_capacity_ml: float = 300.0

    def sampled(
        self,
        seed: int,
        bottle_range: tuple[float, float] = (0.10, 0.10),
        glass_range: tuple[float, float, float] = (0.05, 0.05, 0.05),
    ) -> WorldConfig:
        """A copy with the bottle moved uniformly within ``±bottle_range`` (m) in x and y
        and the glass within ``±glass_range`` (m) in x, y and z, both drawn from
        ``numpy.random.default_rng(seed)`` (same seed, same world)."""
        rng = np.random.default_rng(seed)
        dx, dy = rng.uniform(-1.0, 1.0, size=2) * np.asarray(bottle_range, dtype=float)
        glass = rng.uniform(-1.0, 1.0, size=3) * np.asarray(glass_range, dtype=float)
        return replace(
            self,
            bottle_xy=(self.bottle_xy[0] + float(dx), self.bottle_xy[1] + float(dy)),
            glass_offset=tuple(float(o + g) for o, g in zip(self.glass_offset, glass)),  # type: ignore[arg-type]
        )


@dataclass
class _Object:
    pose: FloatArray
    dims: dict[str, float]
    attached_to: str | None = None
    in_gripper: FloatArray = field(default_factory=lambda: np.eye(4))
    #: (gripper pose, in_gripper) arrays ``pose`` was last computed from
    follows: tuple[FloatArray, FloatArray] | None = None


class SimWorld(World):
    """Kinematic world. Deterministic: nothing random happens after construction."""

    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        c = config
        table = np.eye(4)
        table[:3, 3] = c.table_center
        bottle = np.eye(4)
        bottle[:3, :3] = Rotation.from_euler("z", c.bottle_yaw_deg, degrees=True).as_matrix()
        bottle[:3, 3] = (c.bottle_xy[0], c.bottle_xy[1], c.table_center[2] + c.bottle_height / 2)
        self._objects: dict[str, _Object] = {
            "table": _Object(
                table,
                {"size_x": c.table_size[0], "size_y": c.table_size[1], "size_z": c.table_size[2]},
            ),
            "bottle": _Object(bottle, {"radius": c.bottle_radius, "height": c.bottle_height}),
            "glass": _Object(np.eye(4), {"radius": c.glass_radius, "height": c.glass_height}),
        }
        self.pour = PourModel(initial_ml=c.liquid_ml, glass_capacity_ml=c.glass_capacity_ml)
        self.last_outflow_ml = 0.0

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

    def dimensions(self, name: str) -> dict[str, float]:
        return dict(self._get(name).dims)

    def attached_to(self, name: str) -> str | None:
        return self._get(name).attached_to

    def liquid(self) -> LiquidState:
        p = self.pour
        return LiquidState(p.initial_ml, p.in_bottle, p.poured, p.spilled)

    # -- changes (used by the simulated robot and by tests) ------------------------------
    def set_pose(self, name: str, pose: FloatArray) -> None:
        """Move a free object (e.g. someone moves the bottle during a grasp)."""
        obj = self._get(name)
        if obj.attached_to is not None:
            raise HalError(f"object {name!r} is held by the {obj.attached_to} gripper")
        obj.pose = np.array(pose, dtype=float)

    def attach(self, name: str, gripper: str, gripper_pose: FloatArray) -> None:
        """Fix object ``name`` rigidly to ``gripper`` (whose pose is ``gripper_pose``)."""
        obj = self._get(name)
        obj.attached_to = gripper
        obj.in_gripper = np.linalg.inv(gripper_pose) @ obj.pose

    def place_in_gripper(self, name: str, gripper: str, gripper_pose: FloatArray) -> None:
        """Put object ``name`` upright at the gripper, offset by ``glass_in_gripper``."""
        obj = self._get(name)
        pose = np.eye(4)
        pose[:3, 3] = gripper_pose[:3, 3] + np.asarray(self.config.glass_in_gripper)
        obj.pose = pose
        self.attach(name, gripper, gripper_pose)

    def release(self, name: str) -> None:
        """Let go of object ``name``; it stays where it is (kinematic world)."""
        self._get(name).attached_to = None

    def graspable_at(self, grasp_point: FloatArray, radial_tolerance: float = 0.025) -> str | None:
        """A free object whose axis passes within ``radial_tolerance`` of ``grasp_point``
        (3,) and whose height spans it; None if there is none."""
        for name, obj in self._objects.items():
            if name == "table" or obj.attached_to is not None:
                continue
            rel = grasp_point - obj.pose[:3, 3]
            axis = obj.pose[:3, 2]
            along = float(rel @ axis)
            radial = float(np.linalg.norm(rel - along * axis))
            if radial <= radial_tolerance and abs(along) <= obj.dims["height"] / 2.0:
                return name
        return None

    def update(self, dt: float, gripper_poses: dict[str, FloatArray]) -> None:
        """Move attached objects with their grippers, then let liquid flow for ``dt`` s."""
        for obj in self._objects.values():
            if obj.attached_to is not None:
                gripper = gripper_poses[obj.attached_to]
                # a read-only pose array (the simulator's) is replaced, never changed, when
                # the gripper moves: the same arrays give the same pose
                last = obj.follows
                if (
                    last is None
                    or last[0] is not gripper
                    or last[1] is not obj.in_gripper
                    or gripper.flags.writeable
                ):
                    obj.pose = gripper @ obj.in_gripper
                    obj.follows = (gripper, obj.in_gripper)
        bottle, glass = self._objects["bottle"], self._objects["glass"]
        self.last_outflow_ml, _ = self.pour.update(
            dt,
            bottle.pose,
            bottle.dims["height"],
            glass.pose,
            glass.dims["radius"],
            glass.dims["height"],
        )
