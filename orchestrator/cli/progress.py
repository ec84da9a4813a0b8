"""A one-line progress display for a terminal: state, time, distance to the goal, the
containers' liquid (read from the loop's snapshot)."""

from __future__ import annotations

import sys
import time as wall
from typing import TextIO

from orchestrator.control_loop import ControlLoop


class Progress:
    """Redraws one status line at most ``hz`` times per wall second (tick observer)."""

    def __init__(self, stream: TextIO = sys.stderr, hz: float = 10.0) -> None:
        self.stream = stream
        self.period = 1.0 / hz
        self._last = 0.0

    def attach(self, loop: ControlLoop) -> None:
        loop.subscribe_tick(self)

    def __call__(self, loop: ControlLoop) -> None:
        now = wall.perf_counter()
        if now - self._last < self.period:
            return
        self._last = now
        active = loop.active
        snapshot = loop.snapshot
        if active is None:
            text = f"{loop.state}"
        else:
            # what containers hold (the liquid plug-in), if the scene has any
            held = "  ".join(
                f"{name} {obj.properties['liquid_ml']:5.1f} ml"
                for name, obj in snapshot.objects.items()
                if "liquid_ml" in obj.properties
            )
            text = (
                f"{active.name:<14} {active.phase:<5} t={snapshot.time:6.2f} s  "
                f"goal {active.distance * 100:6.1f} cm  {held}"
            )
        self.stream.write("\r" + text.ljust(100)[:100])
        self.stream.flush()

    def done(self) -> None:
        self.stream.write("\r" + " " * 100 + "\r")
        self.stream.flush()
