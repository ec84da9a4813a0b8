"""A kinematic model of pouring liquid from the bottle into the glass."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass
class PourModel:
    """Liquid leaves the bottle once its tilt passes a threshold, faster the more it tilts.

    The threshold depends on how full the bottle is (a full bottle spills at a small tilt,
    an almost empty one must be turned further): it goes linearly from
    ``threshold_full_deg`` (full) to ``threshold_empty_deg`` (empty). The outflow rate is
    ``rate_ml_per_s_rad * (tilt - threshold)``. The stream falls vertically from the bottle
    mouth; it lands in the glass when the mouth is above the glass rim and within the
    glass opening (radius less ``margin``), otherwise it is spilled. Liquid poured into a
    full glass overflows and counts as spilled.

    Invariant: ``in_bottle + poured + spilled == initial_ml`` (up to float rounding: the
    model only moves liquid between the three).

    Attributes:
        initial_ml: liquid in the bottle at the start, in ml.
        glass_capacity_ml: what the glass holds, in ml.
    """

    initial_ml: float = 200.0
    glass_capacity_ml: float = 300.0
    threshold_full_deg: float = 45.0
    threshold_empty_deg: float = 105.0
    rate_ml_per_s_rad: float = 250.0
    margin: float = 0.005
    in_bottle: float = -1.0
    poured: float = 0.0
    spilled: float = 0.0

    def __post_init__(self) -> None:
        if self.in_bottle < 0:
            self.in_bottle = float(self.initial_ml)

    @staticmethod
    def tilt(bottle_pose: FloatArray) -> float:
        """Angle in rad between the bottle's axis (its z) and the vertical."""
        return math.acos(max(-1.0, min(1.0, float(bottle_pose[2, 2]))))

    def threshold(self) -> float:
        """Current pouring threshold in rad (depends on the fill level)."""
        fill = self.in_bottle / self.initial_ml if self.initial_ml > 0 else 0.0
        deg = self.threshold_empty_deg + (self.threshold_full_deg - self.threshold_empty_deg) * fill
        return math.radians(deg)

    def flow_rate(self, bottle_pose: FloatArray) -> float:
        """Outflow in ml/s at this pose (0 below the threshold or when empty)."""
        return self._rate_at(self.tilt(bottle_pose))

    def _rate_at(self, tilt: float) -> float:
        """:meth:`flow_rate` at a tilt of ``tilt`` rad."""
        if self.in_bottle <= 0.0:
            return 0.0
        excess = tilt - self.threshold()
        return self.rate_ml_per_s_rad * excess if excess > 0.0 else 0.0

    def lands_in_glass(
        self, mouth: FloatArray, glass_pose: FloatArray, glass_radius: float, glass_height: float
    ) -> bool:
        """Whether a vertical stream from ``mouth`` (3,) enters the glass opening."""
        axis = glass_pose[:3, 2]
        if axis[2] < math.cos(math.radians(30.0)):  # a glass tipped over catches nothing
            return False
        rim = glass_pose[:3, 3] + axis * (glass_height / 2.0)
        if mouth[2] < rim[2]:
            return False
        dx, dy = mouth[0] - rim[0], mouth[1] - rim[1]
        return math.hypot(dx, dy) <= glass_radius - self.margin

    def update(
        self,
        dt: float,
        bottle_pose: FloatArray,
        bottle_height: float,
        glass_pose: FloatArray,
        glass_radius: float,
        glass_height: float,
    ) -> tuple[float, bool]:
        """Advance ``dt`` s. Returns (ml that left the bottle, whether it went in the glass)."""
        tilt = self.tilt(bottle_pose)
        # most steps: the bottle is tilted less than the smallest threshold of any fill
        # level in [0, 1] (less a margin for the rounding of the threshold's formula), so
        # nothing flows: the same answer as the threshold's, without computing it
        lowest = math.radians(min(self.threshold_full_deg, self.threshold_empty_deg)) - 1e-9
        if tilt < lowest and 0.0 <= self.in_bottle <= self.initial_ml:
            return 0.0, False
        rate = self._rate_at(tilt)
        if rate <= 0.0:
            return 0.0, False
        out = min(self.in_bottle, rate * dt)
        mouth = bottle_pose[:3, 3] + bottle_pose[:3, 2] * (bottle_height / 2.0)
        into_glass = self.lands_in_glass(mouth, glass_pose, glass_radius, glass_height)
        self.in_bottle -= out
        if into_glass:
            room = max(0.0, self.glass_capacity_ml - self.poured)
            kept = min(out, room)
            self.poured += kept
            self.spilled += out - kept
        else:
            self.spilled += out
        return out, into_glass
