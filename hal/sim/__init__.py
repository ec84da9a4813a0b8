"""The simulated Baxter and its world."""

from hal.sim.pour_model import PourModel
from hal.sim.sim_arm import SimArm
from hal.sim.sim_baxter import LEFT_GLASS, RIGHT_START, SimBaxter, SimBaxterConfig
from hal.sim.sim_gripper import SimGripper
from hal.sim.sim_world import SimWorld, WorldConfig

__all__ = [
    "LEFT_GLASS",
    "RIGHT_START",
    "PourModel",
    "SimArm",
    "SimBaxter",
    "SimBaxterConfig",
    "SimGripper",
    "SimWorld",
    "WorldConfig",
]
