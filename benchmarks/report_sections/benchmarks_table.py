"""Section 4: every benchmark script in ``benchmarks/``, run as a subprocess, against its target.

Scripts are discovered (every ``benchmarks/*.py`` but the report itself), so a new
benchmark appears in the report without editing it. Targets are the issues' acceptance
figures (listed in :data:`TARGETS` with their source); a benchmark that prints its own
``targets`` object is checked against those. In ``--quick`` mode the long benchmarks are
not run (the table says so and gives the command), and the short ones run reduced.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from typing import Any

import matplotlib.pyplot as plt

from benchmarks.report_sections.common import BENCH_DIR, Context, Section, fmt, run_json, table
from benchmarks.report_sections.lasa_table import lasa_command, lasa_result

Compare = Callable[[Any, Any], bool]
LE: Compare = operator.le
GE: Compare = operator.ge

#: (benchmark, key) -> (compare, target, source)
TARGETS: dict[tuple[str, str], tuple[Compare, Any, str]] = {
    ("gmr_predict", "speedup_vs_gmr"): (GE, 30.0, "issue 3"),
    ("gmr_predict", "max_abs_diff"): (LE, 1e-9, "issue 3"),
    ("skill_step", "step_us_median"): (LE, 50.0, "issue 3"),
    ("skill_step", "step_us_median_forcing"): (LE, 50.0, "issue 3"),
    ("skill_step", "train_s"): (LE, 0.5, "issue 3"),
    ("hal_step", "step_us_median"): (LE, 30.0, "issue 2"),
    ("hal_step", "collision_check_us_median"): (LE, 300.0, "issue 2"),
    ("teleop", "joint_mapping_max_error_rad"): (LE, 1e-6, "issue 4"),
    ("teleop", "cartesian_tracking_rms_mm"): (LE, 5.0, "issue 4"),
    ("teleop", "shoulder_calibration_error_mm"): (LE, 10.0, "issue 4"),
    ("teleop", "misalignment_error_deg"): (LE, 1.0, "issue 4"),
    ("teleop", "tick_us_median"): (LE, 200.0, "issue 4"),
    ("teleop", "record_42_demos_s"): (LE, 30.0, "issue 4"),
    ("lasa", "ratio_best_vs_dmp_mean_loo"): (LE, 0.8, "issue 15"),
    ("lasa", "converged_within_1pct"): (operator.eq, True, "benchmarks/lasa.py"),
    ("control_tick", "tick_us_median"): (LE, 300.0, "issue 5"),
    ("control_tick", "realtime_factor"): (GE, 100.0, "issue 5"),
    ("control_tick_peer", "ratio_realtime_factor"): (GE, 0.9, "issue 10"),
    ("mcap_write", "identical_messages"): (operator.eq, True, "benchmarks/mcap_write.py"),
}

#: (benchmark, value key, peer key, what): the peer measured in the same run
PEERS = [
    ("gmr_predict", "ours_us_median", "gmr_us_median", "the `gmr` library's query [us]"),
    ("skill_step", "step_us_median", "dmp_step_us_median",
     "one `movement_primitives` CartesianDMP step [us]"),
    ("hal_step", "collision_check_us_median", "collision_check_pairwise_us_median",
     "the pair-by-pair check (Pinocchio `computeCollisions`) [us]"),
    ("hal_step", "collision_check_us_median", "collision_check_tree_us_median",
     "coal's dynamic AABB tree as the broad phase, same configurations [us]"),
    ("lasa", "mean_rmse_forcing_loo", "mean_rmse_dmp_mean_loo",
     "movement_primitives DMP of the mean demonstration, leave-one-out RMSE"),
    ("lasa", "mean_rmse_forcing_loo", "mean_rmse_promp_loo",
     "movement_primitives ProMP, leave-one-out RMSE"),
    ("lasa", "mean_rmse_forcing_loo", "mean_rmse_dmp_single_loo",
     "movement_primitives DMP of one demonstration, leave-one-out RMSE"),
    ("lasa", "mean_rmse_modulated_loo", "mean_rmse_dmp_mean_loo",
     "DMP of the mean, leave-one-out RMSE (modulated)"),
    ("teleop", "tick_us_median", "joint_mapping_tick_us_median",
     "one tick of the thesis's joint-mapping teleoperation, same sessions [us]"),
    ("mcap_write", "ours_us_per_message", "mcap_us_per_message",
     "the `mcap` library's `Writer.add_message`, same messages [us]"),
    ("control_tick", "tick_us_median", "tick_us_median_no_log",
     "the same tick without MCAP logging [us] (the cost of logging, not an outside peer)"),
    ("control_tick", "realtime_factor", "realtime_factor_no_log",
     "the realtime factor without logging"),
    ("control_tick_peer", "realtime_factor", "peer_realtime_factor",
     "the pour job's realtime factor at 24bae14, before issue 10 (its own benchmark)"),
    ("control_tick_peer", "realtime_factor_cpu", "peer_realtime_factor_cpu",
     "the same from the loop's CPU time"),
]
#: figures where higher is better (the others are times or errors)
HIGHER_BETTER = {"realtime_factor", "realtime_factor_cpu"}
#: benchmarks without a peer, and what they are held to instead (none at present)
NO_PEER: dict[str, str] = {}

#: extra arguments in quick mode; None = not run in quick mode
QUICK_ARGS: dict[str, list[str] | None] = {
    "gmr_predict": [],
    "skill_step": [],
    "hal_step": ["--steps", "2000", "--checks", "300"],
    "teleop": None,
    "corrections": None,  # four sweeps and a correction per failure: minutes, not seconds
    "control_tick": ["--runs", "1"],
    "control_tick_peer": None,  # the peer's tree from git and 2 x 5 benchmark processes
    "mcap_write": ["--messages", "3000"],
}
SKIP = {"report"}


def discover() -> list[str]:
    return sorted(p.stem for p in BENCH_DIR.glob("*.py") if p.stem not in SKIP)


def _numbers(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flat scalar (number / bool) entries of a benchmark's JSON (nested dicts dotted,
    per-shape tables left out)."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        if k in {"shapes", "params", "targets"}:
            continue
        if isinstance(v, dict):
            out.update(_numbers(v, f"{prefix}{k}."))
        elif isinstance(v, (bool, int, float)):
            out[prefix + k] = v
    return out


def _target(name: str, key: str, data: dict[str, Any]) -> tuple[Compare, Any, str] | None:
    own = data.get("targets", {})
    if isinstance(own, dict) and key in own:
        return LE, own[key], f"`{name}.py` output"
    return TARGETS.get((name, key))


def _show(v: Any) -> str:
    return str(v) if isinstance(v, (bool, str)) else fmt(float(v))


def section(ctx: Context) -> Section:
    rows, cmds, missing, verdicts = [], [], [], []
    peers = []
    peer_bars: list[tuple[str, float]] = []
    bars: list[tuple[str, float, float, bool, bool]] = []
    results: dict[str, dict[str, Any]] = {}
    for name in discover():
        quick_args = QUICK_ARGS.get(name, [])
        if name == "lasa":
            cmd = lasa_command(ctx)
        elif ctx.quick and quick_args is None:
            missing.append(name)
            cmds.append([f"`{name}`", f"`python benchmarks/{name}.py`", "not run (--quick)"])
            continue
        else:
            cmd = [f"benchmarks/{name}.py", *((quick_args or []) if ctx.quick else [])]
        try:
            if name == "lasa":
                run = lasa_result(ctx)
                data, elapsed = run["data"], run["elapsed_s"]
            else:
                data, elapsed = run_json(cmd)
        except Exception as err:  # a broken benchmark is reported, not fatal
            cmds.append([f"`{name}`", f"`python {' '.join(cmd)}`", f"**failed**: {err}"])
            continue
        results[name] = data
        cmds.append([f"`{name}`", f"`python {' '.join(cmd)}`", f"{fmt(elapsed)} s"])
        for key, value in _numbers(data).items():
            tgt = _target(name, key, data)
            if tgt is None:
                rows.append([name, key, _show(value), "", ""])
                continue
            cmp, goal, src = tgt
            ok = bool(cmp(value, goal))
            sym = {LE: "<=", GE: ">="}.get(cmp, "==")
            verdicts.append((name, key, ok))
            if not isinstance(value, bool) and value and goal:
                bars.append((f"{name}.{key}", float(value), float(goal), cmp is GE, ok))
            rows.append([name, f"**{key}**", _show(value), f"{sym} {_show(goal)} ({src})",
                         "met" if ok else "**missed**"])
    for name, key, peer, what in PEERS:
        d = results.get(name)
        if d is None or key not in d or peer not in d:
            continue
        peers.append([name, key, fmt(d[key]), what, fmt(d[peer]), fmt(d[key] / d[peer]),
                      fmt(d[peer] / d[key])])
        gain = d[key] / d[peer] if key in HIGHER_BETTER else d[peer] / d[key]
        peer_bars.append((f"{name}: {key}", float(gain)))
    no_peer = [f"`{n}`: {why}." for n, why in NO_PEER.items() if n in results]
    n_met = sum(ok for *_, ok in verdicts)
    missed = [f"{n}.{k}" for n, k, ok in verdicts if not ok]
    text = [
        "Each benchmark ran as a subprocess of this report (same interpreter, one after "
        "another, nothing else of the report running meanwhile; the machine itself may be "
        "shared, so absolute times vary between runs, while the ratio to a peer timed in the "
        "same run holds better); the last table lists every number it printed. Targets are "
        "the issues' acceptance figures.",
        f"**{n_met} of {len(verdicts)} targets met**"
        + (f"; missed: {', '.join(missed)}." if missed else ".")
        + (f" Not run in quick mode: {', '.join(missing)}." if missing else ""),
        table(["benchmark", "command", "wall time"], cmds),
        "Against the peer measured in the same run:",
        table(["benchmark", "figure", "ours", "peer", "peer value", "ours / peer",
               "peer / ours"], peers) if peers else "(no peer measured in this run)",
        *(["Without a peer: " + " ".join(no_peer)] if no_peer else []),
        table(["benchmark", "figure", "value", "target", "verdict"], rows),
    ]
    figs = []
    if peer_bars:
        fig = _peer_figure(peer_bars)
        text.insert(5, ctx.save(fig, "s4_peers.png"))
        figs.append("s4_peers.png")
    if bars:
        fig, name = _figure(bars)
        text.append(ctx.save(fig, name))
        figs.append(name)
    return Section("4. Benchmarks", "\n\n".join(text), figs)


def _figure(bars: list[tuple[str, float, float, bool, bool]]) -> tuple[plt.Figure, str]:
    """Each targeted figure as value / target on a log axis (below 1: better than target)."""
    labels = [b[0] for b in bars]
    ratios = [goal / v if ge else v / goal for _, v, goal, ge, _ in bars]
    colors = ["tab:green" if ok else "tab:red" for *_, ok in bars]
    fig, ax = plt.subplots(figsize=(7, 0.3 * len(labels) + 1.2))
    ax.barh(range(len(labels)), ratios, color=colors)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("value / target, inverted for >= targets (below 1: better than the target)")
    ax.invert_yaxis()
    fig.tight_layout()
    return fig, "s4_benchmarks.png"


def _peer_figure(bars: list[tuple[str, float]]) -> plt.Figure:
    """How many times better than its peer each compared figure is (peer / ours for times and
    errors, ours / peer for the realtime factor; log axis, above 1: better than the peer)."""
    fig, ax = plt.subplots(figsize=(8, 0.35 * len(bars) + 1.3))
    vals = [v for _, v in bars]
    ax.barh(range(len(bars)), vals, color=["tab:green" if v > 1 else "tab:orange" for v in vals])
    ax.axvline(1.0, color="k", lw=0.8)
    for i, v in enumerate(vals):
        ax.text(v, i, f" {fmt(v)}", va="center", fontsize=7)
    ax.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("times better than the peer measured in the same run (log)")
    ax.set_title("against the peer: above 1 better, below 1 worse", fontsize=9)
    ax.invert_yaxis()
    fig.tight_layout()
    return fig
