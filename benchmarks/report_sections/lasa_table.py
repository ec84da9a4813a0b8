"""Section 2: LASA handwriting shapes: GMRDMP's formulations against three baselines
(a single-demonstration DMP, a DMP of the mean demonstration, a ProMP), leave-one-out and
trained on all 7, every demonstration at its own time stamps.

The numbers come from one run of ``benchmarks/lasa.py`` (its docstring states the
protocol); the JSON is cached in the context so section 4 reuses it instead of running the
benchmark twice. The reproduction figure re-runs a few shapes here with the benchmark's
own parameters and loader.
"""

from __future__ import annotations

import importlib.util
import os
from types import ModuleType
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from benchmarks.report_sections.common import (
    BENCH_DIR,
    Context,
    Section,
    fmt,
    run_json,
    table,
    word,
)

RATIO_TARGET = 0.8  # benchmarks/lasa.py: ratio_best_vs_dmp_mean_loo target (issue 15)
METHODS = ("forcing", "modulated", "dmp_single", "dmp_mean", "promp")
LABELS = {"forcing": "forcing", "modulated": "modulated", "dmp_single": "DMP (1 demo)",
          "dmp_mean": "DMP (mean)", "promp": "ProMP"}
FIGURE_SHAPES = ("Angle", "GShape", "Sshape", "Worm")


def lasa_module() -> ModuleType:
    """``benchmarks/lasa.py`` imported by path (it is a script, not a package module)."""
    spec = importlib.util.spec_from_file_location("_lasa_benchmark", BENCH_DIR / "lasa.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def lasa_command(ctx: Context) -> list[str]:
    """The benchmark's command line: 1 shape in quick mode, else all 30, shapes spread over
    (up to) 2 processes (``--workers``: the same numbers, about half the wall time)."""
    n = 1 if ctx.quick else 30
    workers = 1 if ctx.quick else min(2, os.cpu_count() or 1)
    return ["benchmarks/lasa.py", "--shapes", str(n), "--seed", str(ctx.seed),
            "--workers", str(workers)]


def lasa_result(ctx: Context) -> dict[str, Any]:
    """Run the LASA benchmark once per report (cached)."""
    if "lasa" not in ctx.cache:
        cmd = lasa_command(ctx)
        data, elapsed = run_json(cmd)
        ctx.cache["lasa"] = {"data": data, "elapsed_s": elapsed, "cmd": cmd}
    return ctx.cache["lasa"]  # type: ignore[no-any-return]


def section(ctx: Context) -> Section:
    try:
        lasa_module().load_shape("Angle")
    except ImportError as err:
        return Section("2. LASA", f"Not run: the LASA data set cannot be loaded ({err}).",
                       status="skipped")
    run = lasa_result(ctx)
    d = run["data"]
    shapes: dict[str, Any] = d["shapes"]
    names = list(shapes)
    best = d["best_formulation"]
    ratio = d["ratio_best_vs_dmp_mean_loo"]
    tables = []
    for split, what in (("loo", "leave-one-out (trained on the other 6)"),
                        ("all", "trained on all 7")):
        rows = []
        for n in names:
            s = shapes[n]
            rows.append([n, *(fmt(s[m][split]) for m in METHODS),
                         fmt(s[best][split] / s["dmp_mean"][split])])
        rows.append(["**mean**", *(fmt(d[f"mean_rmse_{m}_{split}"]) for m in METHODS),
                     f"**{fmt(d['ratios'][f'{best}_vs_dmp_mean_{split}'])}**"])
        tables.append(f"RMSE, {what}:\n\n" + table(
            ["shape", *(LABELS[m] for m in METHODS), f"{best}/DMP (mean)"], rows))
    wins = d["shapes_best_beats_dmp_mean_loo"]
    worst = max(max(shapes[n]["forcing"]["final_dist_max"],
                    shapes[n]["forcing"]["novel_final_dist_max"]) / shapes[n]["extent"]
                for n in names)
    single = [n for n in names if not n.startswith("Multi_Models")]
    split_note = ""
    if single and len(single) < len(names):
        r1 = (np.mean([shapes[n][best]["loo"] for n in single])
              / np.mean([shapes[n]["dmp_mean"]["loo"] for n in single]))
        multi = [n for n in names if n not in single]
        r2 = (np.mean([shapes[n][best]["loo"] for n in multi])
              / np.mean([shapes[n]["dmp_mean"]["loo"] for n in multi]))
        split_note = (
            f" Where the gain comes from: on the {len(single)} single-mode shapes the ratio is "
            f"{fmt(float(r1))}, on the {len(multi)} `Multi_Models` shapes (demonstrations "
            f"from different starts, whose mean is no demonstration) {fmt(float(r2))}: the "
            "similarity goal scaling aligns each demonstration in its start-goal frame, an "
            "average of raw trajectories cannot."
        )
    text = [
        f"`python {' '.join(run['cmd'])}` ({len(names)} shape{'s' * (len(names) != 1)}, "
        f"{fmt(run['elapsed_s'])} s). Every demonstration is reproduced from its own start to "
        "its own goal over its own duration (GMRDMP and the DMPs by their `execution_time`, "
        "the ProMP over the normalised phase conditioned on start and goal), evaluated at its "
        "own 1000 time stamps; RMSE in dataset units (mm), mean over the demonstrations, then "
        "over the shapes. Leave-one-out: trained on the other 6 demonstrations (the "
        "single-demonstration DMP: on each of the other 6 in turn); `all`: trained on all 7 "
        "(the single-demonstration DMP on the reproduced one itself).",
        f"Leave-one-out mean RMSE: forcing {fmt(d['mean_rmse_forcing_loo'])}, modulated "
        f"{fmt(d['mean_rmse_modulated_loo'])}; DMP of the mean "
        f"{fmt(d['mean_rmse_dmp_mean_loo'])}, ProMP {fmt(d['mean_rmse_promp_loo'])}, DMP of "
        f"one demonstration {fmt(d['mean_rmse_dmp_single_loo'])}. The best formulation "
        f"({best}) against the DMP of the mean: **{fmt(ratio)}**, "
        + word(ratio <= RATIO_TARGET, "within", "outside")
        + f" the target <= {RATIO_TARGET}; better on {wins} of {len(names)} shapes; against "
        f"the ProMP {fmt(d['ratios'][f'{best}_vs_promp_loo'])}, against the "
        f"single-demonstration DMP {fmt(d['ratios'][f'{best}_vs_dmp_single_loo'])}."
        + split_note,
        "Convergence: every forcing rollout (trained on all 7; from the 7 demonstration starts "
        "and 10 novel starts per shape, run until done) ends within 1 % of the shape's extent "
        "of its goal: " + word(bool(d["converged_within_1pct"]), "**yes**", "**no**")
        + f" (worst {fmt(100 * worst)} %).",
        *tables,
    ]
    figs = [_bar_figure(ctx, shapes)]
    text += [ctx.save(*figs[0])]
    repro = _reproductions(ctx, [n for n in FIGURE_SHAPES if n in shapes] or names[:1])
    text += ["Reproductions trained on all 7 (grey: the demonstrations; solid: forcing from "
             "each demonstration's start over its duration; dashed: modulated; dotted: forcing "
             "from novel starts; the star is the mean goal):", ctx.save(*repro)]
    return Section("2. LASA", "\n\n".join(text), [figs[0][1], repro[1]])


def _bar_figure(ctx: Context, shapes: dict[str, Any]) -> tuple[plt.Figure, str]:
    names = list(shapes)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(names) + 2), 3.8))
    w = 0.8 / len(METHODS)
    for i, m in enumerate(METHODS):
        ax.bar(x + (i - (len(METHODS) - 1) / 2) * w, [shapes[n][m]["loo"] for n in names], w,
               label=LABELS[m])
    ax.set_xticks(x, names, rotation=70, fontsize=7)
    ax.set_ylabel("leave-one-out RMSE [mm]")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title("LASA: leave-one-out RMSE per shape", fontsize=9)
    fig.tight_layout()
    return fig, "s2_lasa_rmse.png"


def _reproductions(ctx: Context, names: list[str]) -> tuple[plt.Figure, str]:
    from skills import GMRDMP

    lasa = lasa_module()
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.6), squeeze=False)
    for k, (ax, name) in enumerate(zip(axes[0], names)):
        ts, ys = lasa.load_shape(name)
        forcing = GMRDMP(**lasa.FORCING).imitate(ts, ys)
        modulated = GMRDMP(**lasa.MODULATED).imitate(ts, ys)
        for y in ys:
            ax.plot(y[:, 0], y[:, 1], color="0.75", lw=2)
        for i, (t, y) in enumerate(list(zip(ts, ys))[:3]):
            for prim, ls in ((forcing, "-"), (modulated, "--")):
                prim.configure(start=y[0], goal=y[-1], execution_time=float(t[-1]))
                out = prim.open_loop(run_t=float(t[-1]))[1]
                ax.plot(out[:, 0], out[:, 1], ls, color=f"C{i}", lw=1)
        goal = np.mean([y[-1] for y in ys], axis=0)
        forcing.execution_time_ = None
        for s in lasa.novel_starts(np.vstack(ys), 3, ctx.seed + 100 + k):
            forcing.configure(start=s, goal=goal)
            out = forcing.open_loop()[1]
            ax.plot(out[:, 0], out[:, 1], ":", color="k", lw=1)
            ax.plot(*s, "ko", ms=3)
        ax.plot(*goal, "k*", ms=9)
        ax.set_title(name, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    return fig, "s2_lasa_reproductions.png"
