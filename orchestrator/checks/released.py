"""``released``: an object is no longer held (by one gripper, or by any)."""

from __future__ import annotations

from pydantic import Field

from hal.snapshot import Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.plugin import PluginParams
from orchestrator.references import ArmRef, ObjectRef


class ReleasedParams(PluginParams):
    """Success needs ``object`` out of the gripper of ``arm`` (default: out of every
    gripper)."""

    object: ObjectRef = Field(description="the object that must be let go")
    arm: ArmRef | None = Field(None, description="only this arm's gripper (default: any)")


@CHECKS.register("released")
class ReleasedCheck(Check):
    """Passes when no (or not ``arm``'s) gripper holds the object; figure ``held_by``."""

    Params = ReleasedParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, ReleasedParams)
        holders = snapshot.objects[p.object].held_by
        still = [h for h in holders if p.arm is None or h == p.arm]
        figures: dict[str, float | str | None] = {"held_by": ",".join(holders) or None}
        if still:
            return CheckResult(
                False, f"{p.object!r} is still held by the {', '.join(still)} gripper", figures
            )
        return CheckResult(True, f"{p.object!r} released", figures)
