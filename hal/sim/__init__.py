"""The simulated Baxter and its world."""

from hal.sim.sim_arm import SimArm
from hal.sim.sim_baxter import (
    LEFT_START,
    RIGHT_START,
    SimBaxter,
    SimBaxterConfig,
    SimBaxterParams,
)
from hal.sim.sim_gripper import SimGripper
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
    "SimWorld",
    "WorldPlugin",
]
