"""Section 2: LASA handwriting shapes, forcing vs modulated vs a single-demonstration DMP.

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

RATIO_TARGET = 0.75  # benchmarks/lasa.py: ratio_forcing_vs_dmp target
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
    rows = []
    for n in names:
        s = shapes[n]
        worst = max(s["forcing"]["final_dist_max"], s["forcing"]["novel_final_dist_max"])
        rows.append([
            n, fmt(s["forcing"]["rmse"]), fmt(s["forcing"]["rmse_loo"]),
            fmt(s["modulated"]["rmse"]), fmt(s["dmp"]["rmse"]), fmt(s["dmp"]["rmse_self"]),
            fmt(s["forcing"]["rmse"] / s["dmp"]["rmse"]), fmt(100 * worst / s["extent"]),
            fmt(100 * s["dmp"]["novel_final_dist_max"] / s["extent"]),
        ])
    ratio = d["ratio_forcing_vs_dmp"]
    rows.append([
        "**mean**", fmt(d["mean_rmse_forcing"]), fmt(d["mean_rmse_forcing_loo"]),
        fmt(d["mean_rmse_modulated"]), fmt(d["mean_rmse_dmp"]), fmt(d["mean_rmse_dmp_self"]),
        f"**{fmt(ratio)}**", "", "",
    ])
    better = sum(shapes[n]["forcing"]["rmse"] < shapes[n]["dmp"]["rmse"] for n in names)
    better_loo = sum(shapes[n]["forcing"]["rmse_loo"] < shapes[n]["dmp"]["rmse"] for n in names)
    mod_worse = sum(shapes[n]["modulated"]["rmse"] > shapes[n]["forcing"]["rmse"] for n in names)
    text = [
        f"`python {' '.join(run['cmd'])}` ({len(names)} shape{'s' * (len(names) != 1)}, "
        f"{fmt(run['elapsed_s'])} s). "
        "GMRDMP learns from all 7 demonstrations of a shape and reproduces each from its start "
        "to its goal; the DMP (`movement_primitives`, 50 weights per dimension) learns from one "
        "demonstration and is scored on the other six (its score on its own training "
        "demonstration is the `DMP self` column). RMSE in dataset units (mm).",
        f"Mean RMSE: forcing {fmt(d['mean_rmse_forcing'])} (leave-one-out "
        f"{fmt(d['mean_rmse_forcing_loo'])}), modulated {fmt(d['mean_rmse_modulated'])}, DMP "
        f"{fmt(d['mean_rmse_dmp'])}: ratio forcing/DMP **{fmt(ratio)}** (leave-one-out "
        f"{fmt(d['ratio_forcing_loo_vs_dmp'])}, modulated/DMP {fmt(d['ratio_modulated_vs_dmp'])}), "
        + word(ratio <= RATIO_TARGET, "within", "outside")
        + f" the target <= {RATIO_TARGET}. The forcing formulation is better than the DMP on "
        f"{better} of {len(names)} shapes ({better_loo} leave-one-out); the thesis's modulated "
        f"formulation is worse than the forcing one on {mod_worse} of {len(names)}.",
        "Convergence: every forcing rollout (7 demonstration starts and 10 novel starts per "
        "shape) ends within 1 % of the shape's extent of its goal: "
        + word(bool(d["converged_within_1pct"]), "**yes**", "**no**")
        + f" (worst {fmt(max(float(r[7]) for r in rows[:-1]))} %). GMRDMP rollouts stop when "
        "the primitive reports done (phase over, within 0.1 % of the extent of the goal and "
        "nearly still; at most 5 tau), so a final distance at 0.1 % is that stopping rule, "
        "not a floor of the method; the DMP runs its fixed duration.",
        table(["shape", "forcing", "forcing LOO", "modulated", "DMP", "DMP self",
               "forcing/DMP", "forcing worst final dist [% extent]",
               "DMP novel final dist [% extent]"], rows),
    ]
    figs = [_bar_figure(ctx, shapes), _convergence_figure(ctx, shapes)]
    text += [ctx.save(*figs[0]), ctx.save(*figs[1])]
    repro = _reproductions(ctx, [n for n in FIGURE_SHAPES if n in shapes] or names[:1])
    text += ["Reproductions (grey: the 7 demonstrations; solid: forcing from each "
             "demonstration's start; dashed: modulated; dotted: forcing from novel starts; "
             "the star is the goal):", ctx.save(*repro)]
    return Section("2. LASA", "\n\n".join(text), [figs[0][1], figs[1][1], repro[1]])


def _bar_figure(ctx: Context, shapes: dict[str, Any]) -> tuple[plt.Figure, str]:
    names = list(shapes)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.4 * len(names) + 2), 3.8))
    series = [("forcing", "rmse"), ("forcing", "rmse_loo"), ("modulated", "rmse"),
              ("dmp", "rmse")]
    w = 0.8 / len(series)
    for i, (k, sub) in enumerate(series):
        ax.bar(x + (i - 1.5) * w, [shapes[n][k][sub] for n in names], w,
               label=k + (" LOO" if sub == "rmse_loo" else ""))
    ax.set_xticks(x, names, rotation=70, fontsize=7)
    ax.set_ylabel("RMSE [mm]")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title("LASA: RMSE per shape", fontsize=9)
    fig.tight_layout()
    return fig, "s2_lasa_rmse.png"


def _convergence_figure(ctx: Context, shapes: dict[str, Any]) -> tuple[plt.Figure, str]:
    names = list(shapes)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.4 * len(names) + 2), 3.5))
    for k, sub, mk in (("forcing", "final_dist_max", "o"), ("forcing", "novel_final_dist_max",
                       "s"), ("modulated", "novel_final_dist_max", "^"),
                       ("dmp", "novel_final_dist_max", "x")):
        ax.plot(x, [100 * shapes[n][k][sub] / shapes[n]["extent"] for n in names], mk,
                label=f"{k} {'novel starts' if 'novel' in sub else 'demo starts'}")
    ax.axhline(1.0, color="r", ls="--", lw=0.8, label="1 % of extent")
    ax.set_yscale("log")
    ax.set_xticks(x, names, rotation=70, fontsize=7)
    ax.set_ylabel("worst final distance [% extent]")
    ax.legend(fontsize=7)
    ax.set_title("LASA: convergence to the goal", fontsize=9)
    fig.tight_layout()
    return fig, "s2_lasa_convergence.png"


def _reproductions(ctx: Context, names: list[str]) -> tuple[plt.Figure, str]:
    from skills import GMRDMP

    lasa = lasa_module()
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.6), squeeze=False)
    for k, (ax, name) in enumerate(zip(axes[0], names)):
        T, Y = lasa.load_shape(name)
        forcing = GMRDMP(**lasa.FORCING).imitate(T, Y)
        modulated = GMRDMP(**lasa.MODULATED).imitate(T, Y)
        for y in Y:
            ax.plot(y[:, 0], y[:, 1], color="0.75", lw=2)
        for i, y in enumerate(Y[:3]):
            for prim, ls in ((forcing, "-"), (modulated, "--")):
                prim.configure(start=y[0], goal=y[-1])
                out = prim.open_loop()[1]
                ax.plot(out[:, 0], out[:, 1], ls, color=f"C{i}", lw=1)
        goal = Y[:, -1].mean(axis=0)
        for s in lasa.novel_starts(Y, 3, ctx.seed + 100 + k):
            forcing.configure(start=s, goal=goal)
            out = forcing.open_loop()[1]
            ax.plot(out[:, 0], out[:, 1], ":", color="k", lw=1)
            ax.plot(*s, "ko", ms=3)
        ax.plot(*goal, "k*", ms=9)
        ax.set_title(name, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    return fig, "s2_lasa_reproductions.png"
