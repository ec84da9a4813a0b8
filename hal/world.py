"""The world interface: named objects with poses, and what the robot can know of them."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LiquidState:
    """Liquid volumes in ml. ``in_bottle + poured + spilled == initial`` always."""

    initial: float
    in_bottle: float
    poured: float
    spilled: float


class World(ABC):
    """Objects (``table``, ``bottle``, ``glass``) with poses in the robot base frame.

    Poses are 4x4 homogeneous transforms, metres. An object attached to a gripper
    follows it rigidly until released.
    """

    @property
    @abstractmethod
    def object_names(self) -> tuple[str, ...]:
        """Names of the objects in the world."""

    @abstractmethod
    def pose(self, name: str) -> FloatArray:
        """(4, 4) pose of object ``name``.

        Raises:
            UnknownNameError: no such object (the message lists the objects).
        """

    @abstractmethod
    def dimensions(self, name: str) -> dict[str, float]:
        """Size of object ``name`` in m (e.g. ``radius``, ``height``; a box's ``size_x`` ...)."""

    @abstractmethod
    def attached_to(self, name: str) -> str | None:
        """The gripper holding object ``name``, or None."""

    @abstractmethod
    def liquid(self) -> LiquidState:
        """Volumes of liquid in the bottle, poured into the glass and spilled."""

    @abstractmethod
    def attach(self, name: str, gripper: str, gripper_pose: FloatArray) -> None:
        """Fix object ``name`` rigidly to ``gripper``, whose pose is ``gripper_pose`` (4, 4)."""

    @abstractmethod
    def release(self, name: str) -> None:
        """Let go of object ``name``; it stays where it is."""

    def locate(self, name: str) -> FloatArray:
        """(3,) position of object ``name``: the query the thesis relies on (the bottle)."""
        return np.array(self.pose(name)[:3, 3])

    def bottle_position(self) -> FloatArray:
        """(3,) position of the bottle's centre, in m."""
        return self.locate("bottle")
