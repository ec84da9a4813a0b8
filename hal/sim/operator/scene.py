"""Setting up the simulated world for a demonstration (simulation only: teleports).

The world is the scene file the task's motion names (the pour world,
``tasks/scenes/pour.yaml``, for the pour job's three tasks). The set-up puts the scene's
objects where the demonstration drew them, the other grippers where they hold still, and
the steered gripper at the motion's start (first grasping the object the motion starts
holding).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from hal.diff_ik import solve_ik
from hal.exceptions import HalError
from hal.scene import SceneSpec, read_scene
from hal.sim.operator.gripper_path import DemoScene, GripperPath
from hal.sim.operator.motion import OperatorMotion, OtherGripper
from hal.sim.operator.motion_file import operator_motion, sim_robot_class
from hal.sim.sim_robot import SimRobot

#: the pour world, relative to the project's folder (or the working directory)
POUR_SCENE = Path("tasks/scenes/pour.yaml")


@lru_cache(maxsize=4)
def pour_world(path: Path | None = None) -> SceneSpec:
    """The pour world's scene (``path``, or :data:`POUR_SCENE` in the source checkout the
    package runs from, else in the working directory).

    Raises:
        SceneError: the file is missing or not a valid scene.
    """
    if path is None:
        beside = Path(__file__).resolve().parents[3] / POUR_SCENE
        path = beside if beside.is_file() else POUR_SCENE
    return read_scene(path)


def _teleport_to(robot: SimRobot, side: str, pose: np.ndarray, q0: tuple[float, ...]) -> None:
    arm = robot.arm(side)
    q, err = solve_ik(arm, pose, np.asarray(q0))
    if err > 1e-3:
        raise HalError(f"{side} arm: no IK solution for the scene pose (residual {err:.3g})")
    robot.teleport(side, q.tolist())


def motion_world(motion: OperatorMotion) -> SceneSpec:
    """The scene file ``motion`` names (read once)."""
    return pour_world(motion.scene_path())


def _placed(world: SceneSpec, scene: DemoScene) -> SceneSpec:
    """``world`` with its free objects where ``scene`` has them (held ones move with
    their grippers)."""
    objects = dict(world.objects)
    for name, obj in world.objects.items():
        if name not in scene.positions or obj.held_in is not None:
            continue
        p = scene.positions[name]
        if obj.on is not None:
            objects[name] = obj.model_copy(update={"xy": (float(p[0]), float(p[1]))})
        elif obj.position is not None:
            objects[name] = obj.model_copy(update={"position": tuple(float(v) for v in p)})
    return world.model_copy(update={"objects": objects})


def _hold(robot: SimRobot, side: str, name: str) -> None:
    gripper = robot.gripper(side)
    gripper.close()
    for _ in range(200):
        robot.step()
        if gripper.holding is not None:
            break
    if gripper.holding != name:
        raise HalError(f"scene set-up: the {side} gripper did not grasp the {name}")


def build_robot(
    task: str | OperatorMotion,
    scene: DemoScene,
    path: GripperPath,
    world: SceneSpec | None = None,
) -> SimRobot:
    """A fresh simulated robot of the motion's type (``robot:``, default Baxter) in the
    task's world (``world``, default the scene file its motion names) set up for the
    demonstration ``scene``: objects placed, the other grippers where they hold still,
    the steered gripper at the path's start (holding the object the motion starts with,
    grasped at its centre plus ``start.grasp_offset`` in the start orientation). A
    motion's ``other`` block sets the other gripper up first (:func:`_set_up_other`).

    Raises:
        MotionError: no motion for ``task``.
        HalError: a pose without an inverse-kinematics solution, a failed grasp.
    """
    motion = operator_motion(task)
    world = world or motion_world(motion)
    robot = sim_robot_class(motion.robot)(scene=_placed(world, scene).draw(None))
    side = motion.side
    setup = motion.other
    for other in robot.arms:
        frame = f"{other}_gripper"
        if other == side or frame not in scene.positions or (setup and setup.gripper == frame):
            continue
        pose = robot.gripper_pose(other).copy()
        pose[:3, 3] = scene.positions[frame]
        _teleport_to(robot, other, pose, tuple(robot.arm(other).state().q))
    held = motion.start.holding
    if setup is not None:  # the other gripper first: it may hold out what the steered takes
        _set_up_other(robot, setup, scene)
    q0 = tuple(robot.arm(side).state().q)
    if held is None:
        _teleport_to(robot, side, path.start_pose, q0)
    else:
        grasp = np.eye(4)
        grasp[:3, :3] = motion.start.orientation.matrix()
        grasp[:3, 3] = scene.positions[held] + np.asarray(motion.start.grasp_offset)
        _teleport_to(robot, side, grasp, q0)
        _hold(robot, side, held)
        if not np.array_equal(path.position[0], grasp[:3, 3]):
            _teleport_to(robot, side, path.start_pose, tuple(robot.arm(side).state().q))
    return robot


def _set_up_other(robot: SimRobot, setup: OtherGripper, scene: DemoScene) -> None:
    """The other gripper at its set-up place (``scene``'s position of it) in its
    orientation, holding its object: grasped where it stands (at its centre plus
    ``grasp_offset``, in that orientation), then carried there."""
    arm = setup.gripper.removesuffix("_gripper")
    pose = np.eye(4)
    pose[:3, :3] = setup.orientation.matrix()
    pose[:3, 3] = scene.positions[setup.gripper]
    if setup.holding is not None:
        grasp = pose.copy()
        grasp[:3, 3] = robot.world.pose(setup.holding)[:3, 3] + np.asarray(setup.grasp_offset)
        _teleport_to(robot, arm, grasp, tuple(robot.arm(arm).state().q))
        _hold(robot, arm, setup.holding)
    _teleport_to(robot, arm, pose, tuple(robot.arm(arm).state().q))
