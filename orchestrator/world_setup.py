"""Build the robot and its world from a task file, drawing the random parts from a seed.

The robot is the plug-in registered as ``robot.type`` (:data:`hal.robot.ROBOTS`), built
from its parameters and the task's scene (:mod:`hal.scene`) drawn with the seed.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hal.exceptions import FrameworkError
from hal.robot import ROBOTS, Robot, RobotDescription, RobotParams
from hal.scene import ResolvedScene, SceneObjectError
from orchestrator.exceptions import TaskFileError, TaskRuntimeError

if TYPE_CHECKING:
    from orchestrator.schema.loader import LoadedTask

#: keys of the ``robot:`` block that are the framework's, not the robot type's
FRAMEWORK_KEYS = {"type", "workspace", "mocap", "avoid_obstacles"}


def robot_params(spec: Any) -> tuple[type[Robot], RobotParams]:
    """The robot class of a task file's ``robot:`` block and its parameters."""
    cls = ROBOTS.get(spec.type)
    return cls, cls.Params.model_validate(spec.model_dump(exclude=FRAMEWORK_KEYS))


def describe_robot(spec: Any) -> RobotDescription:
    """Arms, grippers and frames of the robot a ``robot:`` block builds (no build)."""
    cls, params = robot_params(spec)
    return cls.describe(params)


def draw_scene(loaded: LoadedTask, seed: int | None) -> ResolvedScene:
    """The task's scene drawn with ``seed`` (None: the nominal scene).

    Raises:
        TaskRuntimeError: the scene cannot be resolved (an unknown support).
    """
    try:
        return loaded.task.scene.draw(seed, base_dir=loaded.scene_base_dir)
    except FrameworkError as err:
        raise TaskRuntimeError(f"cannot set up the scene: {err}") from err


def build_robot(loaded: LoadedTask, seed: int | None = None) -> Robot:
    """The task's robot in its scene drawn with ``seed`` (or, for a teaching task whose
    mocap session says where things were, in that scene).

    Raises:
        TaskRuntimeError: the robot cannot be built there (an object out of reach, a
            colliding start, initial joints outside the limits).
    """
    return build_robot_in(loaded, draw_scene(loaded, seed))


def robot_error(loaded: LoadedTask, err: TaskRuntimeError) -> TaskFileError:
    """The task-file error of a robot that could not be built: at the scene object to
    blame (an object placed inside another: its line in the scene file), else at
    ``robot``."""
    cause = err.__cause__
    if isinstance(cause, SceneObjectError):
        message = str(cause).removeprefix("scene: ")
        return loaded.error(("scene", "objects", cause.name), message)
    return loaded.error(("robot",), str(err))


def build_robot_in(loaded: LoadedTask, scene: ResolvedScene) -> Robot:
    """The task's robot in ``scene`` (see :func:`build_robot`).

    The garbage of earlier runs (a robot, its control loop and its log, kept in reference
    cycles until the cyclic collector finds them) is collected first: here, before the
    run, rather than at an arbitrary tick of the next control loop, where freeing a
    simulator's collision data took several ms of cache misses.
    """
    gc.collect()
    spec = loaded.task.robot
    if spec.mocap is not None and spec.mocap.scene_from_session:
        return _session_robot(loaded)
    cls, params = robot_params(spec)
    try:
        return cls.from_scene(params, scene)
    except FrameworkError as err:
        raise TaskRuntimeError(f"cannot build the robot ({spec.type}): {err}") from err


def _session_robot(loaded: LoadedTask) -> Robot:
    from hal.mocap.session import read_session
    from hal.sim.operator.scene import build_robot as scene_robot
    from hal.teleop.simulated import scene_from_metadata

    mocap = loaded.task.robot.mocap
    assert mocap is not None
    path: Path = loaded.base_dir / mocap.session
    try:
        mapping = None if mocap.mapping is None else loaded.base_dir / mocap.mapping
        session = read_session(path, mapping)
        if "task" not in session.metadata:
            raise TaskRuntimeError(f"{path}: no scene metadata (task, bottle, glass, start)")
        task, scene, gripper_path = scene_from_metadata(session)
        world = loaded.task.scene if loaded.task.scene.objects else None
        return scene_robot(task, scene, gripper_path, world)
    except FrameworkError as err:
        if isinstance(err, TaskRuntimeError):
            raise
        raise TaskRuntimeError(f"cannot set up the scene of {path}: {err}") from err
