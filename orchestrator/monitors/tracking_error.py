"""``tracking_error``: a gripper must stay near its skill's reference."""

from __future__ import annotations

import math
from collections.abc import Mapping

from pydantic import Field, PositiveFloat

from hal.snapshot import Snapshot
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginParams


class TrackingErrorParams(PluginParams):
    """Each moving gripper must stay within ``max_m`` of its skill's reference."""

    max_m: PositiveFloat = Field(0.15, description="largest distance to the reference, m")


@MONITORS.register("tracking_error")
class TrackingErrorMonitor(Monitor):
    """Ends the state with ``tracking_error`` when a gripper is more than ``max_m`` from
    the reference of the skill moving it."""

    Params = TrackingErrorParams
    outcomes = ("tracking_error",)

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        p = self.params
        assert isinstance(p, TrackingErrorParams)
        limit = p.max_m
        for arm, motion in motions.items():
            ref = motion.reference
            if ref is None:
                continue
            pose = snapshot.arms[arm].gripper_pose
            dx = float(ref[0]) - float(pose[0, 3])
            dy = float(ref[1]) - float(pose[1, 3])
            dz = float(ref[2]) - float(pose[2, 3])
            track = math.sqrt(dx * dx + dy * dy + dz * dz)
            if track > limit:
                return Alarm(
                    "tracking_error",
                    f"the {arm} gripper is {track:.3f} m from the skill's reference "
                    f"(limit {limit} m)",
                )
        return None
