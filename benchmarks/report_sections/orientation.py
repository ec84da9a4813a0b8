"""Section 3: geodesic orientation against the thesis's quaternion-component variant.

Both variants of :class:`skills.GMRDMP` (modulated formulation, K = 8) learn from the same
14 pose demonstrations (``benchmarks/skill_step.py``'s ``synthetic_pose_demos``: a reach
with a 90-degree turn about z, 50 Hz) and are rolled out from the same starts to the same
goals: the demonstrations' own, goals rotated ever further about z, and a start and goal
on either side of ``qw = 0`` (160 and 200 degrees about x: 40 degrees apart, but in the
``qw >= 0`` hemisphere the thesis's variant must go through the identity).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from benchmarks.report_sections.common import BENCH_DIR, Context, Section, fmt, table, word
from hal.pose import conjugate, from_rotvec, multiply, to_rotvec
from skills import GMRDMP

VARIANTS = ("geodesic", "quaternion")
ANGLES = (0.5, 1.5, 2.5, 3.0, 3.1)  # rad about z, goal relative to the start
TOL = 0.01  # rad


def pose_demos(seed: int) -> tuple[np.ndarray, np.ndarray]:
    spec = importlib.util.spec_from_file_location("_skill_step", BENCH_DIR / "skill_step.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    T, Y = mod.synthetic_pose_demos(seed=seed)
    return np.asarray(T), np.asarray(Y)


@dataclass
class OriRollout:
    t: np.ndarray
    q: np.ndarray  # (n, 4)
    goal: np.ndarray  # (4,)

    @property
    def err(self) -> np.ndarray:
        """(n,) rotation angle to the goal [rad]."""
        return np.linalg.norm(to_rotvec(multiply(self.goal[None], conjugate(self.q))), axis=1)

    @property
    def travelled(self) -> float:
        """Total rotation angle travelled [rad]."""
        d = to_rotvec(multiply(self.q[1:], conjugate(self.q[:-1])))
        return float(np.sum(np.linalg.norm(d, axis=1)))

    @property
    def settle_s(self) -> float:
        out = self.err > TOL
        if out[-1]:
            return float("inf")
        idx = np.nonzero(out)[0]
        return float(self.t[idx[-1] + 1]) if len(idx) else 0.0

    @property
    def norm_dev(self) -> float:
        return float(np.max(np.abs(np.linalg.norm(self.q, axis=1) - 1.0)))


def roll(prim: GMRDMP, start: np.ndarray, goal: np.ndarray) -> OriRollout:
    prim.configure(start=start, goal=goal)
    t, y = prim.open_loop(dt=0.01, run_t=2.5 * prim.tau_)
    return OriRollout(t, y[:, 3:], goal[3:] / np.linalg.norm(goal[3:]))


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(to_rotvec(multiply(a, conjugate(b)))))


def section(ctx: Context) -> Section:
    T, Y = pose_demos(ctx.seed)
    prims = {v: GMRDMP(n_components=8, orientation=v, random_state=ctx.seed).imitate(T, Y)
             for v in VARIANTS}
    forcing = {v: GMRDMP(n_components=8, orientation=v, formulation="forcing",
                         random_state=ctx.seed).imitate(T, Y) for v in VARIANTS}
    # 1. the demonstrations' own starts and goals
    demo_rmse = {}
    for v, p in [*prims.items(), *((f"{v}, forcing", f) for v, f in forcing.items())]:
        errs = []
        for y in Y:
            p.configure(start=y[0], goal=y[-1])
            rep = p.open_loop(dt=0.02)[1][: len(y), 3:]
            d = to_rotvec(multiply(rep, conjugate(y[: len(rep), 3:])))
            errs.append(float(np.sqrt(np.mean(np.sum(d**2, axis=1)))))
        demo_rmse[v] = float(np.mean(errs))
    # 2. goals rotated about z; 3. across qw = 0
    cases: list[tuple[str, np.ndarray, np.ndarray]] = []
    for a in ANGLES:
        goal = Y[0, -1].copy()
        goal[3:] = multiply(from_rotvec(np.array([0.0, 0.0, a])), Y[0, 0, 3:])
        cases.append((f"z +{a:g} rad", Y[0, 0], goal))
    start = Y[0, 0].copy()
    start[3:] = from_rotvec(np.array([np.radians(160.0), 0.0, 0.0]))
    goal = Y[0, -1].copy()
    goal[3:] = from_rotvec(np.array([np.radians(200.0), 0.0, 0.0]))
    cases.append(("x 160 -> 200 deg (across qw = 0)", start, goal))
    res = {v: [roll(prims[v], s, g) for _, s, g in cases] for v in VARIANTS}
    rows = []
    for i, (name, s, g) in enumerate(cases):
        geo = angle_between(g[3:], s[3:])
        for v in VARIANTS:
            r = res[v][i]
            rows.append([name, v, fmt(geo), fmt(float(r.err[-1])), fmt(r.travelled),
                         fmt(r.travelled / geo), fmt(r.settle_s), fmt(r.norm_dev)])
    figs = [_figure(ctx, cases, res)]
    q_cross, g_cross = res["quaternion"][-1], res["geodesic"][-1]
    geo_cross = angle_between(cases[-1][2][3:], cases[-1][1][3:])
    far_q = res["quaternion"][len(ANGLES) - 1]
    far_g = res["geodesic"][len(ANGLES) - 1]
    text = [
        f"Same data for both: 14 pose demonstrations (seed {ctx.seed}), modulated formulation, "
        "K = 8, rollouts of 2.5 tau at 100 Hz. Rotation RMSE against the demonstrations "
        f"reproduced from their own starts to their goals: geodesic "
        f"{fmt(demo_rmse['geodesic'])} rad, quaternion-component {fmt(demo_rmse['quaternion'])} "
        f"rad; with the forcing formulation {fmt(demo_rmse['geodesic, forcing'])} and "
        f"{fmt(demo_rmse['quaternion, forcing'])} rad: on these demonstrations the "
        + word(abs(demo_rmse["geodesic"] - demo_rmse["quaternion"])
               < abs(demo_rmse["geodesic"] - demo_rmse["geodesic, forcing"]),
               "formulation matters more than the orientation variant",
               "orientation variant matters more than the formulation")
        + f" (variants {fmt(abs(demo_rmse['geodesic'] - demo_rmse['quaternion']))} rad apart, "
        f"formulations {fmt(abs(demo_rmse['geodesic'] - demo_rmse['geodesic, forcing']))} "
        "rad).",
        f"Across qw = 0 (start and goal {fmt(np.degrees(geo_cross))} degrees apart): the "
        f"geodesic variant travels {fmt(np.degrees(g_cross.travelled))} degrees and "
        + word(g_cross.err[-1] <= TOL, "reaches", "does not reach")
        + f" the goal (final error {fmt(float(g_cross.err[-1]))} rad); the thesis's variant "
        f"travels {fmt(np.degrees(q_cross.travelled))} degrees "
        + word(q_cross.travelled > 1.5 * g_cross.travelled,
               f"({fmt(q_cross.travelled / g_cross.travelled)} times as far: in the qw >= 0 "
               "hemisphere it goes the long way, through the identity)",
               "(about as far)")
        + " and " + word(q_cross.err[-1] <= TOL, "reaches", "does not reach")
        + f" it (final error {fmt(float(q_cross.err[-1]))} rad, "
        f"settling after {fmt(q_cross.settle_s)} s against {fmt(g_cross.settle_s)} s).",
        f"For a goal {ANGLES[-1]:g} rad about z from the start, the final errors are "
        f"{fmt(float(far_g.err[-1]))} (geodesic) and {fmt(float(far_q.err[-1]))} rad "
        "(quaternion-component). Both keep unit quaternions (largest norm deviation "
        f"{fmt(max(r.norm_dev for v in VARIANTS for r in res[v]))}).",
        table(["case", "variant", "start-goal angle [rad]", "final error [rad]",
               "travelled [rad]", "travelled / angle", "settle [s]", "max | |q| - 1 |"], rows),
        ctx.save(*figs[0]),
    ]
    return Section("3. Orientation: geodesic vs the thesis's quaternion components",
                   "\n\n".join(text), [figs[0][1]])


def _figure(ctx: Context, cases: list[tuple[str, np.ndarray, np.ndarray]],
            res: dict[str, list[OriRollout]]) -> tuple[plt.Figure, str]:
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for i, (name, _, _) in enumerate(cases):
        for v, ls in zip(VARIANTS, ("-", "--")):
            r = res[v][i]
            axes[0 if i < len(ANGLES) else 1].plot(r.t, r.err, ls, color=f"C{i}",
                                                   label=f"{name}, {v}")
    for v, ls in zip(VARIANTS, ("-", "--")):
        r = res[v][-1]
        axes[2].plot(r.t, r.q[:, 3], ls, label=f"qw, {v}")
        axes[2].plot(r.t, r.q[:, 0], ls, label=f"qx, {v}")
    axes[0].set_title("angle to goal, goals rotated about z (solid geodesic)", fontsize=9)
    axes[1].set_title("angle to goal, across qw = 0", fontsize=9)
    axes[2].set_title("across qw = 0: quaternion components", fontsize=9)
    for ax in axes:
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=6)
    axes[0].set_ylabel("rad")
    fig.tight_layout()
    return fig, "s3_orientation.png"
