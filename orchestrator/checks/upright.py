"""``upright``: an object's axis is within an angle of the vertical."""

from __future__ import annotations

import math

from pydantic import Field

from hal.snapshot import FloatArray, Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.plugin import PluginParams
from orchestrator.references import ObjectRef


class UprightParams(PluginParams):
    """Success needs ``object``'s z axis within ``max_deg`` of the vertical."""

    object: ObjectRef = Field(description="the object")
    max_deg: float = Field(10.0, ge=0.0, le=180.0, description="largest tilt allowed, degrees")


def tilt_deg(pose: FloatArray) -> float:
    """Angle in degrees between a (4, 4) pose's z axis and the vertical."""
    zz = float(pose[2, 2])
    return math.degrees(math.acos(max(-1.0, min(1.0, zz))))


@CHECKS.register("upright")
class UprightCheck(Check):
    """Passes when the object's tilt is at most ``max_deg``; figure ``tilt_deg``."""

    Params = UprightParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, UprightParams)
        tilt = tilt_deg(snapshot.objects[p.object].pose)
        figures: dict[str, float | str | None] = {"tilt_deg": round(tilt, 4)}
        if tilt <= p.max_deg:
            return CheckResult(True, f"{p.object!r} upright (tilt {tilt:.1f} deg)", figures)
        return CheckResult(
            False, f"{p.object!r} tilted {tilt:.1f} deg, more than {p.max_deg} deg", figures
        )
