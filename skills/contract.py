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

#: phases at which the demonstrated tube is tabulated (0, 0.01, ..., 1)
TUBE_PHASES = 101
#: rows of each demonstration the tube's mixture is fitted on (evenly spaced in time)
TUBE_ROWS = 100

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
        tube: (:data:`TUBE_PHASES`,) the demonstrated tube: at phase ``i / 100``, the
            spread (m, one standard deviation along the widest direction) of the
            demonstrations about their mean shape, from a GMR's conditional covariance
            (:func:`demonstrated_tube`); None: not known (an older model).
    """

    starts: FloatArray
    goals: FloatArray
    durations: FloatArray
    tube: FloatArray | None = None

    def tube_at(self, phase: float) -> float | None:
        """The tube's spread at ``phase`` in [0, 1] (m; None: no tube)."""
        if self.tube is None:
            return None
        i = min(max(round(phase * (TUBE_PHASES - 1)), 0), TUBE_PHASES - 1)
        return float(self.tube[i])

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
        tube = demonstrated_tube(times, positions)
        return cls(np.array(starts), np.array(goals), np.array(durations), tube)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (for a model's metadata and the log)."""
        out = {
            "starts": np.round(self.starts, 9).tolist(),
            "goals": np.round(self.goals, 9).tolist(),
            "durations": np.round(self.durations, 9).tolist(),
        }
        if self.tube is not None:
            out["tube"] = np.round(self.tube, 9).tolist()
        return out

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
            tube = None
            if data.get("tube") is not None:
                tube = np.asarray(data["tube"], dtype=float).reshape(-1)
                if tube.shape != (TUBE_PHASES,) or not np.isfinite(tube).all():
                    raise ValueError(f"tube of {TUBE_PHASES} finite spreads, got {tube.shape}")
        except (KeyError, TypeError, ValueError) as err:
            raise SkillError(f"expected a contract with starts, goals, durations: {err}") from err
        if not len(starts) == len(goals) == len(durations) or len(starts) == 0:
            raise SkillError(
                f"expected as many starts, goals and durations (at least one), got "
                f"{len(starts)}, {len(goals)}, {len(durations)}"
            )
        return cls(starts, goals, durations, tube)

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


def demonstrated_tube(
    times: Sequence[FloatArray], positions: Sequence[FloatArray], random_state: int = 0
) -> FloatArray:
    """The demonstrated tube: (:data:`TUBE_PHASES`,) spreads in m, one per phase.

    Each demonstration's shape is its position minus the straight line from its start to
    its goal, over its phase ``(t - t0) / T`` (so demonstrations that go from different
    starts to different goals are compared by their shape, as the skill reproduces it
    between a new start and goal). A GMM by EM on rows ``[phase, shape]`` and its GMR give
    the conditional covariance of the shape at each phase; the spread is the square root
    of its largest eigenvalue.
    """
    from skills.gmm import fit_gmm
    from skills.gmr import GMR

    rows = []
    for t, y in zip(times, positions):
        t = np.asarray(t, dtype=float)
        y = np.asarray(y, dtype=float)[:, :3]
        span = float(t[-1] - t[0])
        if len(t) < 2 or span <= 0:
            continue
        pick = np.unique(np.linspace(0, len(t) - 1, min(TUBE_ROWS, len(t))).round().astype(int))
        s = (t[pick] - t[0]) / span
        line = y[0] + s[:, None] * (y[-1] - y[0])
        rows.append(np.column_stack([s, y[pick] - line]))
    phases = np.linspace(0.0, 1.0, TUBE_PHASES)
    if len(rows) < 2:  # one demonstration: no spread to learn
        return np.zeros(TUBE_PHASES)
    X = np.vstack(rows)
    k = int(min(5, max(1, len(X) // 40)))
    _, cov = GMR(fit_gmm(X, k, random_state=random_state)).predict_with_covariance(phases)
    widest = np.linalg.eigvalsh(cov)[:, -1]
    return np.sqrt(np.maximum(widest, 0.0))


def _spreads(points: FloatArray, x: FloatArray) -> float:
    """Mahalanobis distance of ``x`` to ``points`` (n, 3), the covariance floored."""
    mean = points.mean(axis=0)
    cov = np.cov(points.T, bias=True) if len(points) > 1 else np.zeros((3, 3))
    cov = np.atleast_2d(cov) + SPREAD_FLOOR_M**2 * np.eye(3)
    diff = x - mean
    return float(np.sqrt(diff @ np.linalg.solve(cov, diff)))
