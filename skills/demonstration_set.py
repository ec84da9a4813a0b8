"""Whether a set of demonstration files belongs together, before a skill learns from it.

:func:`hal.demonstration.read_demonstration` refuses a file that is broken in itself (a
zero quaternion, times that go back, a position 1e6 m away). A file can be fine on its own
and still wrong for the set: a demonstration of another task or arm, in another frame, or
an outlier among its peers. :func:`check_demonstration_set` refuses those, naming each
file and how it differs from the others:

* metadata ``task`` and ``arm``, the joint names and the pose frame: one value for the
  whole set (a file without the metadata key is not compared on it);
* duration and number of samples: within a factor :data:`OUTLIER_FACTOR` of the set's
  median (a 3-sample demonstration among 200-sample ones, times scaled by 1e6);
* the fastest step between two samples: at most :data:`OUTLIER_FACTOR` times the set's
  median of the same and :data:`MIN_SPIKE_SPEED_M_S` (a position glitch).

A set of one demonstration has no peers to differ from; the learner asks for at least two.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from hal.demonstration import Demonstration
from skills.exceptions import SkillError

#: how far (as a ratio) a demonstration's duration, sample count or fastest step may be
#: from the set's median before it is refused as an outlier
OUTLIER_FACTOR = 4.0
#: a step faster than this [m/s] (and than the set's usual fastest) is a position glitch;
#: Baxter's grippers move at ~1.5 m/s at most
MIN_SPIKE_SPEED_M_S = 2.0


def check_demonstration_set(demos: Sequence[tuple[str | Path, Demonstration]]) -> None:
    """Refuse demonstrations that do not belong with the others.

    Args:
        demos: (file, demonstration) pairs, as read by
            :func:`hal.demonstration.read_demonstration`.

    Raises:
        SkillError: ``"<file>: metadata task 'grasp_bottle', the other 13 demonstrations
            'pour'"``; every problem of every file, separated by ``"; "``.
    """
    if len(demos) < 2:
        return
    problems: list[str] = []
    named = [(Path(f).name, d) for f, d in demos]
    problems += _disagreements(named, "metadata task", lambda d: d.metadata.get("task"))
    problems += _disagreements(named, "metadata arm", lambda d: d.metadata.get("arm"))
    problems += _disagreements(named, "joint names", lambda d: ", ".join(d.joint_names))
    problems += _disagreements(named, "pose frame", lambda d: d.frame_id)
    durations = np.array([float(d.t[-1] - d.t[0]) for _, d in named])
    problems += _outliers(named, durations, "duration", "s")
    problems += _outliers(named, np.array([float(len(d)) for _, d in named]), "samples", "")
    speeds = np.array([_fastest_step(d) for _, d in named])
    limit = max(OUTLIER_FACTOR * float(np.median(speeds)), MIN_SPIKE_SPEED_M_S)
    for (name, demo), speed in zip(named, speeds):
        if speed > limit:
            k = int(np.argmax(_step_speeds(demo) > limit)) + 1  # the first step too fast
            problems.append(
                f"{name}: position jumps at sample {k} (t = {demo.t[k]:.3f} s) at "
                f"{_step_speeds(demo)[k - 1]:.3g} m/s, the set's usual fastest step "
                f"{np.median(speeds):.3g} m/s (expected at most {limit:.3g} m/s: a glitch?)"
            )
    if problems:
        raise SkillError(
            f"demonstrations that do not belong with the others ({len(demos)} files): "
            + "; ".join(problems)
        )


def _disagreements(
    named: Sequence[tuple[str, Demonstration]],
    what: str,
    key: Callable[[Demonstration], object],
) -> list[str]:
    values = [(name, key(d)) for name, d in named]
    counts = Counter(repr(v) for _, v in values if v is not None)
    if len(counts) <= 1:
        return []
    (common, n_common), (_, n_next) = counts.most_common(2)
    if n_common == n_next:  # no majority: name every value and its files
        groups = {r: [name for name, v in values if v is not None and repr(v) == r] for r in counts}
        listed = "; ".join(f"{r} in {', '.join(files)}" for r, files in sorted(groups.items()))
        return [f"{what} differs between the files ({listed})"]
    return [
        f"{name}: {what} {value!r}, the other {n_common} demonstrations {common}"
        for name, value in values
        if value is not None and repr(value) != common
    ]


def _outliers(
    named: Sequence[tuple[str, Demonstration]], values: np.ndarray, what: str, unit: str
) -> list[str]:
    median = float(np.median(values))
    lo, hi = median / OUTLIER_FACTOR, median * OUTLIER_FACTOR
    unit = f" {unit}" if unit else ""
    return [
        f"{name}: {what} {v:.4g}{unit}, expected {lo:.4g} to {hi:.4g}{unit} (within "
        f"x{OUTLIER_FACTOR:g} of the set's median {median:.4g}{unit})"
        for (name, _), v in zip(named, values)
        if not lo <= v <= hi
    ]


def _step_speeds(demo: Demonstration) -> np.ndarray:
    if len(demo) < 2:
        return np.zeros(1)
    steps = np.linalg.norm(np.diff(demo.position, axis=0), axis=1)
    return np.asarray(steps / np.diff(demo.t), dtype=float)


def _fastest_step(demo: Demonstration) -> float:
    return float(_step_speeds(demo).max())
