"""The three tasks as gripper motions the robot must make (METHOD.md §9).

The simulated operator plans in the robot's space (a person watching the robot does the
same) and turns these gripper paths into wrist paths by inverting the teleoperation's
scaling. Every path starts and ends at rest, with a hold before and after.

* ``grasp_bottle``: from a start above and behind the bottle to a pre-grasp point
  ``PREGRASP_HEIGHT`` above the bottle's centre, then a pure descent along z to the
  centre; orientation constant: gripper z forward (+x), gripper x up.
* ``reach_glass``: from the grasp pose (bottle in hand) to ``glass + REACH_OFFSET``
  (bottle beside and above the glass), rising first; orientation constant, which equals
  METHOD §9's ``Rx(90 deg) R_EE_left`` for the glass held by ``LEFT_START``.
* ``pour``: position held; the gripper turns about its own z by ``POUR_ANGLE_DEG``
  (-90 deg: with gripper x up and z forward, this swings the bottle's mouth toward +y,
  over the glass; +90 would pour away from it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hal.sim.operator.min_jerk import min_jerk, segments

FloatArray = NDArray[np.float64]

TASKS: tuple[str, ...] = ("grasp_bottle", "reach_glass", "pour")
PREGRASP_HEIGHT = 0.14
REACH_OFFSET = np.array([0.0, -0.13, 0.12])
POUR_ANGLE_DEG = -90.0
#: Gripper orientation of the grasp: z along base +x, x along base +z.
GRASP_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class Scene:
    """Where things are for one demonstration (base frame, m).

    Attributes:
        bottle: (3,) bottle centre; glass: (3,) glass centre (= left gripper position).
        start: (3,) right gripper start for ``grasp_bottle``.
    """

    bottle: FloatArray
    glass: FloatArray
    start: FloatArray


@dataclass(frozen=True)
class GripperPath:
    """A sampled gripper motion: times (T,) s, positions (T, 3) m, rotations (T)."""

    t: FloatArray
    position: FloatArray
    rotation: Rotation
    goal: FloatArray

    @property
    def start_pose(self) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = self.rotation[0].as_matrix()
        T[:3, 3] = self.position[0]
        return T


def grasp_pose(scene: Scene) -> FloatArray:
    """(4, 4) gripper pose grasping the bottle at its centre."""
    T = np.eye(4)
    T[:3, :3] = GRASP_ROTATION
    T[:3, 3] = scene.bottle
    return T


def reach_goal(scene: Scene) -> FloatArray:
    """(3,) gripper position beside and above the glass."""
    return scene.glass + REACH_OFFSET


def gripper_path(task: str, scene: Scene, time_scale: float, rate_hz: float) -> GripperPath:
    """The gripper path of ``task`` in ``scene``; ``time_scale`` stretches its durations."""
    s = time_scale
    if task == "grasp_bottle":
        pre = scene.bottle + np.array([0.0, 0.0, PREGRASP_HEIGHT])
        knots = np.stack([scene.start, pre, scene.bottle])
        durations, holds, final = [2.2 * s, 1.6 * s], [0.5, 0.15 * s], 0.5
        t = np.arange(round((sum(durations) + sum(holds) + final) * rate_hz)) / rate_hz
        pos = segments(t, knots, durations, holds)
        rot = Rotation.from_matrix(np.repeat(GRASP_ROTATION[None], len(t), axis=0))
        return GripperPath(t, pos, rot, scene.bottle.copy())
    if task == "reach_glass":
        goal = reach_goal(scene)
        hold, dur, final = 0.5, 3.5 * s, 0.5
        t = np.arange(round((hold + dur + final) * rate_hz)) / rate_hz
        phase = (t - hold) / dur
        pos = scene.bottle + min_jerk(phase)[:, None] * (goal - scene.bottle)
        pos[:, 2] = scene.bottle[2] + min_jerk(phase / 0.6) * (goal[2] - scene.bottle[2])
        rot = Rotation.from_matrix(np.repeat(GRASP_ROTATION[None], len(t), axis=0))
        return GripperPath(t, pos, rot, goal)
    if task == "pour":
        hold, dur, final = 0.5, 2.5 * s, 1.5
        t = np.arange(round((hold + dur + final) * rate_hz)) / rate_hz
        angle = np.radians(POUR_ANGLE_DEG) * min_jerk((t - hold) / dur)
        rot = Rotation.from_matrix(GRASP_ROTATION) * Rotation.from_euler("z", angle[:, None])
        pos = np.repeat(scene.start[None], len(t), axis=0)
        return GripperPath(t, pos, rot, scene.start.copy())
    raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(TASKS)}")
