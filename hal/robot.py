"""The robot interface: named arms and grippers, a world, a clock, an event bus."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from hal.arm import Arm
from hal.events import EventBus
from hal.exceptions import UnknownNameError
from hal.gripper import Gripper
from hal.world import World

FloatArray = NDArray[np.float64]


class Robot(ABC):
    """A dual-arm robot stepped by whoever owns the control loop.

    The owner calls :meth:`step` once per control period (``1 / rate_hz`` s); commands
    sent to arms and grippers between two steps take effect at the next step.
    """

    events: EventBus

    @property
    @abstractmethod
    def arms(self) -> Mapping[str, Arm]:
        """Arms by name (``left``, ``right``)."""

    @property
    @abstractmethod
    def grippers(self) -> Mapping[str, Gripper]:
        """Grippers by arm name."""

    @property
    @abstractmethod
    def world(self) -> World:
        """The world the robot acts in."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Robot time in s since start."""

    @property
    @abstractmethod
    def rate_hz(self) -> float:
        """Control rate in Hz."""

    @abstractmethod
    def step(self) -> None:
        """Advance one control period: apply commands, move, check safety, update world."""

    @abstractmethod
    def link_transforms(self) -> dict[str, FloatArray]:
        """(4, 4) pose of every robot link in the base frame, by link name."""

    @property
    def dt(self) -> float:
        """Control period in s."""
        return 1.0 / self.rate_hz

    def arm(self, name: str) -> Arm:
        """The arm called ``name``; the error lists the valid names."""
        try:
            return self.arms[name]
        except KeyError:
            raise UnknownNameError("arm", name, self.arms.keys()) from None

    def gripper(self, name: str) -> Gripper:
        """The gripper on arm ``name``; the error lists the valid names."""
        try:
            return self.grippers[name]
        except KeyError:
            raise UnknownNameError("gripper", name, self.grippers.keys()) from None
