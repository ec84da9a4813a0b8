"""The simulated Baxter: the generic simulated robot with Baxter's description.

Everything Baxter-specific (two 7-DoF arms, their grippers, home poses, control modes,
the head counted as static in the collision checks) is data: ``hal/sim/robots/
baxter.yaml``. This module registers it as ``robot.type: sim_baxter`` and keeps the
Baxter names of its settings (:class:`SimBaxterConfig`: ``q_left``, ``q_right``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hal.robot import ROBOTS
from hal.scene import ResolvedScene
from hal.sim.robot_description import SimRobotDescription, builtin_description
from hal.sim.sim_robot import SimRobot
from hal.sim.sim_robot_config import Disturbance, SimRobotConfig, params_model

#: Baxter's description (hal/sim/robots/baxter.yaml)
BAXTER: SimRobotDescription = builtin_description("baxter")

#: Start pose of the right arm: gripper 0.2 m above the table, pointing forward, ready to
#: grasp a bottle from above (gripper frame at about (0.62, -0.45, 0.12) m).
RIGHT_START = BAXTER.arms["right"].home
#: Start pose of the left arm: gripper in front of the robot, pointing forward (its z along
#: base x, its x along base y), frame at about (0.78, 0.08, 0.05) m (holds a glass upright).
LEFT_START = BAXTER.arms["left"].home


@dataclass(frozen=True)
class SimBaxterConfig:
    """Settings of the simulated Baxter (:class:`~hal.sim.sim_robot.SimRobotConfig`
    with the arms' start positions by their Baxter names).

    Attributes:
        rate_hz: control rate; one :meth:`SimBaxter.step` advances ``1 / rate_hz`` s.
        velocity_timeout: a velocity command not renewed within this many s decays to 0
            (Baxter's motor controller does the same; 0.2 s on the real robot).
        check_collisions: refuse motions that collide (arms, torso, head, pedestal and
            the scene's objects), anywhere along a step.
        collision_every: n > 1 lets up to n - 1 steps in a row go unchecked, but only
            while a clearance certificate proves them free (far from everything; see
            :mod:`hal.sim.motor_controller`); a step never ends in collision either way.
        q_left, q_right: initial joint positions in rad.
        disturbances: pushes of the arms at given times
            (:class:`~hal.sim.sim_robot_config.Disturbance`).
    """

    rate_hz: float = 100.0
    velocity_timeout: float = 0.2
    check_collisions: bool = True
    collision_every: int = 10
    q_left: Sequence[float] = LEFT_START
    q_right: Sequence[float] = RIGHT_START
    disturbances: Sequence[Disturbance] = ()

    def robot_config(self) -> SimRobotConfig:
        """The same settings as a :class:`~hal.sim.sim_robot.SimRobotConfig`."""
        return SimRobotConfig(
            rate_hz=self.rate_hz,
            velocity_timeout=self.velocity_timeout,
            check_collisions=self.check_collisions,
            collision_every=self.collision_every,
            initial={"left": self.q_left, "right": self.q_right},
            disturbances=tuple(self.disturbances),
        )


SimBaxterParams = params_model(
    BAXTER, "SimBaxterParams", "The simulated Baxter's parameters (``robot:`` in a task file)."
)


@ROBOTS.register("sim_baxter")
class SimBaxter(SimRobot):
    """Baxter simulated kinematically, as its motor controller would execute commands.

    The step is :class:`~hal.sim.sim_robot.SimRobot`'s; the robot is
    ``hal/sim/robots/baxter.yaml``.

    Args:
        config: the robot's settings (a :class:`SimBaxterConfig` or a
            :class:`~hal.sim.sim_robot.SimRobotConfig`).
        scene: its world (None: no objects); objects held ``in`` a gripper start there.
    """

    description = BAXTER
    Params = SimBaxterParams

    def __init__(
        self,
        config: SimBaxterConfig | SimRobotConfig | None = None,
        scene: ResolvedScene | None = None,
    ) -> None:
        if isinstance(config, SimBaxterConfig):
            config = config.robot_config()
        super().__init__(config, scene)
