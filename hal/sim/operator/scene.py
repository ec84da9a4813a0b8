"""Setting up the simulated world for a demonstration (simulation only: teleports)."""

from __future__ import annotations

import numpy as np

from hal.diff_ik import solve_ik
from hal.exceptions import HalError
from hal.sim.operator.task_motions import GripperPath, Scene, grasp_pose
from hal.sim.sim_baxter import LEFT_GLASS, RIGHT_START, SimBaxter, SimBaxterConfig
from hal.sim.sim_world import WorldConfig


def _teleport_to(robot: SimBaxter, side: str, pose: np.ndarray, q0: tuple[float, ...]) -> None:
    arm = robot.arm(side)
    q, err = solve_ik(arm, pose, np.asarray(q0))
    if err > 1e-3:
        raise HalError(f"{side} arm: no IK solution for the scene pose (residual {err:.3g})")
    robot.teleport(side, q.tolist())


def build_robot(task: str, scene: Scene, path: GripperPath) -> SimBaxter:
    """A fresh simulated Baxter with the bottle at ``scene.bottle`` and, for the tasks
    after the grasp, the bottle already in the right gripper at the path's start."""
    base = WorldConfig()
    world = WorldConfig(
        **{**base.__dict__, "bottle_xy": (float(scene.bottle[0]), float(scene.bottle[1]))}
    )
    robot = SimBaxter(SimBaxterConfig(world=world))
    left = robot.gripper_pose("left").copy()
    left[:3, 3] = scene.glass
    _teleport_to(robot, "left", left, LEFT_GLASS)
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
