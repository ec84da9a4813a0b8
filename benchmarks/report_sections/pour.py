"""Section 5: the pour job (METHOD §9) on the simulated Baxter, through the orchestrator.

``tasks/pour.yaml`` is loaded and run programmatically (:func:`orchestrator.session.run_task`,
what ``run-task`` calls) with the skills trained from the shipped demonstrations into a
temporary models folder (``--set models_dir=...``), its MCAP log read back with
:func:`orchestrator.logging.log_reader.read_log` (what ``task-log`` uses) and drawn with
:func:`orchestrator.logging.plots.plot_run` (``task-log plot``). Then: four right-arm starts
on one bottle, four bottle positions (two of each with ``--quick``), and the success rate
and spill over N seeded worlds.
"""

from __future__ import annotations

import tempfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from benchmarks.report_sections.common import REPO, Context, Section, fmt, table, word

TASK = REPO / "tasks" / "pour.yaml"
#: right-arm start offsets [rad] from the simulator's default (tried in order, first 4 kept)
START_OFFSETS = (
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (-0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 0.2, 0.0, -0.3, 0.0, 0.2, 0.0),
    (0.0, -0.15, 0.2, 0.1, 0.0, 0.0, 0.0),
    (0.15, 0.1, -0.2, -0.2, 0.0, 0.0, 0.0),
)
SPILL_MAX_FRACTION = 0.05  # the task file's spill check / issue 5


@dataclass
class Run:
    result: Any  # orchestrator.control_loop.RunResult
    log: Any | None  # orchestrator.logging.log_reader.RunLog
    label: str

    def figure(self, name: str) -> float:
        """A check's figure of the run (``poured_ml``, ``spilled_ml``; NaN when that check
        did not run)."""
        value = self.result.figures.get(name)
        return float(value) if isinstance(value, (int, float)) else float("nan")

    def left_in(self, container: str) -> float:
        """What ``container`` held at the end, ml (the log's last ``/world/liquid``)."""
        liquid = self.log.topic("/world/liquid") if self.log is not None else []
        if not liquid:
            return float("nan")
        return float(liquid[-1].data["liquid_ml"].get(container, float("nan")))

    def path(self, state: str | None = None) -> np.ndarray:
        """(n, 3) right gripper positions [m], optionally during ``state`` only."""
        assert self.log is not None
        poses = self.log.topic("/robot/right/ee_pose")
        p = np.array([[m.data["pose"]["position"][k] for k in "xyz"] for m in poses])
        if state is None:
            return p
        status = self.log.topic("/task/status")
        names = np.array([m.data.get("state", "") for m in status])
        n = min(len(names), len(p))
        return p[:n][names[:n] == state]

    def start_distance(self, state: str) -> float:
        """Measured gripper position to the state's goal position on entering it [m]."""
        assert self.log is not None
        goal = next((t["goal"] for t in self.log.transitions if t["source"] == state), None)
        p = self.path(state)
        if goal is None or not len(p):
            return float("nan")
        return float(np.linalg.norm(p[0] - np.asarray(goal[:3])))

    def final_distance(self, state: str) -> float:
        """Measured gripper position to the state's goal position on leaving it [m]."""
        assert self.log is not None
        goal = next((t["goal"] for t in self.log.transitions if t["source"] == state), None)
        p = self.path(state)
        if goal is None or not len(p):
            return float("nan")
        return float(np.linalg.norm(p[-1] - np.asarray(goal[:3])))


class PourRunner:
    """Runs tasks/pour.yaml with overrides; skills cached in a temporary folder."""

    def __init__(self, scratch: Path) -> None:
        self.scratch = scratch
        self.models = scratch / "models"
        self.n = 0

    def run(self, overrides: list[str], seed: int | None = None, log: bool = True,
            label: str = "") -> Run:
        from orchestrator.logging.log_reader import read_log
        from orchestrator.schema.loader import load_task_file
        from orchestrator.session import run_task

        loaded = load_task_file(TASK, [f"models_dir={self.models}", *overrides])
        self.n += 1
        path = self.scratch / f"run{self.n}.mcap" if log else None
        result, written = run_task(loaded, seed=seed, log_path=path if log else "",
                                   argv=["run-task", "tasks/pour.yaml"])
        return Run(result, read_log(written) if written else None, label)


def not_measured(reason: str) -> Section:
    return Section(
        "5. The pour job (METHOD §9)",
        f"**Not yet measured**: {reason}. The section needs "
        "`orchestrator.session.run_task(load_task_file(path, overrides), seed=, log_path=)` and "
        "`orchestrator.logging.log_reader.read_log(path)`.",
        status="skipped",
    )


def section(ctx: Context) -> Section:
    try:
        from hal.sim.sim_baxter import RIGHT_START
        from orchestrator.logging.plots import plot_run
        from orchestrator.world_setup import draw_scene
    except ImportError as err:
        return not_measured(f"the orchestrator cannot be imported ({err})")
    if not any((TASK.parent / "demos").glob("*/*.mcap")):
        return not_measured("tasks/demos holds no demonstrations")
    with tempfile.TemporaryDirectory() as tmp:
        runner = PourRunner(Path(tmp))
        nominal = runner.run([], label="nominal")
        ctx.fig_dir.mkdir(parents=True, exist_ok=True)
        assert nominal.log is not None
        plot_run(nominal.log, ctx.fig_dir / "s5_pour_run.png")
        n_cases = 2 if ctx.quick else 4
        starts = _starts(runner, RIGHT_START, n_cases)
        bottles = _bottles(runner, n_cases)
        n_seeds = 2 if ctx.quick else 40
        seeds = range(ctx.seed, ctx.seed + n_seeds)
        sweep = [runner.run([], seed=s, log=False, label=str(s)) for s in seeds]
        loaded = _loaded()
        draws = [draw_scene(loaded, s) for s in seeds]
    figs = ["s5_pour_run.png"]
    parts = [_nominal_text(nominal), "![s5_pour_run.png](figures/s5_pour_run.png)"]
    fig = _paths_figure(starts, bottles)
    parts += [_convergence_text(starts, bottles), ctx.save(fig, "s5_starts_bottles.png")]
    figs.append("s5_starts_bottles.png")
    text, fig = _sweep(sweep, draws, _volume_ml(nominal))
    parts += [text, ctx.save(fig, "s5_seeds.png")]
    figs.append("s5_seeds.png")
    return Section("5. The pour job (METHOD §9)", "\n\n".join(parts), figs)


def _loaded() -> Any:
    from orchestrator.schema.loader import load_task_file

    return load_task_file(TASK, check_world=False)


def _volume_ml(run: Run) -> float:
    """All the liquid of ``run``'s world (the spill check's reference), ml: the world
    figure ``liquid_ml`` of its log's ``/world/liquid``."""
    liquid = run.log.topic("/world/liquid") if run.log is not None else []
    return float(liquid[0].data["figures"]["liquid_ml"]) if liquid else float("nan")


def _starts(runner: PourRunner, q0: tuple[float, ...], n: int) -> list[Run]:
    from orchestrator.exceptions import OrchestratorError

    runs: list[Run] = []
    for dq in START_OFFSETS:
        q = np.round(np.asarray(q0) + np.asarray(dq), 4).tolist()
        try:
            runs.append(runner.run([f"robot.initial.right={q}"], label=f"q_right + {list(dq)}"))
        except OrchestratorError:  # outside the joint limits or in collision: next offset
            continue
        if len(runs) == n:
            break
    return runs


def _bottles(runner: PourRunner, n: int) -> list[Run]:
    bottle = _loaded().task.scene.objects["bottle"]
    assert bottle.xy is not None
    x, y = bottle.xy
    dx, dy = (0.8 * r for r in bottle.range.position[:2])
    return [runner.run([f"scene.objects.bottle.xy=[{x + sx * dx:.3f}, {y + sy * dy:.3f}]"],
                       label=f"bottle ({x + sx * dx:.2f}, {y + sy * dy:.2f})")
            for sx, sy in ((-1, -1), (1, 1), (1, -1), (-1, 1))[:n]]


def _nominal_text(run: Run) -> str:
    r = run.result
    poured, spilled = run.figure("poured_ml"), run.figure("spilled_ml")
    left = run.left_in("bottle")
    trans = run.log.transitions if run.log is not None else []
    rows = [[t["source"], fmt(t["time_in_state"]), t["outcome"],
             fmt(1000 * run.final_distance(t["source"]))] for t in trans]
    return (
        "The nominal world of `tasks/pour.yaml` (bottle at its default position, glass not "
        "moved), skills trained from the shipped demonstrations, run by "
        "`orchestrator.session.run_task` and drawn from its MCAP log by `task-log plot`'s "
        f"function: outcome **{r.outcome}** ({r.reason}) after {fmt(r.time)} s of robot time "
        f"({fmt(r.wall_s)} s wall), states {' -> '.join(r.states)}; poured "
        f"{fmt(poured)} ml, spilled {fmt(spilled)} ml, {fmt(left)} ml left "
        "in the bottle (thesis Fig. 6.13-6.14: the whole job in 3-D and over time).\n\n"
        + table(["outcome", "reason", "robot time [s]", "wall time [s]", "poured [ml]",
                 "spilled [ml]", "left in the bottle [ml]"],
                [[r.outcome, r.reason, fmt(r.time), fmt(r.wall_s), fmt(poured),
                  fmt(spilled), fmt(left)]])
        + "\n\n"
        + table(["state", "time in state [s]", "outcome", "gripper to goal on exit [mm]"],
                rows)
    )


def _paths_figure(starts: list[Run], bottles: list[Run]) -> plt.Figure:
    fig = plt.figure(figsize=(12, 5))
    for col, (runs, title) in enumerate(((starts, f"{len(starts)} starts, one bottle"),
                                         (bottles, f"{len(bottles)} bottle positions"))):
        ax = fig.add_subplot(1, 2, col + 1, projection="3d")
        for i, run in enumerate(runs):
            p = run.path("grasp_bottle")
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=f"C{i}", lw=1.2, label=run.label)
            ax.plot(*p[0], "o", color=f"C{i}", ms=4)
            assert run.log is not None
            goal = next((t["goal"] for t in run.log.transitions
                         if t["source"] == "grasp_bottle"), None)
            if goal is not None:
                ax.plot(goal[0], goal[1], goal[2], "*", color=f"C{i}", ms=10)
        ax.set_title(f"grasp_bottle: {title} (star: grasp goal)", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    return fig


def _convergence_text(starts: list[Run], bottles: list[Run]) -> str:
    rows = []
    for kind, runs in (("start", starts), ("bottle", bottles)):
        for run in runs:
            r = run.result
            rows.append([kind, run.label, r.outcome,
                         fmt(1000 * run.start_distance("grasp_bottle")),
                         fmt(1000 * run.final_distance("grasp_bottle")),
                         fmt(r.time), fmt(run.figure("spilled_ml"))])
    runs = [*starts, *bottles]
    ok_s = sum(run.result.success for run in starts)
    ok_b = sum(run.result.success for run in bottles)
    first = [run.start_distance("grasp_bottle") for run in runs]
    last = [run.final_distance("grasp_bottle") for run in runs]
    spread = max(last) - min(last)
    return (
        f"{len(starts)} right-arm starts on one bottle (thesis Fig. 6.15) and {len(bottles)} "
        "bottle positions at "
        f"80 % of the file's range (Fig. 6.16): {ok_s} of {len(starts)} and {ok_b} of "
        f"{len(bottles)} jobs succeed. The grasps start {fmt(1000 * min(first))} to "
        f"{fmt(1000 * max(first))} mm from their goal and end within "
        f"{fmt(1000 * max(last))} mm of it (measured gripper position on leaving "
        "grasp_bottle)"
        + word(spread < 1e-6, f", the same residual in all {len(runs)} (spread "
               f"{fmt(1e6 * spread)} um, whatever the start distance).",
               f" (spread {fmt(1000 * spread)} mm).")
        + "\n\n"
        + table(["case", "variation", "outcome", "grasp distance at start [mm]",
                 "grasp distance on exit [mm]", "job time [s]", "spilled [ml]"], rows)
    )


def _sweep(runs: list[Run], draws: list[Any], volume_ml: float) -> tuple[str, plt.Figure]:
    n = len(runs)
    limit = SPILL_MAX_FRACTION * volume_ml
    spill = np.array([r.figure("spilled_ml") for r in runs])
    poured = np.array([r.figure("poured_ml") for r in runs])
    ok = [bool(r.result.success and s <= limit) for r, s in zip(runs, spill.tolist())]
    outcomes = Counter(
        "success" if k else f"{r.result.outcome}: {r.result.reason}" for r, k in zip(runs, ok)
    )
    times = np.array([r.result.time for r in runs])
    wall = np.array([r.result.wall_s for r in runs])
    rate = sum(ok) / n
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    xy = np.array([d.poses["bottle"][:2, 3] for d in draws])
    sc = axes[0].scatter(xy[:, 0], xy[:, 1], c=spill, cmap="viridis", s=40, vmin=0.0,
                         vmax=max(limit, float(np.nanmax(spill))),
                         edgecolors=["k" if k else "r" for k in ok])
    fig.colorbar(sc, ax=axes[0], label=f"spilled [ml] (scale up to the {fmt(limit)} ml allowed)")
    axes[0].set_xlabel("bottle x [m]")
    axes[0].set_ylabel("bottle y [m]")
    axes[0].set_title("seeded worlds: bottle position, spill (red edge: failed)", fontsize=9)
    lo, hi = float(np.nanmin(poured)), float(np.nanmax(poured))
    mid, half = (lo + hi) / 2, max((hi - lo) / 2 * 1.1, 1.0)  # at least 2 ml wide
    axes[1].hist(poured, bins=15, range=(mid - half, mid + half), color="tab:blue")
    axes[1].ticklabel_format(axis="x", useOffset=False)
    axes[1].set_xlabel("poured into the glass [ml]")
    axes[1].set_ylabel("runs")
    axes[1].set_title(f"poured over {n} seeds (range {fmt(hi - lo)} ml)", fontsize=9)
    fig.tight_layout()
    objects = _loaded().task.scene.objects
    bx, by = (100 * r for r in objects["bottle"].range.position[:2])
    gx, gy, gz = (100 * r for r in (*objects["glass"].range.position, 0.0, 0.0, 0.0)[:3])
    text = (
        f"Over {n} seeded worlds (seeds {runs[0].label}..{runs[-1].label}, drawn from the task "
        f"file's ranges: bottle within +-{fmt(bx)} cm in x and +-{fmt(by)} cm in y, glass "
        f"within +-{fmt(gx)}, +-{fmt(gy)}, +-{fmt(gz)} cm): success rate "
        f"**{fmt(100 * rate)} %** ({sum(ok)} of {n}; success = the job's success outcome and at "
        f"most {fmt(100 * SPILL_MAX_FRACTION)} % spilled), "
        + word(rate >= 0.95, "meeting", "missing")
        + " issue 5's 95 %. Spill: mean "
        f"{fmt(float(np.nanmean(spill)))} ml, max {fmt(float(np.nanmax(spill)))} ml; poured: "
        f"mean {fmt(float(np.nanmean(poured)))} ml, min {fmt(lo)} ml; job time "
        f"{fmt(float(times.min()))}-{fmt(float(times.max()))} s of robot time, "
        f"{fmt(float(wall.mean()))} s wall per run without a log.\n\n"
        + table(["outcome", "runs"], outcomes.most_common())
    )
    return text, fig
