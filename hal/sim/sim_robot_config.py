"""A simulated robot's settings: the config of its constructor and the parameters of its
``robot:`` block in a task file, with the defaults its description declares."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model

from hal.robot import RobotParams
from hal.sim.robot_description import Joints7, SimRobotDescription


class Disturbance(BaseModel):
    """An outside hand pushing an arm (simulation only: tests, task overrides): from robot
    time ``at_s`` the gripper of ``arm`` is moved by ``displacement_m`` over ``duration_s``,
    on top of what the arm is commanded (joint limits and collisions apply as to any
    motion; :meth:`SimRobot.push`)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    arm: str = Field(description="the arm pushed")
    at_s: float = Field(ge=0.0, description="robot time of the push, s")
    displacement_m: tuple[float, float, float] = Field(
        description="how far the gripper is pushed, base frame, m"
    )
    duration_s: float = Field(0.5, gt=0.0, le=10.0, description="how long the push lasts, s")


@dataclass(frozen=True)
class SimRobotConfig:
    """Settings of a simulated robot (None: its description's default).

    Attributes:
        rate_hz: control rate; one :meth:`SimRobot.step` advances ``1 / rate_hz`` s.
        velocity_timeout: a velocity command not renewed within this many s decays to 0.
        check_collisions: refuse motions that collide (links and the scene's objects),
            anywhere along a step.
        collision_every: n > 1 lets up to n - 1 steps in a row go unchecked, but only
            while a clearance certificate proves them free (far from everything; see
            :mod:`hal.sim.motor_controller`); a step never ends in collision either way.
        initial: start joint positions in rad per arm (an arm left out: its home).
        disturbances: pushes of the arms at given times (:class:`Disturbance`).
    """

    rate_hz: float = 100.0
    velocity_timeout: float | None = None
    check_collisions: bool | None = None
    collision_every: int = 10
    initial: Mapping[str, Sequence[float]] = field(default_factory=dict)
    disturbances: Sequence[Disturbance] = ()


class SimRobotParams(RobotParams):
    """A simulated robot's parameters (``robot:`` in a task file)."""

    velocity_timeout: float = Field(
        0.2, gt=0.0, le=5.0, description="s after which an unrenewed velocity command stops"
    )
    check_collisions: bool = Field(True, description="refuse motions that collide")
    collision_every: int = Field(
        10,
        ge=1,
        le=10,
        description="skip up to n-1 collision checks in a row where a clearance proves them free",
    )
    initial: dict[str, Joints7] = Field(
        {}, description="start joint positions per arm, rad (default: the framework's)"
    )
    disturbances: list[Disturbance] = Field(
        [], max_length=100, description="pushes of the arms at given times (simulation only)"
    )


def params_model(description: SimRobotDescription, name: str, doc: str) -> type[SimRobotParams]:
    """The parameter model of the robot ``description`` declares: :class:`SimRobotParams`
    with its defaults and ``initial`` keyed by its arm names."""
    arms: Any = Literal[description.arm_names]  # type: ignore[valid-type]
    model: type[SimRobotParams] = create_model(  # type: ignore[call-overload]
        name,
        __base__=SimRobotParams,
        __doc__=doc,
        __module__=SimRobotParams.__module__,
        velocity_timeout=(
            float,
            Field(
                description.control.velocity_timeout,
                gt=0.0,
                le=5.0,
                description="s after which an unrenewed velocity command stops",
            ),
        ),
        check_collisions=(
            bool,
            Field(description.collision.check, description="refuse motions that collide"),
        ),
        initial=(
            dict[arms, Joints7],
            Field({}, description="start joint positions per arm, rad (default: the framework's)"),
        ),
    )
    return model
