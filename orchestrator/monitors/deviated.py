"""``deviated``: a gripper must stay in the tube its skill's demonstrations spanned.

GMR's conditional covariance gives, at each phase of a skill, how widely its
demonstrations spread about their mean shape (:attr:`skills.contract.SkillContract.tube`).
The skill's reference is that mean shape between this motion's start and goal; the
gripper's distance to it, divided by the spread at the reference's phase (with a floor for
the controller's own tracking), is the deviation in sigmas. Past ``k`` sigmas for longer
than ``time_s`` the state ends with ``deviated`` (a pushed arm, a collision the arm is
sliding along, a skill asked far outside what it knows); the reason gives the distance in
sigmas.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from pydantic import Field, PositiveFloat

from hal.snapshot import Snapshot
from orchestrator.monitor import MONITORS, Alarm, Monitor, MotionView
from orchestrator.plugin import PluginContext, PluginParams


class DeviatedParams(PluginParams):
    """Each moving gripper must stay within ``k`` sigmas of its skill's reference."""

    k: PositiveFloat = Field(4.0, description="sigmas of the demonstrated tube allowed")
    time_s: PositiveFloat = Field(0.2, description="s outside the tube before the state ends")
    floor_m: PositiveFloat = Field(
        0.01, description="smallest sigma, m: the controller's own tracking error"
    )


@MONITORS.register("deviated")
class DeviatedMonitor(Monitor):
    """Ends the state with ``deviated`` when a gripper stays more than ``k`` sigmas of
    its skill's demonstrated tube from the skill's reference for ``time_s``."""

    Params = DeviatedParams
    outcomes = ("deviated",)

    def __init__(self, params: PluginParams, context: PluginContext) -> None:
        super().__init__(params, context)
        assert isinstance(params, DeviatedParams)
        self._k, self._time, self._floor2 = params.k, params.time_s, params.floor_m**2
        self._since: dict[str, float] = {}  # arm -> robot time it left the tube
        #: the largest deviation seen, sigmas (for tests and the reason)
        self.worst = 0.0

    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        for arm, motion in motions.items():
            d, tube = motion.tracking_m, motion.tube_m
            if d is None or tube is None:
                self._since.pop(arm, None)
                continue
            sigma = math.sqrt(tube * tube + self._floor2)
            sigmas = d / sigma
            self.worst = max(self.worst, sigmas)
            if sigmas <= self._k:
                self._since.pop(arm, None)
                continue
            since = self._since.setdefault(arm, snapshot.time)
            if snapshot.time - since >= self._time - 1e-9:
                return Alarm(
                    "deviated",
                    f"the {arm} gripper left its skill's demonstrated tube: {sigmas:.1f} sigma "
                    f"({d:.3f} m from the reference, sigma {sigma:.3f} m)"
                    f" for {snapshot.time - since + 1e-9:.2f} s (limit {self._k:g} sigma, "
                    f"{self._time:g} s)",
                )
        return None
