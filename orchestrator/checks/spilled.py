"""``spilled``: the liquid spilled stays below a fraction of all liquid (or a volume)."""

from __future__ import annotations

from pydantic import Field, model_validator

from hal.scene import SceneSpec
from hal.snapshot import Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.plugin import PluginParams


class SpilledParams(PluginParams):
    """Success needs the liquid spilled so far at or below ``max_fraction`` of all the
    liquid at the start, or at or below ``max_ml``."""

    max_fraction: float | None = Field(
        None, ge=0.0, le=1.0, description="largest spilled fraction of the start's liquid"
    )
    max_ml: float | None = Field(None, ge=0.0, description="or: largest spilled volume, ml")

    def problems(self, scene: SceneSpec) -> list[str]:
        if not any(p.plugin == "liquid" for p in scene.plugins):
            return ["nothing spills without the liquid world plug-in (scene plugins)"]
        return []

    @model_validator(mode="after")
    def _one_limit(self) -> SpilledParams:
        if (self.max_fraction is None) == (self.max_ml is None):
            raise ValueError("give exactly one of max_fraction or max_ml")
        return self


@CHECKS.register("spilled")
class SpilledCheck(Check):
    """Passes when little enough was spilled; figures ``spilled_ml``, ``spilled_fraction``."""

    Params = SpilledParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, SpilledParams)
        spilled = float(snapshot.figures.get("spilled_ml", 0.0))
        total = float(snapshot.figures.get("liquid_ml", 0.0))
        fraction = spilled / total if total > 0 else 0.0
        figures: dict[str, float | str | None] = {
            "spilled_ml": round(spilled, 3),
            "spilled_fraction": round(fraction, 6),
        }
        if p.max_ml is not None:
            limit, text = p.max_ml, f"{p.max_ml} ml"
        else:
            assert p.max_fraction is not None
            limit, text = p.max_fraction * total, f"{p.max_fraction:.0%} of {total:.0f} ml"
        if spilled <= limit:
            return CheckResult(True, f"spilled {spilled:.1f} ml", figures)
        return CheckResult(False, f"spilled {spilled:.1f} ml, more than {text}", figures)
