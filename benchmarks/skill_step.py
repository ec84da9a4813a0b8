"""Cost of one control tick of a 6-D pose GMRDMP and of training it.

Usage: ``python benchmarks/skill_step.py``; prints JSON with ``step_us_median`` (one
``step(dt=0.01)`` of a pose7 skill: GMR query + spring-damper on position and geodesic
orientation, open loop) for both formulations, and ``train_s`` (median of 5 trainings on 14
synthetic demonstrations of 200 samples, K = 8). The peer, measured in the same run:
``dmp_step_us_median``, one ``step`` of ``movement_primitives.dmp.CartesianDMP`` (50
weights per dimension, its defaults otherwise: RK4 at ``int_dt = 0.001``) imitating one of
the same demonstrations, with ``ratio_step_vs_dmp`` = ours / peer.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hal.pose import from_rotvec
from skills import GMRDMP


def synthetic_pose_demos(n_demos: int = 14, n: int = 200, seed: int = 0):
    """14 reaching motions with a 90-degree turn about z, pose7, 50 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.02
    s = t / t[-1]
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    demos = []
    for _ in range(n_demos):
        p0 = rng.uniform(-0.1, 0.1, 3) + [0.6, -0.3, 0.2]
        p1 = rng.uniform(-0.05, 0.05, 3) + [0.7, 0.0, 0.0]
        pos = p0 + blend[:, None] * (p1 - p0)
        pos[:, 2] += 0.1 * np.sin(np.pi * s)
        rv = np.outer(blend, [0.0, 0.0, np.pi / 2]) + rng.normal(0, 0.05, 3)
        demos.append(np.hstack([pos, from_rotvec(rv)]))
    return t, np.stack(demos)


def median_us(fn, repeats: int, inner: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return float(np.median(times) * 1e6)


def compare_orientation(T: np.ndarray, Y: np.ndarray) -> dict[str, dict[str, float]]:
    """Geodesic vs the thesis's quaternion-component variant on the same data.

    ``demo_rot_rmse_rad``: orientation RMSE against each demonstration reproduced from its
    start to its goal; ``final_err_rad_<angle>``: final orientation error for a goal rotated
    by ``angle`` rad about z from the start (3.0 rad is near ``qw = 0``).
    """
    from hal.pose import conjugate, multiply, to_rotvec

    out: dict[str, dict[str, float]] = {}
    for variant in ("geodesic", "quaternion"):
        prim = GMRDMP(n_components=8, orientation=variant, random_state=0).imitate(T, Y)
        errs = []
        for y in Y:
            prim.configure(start=y[0], goal=y[-1])
            _, r = prim.open_loop(dt=0.02)
            d = to_rotvec(multiply(r[: len(y), 3:], conjugate(y[:, 3:])))
            errs.append(float(np.sqrt(np.mean(np.sum(d**2, axis=1)))))
        row = {"demo_rot_rmse_rad": float(np.mean(errs))}
        for angle in (0.5, 2.0, 3.0):
            goal = Y[0, -1].copy()
            goal[3:] = multiply(from_rotvec(np.array([0.0, 0.0, angle])), Y[0, 0, 3:])
            prim.configure(start=Y[0, 0], goal=goal)
            _, r = prim.open_loop(dt=0.01)
            row[f"final_err_rad_{angle}"] = float(
                np.linalg.norm(to_rotvec(multiply(goal[3:], conjugate(r[-1, 3:]))))
            )
        out[variant] = row
    return out


def dmp_step_us(T: np.ndarray, Y: np.ndarray) -> float:
    """One ``CartesianDMP.step`` (movement_primitives, scalar-first quaternions) [us]."""
    from movement_primitives.dmp import CartesianDMP

    y = np.hstack([Y[0, :, :3], Y[0, :, 6:7], Y[0, :, 3:6]])
    dmp = CartesianDMP(execution_time=float(T[-1]), dt=0.01, n_weights_per_dim=50)
    dmp.imitate(T, y)
    dmp.configure(start_y=y[0], goal_y=y[-1])
    state = [y[0].copy(), np.zeros(6)]

    def tick() -> None:
        if dmp.t > 0.9 * float(T[-1]):  # the same part of the motion as ours
            dmp.reset()
            state[:] = [y[0].copy(), np.zeros(6)]
        state[:] = dmp.step(state[0], state[1])

    return median_us(tick, repeats=20, inner=500)


def main() -> dict[str, float]:
    T, Y = synthetic_pose_demos()
    train = []
    for _ in range(5):
        t0 = time.perf_counter()
        prim = GMRDMP(n_components=8, random_state=0).imitate(T, Y)
        train.append(time.perf_counter() - t0)
    result: dict[str, float] = {"train_s": float(np.median(train))}
    for form in ("modulated", "forcing"):
        prim = GMRDMP(n_components=8, formulation=form, random_state=0).imitate(T, Y)
        prim.configure(start=Y[0, 0], goal=Y[0, -1])

        def tick(prim: GMRDMP = prim) -> None:
            if prim.phase > 0.9:  # stay in the part where the GMR is evaluated
                prim.reset()
            prim.step(dt=0.01)

        key = "step_us_median" if form == "modulated" else "step_us_median_forcing"
        result[key] = median_us(tick, repeats=50, inner=500)
    result["dmp_step_us_median"] = dmp_step_us(T, Y)
    result["ratio_step_vs_dmp"] = result["step_us_median"] / result["dmp_step_us_median"]
    result["orientation_comparison"] = compare_orientation(T, Y)  # type: ignore[assignment]
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
