"""The simulated robots (one generic class, a description per robot) and their world."""

from hal.sim.sim_arm import SimArm
from hal.sim.sim_baxter import (
    LEFT_START,
    RIGHT_START,
    SimBaxter,
    SimBaxterConfig,
    SimBaxterParams,
)
from hal.sim.sim_gripper import SimGripper
from hal.sim.sim_panda import SimPanda, SimPandaParams
from hal.sim.sim_robot import SimRobot
from hal.sim.sim_robot_config import SimRobotConfig, SimRobotParams
from hal.sim.sim_world import SimWorld
from hal.sim.world_plugin import WORLD_PLUGINS, WorldPlugin

__all__ = [
    "LEFT_START",
    "RIGHT_START",
    "WORLD_PLUGINS",
    "SimArm",
    "SimBaxter",
    "SimBaxterConfig",
    "SimBaxterParams",
    "SimGripper",
    "SimPanda",
    "SimPandaParams",
    "SimRobot",
    "SimRobotConfig",
    "SimRobotParams",
    "SimWorld",
    "WorldPlugin",
]
