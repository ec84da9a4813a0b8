"""Modulation schedules gamma(s) of the thesis's spring-damper (METHOD §7).

gamma weights the learned velocity against the spring-damper: 1 follows the primitive,
0 is the pure PD motion to the goal. All schedules are functions of the phase
``s = t / tau`` (the thesis's ``t / N`` with N samples) and are 0 from ``s = 1`` on, which is
what guarantees convergence to the goal.

* ``linear``: ``1 - s``;
* ``parabolic``: ``(1 - s)^2`` (the thesis's choice: keeps the shape, still converges);
* ``exponential``: ``exp(-5.5 s)``;
* ``second_order``: ``gamma'' = a_g (-gamma' - a_g gamma / 4)``, ``gamma(0) = 1``,
  ``gamma'(0) = 0``. The system is critically damped (double root ``-a_g / 2``), so it is
  evaluated in closed form, ``(1 + a_g s / 2) exp(-a_g s / 2)``: exact, no integration state;
* ``pd`` (constant 0) and ``learned`` (constant 1, until ``s = 1``) for comparisons.
"""

from __future__ import annotations

import math

from skills.exceptions import SkillError

SCHEDULES = ("linear", "parabolic", "exponential", "second_order", "pd", "learned")


class Schedule:
    """gamma as a function of the phase.

    Args:
        name: one of :data:`SCHEDULES`.
        a_g: rate of the second-order system, per unit phase.
    """

    def __init__(self, name: str = "parabolic", a_g: float = 12.0) -> None:
        if name not in SCHEDULES:
            raise SkillError(f"unknown schedule {name!r}; valid schedules: {', '.join(SCHEDULES)}")
        self.name = name
        self.a_g = float(a_g)

    def __call__(self, s: float) -> float:
        """gamma at phase ``s`` (>= 0); 0 for ``s >= 1``."""
        if s >= 1.0 or self.name == "pd":
            return 0.0
        if self.name == "parabolic":
            return (1.0 - s) * (1.0 - s)
        if self.name == "linear":
            return 1.0 - s
        if self.name == "exponential":
            return math.exp(-5.5 * s)
        if self.name == "second_order":
            h = 0.5 * self.a_g * s
            return (1.0 + h) * math.exp(-h)
        return 1.0
