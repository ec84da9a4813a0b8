"""A lab's own plug-ins, as an installed package would ship them (tests only).

``dry`` is a check (a container stays empty), ``off_line`` a monitor with an outcome of
its own (a gripper strayed from the straight line to its goal), ``lab_baxter`` a robot
type (the simulated Baxter whose start pose the lab fixes), ``lab_dmp`` a skill type
without a parameter model of its own and ``evaporation`` a world plug-in with a
parameter; all are found through the entry points of this package's metadata, never
imported by the framework by path.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import Field

from hal.robot import RobotParams
from hal.scene import ResolvedScene
from hal.sim import SimBaxter, SimBaxterParams
from hal.sim.world_plugin import PluginParams as WorldPluginParams
from hal.sim.world_plugin import WorldPlugin
from hal.snapshot import Snapshot
from orchestrator.check import Check, CheckResult
from orchestrator.monitor import Alarm, Monitor, MotionView
from orchestrator.plugin import PluginParams
from orchestrator.references import ObjectRef
from skills import GMRDMP


class DryParams(PluginParams):
    """Success needs ``object``'s content at most ``max_ml``."""

    object: ObjectRef = Field(description="the container that must stay dry")
    max_ml: float = Field(0.0, ge=0.0, description="largest content, ml")


class DryCheck(Check):
    """Passes when the container holds at most ``max_ml``."""

    Params = DryParams

    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        p = self.params
        assert isinstance(p, DryParams)
        content = float(snapshot.objects[p.object].properties.get("liquid_ml", 0.0))
        return CheckResult(
            content <= p.max_ml, f"{p.object} holds {content:.1f} ml", {"dry_ml": content}
        )


class LabBaxterParams(SimBaxterParams):
    """The lab's Baxter: the simulated one, its right arm started lifted by ``lift``."""

    lift: float = Field(
        0.0, ge=0.0, le=0.3, description="start the right s1 joint this much higher, rad"
    )


class LabBaxter(SimBaxter):
    """The simulated Baxter with the lab's start pose."""

    Params = LabBaxterParams

    @classmethod
    def from_scene(cls, params: RobotParams, scene: ResolvedScene) -> SimBaxter:
        assert isinstance(params, LabBaxterParams)
        q = list(params.initial.get("right", (-0.513, -0.224, 0.319, 2.39, 2.028, 1.517, -0.65)))
        q[1] -= params.lift
        base = params.model_dump(exclude={"lift"})
        base["initial"] = {**params.initial, "right": tuple(q)}
        robot = super().from_scene(SimBaxterParams.model_validate(base), scene)
        robot.lab_lift = params.lift  # type: ignore[attr-defined]
        return robot


class OffLineParams(PluginParams):
    """Each moving gripper must stay within ``max_m`` of the straight line from where the
    state started it to its goal."""

    max_m: float = Field(0.05, gt=0.0, description="largest distance to the line, m")


class OffLineMonitor(Monitor):
    """Ends the state with ``off_line`` when a gripper leaves its straight line."""

    Params = OffLineParams
    outcomes = ("off_line",)

    def initialise(self, snapshot: Snapshot) -> None:
        self._start = {a: snapshot.arms[a].gripper_pose[:3, 3].copy() for a in self.context.arms}

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        p = self.params
        assert isinstance(p, OffLineParams)
        for arm, motion in motions.items():
            a, b = self._start[arm], motion.goal[:3, 3]
            x = snapshot.arms[arm].gripper_pose[:3, 3]
            line = b - a
            t = float(np.clip((x - a) @ line / max(float(line @ line), 1e-12), 0.0, 1.0))
            off = float(np.linalg.norm(x - (a + t * line)))
            if off > p.max_m:
                return Alarm("off_line", f"the {arm} gripper is {off:.3f} m off its line")
        return None


class LabDMP(GMRDMP):
    """The GMR-DMP with the lab's defaults; its constructor is its own and it declares no
    parameter model (the one it inherits does not fit it), so its parameters are an open
    mapping that the constructor checks."""

    def __init__(self, n_components: int | str = 6, lab_gain: float = 1.0) -> None:
        super().__init__(n_components=n_components)
        self.lab_gain = float(lab_gain)

    def get_params(self) -> dict[str, Any]:
        return {"n_components": self.n_components, "lab_gain": self.lab_gain}


class EvaporationParams(WorldPluginParams):
    """Liquid leaves every container at ``rate_ml_s``."""

    rate_ml_s: float = Field(0.0, ge=0.0, description="evaporation of every container, ml/s")


class Evaporation(WorldPlugin):
    """A world plug-in that only declares its parameter (it changes nothing)."""

    Params = EvaporationParams

    def update(self, dt: float) -> bool:
        return False
