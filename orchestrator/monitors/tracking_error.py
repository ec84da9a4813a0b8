"""``tracking_error``: a gripper must stay near its skill's reference."""

from __future__ import annotations

from collections.abc import Mapping

from pydantic import Field, PositiveFloat

from hal.snapshot import Snapshot
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginContext, PluginParams


class TrackingErrorParams(PluginParams):
    """Each moving gripper must stay within ``max_m`` of its skill's reference."""

    max_m: PositiveFloat = Field(0.15, description="largest distance to the reference, m")


@MONITORS.register("tracking_error")
class TrackingErrorMonitor(Monitor):
    """Ends the state with ``tracking_error`` when a gripper is more than ``max_m`` from
    the reference of the skill moving it."""

    Params = TrackingErrorParams
    outcomes = ("tracking_error",)

    def __init__(self, params: PluginParams, context: PluginContext) -> None:
        super().__init__(params, context)
        assert isinstance(params, TrackingErrorParams)
        self._limit = params.max_m

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        limit = self._limit
        for arm, motion in motions.items():
            track = motion.tracking_m  # measured on this snapshot
            if track is not None and track > limit:
                return Alarm(
                    "tracking_error",
                    f"the {arm} gripper is {track:.3f} m from the skill's reference "
                    f"(limit {limit} m)",
                )
        return None
