"""Safety and device events, and the bus that delivers them to subscribers.

The simulated robot (and any real backend) reports every clipped command, every timed-out
velocity stream, every refused (colliding) command and every gripper change as an
:class:`Event`. Loggers subscribe to the robot's :class:`EventBus`; the HAL never knows
who listens.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Generic, TypeVar

logger = logging.getLogger(__name__)


class EventKind(str, Enum):
    """What happened. The values are the strings written to logs."""

    VELOCITY_CLIPPED = "velocity_clipped"
    POSITION_CLIPPED = "position_clipped"
    VELOCITY_TIMEOUT = "velocity_timeout"
    COLLISION_REFUSED = "collision_refused"
    COMMAND_REJECTED = "command_rejected"
    GRIPPER = "gripper"
    GRASP = "grasp"
    RELEASE = "release"
    DISTURBANCE = "disturbance"


@dataclass(frozen=True)
class Event:
    """One event.

    Attributes:
        time: simulated (or robot) time in s.
        kind: what happened.
        source: the arm, gripper or object concerned (e.g. ``"right"``).
        message: one human-readable line.
        data: JSON-able details (joint names, requested and applied values, pairs).
    """

    time: float
    kind: EventKind
    source: str
    message: str
    data: dict[str, object] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """A JSON-able dict (for MCAP logging)."""
        return {
            "time": self.time,
            "kind": self.kind.value,
            "source": self.source,
            "message": self.message,
            "data": self.data,
        }


T = TypeVar("T")


class Signal(Generic[T]):
    """Synchronous publish/subscribe: the framework's one observer mechanism (robot
    events, state transitions, control ticks)."""

    def __init__(self) -> None:
        # a tuple, replaced on a change: an emit in progress goes on with the subscribers
        # it started with, and needs no copy of them (it runs every tick)
        self._subscribers: tuple[Callable[[T], None], ...] = ()

    def subscribe(self, callback: Callable[[T], None]) -> Callable[[], None]:
        """Call ``callback(value)`` for every emitted value; returns a function that
        unsubscribes."""
        self._subscribers = (*self._subscribers, callback)

        def unsubscribe() -> None:
            subscribers = list(self._subscribers)
            if callback in subscribers:
                subscribers.remove(callback)
                self._subscribers = tuple(subscribers)

        return unsubscribe

    def emit(self, value: T) -> None:
        """Deliver ``value`` to every subscriber, in subscription order."""
        for callback in self._subscribers:
            callback(value)


class EventBus(Signal[Event]):
    """The robot's :class:`Event` signal, counting the events of each kind."""

    def __init__(self) -> None:
        super().__init__()
        self.counts: dict[EventKind, int] = {}

    def emit(self, event: Event) -> None:
        """Deliver ``event`` to every subscriber, in subscription order."""
        self.counts[event.kind] = self.counts.get(event.kind, 0) + 1
        logger.debug("%s %s: %s", event.kind.value, event.source, event.message)
        super().emit(event)
