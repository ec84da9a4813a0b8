"""``holding``: an object must stay in a gripper while the state runs."""

from __future__ import annotations

from collections.abc import Mapping

from pydantic import Field

from hal.snapshot import Snapshot
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginContext, PluginParams
from orchestrator.references import ArmRef, ObjectRef


class HoldingMonitorParams(PluginParams):
    """The gripper of ``arm`` (default: the state's arm) must keep holding ``object``."""

    object: ObjectRef = Field(description="the object that must stay held")
    arm: ArmRef | None = Field(None, description="whose gripper (default: the state's arm)")


@MONITORS.register("holding")
class HoldingMonitor(Monitor):
    """Ends the state with ``dropped`` when the gripper no longer holds the object."""

    Params = HoldingMonitorParams
    outcomes = ("dropped",)

    def __init__(self, params: PluginParams, context: PluginContext) -> None:
        super().__init__(params, context)
        assert isinstance(params, HoldingMonitorParams)
        self._object, self._arm = params.object, params.arm or context.arm

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        if snapshot.grippers[self._arm].holding != self._object:
            return Alarm("dropped", f"the {self._arm} gripper no longer holds {self._object!r}")
        return None
