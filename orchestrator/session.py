"""One run of a task: world, skills, control loop and log, wired together and cleaned up.

:func:`run_task` is what ``run-task`` calls; it is usable from Python and tests too. The
log is finished whatever happens: a final outcome, Ctrl-C (SIGINT/SIGTERM become an
``interrupted`` outcome at the next tick, never in the middle of a write) or an exception
(the ``result`` metadata then carries the error).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from types import FrameType
from typing import Any

from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.schema.loader import LoadedTask
from orchestrator.schema.validation import check_goals
from orchestrator.skill_runner import train_runners
from orchestrator.world_setup import build_robot_in, draw_scene

log = logging.getLogger(__name__)


def package_version() -> str:
    """The installed package's version (or "unknown")."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("baxter-pbd")
    except PackageNotFoundError:
        return "unknown"


def default_log_path(loaded: LoadedTask) -> Path:
    """``<logging.dir>/<task>-<UTC timestamp>.mcap`` (dir relative to the working dir)."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
    return Path(loaded.task.logging.dir) / f"{loaded.task.name}-{stamp}.mcap"


@dataclass
class _StopFlag:
    reason: str | None = None
    previous: dict[int, Any] = field(default_factory=dict)

    def __call__(self) -> str | None:
        return self.reason

    def handler(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.reason is not None:  # second Ctrl-C: the user insists
            raise KeyboardInterrupt
        self.reason = f"interrupted by {name}"

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self.previous[sig] = signal.signal(sig, self.handler)
            except ValueError:  # not the main thread
                return

    def restore(self) -> None:
        for sig, old in self.previous.items():
            signal.signal(sig, old)


def ros2_bag_path(log: Path) -> Path:
    """The rosbag2 folder a ``logging.format: ros2`` run writes beside its log."""
    return log.with_name(log.stem + "_ros2")


def write_ros2_bag(log: Path) -> Path:
    """The rosbag2 bag of the finished (or, after an error, the flushed) log ``log``; a
    bag an earlier run wrote there is replaced, with a warning."""
    import shutil

    from orchestrator.logging.ros2 import export_ros2

    bag = ros2_bag_path(log)
    if (bag / "metadata.yaml").is_file():
        logging.getLogger(__name__).warning("replacing the earlier bag %s", bag)
        shutil.rmtree(bag)
    return export_ros2(log, bag)


def run_task(
    loaded: LoadedTask,
    seed: int | None = None,
    log_path: str | Path | None = None,
    realtime: bool = False,
    on_loop: Callable[[ControlLoop], None] | None = None,
    argv: list[str] | None = None,
    live_port: int | None = None,
) -> tuple[RunResult, Path | None]:
    """Run ``loaded`` once; returns the result and the log's path (None: no log).

    Args:
        seed: draws the world from the file's ranges (None: the nominal world).
        log_path: where to write the MCAP log; ``""`` disables logging; None: default.
        on_loop: called with the control loop before the first tick (progress display).
        live_port: serve the run to Foxglove over WebSocket on this loopback port (the
            log's messages, as they are written; pair it with ``realtime``).
    """
    from orchestrator.logging.mcap_logger import McapLogger

    task = loaded.task
    scene = draw_scene(loaded, seed)
    robot = build_robot_in(loaded, scene)
    check_goals(loaded, robot)  # the checks of --validate, on the robot that runs
    runners = train_runners(loaded)
    loop = ControlLoop(loaded, robot, runners)
    logger = None
    path = None if log_path == "" else Path(log_path or default_log_path(loaded))
    if path is not None:
        info = {
            "task": task.name,
            "task_file": str(loaded.path),
            "seed": seed,
            "version": package_version(),
            "world": scene.draw_record(),
            "rate_hz": robot.rate_hz,
            "argv": argv if argv is not None else sys.argv,
            "started": datetime.now(timezone.utc).isoformat(),
        }
        # the log's formatting and writing go to a forked process on the other core; a
        # world of a sweep (a pool worker) keeps them inline: every core runs a world
        in_worker = multiprocessing.parent_process() is not None
        logger = McapLogger.from_task(
            path,
            loop,
            info,
            task.logging,
            writer="inline" if in_worker else "process",
            live_port=live_port,
        )
    stop = _StopFlag()
    stop.install()
    result: RunResult | None = None
    try:
        if logger is not None:  # in the try: a failure here still finishes the log
            logger.attach(f"task/{loaded.path.name}", "application/yaml", loaded.text.encode())
            for name, text in loaded.included.items():
                logger.attach(f"task/{name}", "application/yaml", text.encode())
            for name, runner in runners.items():
                params = json.dumps(runner.params()).encode()
                logger.attach(f"skills/{name}.json", "application/json", params)
            logger.flush()
        if on_loop is not None:
            on_loop(loop)
        result = loop.run(realtime=realtime, should_stop=stop)
        return result, path
    except BaseException as err:
        if logger is not None:
            logger.close(loop.result(), error=f"{type(err).__name__}: {err}")
        raise
    finally:
        stop.restore()
        if logger is not None:
            if result is not None:
                logger.close(result)
            logger.reap()  # the writer process's exit, after the finished file
            if path is not None and task.logging.format == "ros2":
                write_ros2_bag(path)
