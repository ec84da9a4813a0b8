"""The simulated Franka Panda: the generic simulated robot with the Panda's description.

One 7-DoF arm named ``arm`` with the Franka Hand (fingers ``panda_finger_joint1/2``, the
gripper frame ``arm_gripper`` at the fingertip centre, the URDF's ``panda_hand_tcp``),
the URDF's joint and velocity limits: ``hal/sim/robots/panda.yaml``. Registered as
``robot.type: sim_panda``.
"""

from __future__ import annotations

from hal.robot import ROBOTS
from hal.sim.robot_description import SimRobotDescription, builtin_description
from hal.sim.sim_robot import SimRobot
from hal.sim.sim_robot_config import params_model

#: the Panda's description (hal/sim/robots/panda.yaml)
PANDA: SimRobotDescription = builtin_description("panda")

SimPandaParams = params_model(
    PANDA, "SimPandaParams", "The simulated Panda's parameters (``robot:`` in a task file)."
)


@ROBOTS.register("sim_panda")
class SimPanda(SimRobot):
    """A Franka Panda simulated kinematically (``hal/sim/robots/panda.yaml``): one arm,
    ``arm``, with its hand; the step is :class:`~hal.sim.sim_robot.SimRobot`'s."""

    description = PANDA
    Params = SimPandaParams
