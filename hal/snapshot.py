"""One immutable picture of the robot and its world per control tick.

:meth:`hal.robot.Robot.step` returns a :class:`Snapshot`; goals, checks, monitors, the
logger and the progress display read only snapshots, never a backend's internals. Every
array in a snapshot is read-only and never changed afterwards (a backend hands out new
arrays when values change), so a snapshot can be kept, compared by identity and sent
elsewhere.

The types are named tuples: building one per tick costs well under a microsecond
(a backend's step may build them with :data:`build`, without the generated ``__new__``'s
Python frame).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from hal.events import Event

FloatArray = NDArray[np.float64]

#: ``build(Snapshot, (time, arms, ...))``: a snapshot type from all its fields, in order,
#: without the named tuple's generated ``__new__`` (a Python function: one more frame)
build = tuple.__new__


class ArmSnapshot(NamedTuple):
    """One arm.

    Attributes:
        q: (n,) joint positions in rad; dq: (n,) joint velocities in rad/s;
        gripper_pose: (4, 4) pose of the arm's gripper (default) frame, base frame, m.
    """

    q: FloatArray
    dq: FloatArray
    gripper_pose: FloatArray


class GripperSnapshot(NamedTuple):
    """One gripper: finger distance in m, the object it holds (or None), moving or not."""

    width: float
    holding: str | None
    moving: bool


class ObjectSnapshot(NamedTuple):
    """One object of the world.

    Attributes:
        pose: (4, 4) pose in the base frame, m.
        held_by: the grippers holding it (by arm name; empty when free).
        properties: what world plug-ins attach to it, by name (e.g. a container's content).
    """

    pose: FloatArray
    held_by: tuple[str, ...]
    properties: Mapping[str, float]


class Snapshot(NamedTuple):
    """The robot and its world after one step.

    Attributes:
        time: robot time in s.
        arms, grippers: by arm name.
        objects: by object name.
        figures: world-wide figures of the world plug-ins (e.g. ``spilled_ml``).
        events: the robot's events emitted during this step.
        configuration: the backend's whole joint vector (for :meth:`Robot.link_frames`).
    """

    time: float
    arms: Mapping[str, ArmSnapshot]
    grippers: Mapping[str, GripperSnapshot]
    objects: Mapping[str, ObjectSnapshot]
    figures: Mapping[str, float]
    events: tuple[Event, ...]
    configuration: FloatArray

    def gripper_pose(self, arm: str) -> FloatArray:
        """(4, 4) pose of ``arm``'s gripper frame."""
        return self.arms[arm].gripper_pose
