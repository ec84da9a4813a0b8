"""Benchmark of the control loop: one tick (both arms: skill step, IK, sim step, checks,
MCAP logging) and the realtime factor of the whole pour job with full logging.

    python benchmarks/control_tick.py [--task tasks/pour.yaml] [--runs 3] [--set KEY=VALUE]

Prints JSON: ``tick_us_median``, ``tick_us_p90``, ``realtime_factor`` (simulated seconds
per wall second of the whole job, logging included), and the no-logging figures. When the
task's demonstrations are missing, synthetic ones (minimum-jerk) are used and the JSON
says so.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from orchestrator.control_loop import ControlLoop
from orchestrator.exceptions import TaskFileError
from orchestrator.logging.mcap_logger import McapLogger
from orchestrator.schema.loader import LoadedTask, load_task_file
from orchestrator.skill_runner import train_runners
from orchestrator.testing.synthetic_demos import write_pour_demos
from orchestrator.world_setup import build_robot

ROOT = Path(__file__).resolve().parents[1]


def _loaded(task: Path, overrides: list[str], scratch: Path) -> tuple[LoadedTask, bool]:
    try:
        return load_task_file(task, overrides), False
    except TaskFileError as err:
        if "no demonstration file matches" not in str(err):
            raise
    copy = scratch / task.name
    shutil.copy(task, copy)
    write_pour_demos(scratch / "demos")
    return load_task_file(copy, [*overrides, "models_dir=models"]), True


def one_run(loaded: LoadedTask, log: Path | None) -> tuple[list[float], float, float, bool]:
    """Tick times [s], simulated time [s], wall time [s], success of one run."""
    robot = build_robot(loaded.task.robot)
    loop = ControlLoop(loaded, robot, train_runners(loaded))
    logger = None
    if log is not None:
        cfg = loaded.task.logging
        logger = McapLogger(
            log,
            loop,
            {"task": loaded.task.name, "benchmark": True},
            cfg.telemetry_hz,
            cfg.links_hz,
            cfg.world_hz,
            cfg.flush_s,
            cfg.chunk_kib,
        )
    ticks: list[float] = []
    clock = time.perf_counter
    start = clock()
    while not loop.finished:
        t0 = clock()
        loop.tick()
        ticks.append(clock() - t0)
    wall = clock() - start
    if logger is not None:
        logger.close(loop.result(wall))
    return ticks, robot.time, wall, loop.machine.is_success


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", type=Path, default=ROOT / "tasks" / "pour.yaml")
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--set", dest="overrides", action="append", default=[])
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        loaded, synthetic = _loaded(args.task, args.overrides, scratch)
        one_run(loaded, None)  # warm-up: trains or loads the skills
        out: dict[str, object] = {"task": str(args.task), "synthetic_demos": synthetic}
        for label, log in (("", scratch / "bench.mcap"), ("_no_log", None)):
            ticks: list[float] = []
            sim = wall = 0.0
            ok = True
            for _ in range(args.runs):
                t, s, w, success = one_run(loaded, log)
                ticks += t
                sim, wall, ok = sim + s, wall + w, ok and success
            ticks.sort()
            out[f"tick_us_median{label}"] = round(statistics.median(ticks) * 1e6, 1)
            out[f"tick_us_p90{label}"] = round(ticks[int(0.9 * len(ticks))] * 1e6, 1)
            out[f"realtime_factor{label}"] = round(sim / wall, 1)
            out[f"success{label}"] = ok
        out["ticks_per_run"] = len(ticks) // args.runs
    print(json.dumps(out))


if __name__ == "__main__":
    main()
