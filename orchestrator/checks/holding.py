"""``holding``: a gripper holds an object."""

from __future__ import annotations

from pydantic import Field

from hal.snapshot import Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.plugin import PluginParams
from orchestrator.references import ArmRef, ObjectRef


class HoldingParams(PluginParams):
    """Success needs the gripper of ``arm`` (default: the state's arm) to hold ``object``."""

    object: ObjectRef = Field(description="the object that must be held")
    arm: ArmRef | None = Field(None, description="whose gripper (default: the state's arm)")


@CHECKS.register("holding")
class HoldingCheck(Check):
    """Passes when the gripper holds the object; figure ``holding``: what it holds."""

    Params = HoldingParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, HoldingParams)
        arm = p.arm or self.context.arm
        held = snapshot.grippers[arm].holding
        if held == p.object:
            return CheckResult(True, f"the {arm} gripper holds {p.object!r}", {"holding": held})
        what = f"holds {held!r}" if held else "holds nothing"
        return CheckResult(
            False, f"the {arm} gripper does not hold {p.object!r} (it {what})", {"holding": held}
        )
