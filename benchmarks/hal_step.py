"""Speed of the simulated Baxter: one control step, and one full collision check.

Prints one JSON object::

    {"step_us_median": ..., "collision_check_us_median": ..., ...}

``step_us_median``: one :meth:`SimBaxter.step` with both arms under velocity control
(commands renewed every step, as a 100 Hz controller does), forward kinematics of both
grippers, grippers and world updated, no collision check; ``step_checked_us_median``: the
same in the pour world with the collision check of every step (collision_every 1), the
normal case of a run; ``set_velocities_us_median``: one ``set_joint_velocities`` with a
float64 (7,) array (the control loop's fast path). ``collision_check_us_median``:
one full check of every collision pair (arms, torso, head, pedestal, table) with
Pinocchio + coal, through coal's naive broad phase (all pairs of bounding boxes);
``collision_check_pairwise_us_median``: the same check pair by pair (Pinocchio's plain
``computeCollisions``), the peer, on the same configurations (answers asserted equal);
``collision_check_tree_us_median``: the same through coal's dynamic AABB tree (rebuilt
as the links move), the broad phase this project used before.
Targets (2-core machine): <= 30 us and <= 300 us.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import pinocchio as pin

from hal.sim import SimBaxter, SimBaxterConfig
from hal.sim.operator.scene import pour_world


def bench_step(n: int) -> list[float]:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    left, right = robot.arm("left"), robot.arm("right")
    rng = np.random.default_rng(0)
    commands = rng.uniform(-0.05, 0.05, size=(n, 2, 7))
    times = []
    for k in range(n):
        left.set_joint_velocities(commands[k, 0])
        right.set_joint_velocities(commands[k, 1])
        t0 = time.perf_counter()
        robot.step()
        times.append(time.perf_counter() - t0)
    return times


def bench_step_checked(n: int) -> tuple[list[float], list[float]]:
    robot = SimBaxter(scene=pour_world().draw(None))
    assert robot.collisions is not None
    left, right = robot.arm("left"), robot.arm("right")
    rng = np.random.default_rng(0)
    commands = rng.uniform(-0.05, 0.05, size=(n, 2, 7))
    times, sets = [], []
    for k in range(n):
        t0 = time.perf_counter()
        left.set_joint_velocities(commands[k, 0])
        t1 = time.perf_counter()
        right.set_joint_velocities(commands[k, 1])
        t2 = time.perf_counter()
        robot.step()
        times.append(time.perf_counter() - t2)
        sets.append(t1 - t0)
    return times, sets


def bench_collision(n: int) -> tuple[list[float], list[float], list[float], int]:
    robot = SimBaxter(scene=pour_world().draw(None))  # the table, the bottle, the glass held
    checker = robot.collisions
    assert checker is not None
    tree_data = checker.model.createData()
    tree_geom_data = pin.GeometryData(checker.geom)
    for k, active in enumerate(checker.geom_data.activeCollisionPairs):  # the same pairs
        if not active:
            tree_geom_data.deactivateCollisionPair(k)
    tree = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(
        checker.model, checker.geom, tree_geom_data
    )
    rng = np.random.default_rng(1)
    configs = []
    for _ in range(n):
        q = robot.q.copy()
        for arm in robot.arms.values():
            sl = robot.sim_arm(arm.name).sl
            q[sl] = np.clip(q[sl] + rng.normal(0.0, 0.05, 7), arm.lower, arm.upper)
        configs.append(q)
    broad, pairwise, trees = [], [], []
    for q in configs:
        t0 = time.perf_counter()
        a = checker.in_collision(q)
        t1 = time.perf_counter()
        b = checker.in_collision_pairwise(q)
        t2 = time.perf_counter()
        c = pin.computeCollisions(checker.model, tree_data, tree, q, True)
        t3 = time.perf_counter()
        assert a == b == bool(c)
        broad.append(t1 - t0)
        pairwise.append(t2 - t1)
        trees.append(t3 - t2)
    return broad, pairwise, trees, checker.n_pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--checks", type=int, default=3000)
    args = parser.parse_args()
    steps = bench_step(args.steps)
    checked, sets = bench_step_checked(args.steps)
    checks, pairwise, trees, n_pairs = bench_collision(args.checks)
    print(
        json.dumps(
            {
                "step_us_median": round(float(np.median(steps)) * 1e6, 2),
                "step_us_p90": round(float(np.percentile(steps, 90)) * 1e6, 2),
                "step_checked_us_median": round(float(np.median(checked)) * 1e6, 2),
                "step_checked_us_p90": round(float(np.percentile(checked, 90)) * 1e6, 2),
                "set_velocities_us_median": round(float(np.median(sets)) * 1e6, 3),
                "collision_check_us_median": round(float(np.median(checks)) * 1e6, 2),
                "collision_check_us_p90": round(float(np.percentile(checks, 90)) * 1e6, 2),
                "collision_check_pairwise_us_median": round(float(np.median(pairwise)) * 1e6, 2),
                "collision_check_tree_us_median": round(float(np.median(trees)) * 1e6, 2),
                "collision_pairs": n_pairs,
                "targets": {"step_us_median": 30, "collision_check_us_median": 300},
                "steps": args.steps,
                "checks": args.checks,
                "python": platform.python_version(),
            }
        )
    )


if __name__ == "__main__":
    main()
