"""The gripper interface (Baxter's electric parallel gripper)."""

from __future__ import annotations

from abc import ABC, abstractmethod


class Gripper(ABC):
    """A parallel gripper. Opening and closing take time: poll :attr:`is_moving`.

    Widths are the distance between the fingers in metres.
    """

    #: the arm it is mounted on ("left" or "right").
    name: str

    @abstractmethod
    def open(self) -> None:
        """Start opening fully; releases a held object."""

    @abstractmethod
    def close(self) -> None:
        """Start closing; stops on an object between the fingers and grasps it."""

    @property
    @abstractmethod
    def width(self) -> float:
        """Current finger distance in m."""

    @property
    @abstractmethod
    def max_width(self) -> float:
        """Finger distance when fully open, in m."""

    @property
    @abstractmethod
    def is_moving(self) -> bool:
        """Whether the fingers are still travelling."""

    @property
    @abstractmethod
    def holding(self) -> str | None:
        """Name of the object held between the fingers, or None."""

    def is_holding(self) -> bool:
        """Whether the gripper holds an object."""
        return self.holding is not None
