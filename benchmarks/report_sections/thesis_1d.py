"""Section 1: the thesis's 1-D experiments (METHOD §7, thesis Fig. 5.3-5.17).

A motion from 0 to 8 (5 synthetic demonstrations, 2 s, 200 samples, seeded: a smooth
min-jerk reach with a back-and-forth bump, start and goal jittered by 0.2) is learned by
:class:`skills.GMRDMP`, then reproduced from new starts, to new goals (one opposite to the
learned motion), with two gain pairs, the four gamma schedules (nominal and far goal) and
with the goal changed online. Every number below is measured on these rollouts.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from benchmarks.report_sections.common import Context, Section, fmt, table, word
from skills import GMRDMP
from skills.plots import plot_primitive_gmr
from skills.schedule import Schedule

SCHEDULES = ("linear", "parabolic", "exponential", "second_order")
FORMS = ("modulated", "forcing")
K = 5  # GMM components
GOAL = 8.0
FAR_GOAL = 40.0


def demonstrations(seed: int, n_demos: int = 5, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """T (n,) s and Y (n_demos, n, 1): 0 -> 8 in 2 s with a bump, jittered (seeded)."""
    rng = np.random.default_rng(seed)
    T = np.linspace(0.0, 2.0, n)
    s = T / T[-1]
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    bump = np.sin(np.pi * s) ** 2 * np.sin(2 * np.pi * s)
    ys = []
    for _ in range(n_demos):
        x0, g = rng.normal(0.0, 0.2), GOAL + rng.normal(0.0, 0.2)
        ys.append(x0 + (g - x0) * blend + 1.5 * (1.0 + rng.normal(0.0, 0.1)) * bump)
    return T, np.stack(ys)[:, :, None]


@dataclass
class Rollout:
    """One 1-D rollout and its figures of merit (``tol``: 1 % of max(|g - x0|, 8))."""

    t: np.ndarray
    x: np.ndarray
    x0: float
    goal: float
    tau: float
    k_from: int = 0  # overshoot counted from this sample (an online goal change)

    @property
    def tol(self) -> float:
        return 0.01 * max(abs(self.goal - self.x0), GOAL)

    def err_at(self, phase: float) -> float:
        k = min(round(phase * self.tau / (self.t[1] - self.t[0])), len(self.x) - 1)
        return float(abs(self.x[k] - self.goal))

    @property
    def err_end(self) -> float:
        return float(abs(self.x[-1] - self.goal))

    @property
    def overshoot(self) -> float:
        """How far the rollout passes the goal (in the start -> goal direction), >= 0; after
        an online goal change, from the state at the change towards the new goal."""
        x = self.x[self.k_from:]
        d = np.sign(self.goal - x[0]) or 1.0
        return float(max(0.0, np.max(d * (x - self.goal))))

    @property
    def overshoot_final(self) -> float:
        """How far the rollout passes the goal after s = 1 (the final approach), >= 0."""
        k = min(round(self.tau / (self.t[1] - self.t[0])), len(self.x) - 1)
        x = self.x[k:]
        d = np.sign(self.goal - x[0]) or 1.0
        return float(max(0.0, np.max(d * (x - self.goal))))

    @property
    def settle_s(self) -> float:
        """First time from which the rollout stays within ``tol`` of the goal (inf: never)."""
        out = np.abs(self.x - self.goal) > self.tol
        if out[-1]:
            return float("inf")
        idx = np.nonzero(out)[0]
        return float(self.t[idx[-1] + 1]) if len(idx) else 0.0


def train(T: np.ndarray, Y: np.ndarray, seed: int, **kw: object) -> GMRDMP:
    return GMRDMP(n_components=K, random_state=seed, **kw).imitate(T, Y)  # type: ignore[arg-type]


def rollout(
    prim: GMRDMP, x0: float, goal: float, run_phase: float = 2.0,
    change: tuple[float, float] | None = None,
) -> Rollout:
    """Open loop for ``run_phase`` tau; ``change=(phase, new_goal)`` moves the goal online."""
    prim.configure(start=[x0], goal=[goal])
    dt = prim.dt_
    n = round(run_phase * prim.tau_ / dt)
    xs = [x0]
    final = goal
    k_change = round(change[0] * prim.tau_ / dt) if change is not None else 0
    for k in range(n):
        if change is not None and k == k_change:
            prim.set_goal([change[1]])
            final = change[1]
        xs.append(float(prim.step(dt=dt).pose[0]))
    return Rollout(dt * np.arange(n + 1), np.array(xs), x0, final, prim.tau_, k_change)


def reach_word(r: Rollout, phase: float = 1.0) -> str:
    return word(r.err_at(phase) <= r.tol, "reaches", "does not reach")


def _plot_rollouts(ax: plt.Axes, demos: np.ndarray, T: np.ndarray,
                   rolls: list[Rollout], labels: list[str], title: str) -> None:
    for y in demos:
        ax.plot(T, y[:, 0], color="0.75", lw=1)
    for r, lab in zip(rolls, labels):
        (line,) = ax.plot(r.t, r.x, lw=1.5, label=lab)
        ax.axhline(r.goal, color=line.get_color(), ls=":", lw=0.8)
    ax.axvline(rolls[0].tau, color="k", ls="--", lw=0.6)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7)


def section(ctx: Context) -> Section:
    seed = ctx.seed
    T, Y = demonstrations(seed)
    prims = {f: train(T, Y, seed, formulation=f) for f in FORMS}
    figs: list[str] = []
    parts: list[str] = [
        f"Five synthetic demonstrations (seed {seed}) of a motion from about 0 to {GOAL:g} in "
        f"2 s (200 samples), with a back-and-forth bump; K = {K}, Kp = 100, Kd = 20, "
        "parabolic gamma unless said otherwise. Rollouts run open loop for 2 tau (the dashed "
        "line is s = 1, the end of the thesis's N samples; dotted lines are the goals). "
        "\"Reaches\" below means within 1 % of max(|g - x0|, 8) of the goal at s = 1; "
        "overshoot is how far the rollout passes the goal at any time."
    ]

    # GMR figure
    prims["modulated"].configure(start=[0.0], goal=[GOAL])
    ctx.fig_dir.mkdir(parents=True, exist_ok=True)
    plot_primitive_gmr(prims["modulated"], ctx.fig_dir / "s1_gmr.png")
    figs.append("s1_gmr.png")
    parts.append(
        "**GMR** (thesis Fig. 5.3-5.6): the modulated formulation's training rows (phase, "
        "velocity), the Gaussians as 2-sigma ellipses and the GMR mean with its 2-sigma band."
        "\n\n![s1_gmr.png](figures/s1_gmr.png)"
    )

    # new starts, new goals (Fig. 5.8, 5.9)
    starts = [-4.0, -2.0, 2.0, 4.0]
    goals = [4.0, 12.0, 16.0, -8.0]
    rows = []
    res: dict[str, dict[str, list[Rollout]]] = {}
    for f in FORMS:
        res[f] = {
            "starts": [rollout(prims[f], x0, GOAL) for x0 in starts],
            "goals": [rollout(prims[f], 0.0, g) for g in goals],
        }
        for kind, rs in res[f].items():
            for r in rs:
                rows.append([f, kind[:-1], fmt(r.x0), fmt(r.goal), fmt(r.err_at(1.0)),
                             fmt(r.err_end), fmt(r.overshoot), fmt(r.settle_s)])
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for i, f in enumerate(FORMS):
        _plot_rollouts(axes[0, i], Y, T, res[f]["starts"], [f"x0={x:g}" for x in starts],
                       f"{f}: new starts, goal {GOAL:g} (Fig. 5.8)")
        _plot_rollouts(axes[1, i], Y, T, res[f]["goals"], [f"g={g:g}" for g in goals],
                       f"{f}: new goals from 0 (Fig. 5.9)")
    fig.tight_layout()
    parts.append("### New starts and new goals\n\n" + ctx.save(fig, "s1_starts_goals.png"))
    figs.append("s1_starts_goals.png")
    all_rs = [r for f in FORMS for rs in res[f].values() for r in rs]
    n_reach = sum(r.err_at(1.0) <= r.tol for r in all_rs)
    n_end = sum(r.err_end <= r.tol for r in all_rs)
    opp = {f: res[f]["goals"][-1] for f in FORMS}
    parts.append(
        f"{n_reach} of {len(all_rs)} rollouts are within tolerance of their goal at s = 1 and "
        f"{n_end} of {len(all_rs)} at 2 tau. To the opposite goal (-8, Fig. 5.9 left) the "
        f"modulated rollout {reach_word(opp['modulated'])} it at s = 1 (error "
        f"{fmt(opp['modulated'].err_at(1.0))}; it first moves "
        f"{fmt(max(0.0, float(opp['modulated'].x.max())))} the learned way) and the forcing "
        f"rollout {reach_word(opp['forcing'])} it (error {fmt(opp['forcing'].err_at(1.0))}, "
        f"{fmt(max(0.0, float(opp['forcing'].x.max())))} the learned way).\n\n"
        + table(["formulation", "case", "x0", "goal", "|err| at s=1", "|err| at 2 tau",
                 "overshoot", "settle [s]"], rows)
    )

    # gains (Fig. 5.10-5.11), at the learned goal and at a new one
    gains = [(100.0, 20.0), (20.0, 10.0)]
    gain_goals = [GOAL, 16.0]
    gprims = [train(T, Y, seed, kp=kp, kd=kd) for kp, kd in gains]
    grs = {g: [rollout(p, 0.0, g, run_phase=3.0) for p in gprims] for g in gain_goals}
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, g in zip(axes, gain_goals):
        _plot_rollouts(ax, Y, T, grs[g], [f"Kp/Kd = {kp:g}/{kd:g}" for kp, kd in gains],
                       f"gains, goal {g:g}, modulated, parabolic gamma (Fig. 5.10-5.11)")
    fig.tight_layout()
    parts.append("### Gain tuning\n\n" + ctx.save(fig, "s1_gains.png"))
    figs.append("s1_gains.png")
    g_rows = [[fmt(g), f"{kp:g}/{kd:g}", fmt(r.err_at(1.0)), reach_word(r), fmt(r.overshoot),
               fmt(r.overshoot_final), fmt(r.settle_s), fmt(r.settle_s / r.tau)]
              for g in gain_goals for (kp, kd), r in zip(gains, grs[g])]
    gain_text = []
    for g in gain_goals:
        hi, lo = grs[g]
        gain_text.append(
            f"To goal {g:g}, with Kp/Kd = 100/20 the rollout {reach_word(hi)} the goal by s = 1 "
            f"(error {fmt(hi.err_at(1.0))}; "
            + (("without overshoot" if hi.overshoot == 0 else
                f"overshooting by {fmt(hi.overshoot)}, within the tolerance")
               if hi.overshoot <= hi.tol else
               f"it passes the goal by {fmt(hi.overshoot)} mid-motion, final approach "
                   + word(hi.overshoot_final <= hi.tol, "without overshoot",
                          f"overshooting by {fmt(hi.overshoot_final)}"))
            + "); with 20/10 it "
            f"{reach_word(lo)} it (error {fmt(lo.err_at(1.0))}) and settles after "
            f"{fmt(lo.settle_s / lo.tau)} tau instead of {fmt(hi.settle_s / hi.tau)} tau"
            + word(lo.err_at(1.0) > lo.tol >= hi.err_at(1.0),
                   " - the thesis's \"does not converge in time\".", ".")
        )
    parts.append(
        " ".join(gain_text) + "\n\n"
        + table(["goal", "Kp/Kd", "|err| at s=1", "at s=1", "overshoot",
                 "overshoot after s=1", "settle [s]", "settle [tau]"], g_rows)
    )

    # gamma schedules (Fig. 5.12-5.15)
    parts.append(_schedules(ctx, T, Y, seed, figs))
    # online goal change (Fig. 5.16-5.17)
    parts.append(_online(ctx, T, Y, seed, figs))
    return Section("1. The thesis's experiments in 1-D (METHOD §7)", "\n\n".join(parts), figs)


def _schedules(ctx: Context, T: np.ndarray, Y: np.ndarray, seed: int, figs: list[str]) -> str:
    mean_demo = Y[:, :, 0].mean(axis=0)
    prims = {name: train(T, Y, seed, schedule=name) for name in SCHEDULES}
    nom = {n: rollout(p, float(mean_demo[0]), float(mean_demo[-1])) for n, p in prims.items()}
    far = {n: rollout(p, 0.0, FAR_GOAL) for n, p in prims.items()}
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    s = np.linspace(0, 1.2, 241)
    for n in SCHEDULES:
        sch = Schedule(n)
        axes[0].plot(s, [sch(v) for v in s], label=n)
        axes[1].plot(nom[n].t, nom[n].x, label=n)
        axes[2].plot(far[n].t, far[n].x, label=n)
    for y in Y:
        axes[1].plot(T, y[:, 0], color="0.75", lw=1, zorder=0)
    axes[0].set_xlabel("phase s")
    axes[0].set_title("gamma(s)", fontsize=9)
    axes[1].set_title("mean demonstration's start and goal", fontsize=9)
    axes[2].set_title(f"far goal {FAR_GOAL:g} (Fig. 5.15)", fontsize=9)
    axes[2].axhline(FAR_GOAL, color="k", ls=":", lw=0.8)
    for ax in axes[1:]:
        ax.axvline(nom["linear"].tau, color="k", ls="--", lw=0.6)
        ax.set_xlabel("time [s]")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    link = ctx.save(fig, "s1_schedules.png")
    figs.append("s1_schedules.png")
    k = len(T)
    rows = []
    for n in SCHEDULES:
        shape = float(np.sqrt(np.mean((nom[n].x[:k] - mean_demo) ** 2)))
        rows.append([n, fmt(shape), fmt(nom[n].err_at(1.0)), fmt(nom[n].overshoot),
                     fmt(nom[n].overshoot_final), fmt(far[n].err_at(1.0)), reach_word(far[n]),
                     fmt(far[n].settle_s)])
    lin = far["linear"]
    others = [far[n] for n in SCHEDULES if n != "linear"]
    failing = [n for n in SCHEDULES if far[n].err_at(1.0) > far[n].tol]
    best_shape = min(SCHEDULES, key=lambda n: float(np.mean((nom[n].x[:k] - mean_demo) ** 2)))
    if failing == ["linear"]:
        verdict = (f"As in the thesis's Fig. 5.15, only the linear schedule does not reach the far "
                   f"goal {FAR_GOAL:g} by s = 1 (error {fmt(lin.err_at(1.0))}, "
                   f"{fmt(100 * lin.err_at(1.0) / FAR_GOAL)} % of the distance; the others' "
                   f"largest is {fmt(max(r.err_at(1.0) for r in others))}).")
    elif not failing:
        verdict = (f"Unlike the thesis's Fig. 5.15, every schedule, the linear one included "
                   f"(error {fmt(lin.err_at(1.0))}), reaches the far goal {FAR_GOAL:g} by s = 1.")
    else:
        verdict = (f"Schedules that do not reach the far goal {FAR_GOAL:g} by s = 1: "
                   f"{', '.join(failing)} (linear error {fmt(lin.err_at(1.0))}).")
    all_end = all(r.err_end <= r.tol for r in [*nom.values(), *far.values()])
    return (
        "### The four gamma schedules\n\n" + link + "\n\n" + verdict
        + f" Closest to the demonstrations' shape (RMSE to the mean demonstration): {best_shape}"
        + word(best_shape == "parabolic", ", as in the thesis.",
               " (the thesis chose parabolic for keeping the shape).")
        + word(all_end, f" All {len(SCHEDULES)} schedules are within tolerance of both goals "
               "by 2 tau.", " Not every schedule is within tolerance of both goals by 2 tau.")
        + "\n\n" + table(["schedule", "RMSE to mean demo", "|err| at s=1", "overshoot",
                        "overshoot after s=1", "far goal |err| at s=1", "far goal at s=1",
                        "far settle [s]"], rows)
    )


def _online(ctx: Context, T: np.ndarray, Y: np.ndarray, seed: int, figs: list[str]) -> str:
    change_at = 0.5
    cases = [12.0, 4.0]
    res = {f: [rollout(train(T, Y, seed, formulation=f, schedule="exponential"), 0.0, GOAL,
                       change=(change_at, g)) for g in cases] for f in FORMS}
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, f in zip(axes, FORMS):
        _plot_rollouts(ax, Y, T, res[f], [f"8 -> {g:g}" for g in cases],
                       f"{f}, exponential gamma: goal changed at s = {change_at:g} "
                       "(Fig. 5.16-5.17)")
        ax.axvline(change_at * res[f][0].tau, color="r", ls="--", lw=0.6)
    fig.tight_layout()
    link = ctx.save(fig, "s1_online_goal.png")
    figs.append("s1_online_goal.png")
    def excursion(r: Rollout) -> float:
        """Largest distance from the new goal after first reaching it (within ``tol / 10``
        or crossing it) after the change; 0 if it is never reached."""
        d = r.x[r.k_from:] - r.goal
        reached = (np.abs(d) <= 0.1 * r.tol) | (np.sign(d) != np.sign(d[0]))
        if not reached.any():
            return 0.0
        return float(np.max(np.abs(d[int(np.argmax(reached)):])))

    rows = [[f, f"8 -> {r.goal:g}", fmt(r.x[r.k_from]), fmt(r.err_at(1.0)), reach_word(r),
             fmt(r.err_end), fmt(excursion(r)), fmt(r.settle_s)]
            for f in FORMS for r in res[f]]
    text = " ".join(
        f"With the {f} formulation (at {fmt(res[f][0].x[res[f][0].k_from])} when the goal "
        f"moves) the rollout {reach_word(res[f][0])} 12 (error {fmt(res[f][0].err_at(1.0))}) "
        f"and {reach_word(res[f][1])} 4 (error {fmt(res[f][1].err_at(1.0))}) by s = 1, "
        "straying from them, once within 0.1 % (a tenth of the tolerance), by at most "
        f"{fmt(excursion(res[f][0]))} and "
        f"{fmt(excursion(res[f][1]))}; at 2 tau the errors are {fmt(res[f][0].err_end)} and "
        f"{fmt(res[f][1].err_end)}." for f in FORMS)
    return ("### Online goal change\n\n" + link + f"\n\nThe goal moves from 8 to 12 and to 4 "
            f"at s = {change_at:g} (red dashed line). " + text + "\n\n" + table(
                ["formulation", "goal", "x at the change", "|err| at s=1", "at s=1",
                 "|err| at 2 tau", "largest deviation once within 0.1 %", "settle [s]"], rows))
