"""``holding``: an object must stay in a gripper while the state runs."""

from __future__ import annotations

from collections.abc import Mapping

from hal.snapshot import Snapshot
from orchestrator.checks.holding import HoldingParams
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginContext, PluginParams


@MONITORS.register("holding")
class HoldingMonitor(Monitor):
    """Ends the state with ``dropped`` when the gripper of ``arm`` (default: the state's)
    no longer holds ``object`` (the parameters of the ``holding`` check)."""

    Params = HoldingParams
    outcomes = ("dropped",)

    def __init__(self, params: PluginParams, context: PluginContext) -> None:
        super().__init__(params, context)
        assert isinstance(params, HoldingParams)
        self._object, self._arm = params.object, params.arm or context.arm

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        if snapshot.grippers[self._arm].holding != self._object:
            return Alarm("dropped", f"the {self._arm} gripper no longer holds {self._object!r}")
        return None
