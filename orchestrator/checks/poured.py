"""``poured``: a container holds at least a volume of liquid (the ``liquid`` plug-in)."""

from __future__ import annotations

from pydantic import Field, NonNegativeFloat

from hal.scene import SceneSpec
from hal.snapshot import Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.plugin import PluginParams
from orchestrator.references import ObjectRef


class PouredParams(PluginParams):
    """Success needs at least ``min_ml`` of liquid in the container ``into``."""

    into: ObjectRef = Field(description="the receiving container")
    min_ml: NonNegativeFloat = Field(description="least volume it must hold, ml")

    def problems(self, scene: SceneSpec) -> list[str]:
        out = []
        obj = scene.objects.get(self.into)
        if obj is not None and obj.container is None:
            out.append(f"{self.into!r} is no container (give it a container: capacity_ml)")
        if not any(p.plugin == "liquid" for p in scene.plugins):
            out.append("nothing pours without the liquid world plug-in (scene plugins)")
        return out


@CHECKS.register("poured")
class PouredCheck(Check):
    """Passes when the container holds ``min_ml``; figure ``poured_ml``: what it holds."""

    Params = PouredParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, PouredParams)
        volume = float(snapshot.objects[p.into].properties.get("liquid_ml", 0.0))
        figures: dict[str, float | str | None] = {"poured_ml": round(volume, 3)}
        if volume >= p.min_ml:
            return CheckResult(True, f"{volume:.1f} ml in {p.into!r}", figures)
        return CheckResult(
            False,
            f"poured {volume:.1f} ml into {p.into!r}, expected at least {p.min_ml} ml",
            figures,
        )
