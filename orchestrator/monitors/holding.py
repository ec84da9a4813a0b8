"""``holding``: an object must stay in a gripper while the state runs."""

from __future__ import annotations

from collections.abc import Mapping

from pydantic import Field

from hal.snapshot import Snapshot
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginParams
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

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        p = self.params
        assert isinstance(p, HoldingMonitorParams)
        arm = p.arm or self.context.arm
        if snapshot.grippers[arm].holding != p.object:
            return Alarm("dropped", f"the {arm} gripper no longer holds {p.object!r}")
        return None
