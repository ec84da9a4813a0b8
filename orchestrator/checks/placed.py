"""``placed``: an object stands where it should, at a position or on another object."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from hal.snapshot import Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.plugin import PluginParams
from orchestrator.references import ObjectRef


class PlacedParams(PluginParams):
    """Success needs ``object`` free (held by no gripper) and either within
    ``tolerance_m`` (horizontally) of ``on``'s centre and resting on its top (its bottom
    within ``height_tolerance_m`` of the support's top), or within ``tolerance_m`` of the
    position ``at``."""

    object: ObjectRef = Field(description="the object that must be placed")
    on: ObjectRef | None = Field(None, description="the object it must rest on")
    at: tuple[float, float, float] | None = Field(
        None, description="or: where its centre must be, base frame m"
    )
    tolerance_m: float = Field(0.02, gt=0.0, description="largest horizontal error, m")
    height_tolerance_m: float = Field(
        0.01,
        gt=0.0,
        description="with on: largest gap or overlap between the object's "
        "bottom and the support's top, m",
    )

    @model_validator(mode="after")
    def _one_target(self) -> PlacedParams:
        if (self.on is None) == (self.at is None):
            raise ValueError("give exactly one of on (an object) or at (a position)")
        return self


@CHECKS.register("placed")
class PlacedCheck(Check):
    """Passes when the object is placed; figures ``error_m`` (horizontal distance to the
    target) and, with ``on``, ``gap_m`` (bottom minus the support's top)."""

    Params = PlacedParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, PlacedParams)
        obj = snapshot.objects[p.object]
        x, y, z = (float(v) for v in obj.pose[:3, 3])
        figures: dict[str, float | str | None] = {}
        if p.on is not None:
            support = snapshot.objects[p.on].pose
            sx, sy = float(support[0, 3]), float(support[1, 3])
            half = self.context.half_height
            top = float(support[2, 3]) + half(p.on)
            gap = z - half(p.object) - top
            figures["gap_m"] = round(gap, 6) + 0.0  # + 0.0: a gap of -0.0 reads 0.0
            error = math.hypot(x - sx, y - sy)
            target = f"the centre of {p.on!r}"
        else:
            assert p.at is not None
            error = math.dist((x, y, z), p.at)
            gap = 0.0
            target = f"{list(p.at)}"
        figures["error_m"] = round(error, 6)
        if obj.held_by:
            return CheckResult(
                False, f"{p.object!r} is still held by the {obj.held_by[0]} gripper", figures
            )
        if error > p.tolerance_m:
            return CheckResult(
                False,
                f"{p.object!r} is {error * 100:.1f} cm from {target} "
                f"(tolerance {p.tolerance_m * 100:.1f} cm)",
                figures,
            )
        if abs(gap) > p.height_tolerance_m:
            where = "above" if gap > 0 else "into"
            return CheckResult(
                False, f"{p.object!r} is {abs(gap) * 100:.1f} cm {where} {p.on!r}", figures
            )
        return CheckResult(True, f"{p.object!r} placed {error * 100:.1f} cm from {target}", figures)
