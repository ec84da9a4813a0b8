"""The sweep's summary: success rate, outcomes, time per state, poured and spilled liquid.

:func:`summarise` is a pure function of the world records sorted by seed, so everything
except the ``run`` key (backend, workers, wall time, worlds per second) is identical for
the same seeds whatever the worker count or backend. Every mapping is flat (names to
numbers) so ``benchmarks/report_sections/sweep.py`` renders each as a table.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from orchestrator.sweep.world_record import SUCCESS, WorldRecord

#: a world "spilled" when more than this fraction of the initial volume went elsewhere
SPILL_FRACTION = 0.05
#: how many error messages the summary quotes
MAX_ERRORS = 10


def _stats(values: Sequence[float], digits: int = 4) -> dict[str, float | None]:
    """mean, p50, p95, max (None for no values: JSON has no NaN)."""
    if not values:
        return dict.fromkeys(("mean", "p50", "p95", "max"))
    a = np.asarray(values, dtype=float)
    return {
        "mean": round(float(a.mean()), digits),
        "p50": round(float(np.percentile(a, 50)), digits),
        "p95": round(float(np.percentile(a, 95)), digits),
        "max": round(float(a.max()), digits),
    }


def _sorted_counts(counter: Counter[str]) -> dict[str, int]:
    return {k: counter[k] for k in sorted(counter, key=lambda k: (-counter[k], k))}


def summarise(
    task: str,
    seeds: str,
    n_requested: int,
    records: Sequence[WorldRecord],
    volume_ml: float,
    interrupted: bool = False,
    plot: str | None = None,
) -> dict[str, Any]:
    """The deterministic part of the summary.

    Args:
        task: the task's name; seeds: the ``A:B`` range asked for.
        n_requested: worlds asked for (``n_worlds`` < this after an interruption).
        records: the worlds that ran (any order).
        volume_ml: liquid in the bottle at the start (spill threshold).
        plot: the failure plot's file name, relative to the summary.
    """
    recs = sorted(records, key=lambda r: r.seed)
    n = len(recs)
    ran = [r for r in recs if not r.errored]
    n_success = sum(r.success for r in recs)
    spilled = [r.spilled_ml for r in ran]
    poured = [r.poured_ml for r in ran]
    limit = SPILL_FRACTION * volume_ml
    state_times: dict[str, list[float]] = {}
    for r in ran:
        for state, t in r.state_time_s.items():
            state_times.setdefault(state, []).append(t)
    time_per_state = {
        f"{state}.{stat}": value
        for state, times in state_times.items()
        for stat, value in _stats(times).items()
    }
    summary: dict[str, Any] = {
        "task": task,
        "seeds": seeds,
        "n_requested": n_requested,
        "n_worlds": n,
        "interrupted": interrupted,
        "success_rate": round(n_success / n, 6) if n else 0.0,
        "n_success": n_success,
        "n_errors": n - len(ran),
        "outcomes": _sorted_counts(Counter(r.outcome for r in recs)),
        "causes": _sorted_counts(Counter(r.cause for r in recs if r.cause != SUCCESS)),
        "run_time_s": _stats([r.time for r in ran]),
        "time_per_state_s": time_per_state,
        "poured_ml": {
            **_stats(poured, 3),
            "min": round(min(poured), 3) if poured else None,
        },
        "spilled_ml": {
            **_stats(spilled, 3),
            "volume_ml": volume_ml,
            "threshold_ml": round(limit, 3),
            "fraction_over_threshold": (
                round(sum(s > limit for s in spilled) / len(spilled), 6) if spilled else 0.0
            ),
        },
        "errors": [{"seed": r.seed, "error": r.reason} for r in recs if r.errored][:MAX_ERRORS],
        "failed_seeds": [r.seed for r in recs if not r.success][:100],
    }
    if plot is not None:
        summary["failures_plot"] = plot
    return summary
