"""A skill's contract: the region its demonstrations covered, and how far a request lies.

A skill learned from demonstrations is trusted where they were: near their starts, their
goals and their durations. :class:`SkillContract` keeps the demonstrations' start and goal
positions and durations (learned with the model, stored in its metadata) and measures a
requested motion against them in *demonstration spreads*: the Mahalanobis distance of the
requested start (and goal) to the demonstrations' starts (goals),

    d(x) = sqrt((x - mu)^T (S + f^2 I)^-1 (x - mu)),

with ``mu`` and ``S`` the demonstrations' mean and covariance and ``f`` =
:data:`SPREAD_FLOOR_M` a floor on the spread (the demonstrations may not vary along an
axis at all: then a request ``k`` floors away along it is ``k`` spreads out). ``d`` = 1 is a
request as far out as a typical demonstration; the orchestrator warns and refuses past
thresholds the task file sets.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skills.exceptions import SkillError

FloatArray = NDArray[np.float64]

#: the smallest spread counted along any axis (m): 3 cm, the size of a grasp's offsets (a
#: task grasping 3 cm above where the demonstrations did asks nothing new of the skill);
#: demonstrations that all start on one table do not vary in height at all
SPREAD_FLOOR_M = 0.03


@dataclass(frozen=True)
class ContractDistance:
    """How far a requested motion lies from the demonstrated region, in spreads.

    Attributes:
        start: of the requested start from the demonstrations' starts.
        goal: of the requested goal from their goals.
        duration: of the skill's duration outside the demonstrated durations (0 inside;
            in units of their standard deviation, floored at 10 % of the mean).
    """

    start: float
    goal: float
    duration: float = 0.0

    @property
    def worst(self) -> float:
        """The largest of the three."""
        return max(self.start, self.goal, self.duration)

    def to_dict(self) -> dict[str, float]:
        return {
            "start_spreads": round(self.start, 3),
            "goal_spreads": round(self.goal, 3),
            "duration_spreads": round(self.duration, 3),
        }


@dataclass(frozen=True)
class SkillContract:
    """The demonstrated region of a skill.

    Attributes:
        starts: (n, 3) the demonstrations' start positions, m.
        goals: (n, 3) their goal (last) positions, m.
        durations: (n,) their durations, s.
    """

    starts: FloatArray
    goals: FloatArray
    durations: FloatArray

    @classmethod
    def from_demonstrations(
        cls, times: Sequence[FloatArray], positions: Sequence[FloatArray]
    ) -> SkillContract:
        """The region of demonstrations given as time stamps (n_i,) s and positions
        (n_i, >= 3) m (pose7 rows work: the first three numbers are used).

        Raises:
            SkillError: no demonstrations, or a demonstration without samples.
        """
        if not positions or len(times) != len(positions):
            raise SkillError(
                f"expected as many time stamp arrays as demonstrations (at least one), got "
                f"{len(times)} and {len(positions)}"
            )
        starts, goals, durations = [], [], []
        for t, y in zip(times, positions):
            y = np.asarray(y, dtype=float)
            t = np.asarray(t, dtype=float)
            if y.ndim != 2 or y.shape[0] == 0 or y.shape[1] < 3 or len(t) != len(y):
                raise SkillError(
                    f"expected a demonstration of (n, >= 3) positions with n time stamps, got "
                    f"{y.shape} and {t.shape}"
                )
            starts.append(y[0, :3])
            goals.append(y[-1, :3])
            durations.append(float(t[-1] - t[0]))
        return cls(np.array(starts), np.array(goals), np.array(durations))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (for a model's metadata and the log)."""
        return {
            "starts": np.round(self.starts, 9).tolist(),
            "goals": np.round(self.goals, 9).tolist(),
            "durations": np.round(self.durations, 9).tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SkillContract:
        """The inverse of :meth:`to_dict`.

        Raises:
            SkillError: a missing key or arrays of the wrong shape.
        """
        try:
            starts = np.asarray(data["starts"], dtype=float).reshape(-1, 3)
            goals = np.asarray(data["goals"], dtype=float).reshape(-1, 3)
            durations = np.asarray(data["durations"], dtype=float).reshape(-1)
        except (KeyError, TypeError, ValueError) as err:
            raise SkillError(f"expected a contract with starts, goals, durations: {err}") from err
        if not len(starts) == len(goals) == len(durations) or len(starts) == 0:
            raise SkillError(
                f"expected as many starts, goals and durations (at least one), got "
                f"{len(starts)}, {len(goals)}, {len(durations)}"
            )
        return cls(starts, goals, durations)

    def distance(
        self, start: FloatArray, goal: FloatArray, duration: float | None = None
    ) -> ContractDistance:
        """How far a motion from position ``start`` (3,) to ``goal`` (3,) m, lasting
        ``duration`` s (None: not checked), lies from the demonstrated region."""
        d = 0.0
        if duration is not None:
            low, high = float(self.durations.min()), float(self.durations.max())
            spread = max(float(self.durations.std()), 0.1 * float(self.durations.mean()), 1e-9)
            d = max(low - duration, duration - high, 0.0) / spread
        return ContractDistance(
            _spreads(self.starts, np.asarray(start, dtype=float)[:3]),
            _spreads(self.goals, np.asarray(goal, dtype=float)[:3]),
            d,
        )


def _spreads(points: FloatArray, x: FloatArray) -> float:
    """Mahalanobis distance of ``x`` to ``points`` (n, 3), the covariance floored."""
    mean = points.mean(axis=0)
    cov = np.cov(points.T, bias=True) if len(points) > 1 else np.zeros((3, 3))
    cov = np.atleast_2d(cov) + SPREAD_FLOOR_M**2 * np.eye(3)
    diff = x - mean
    return float(np.sqrt(diff @ np.linalg.solve(cov, diff)))
