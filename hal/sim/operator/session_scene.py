"""A task session's scene, read back from its metadata (replaying a recorded session).

The simulated operator stores with a task session its task, the positions of the frames
the robot's set-up needs (:func:`hal.sim.human_operator.scene_metadata`), the start, the
goal and the time scale; this rebuilds the demonstration's scene and gripper path from
them, so that a teaching task file can set the world up as the operator had it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hal.exceptions import MocapError
from hal.mocap.session import MocapSession
from hal.scene import read_scene
from hal.sim.operator.gripper_path import DemoScene, GripperPath, gripper_path
from hal.sim.operator.motion import START, FloatArray, OperatorMotion
from hal.sim.operator.motion_file import operator_motion, robot_grippers, task_names


def _position(session: MocapSession, key: str) -> FloatArray:
    try:
        value = np.asarray(session.metadata[key], dtype=float)
    except (KeyError, TypeError, ValueError):
        value = np.empty(0)
    if value.shape != (3,) or not np.isfinite(value).all():
        raise MocapError(
            f"{session.source}: metadata {key!r}: expected a position [x, y, z] in m, "
            f"got {session.metadata.get(key)!r}"
        )
    return value


def scene_from_session(session: MocapSession) -> tuple[OperatorMotion, DemoScene, GripperPath]:
    """The motion, scene and intended gripper path of a task session, from its metadata.

    Raises:
        MocapError: a missing or malformed ``task`` (a task with a motion file), a frame
            position the motion needs ((3,) m each), ``start`` or ``time_scale`` (names
            the session and the key).
    """
    m: dict[str, Any] = dict(session.metadata)
    tasks = task_names()
    task = m.get("task")
    if not isinstance(task, str) or task not in tasks:
        raise MocapError(
            f"{session.source}: metadata 'task': expected one of {', '.join(tasks)}, got {task!r}"
        )
    motion = operator_motion(task)
    spec = read_scene(motion.scene_path())
    positions: dict[str, FloatArray] = {}
    for name in (*spec.objects, *robot_grippers(motion.robot)):
        if name in m:
            positions[name] = _position(session, name)
    for name, obj in spec.objects.items():  # a held object puts its gripper
        if obj.held_in is not None and name in positions and obj.held_in not in positions:
            positions[obj.held_in] = positions[name] - np.asarray(obj.offset, dtype=float)
    needed = [f for f in motion.step_frames() if f != START]
    if motion.start.holding is not None:
        needed.append(motion.start.holding)
    if motion.other is not None:  # the other gripper's set-up place
        needed.append(motion.other.gripper)
    for name in needed:
        if name not in positions:
            _position(session, name)  # raises: missing
    start = _position(session, "start")
    scale = m.get("time_scale")
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.1 <= scale <= 10:
        raise MocapError(
            f"{session.source}: metadata 'time_scale': expected a number in [0.1, 10], "
            f"got {scale!r}"
        )
    scene = DemoScene(positions, start)
    return motion, scene, gripper_path(motion, scene, float(scale), session.rate_hz)
