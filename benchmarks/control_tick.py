"""Benchmark of the control loop: one tick (both arms: skill step, IK, sim step, checks,
MCAP logging) and the realtime factor of the whole pour job with full logging.

    python benchmarks/control_tick.py [--task tasks/pour.yaml] [--runs 9] [--set KEY=VALUE]
                                      [--compression zstd|lz4|none]

Prints JSON: ``tick_us_median``, ``tick_us_p90``, ``realtime_factor`` (simulated seconds
per wall second of the whole job, logging included: from the control loop's construction
(the skills prepared for the control period), the logger's start, which forks the writer
process, to its close, which waits for the finished file; the median of the
runs, each in ``realtime_factor_runs``, so that one run slowed by another process on a
shared machine does not decide it; ``realtime_factor_aggregate`` is all runs' simulated
time over all their wall time, ``realtime_factor_min`` the slowest run), the same with
the in-process writer (``_inline``, the
runs interleaved with the others; ``realtime_factor_ratio`` is process over inline) and
the no-logging figures, and the same with uncompressed chunks (``_uncompressed``).
``log_bytes_per_robot_minute`` (and ``_uncompressed``) is the size of the log's chunks
per simulated minute (the attachments, stored once, not counted);
``size_ratio_uncompressed_over_compressed`` and
``realtime_factor_compressed_over_uncompressed`` compare the two in the same run. Each run
writes a new log file, as ``run-task`` does. When the
task's demonstrations are missing, synthetic ones (minimum-jerk) are used and the JSON
says so. ``breakdown_us`` is the mean time per tick of each part (skill step, IK, sim step
and its collision check, the state's checks, logging, the rest of the tick), measured in
one more run with timers around those calls (the timers add a little to each part;
``breakdown_us_inline``: the same with the in-process writer); ``writer_cpu_per_sim_s`` is
the writer process's CPU time per simulated second (on the other core);
``log_bytes`` is the size of one run's log. ``realtime_factor_cpu`` (and ``_no_log``) is
the realtime factor of the best run from the loop's thread CPU time: on a shared machine
the wall clock also counts the time other processes hold the CPU.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import statistics
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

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
        return load_task_file(task, overrides, check_world=False), False
    except TaskFileError as err:
        if "no demonstration file matches" not in str(err):
            raise
    copy = scratch / task.name
    shutil.copy(task, copy)
    if (task.parent / "scenes").is_dir():  # the scene files the task includes
        shutil.copytree(task.parent / "scenes", scratch / "scenes")
    write_pour_demos(scratch / "demos")
    return load_task_file(copy, [*overrides, "models_dir=models"], check_world=False), True


def one_run(
    loaded: LoadedTask,
    log: Path | None,
    compression: str = "",
    timers: dict[str, float] | None = None,
    writer: str = "process",
) -> tuple[list[float], float, float, bool, float]:
    """Tick times [s], simulated time [s], wall time [s] (the logger's start and close
    included), success and CPU time of the loop [s] of one run (``timers``: add the time
    spent in each part of the tick, in s)."""
    robot = build_robot(loaded)
    runners = train_runners(loaded)  # loaded from the model cache (trained in the warm-up)
    logger = None
    clock = time.perf_counter
    cpu_start = time.thread_time()
    start = clock()
    loop = ControlLoop(loaded, robot, runners)  # timed: it prepares the skills' tables
    if log is not None:
        info = {"task": loaded.task.name, "benchmark": True}
        logger = McapLogger.from_task(log, loop, info, loaded.task.logging, compression, writer)
        assert logger.writer_kind == writer, f"asked for the {writer} writer"
    if timers is not None:
        _instrument(loop, logger, timers)
    ticks: list[float] = []
    while not loop.finished:
        t0 = clock()
        loop.tick()
        ticks.append(clock() - t0)
    if logger is not None:
        logger.close(loop.result(clock() - start))
    wall = clock() - start
    cpu = time.thread_time() - cpu_start
    if logger is not None:
        logger.reap()  # after the clock: the writer's exit (its CPU time then counts)
    return ticks, robot.time, wall, loop.machine.is_success, cpu


def _timed(timers: dict[str, float], key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    clock = time.perf_counter

    def call(*args: Any, **kwargs: Any) -> Any:
        t0 = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            timers[key] += clock() - t0

    return call


def _instrument(loop: ControlLoop, logger: McapLogger | None, timers: dict[str, float]) -> None:
    """Timers around the parts of a tick (instance attributes: nothing else is touched)."""
    robot = loop.robot
    for runner in loop.runners.values():
        runner.step = _timed(timers, "skill", runner.step)  # type: ignore[method-assign]
    for ik in loop.iks.values():
        ik.joint_velocities = _timed(timers, "ik", ik.joint_velocities)  # type: ignore[method-assign]
    robot.step = _timed(timers, "sim_step", robot.step)  # type: ignore[method-assign]
    checker = getattr(robot, "collisions", None)
    if checker is not None:
        checker.in_collision = _timed(timers, "collision", checker.in_collision)
    tick = loop.tick
    loop.tick = _timed(timers, "tick", tick)  # type: ignore[method-assign]
    original_enter = loop._enter

    def enter(name: str) -> None:
        original_enter(name)
        if loop.active is not None:
            loop.active.check = _timed(timers, "check", loop.active.check)  # type: ignore[method-assign]

    loop._enter = enter  # type: ignore[method-assign]
    if loop.active is not None:
        loop.active.check = _timed(timers, "check", loop.active.check)  # type: ignore[method-assign]
    if logger is not None:  # the logger is the only tick observer here
        loop.ticks.emit = _timed(timers, "logging", loop.ticks.emit)  # type: ignore[method-assign]


def breakdown(
    loaded: LoadedTask, log: Path, compression: str, writer: str = "process"
) -> dict[str, float]:
    """Mean us per tick of each part of the tick (one instrumented run)."""
    timers: dict[str, float] = defaultdict(float)
    log.unlink(missing_ok=True)
    ticks, _, _, _, _ = one_run(loaded, log, compression, timers, writer)
    n = len(ticks)
    out = {k: round(timers[k] / n * 1e6, 1) for k in ("skill", "ik", "sim_step", "collision")}
    out["check"] = round(timers["check"] / n * 1e6, 1)
    out["logging"] = round(timers["logging"] / n * 1e6, 1)
    parts = timers["skill"] + timers["ik"] + timers["sim_step"] + timers["check"]
    out["rest_of_tick"] = round((timers["tick"] - parts - timers["logging"]) / n * 1e6, 1)
    return out


def _message_bytes(path: Path) -> int:
    """Bytes of a log's chunks as stored (its messages; the attachments, the URDF among
    them, stored once outside the chunks, are not counted)."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sum(c.compressed_size for c in summary.chunk_indexes)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", type=Path, default=ROOT / "tasks" / "pour.yaml")
    p.add_argument("--runs", type=int, default=9)
    p.add_argument("--set", dest="overrides", action="append", default=[])
    p.add_argument("--compression", choices=["none", "lz4", "zstd"], default="zstd")
    args = p.parse_args()
    compression = "" if args.compression == "none" else args.compression
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        loaded, synthetic = _loaded(args.task, args.overrides, scratch)
        one_run(loaded, None)  # warm-up: trains or loads the skills
        out: dict[str, object] = {"task": str(args.task), "synthetic_demos": synthetic}
        variants = [
            ("", scratch / "bench.mcap", "process", compression),
            ("_uncompressed", scratch / "plain.mcap", "process", ""),
            ("_inline", scratch / "inline.mcap", "inline", compression),
            ("_no_log", None, "inline", compression),
        ]
        ticks: dict[str, list[float]] = defaultdict(list)
        factors: dict[str, list[float]] = defaultdict(list)
        sims: dict[str, float] = defaultdict(float)
        walls: dict[str, float] = defaultdict(float)
        oks: dict[str, bool] = defaultdict(lambda: True)
        cpus: dict[str, list[float]] = defaultdict(list)
        writer_cpu = 0.0
        for _ in range(args.runs):  # interleaved: a change of the machine's load hits all
            for label, log, writer, packing in variants:
                if log is not None:  # a new file each run, as run-task writes one
                    log.unlink(missing_ok=True)
                children = resource.getrusage(resource.RUSAGE_CHILDREN)
                t, s, w, success, cpu = one_run(loaded, log, packing, writer=writer)
                if label == "":
                    after = resource.getrusage(resource.RUSAGE_CHILDREN)
                    writer_cpu += (after.ru_utime + after.ru_stime) - (
                        children.ru_utime + children.ru_stime
                    )
                ticks[label] += t
                factors[label].append(s / w)
                sims[label] += s
                walls[label] += w
                oks[label] = oks[label] and success
                cpus[label].append(cpu / s)  # CPU s per simulated s
        for label, _, _, _ in variants:
            times = sorted(ticks[label])
            out[f"tick_us_median{label}"] = round(statistics.median(times) * 1e6, 1)
            out[f"tick_us_p90{label}"] = round(times[int(0.9 * len(times))] * 1e6, 1)
            out[f"realtime_factor{label}"] = round(statistics.median(factors[label]), 1)
            out[f"realtime_factor_runs{label}"] = [round(f, 1) for f in factors[label]]
            # all runs' simulated time over all their wall time, and the slowest run
            out[f"realtime_factor_aggregate{label}"] = round(sims[label] / walls[label], 1)
            out[f"realtime_factor_min{label}"] = round(min(factors[label]), 1)
            out[f"success{label}"] = oks[label]
            # on a shared machine the wall clock also counts the time other processes
            # hold the CPU: the best run's thread CPU time is the load-independent figure
            out[f"realtime_factor_cpu{label}"] = round(1.0 / min(cpus[label]), 1)
        out["realtime_factor_ratio"] = round(
            statistics.median(factors[""]) / statistics.median(factors["_inline"]), 2
        )
        out["writer_cpu_per_sim_s"] = round(writer_cpu / sims[""], 4)
        out["ticks_per_run"] = len(ticks[""]) // args.runs
        out["compression"] = args.compression
        out["log_bytes"] = (scratch / "bench.mcap").stat().st_size
        minutes = sims[""] / args.runs / 60.0
        per_minute = _message_bytes(scratch / "bench.mcap") / minutes
        plain_per_minute = _message_bytes(scratch / "plain.mcap") / minutes
        out["log_bytes_per_robot_minute"] = round(per_minute)
        out["log_bytes_per_robot_minute_uncompressed"] = round(plain_per_minute)
        out["size_ratio_uncompressed_over_compressed"] = round(plain_per_minute / per_minute, 2)
        out["realtime_factor_compressed_over_uncompressed"] = round(
            statistics.median(factors[""]) / statistics.median(factors["_uncompressed"]), 2
        )
        out["breakdown_us"] = breakdown(loaded, scratch / "bench.mcap", compression)
        out["breakdown_us_inline"] = breakdown(
            loaded, scratch / "inline.mcap", compression, "inline"
        )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
