"""Declarative goals (:class:`~orchestrator.schema.models.GoalSpec`) resolved to poses.

A goal is data: "the bottle's position", "the left gripper's pose translated by an offset
and rotated by 90 degrees about x" (METHOD §9). :class:`GoalResolver` turns it into a
(4, 4) pose in the robot base frame from the robot's latest snapshot, so a goal that
``follow``-s its source moves with it (the glass arm moving during a reach).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from hal.pose import to_pose7_s
from hal.robot import Robot
from hal.snapshot import Snapshot
from orchestrator.schema.models import GoalSpec, Rotation

FloatArray = NDArray[np.float64]


@lru_cache(maxsize=256)
def axis_rotation(axis: str, deg: float) -> FloatArray:
    """(3, 3) rotation by ``deg`` degrees about the unit ``axis`` ("x", "y" or "z");
    read-only (cached: a following goal is resolved again every few ticks)."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == "x":
        R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    elif axis == "y":
        R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    else:
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R.flags.writeable = False
    return R


def apply_rotations(R: FloatArray, rotations: list[Rotation]) -> FloatArray:
    """``R`` after each rotation in turn: world ``Rot @ R``, tool ``R @ Rot``."""
    for rot in rotations:
        M = axis_rotation(rot.axis, rot.deg)
        R = M @ R if rot.frame == "world" else R @ M
    return R


class GoalResolver:
    """Resolves goals against the robot's latest snapshot.

    A goal's source is a scene object (its pose in the snapshot), a robot frame (a
    gripper's pose from the snapshot, any other frame from the robot's kinematics at the
    snapshot's configuration) or ``entry``.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        #: the snapshot goals resolve against (:meth:`update`; the control loop sets it
        #: each tick, the attribute itself: one call less in the hot path)
        self.snapshot: Snapshot = robot.snapshot()
        self._pose7: dict[str, tuple[FloatArray, tuple[float, ...]]] = {}
        #: per goal spec (by id, the spec kept to check it): its sources' bytes, its pose
        self._goals: dict[int, tuple[GoalSpec, bytes, FloatArray]] = {}

    def update(self, snapshot: Snapshot) -> None:
        """Resolve against ``snapshot`` from now on (the control loop's, every tick)."""
        self.snapshot = snapshot

    def gripper_pose(self, side: str) -> FloatArray:
        """(4, 4) pose of the ``side`` gripper frame (a copy)."""
        return np.array(self.snapshot.arms[side].gripper_pose)

    def gripper_pose7(self, side: str) -> tuple[float, ...]:
        """pose7 of the ``side`` gripper frame as 7 floats, computed once per robot step.

        A snapshot's gripper pose is a read-only array that is replaced when the arm
        moves, so the conversion is cached on that array's identity: the state, its
        checks and the logger share one conversion per tick.
        """
        T = self.snapshot.arms[side].gripper_pose
        cached = self._pose7.get(side)
        if cached is not None and cached[0] is T and not T.flags.writeable:
            return cached[1]
        pose = to_pose7_s(T)
        self._pose7[side] = (T, pose)
        return pose

    def source_pose(self, source: str, entry: FloatArray) -> FloatArray:
        """(4, 4) pose of a goal source (``entry``: the arm's pose at state entry)."""
        if source == "entry":
            return entry
        snap = self.snapshot
        obj = snap.objects.get(source)
        if obj is not None:
            return obj.pose
        return self.robot.frame_pose(source, snap)

    def resolve(self, spec: GoalSpec, entry: FloatArray) -> FloatArray:
        """(4, 4) goal pose of ``spec`` now (read-only: the same array while its sources
        have not moved, so a following goal costs a comparison when nothing moved)."""
        src = self.source_pose(spec.source, entry)
        rsrc = (
            src
            if spec.orientation_from in (None, spec.source)
            else self.source_pose(spec.orientation_from, entry)
        )
        key = src.tobytes() + rsrc.tobytes()
        cached = self._goals.get(id(spec))
        if cached is not None and cached[0] is spec and cached[1] == key:
            return cached[2]
        offset = np.asarray(spec.offset)
        goal = np.eye(4)
        if spec.offset_frame == "source":
            offset = src[:3, :3] @ offset
        goal[:3, 3] = src[:3, 3] + offset
        goal[:3, :3] = apply_rotations(rsrc[:3, :3], spec.rotate)
        goal.flags.writeable = False
        self._goals[id(spec)] = (spec, key, goal)
        return goal
