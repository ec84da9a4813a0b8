"""Setting up the simulated world for a demonstration (simulation only: teleports).

The simulated operator performs the pour job's three tasks in the pour world, read from
its scene file (``tasks/scenes/pour.yaml``: the one the task files use).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from hal.diff_ik import solve_ik
from hal.exceptions import HalError
from hal.scene import SceneSpec, read_scene
from hal.sim.operator.task_motions import GripperPath, Scene, grasp_pose
from hal.sim.sim_baxter import LEFT_START, RIGHT_START, SimBaxter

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


def _teleport_to(robot: SimBaxter, side: str, pose: np.ndarray, q0: tuple[float, ...]) -> None:
    arm = robot.arm(side)
    q, err = solve_ik(arm, pose, np.asarray(q0))
    if err > 1e-3:
        raise HalError(f"{side} arm: no IK solution for the scene pose (residual {err:.3g})")
    robot.teleport(side, q.tolist())


def build_robot(
    task: str, scene: Scene, path: GripperPath, world: SceneSpec | None = None
) -> SimBaxter:
    """A fresh simulated Baxter in the pour world (``world``, default :func:`pour_world`)
    with the bottle at ``scene.bottle`` and, for the tasks after the grasp, the bottle
    already in the right gripper at the path's start."""
    world = world or pour_world()
    bottle = world.objects["bottle"].model_copy(
        update={"xy": (float(scene.bottle[0]), float(scene.bottle[1]))}
    )
    spec = world.model_copy(update={"objects": {**world.objects, "bottle": bottle}})
    robot = SimBaxter(scene=spec.draw(None))
    left = robot.gripper_pose("left").copy()
    left[:3, 3] = scene.glass
    _teleport_to(robot, "left", left, LEFT_START)
    if task in ("reach_glass", "pour"):
        _teleport_to(robot, "right", grasp_pose(scene), RIGHT_START)
        robot.gripper("right").close()
        for _ in range(200):
            robot.step()
            if robot.gripper("right").holding is not None:
                break
        if robot.gripper("right").holding != "bottle":
            raise HalError("scene set-up: the right gripper did not grasp the bottle")
        if task == "pour":
            _teleport_to(robot, "right", path.start_pose, tuple(robot.arm("right").state().q))
    else:
        _teleport_to(robot, "right", path.start_pose, RIGHT_START)
    return robot
