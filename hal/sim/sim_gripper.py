"""A parallel gripper, simulated kinematically."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hal.events import Event, EventKind
from hal.gripper import Gripper

if TYPE_CHECKING:
    from hal.sim.sim_robot import SimRobot


class SimGripper(Gripper):
    """Fingers travel at ``speed`` m/s; closing stops on a graspable object and grasps it.

    An object is grasped when the scene marks it graspable, it lies between the fingers
    (:meth:`~hal.sim.sim_world.SimWorld.graspable_at`, within ``radial_tolerance`` of the
    gripper frame's origin) and it is no wider than the open gripper.

    Args:
        robot: the robot it belongs to.
        side: the name of the arm it is on.
        max_width: finger distance fully open, in m (the robot description's; 0.09 m:
            Baxter's wide finger slots).
        speed: finger-distance rate in m/s (0.09 m/s: Baxter's full stroke in about a
            second).
        radial_tolerance: how far off the gripper frame's origin an object is grasped, m.
    """

    def __init__(
        self,
        robot: SimRobot,
        side: str,
        max_width: float = 0.09,
        speed: float = 0.09,
        radial_tolerance: float = 0.025,
    ) -> None:
        self._robot = robot
        self.name = side
        self._max_width = max_width
        self.speed = speed
        self.radial_tolerance = radial_tolerance
        self._width = max_width
        self._target = max_width
        self._holding: str | None = None

    def _changed(self) -> None:
        """Width, target or holding changed: the robot takes its snapshot again."""
        self._robot.gripper_changes += 1

    @property
    def width(self) -> float:
        return self._width

    @property
    def max_width(self) -> float:
        return self._max_width

    @property
    def is_moving(self) -> bool:
        return abs(self._width - self._target) > 1e-9

    @property
    def holding(self) -> str | None:
        return self._holding

    def _emit(self, kind: EventKind, message: str, **data: object) -> None:
        self._robot.events.emit(Event(self._robot.time, kind, self.name, message, dict(data)))

    def open(self) -> None:
        self._changed()
        self._target = self._max_width
        if self._holding is not None:
            name = self._holding
            world = self._robot.world
            world.release(name, self.name)
            self._holding = None
            held = world.held_by(name)  # another gripper may still hold it: no settling
            settled = None if held else world.settling_of(name)
            where = f": {settled.describe()}" if settled is not None else ""
            extra = settled.data() if settled is not None else {}
            if held:  # a handover: who has it now
                where = f" (still held by the {', '.join(held)} gripper)"
                extra = {"held_by": list(held)}
            self._emit(
                EventKind.RELEASE,
                f"{self.name} gripper released {name}{where}",
                object=name,
                **extra,
            )
        self._emit(EventKind.GRIPPER, f"{self.name} gripper opening", action="open")

    def close(self) -> None:
        self._changed()
        self._target = 0.0
        self._emit(EventKind.GRIPPER, f"{self.name} gripper closing", action="close")

    def hold(self, name: str, width: float) -> None:
        """Start already holding object ``name`` at finger distance ``width`` (set-up)."""
        self._changed()
        self._holding = name
        self._width = self._target = width

    def step(self, dt: float) -> None:
        """Move the fingers for ``dt`` s; grasp what they close on."""
        if not self.is_moving or self._holding is not None:
            return
        self._changed()
        if self._target > self._width:
            self._width = min(self._target, self._width + self.speed * dt)
            if self._target - self._width < 1e-9:
                self._width = self._target
            return
        new_width = max(self._target, self._width - self.speed * dt)
        if new_width - self._target < 1e-9:
            new_width = self._target
        world = self._robot.world
        grasp_point = self._robot.gripper_pose(self.name)[:3, 3]
        name = world.graspable_at(grasp_point, self.radial_tolerance)
        if name is not None:
            diameter = world.grasp_width(name)
            if diameter <= self._width and new_width <= diameter:
                self._width = self._target = diameter
                world.attach(name, self.name, self._robot.gripper_pose(self.name))
                self._holding = name
                self._emit(EventKind.GRASP, f"{self.name} gripper grasped {name}", object=name)
                return
        self._width = new_width
        if not self.is_moving:
            self._emit(
                EventKind.GRIPPER, f"{self.name} gripper closed on nothing", action="closed_empty"
            )
