"""The turn about the vertical a goal with ``free_yaw_deg`` takes (see ``GoalSpec``).

A bottle standing on a table can be grasped from any side: its goal's orientation is
defined up to a turn about the world z axis through the goal. :func:`choose_yaw` keeps the
goal as written when the arm reaches it well and free of collisions from where it starts
(so a world the demonstrations cover runs exactly as before), and otherwise takes the
smallest turn, in steps of :data:`YAW_STEP_DEG` (positive first), that the arm reaches
free. Used at run time (:class:`~orchestrator.motion_runner.MotionRunner`, at the
motion's start) and by the goal check before a run
(:func:`~orchestrator.schema.validation.check_goals`), both from the arm's configuration
then, so the two choose alike.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hal.arm import Arm
from hal.diff_ik import solve_ik
from orchestrator.goals import FloatArray, axis_rotation

#: the turns tried, in degrees: multiples of this up to ``free_yaw_deg``
YAW_STEP_DEG = 15.0
#: a goal counts as reached well when the inverse kinematics from the arm's start
#: converges below this residual (m and rad mixed; the goal check's limit is 5e-3: a goal
#: reached only to a few mm is at the edge of the arm's reach, stretched)
REACH_RESIDUAL = 1e-3
#: the goal check's limit: beyond this residual a goal is out of the arm's reach
REACH_LIMIT = 5e-3


@dataclass(frozen=True)
class YawChoice:
    """A goal's turn about world z.

    Attributes:
        yaw_deg: the turn, degrees (0: the goal as written).
        goal: (4, 4) the turned goal pose.
        q: (7,) the arm's inverse kinematics solution at ``goal``, rad.
        residual: that solution's pose error (m and rad mixed).
        free: whether ``q`` is free of collisions (True when not checked).
        best_residual: the smallest residual of the turns tried (how far out of reach a
            goal no turn reaches is).
    """

    yaw_deg: float
    goal: FloatArray
    q: FloatArray
    residual: float
    free: bool
    best_residual: float


def turned(goal: FloatArray, yaw_deg: float) -> FloatArray:
    """(4, 4) ``goal`` turned by ``yaw_deg`` degrees about the world z axis through its
    position (read-only, like a resolved goal; ``goal`` itself when the turn is 0)."""
    if yaw_deg == 0.0:
        return goal
    out = np.array(goal, dtype=float)
    out[:3, :3] = axis_rotation("z", yaw_deg) @ out[:3, :3]
    out.flags.writeable = False
    return out


def yaw_candidates(free_yaw_deg: float) -> list[float]:
    """The turns tried, in order: 0, +step, -step, +2 step, ... within ``free_yaw_deg``."""
    out = [0.0]
    k = 1
    while k * YAW_STEP_DEG <= free_yaw_deg + 1e-9:
        out += [k * YAW_STEP_DEG, -k * YAW_STEP_DEG]
        k += 1
    return out


def choose_yaw(
    arm: Arm,
    goal: FloatArray,
    q0: FloatArray,
    free_yaw_deg: float,
    in_collision: Callable[[FloatArray], bool] | None = None,
) -> YawChoice:
    """The turn of ``goal`` (4, 4) the arm takes from ``q0`` (7,) rad: the first of
    :func:`yaw_candidates` whose inverse kinematics converges below
    :data:`REACH_RESIDUAL` to a configuration ``in_collision`` (None: not checked) calls
    free; else the first reached below :data:`REACH_LIMIT` and free; else the goal as
    written (its residual and freedom as found)."""
    tried: list[tuple[float, FloatArray, FloatArray, float, bool]] = []
    best = math.inf
    for yaw in yaw_candidates(free_yaw_deg):
        pose = turned(goal, yaw)
        q, residual = solve_ik(arm, pose, q0=q0)
        free = in_collision is None or not in_collision(q)
        best = min(best, residual)
        if residual < REACH_RESIDUAL and free:
            return YawChoice(yaw, pose, q, residual, free, best)
        tried.append((yaw, pose, q, residual, free))
    reached = [t for t in tried if t[3] < REACH_LIMIT and t[4]]
    return YawChoice(*(reached[0] if reached else tried[0]), best)
