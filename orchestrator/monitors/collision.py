"""``collision``: a moving arm's command was refused because it would collide."""

from __future__ import annotations

from collections.abc import Mapping

from hal.events import EventKind
from hal.snapshot import Snapshot
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginParams


class CollisionParams(PluginParams):
    """No parameters: any refused motion of the state's arms ends the state."""


@MONITORS.register("collision")
class CollisionMonitor(Monitor):
    """Ends the state with ``collision`` when the robot refused a motion of one of its
    arms (a ``collision_refused`` event in the step's snapshot)."""

    Params = CollisionParams
    outcomes = ("collision",)

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        if not snapshot.events:
            return None
        for event in snapshot.events:
            if event.kind is EventKind.COLLISION_REFUSED and event.source in self.context.arms:
                return Alarm(
                    "collision", f"the {event.source} arm's motion was refused (collision)"
                )
        return None
