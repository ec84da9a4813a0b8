"""The sweep's summary: success rate, outcomes and causes, time per state, the checks' figures.

:func:`summarise` is a pure function of the world records sorted by seed, so everything
except the ``run`` key (backend, workers, wall time, worlds per second) is identical for
the same seeds whatever the worker count or backend. Every mapping is flat (names to
numbers) so ``benchmarks/report_sections/sweep.py`` renders each as a table.

The task's own figures (whatever its checks measure: ``poured_ml`` of a pouring job,
``error_m`` of a placing one) are summarised generically: every numeric figure of the
successful worlds as ``NAME.mean``, ``NAME.min``, ``NAME.max``, ``NAME.std``.
"""

from __future__ import annotations

import math
import numbers
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from orchestrator.sweep.world_record import SUCCESS, WorldRecord

#: how many error messages the summary quotes
MAX_ERRORS = 10
#: how many seeds that did not succeed the summary lists
MAX_FAILED_SEEDS = 100
#: the statistics of a figure, over the successful worlds
FIGURE_STATS = ("mean", "min", "max", "std")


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


def _numeric(value: Any) -> bool:
    """A number a statistic can be taken of (not a boolean, not NaN or infinite)."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def figure_stats(records: Sequence[WorldRecord], digits: int = 6) -> dict[str, float]:
    """``{"NAME.mean", "NAME.min", "NAME.max", "NAME.std"}`` of every numeric figure of
    ``records``, by figure name (sorted); each over the records that have it (std: the
    population standard deviation)."""
    values: dict[str, list[float]] = {}
    for r in records:
        for name, value in r.figures.items():
            if _numeric(value):
                values.setdefault(name, []).append(float(value))
    out: dict[str, float] = {}
    for name in sorted(values):
        a = np.asarray(values[name])
        for stat, v in zip(FIGURE_STATS, (a.mean(), a.min(), a.max(), a.std())):
            out[f"{name}.{stat}"] = round(float(v), digits)
    return out


def _sorted_counts(counter: Counter[str]) -> dict[str, int]:
    return {k: counter[k] for k in sorted(counter, key=lambda k: (-counter[k], k))}


#: bin edges (demonstration spreads) of ``by_contract_spreads``
CONTRACT_BINS = (0.0, 2.0, 4.0, 6.0, 8.0)


def by_contract_spreads(records: Sequence[WorldRecord]) -> dict[str, Any]:
    """Worlds and their success by how far the run asked a skill outside its
    demonstrations (the record's ``contract_spreads``), in bins ``a-b`` (and ``>=8``), flat:
    ``"4-6.worlds"``, ``"4-6.success_rate"`` and ``"4-6.cause.<cause>"`` (failures)."""
    bins: dict[str, list[WorldRecord]] = {}
    for r in records:
        if r.contract_spreads is None:
            continue
        edges = [e for e in CONTRACT_BINS if e <= r.contract_spreads]
        low = edges[-1] if edges else CONTRACT_BINS[0]
        i = CONTRACT_BINS.index(low)
        name = f">={low:g}" if i == len(CONTRACT_BINS) - 1 else f"{low:g}-{CONTRACT_BINS[i + 1]:g}"
        bins.setdefault(name, []).append(r)
    out: dict[str, Any] = {}
    for name in sorted(bins, key=lambda n: float(n.lstrip(">=").split("-")[0])):
        worlds = bins[name]
        out[f"{name}.worlds"] = len(worlds)
        out[f"{name}.success_rate"] = round(sum(r.success for r in worlds) / len(worlds), 6)
        causes = Counter(r.cause for r in worlds if not r.success)
        for cause, n in _sorted_counts(causes).items():
            out[f"{name}.cause.{cause}"] = n
    return out


def summarise(
    task: str,
    seeds: str,
    n_requested: int,
    records: Sequence[WorldRecord],
    interrupted: bool = False,
    plot: str | None = None,
) -> dict[str, Any]:
    """The deterministic part of the summary.

    Args:
        task: the task's name; seeds: the ``A:B`` range asked for.
        n_requested: worlds asked for (``n_worlds`` < this after an interruption).
        records: the worlds that ran (any order).
        plot: the failure plot's file name, relative to the summary.
    """
    recs = sorted(records, key=lambda r: r.seed)
    n = len(recs)
    ran = [r for r in recs if not r.errored]
    succeeded = [r for r in recs if r.success]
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
        "success_rate": round(len(succeeded) / n, 6) if n else 0.0,
        "n_success": len(succeeded),
        "n_errors": n - len(ran),
        "outcomes": _sorted_counts(Counter(r.outcome for r in recs)),
        "causes": _sorted_counts(Counter(r.cause for r in recs if r.cause != SUCCESS)),
        "run_time_s": _stats([r.time for r in ran]),
        "time_per_state_s": time_per_state,
        "figures": figure_stats(succeeded),
        "errors": [{"seed": r.seed, "error": r.reason} for r in recs if r.errored][:MAX_ERRORS],
        "failed_seeds": [r.seed for r in recs if not r.success][:MAX_FAILED_SEEDS],
        "by_contract_spreads": by_contract_spreads(recs),
    }
    if plot is not None:
        summary["failures_plot"] = plot
    return summary
