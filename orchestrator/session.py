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
import os
import signal
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from types import FrameType
from typing import Any

from hal.exceptions import FrameworkError
from orchestrator.contracts import check_contracts
from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.exceptions import TaskRuntimeError
from orchestrator.logging.log_batch import LOG_ERROR, LogWriterError
from orchestrator.schema.loader import LoadedTask
from orchestrator.schema.validation import check_goals
from orchestrator.skill_runner import SkillRunner, train_runners
from orchestrator.world_setup import build_robot_in, draw_scene

log = logging.getLogger(__name__)


def package_version() -> str:
    """The installed package's version (or "unknown")."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("baxter-pbd")
    except PackageNotFoundError:
        return "unknown"


def log_dir(loaded: LoadedTask) -> Path:
    """The folder of ``logging.dir``, relative to the task file like every path in it,
    normalised (``tasks/../logs`` is ``logs``): relative to the working dir when it is
    under it, else absolute."""
    folder = (loaded.base_dir / loaded.task.logging.dir).resolve()
    try:
        return folder.relative_to(Path.cwd().resolve())
    except (ValueError, OSError):  # not under it (or no working dir any more)
        return folder


def default_log_path(loaded: LoadedTask) -> Path:
    """``<logging.dir>/<task>-<UTC timestamp>.mcap`` (see :func:`log_dir`).

    Raises:
        LogPathError: the task's name would take the file out of ``logging.dir`` (a
            ``/`` in it) or is not a file name.
    """
    from orchestrator.logging.mcap_logger import LogPathError

    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
    name = f"{loaded.task.name}-{stamp}.mcap"
    folder = log_dir(loaded)
    separators = {os.sep, os.altsep or os.sep, "\0"}
    if any(c in name for c in separators):
        raise LogPathError(
            f"the task's name {loaded.task.name!r} would put its log outside logging.dir"
            f" ({folder}); name the task without '/' or give --log FILE"
        )
    return folder / name


@dataclass
class _StopFlag:
    reason: str | None = None
    signum: int | None = None
    previous: dict[int, Any] = field(default_factory=dict)

    def __call__(self) -> str | None:
        return self.reason

    def handler(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.reason is not None:  # second Ctrl-C: the user insists
            raise KeyboardInterrupt
        self.reason = f"interrupted by {name}"
        self.signum = signum

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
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
    world: Mapping[str, Any] | None = None,
    runners: Mapping[str, SkillRunner] | None = None,
    replay_of: str | None = None,
) -> tuple[RunResult, Path | None]:
    """Run ``loaded`` once; returns the result and the log's path (None: no log).

    The log's path is checked first, before anything is built, and locked before the
    first byte is written (another run writing it: refused at once). A log that fails
    during the run (a full disk, a killed writer process) or reaches its size limit ends
    it through the machine's failure final with the outcome ``log_error`` or
    ``log_full``, the reason naming the file; a write that fails after the job's final
    outcome (the summary) makes the result ``log_error``.

    Args:
        seed: draws the world from the file's ranges (None: the nominal world).
        log_path: where to write the MCAP log; ``""`` disables logging; None: default.
        on_loop: called with the control loop before the first tick (progress display).
        live_port: serve the run to Foxglove over WebSocket on this loopback port (the
            log's messages, as they are written; pair it with ``realtime``).
        world: start poses of another run (its log's ``world`` draw record) to impose on
            the drawn scene (:meth:`hal.scene.ResolvedScene.with_record`).
        runners: trained skills to use instead of the task's (a log's models, replayed).
        replay_of: the log this run replays (kept in the log's metadata).

    Raises:
        LogPathError: the log path cannot be written, or another run writes it.
        TaskFileError: the checks of ``run-task --validate`` fail on this run's robot (a
            goal outside the workspace or out of reach, a request past a skill's
            ``contract.refuse``), before anything moves and before the log is started.
    """
    from orchestrator.logging.mcap_logger import LogLock, McapLogger, check_log_path

    task = loaded.task
    path = None if log_path == "" else Path(log_path or default_log_path(loaded))
    if path is not None:
        check_log_path(path)  # a bad path fails before anything is built; nothing written
    scene = draw_scene(loaded, seed)
    if world is not None:
        try:
            scene = scene.with_record(world)
        except FrameworkError as err:
            raise TaskRuntimeError(f"cannot impose the logged world: {err}") from err
    robot = build_robot_in(loaded, scene)
    # the checks of --validate, on the robot that runs, before anything moves: the goals
    # before training (an unreachable goal is refused at once), the contracts with the
    # trained skills' own (the ones the run judges with)
    check_goals(loaded, robot)
    runners = dict(runners) if runners is not None else train_runners(loaded)
    check_contracts(loaded, robot, runners)
    loop = ControlLoop(loaded, robot, runners)
    logger = None
    if path is not None:
        lock = LogLock.take(path)  # before the first byte; held until the file is finished
        try:
            info = {
                "task": task.name,
                "task_file": str(loaded.path),
                "seed": seed,
                "version": package_version(),
                "world": scene.draw_record(),
                "rate_hz": robot.rate_hz,
                "argv": argv if argv is not None else sys.argv,
                "overrides": loaded.overrides,
                "started": datetime.now(timezone.utc).isoformat(),
            }
            if replay_of is not None:
                info["replay_of"] = replay_of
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
                lock=lock,  # the logger's from here on (released when the file is done)
            )
        except BaseException:
            if logger is None:
                lock.release()
            raise
    stop = _StopFlag()
    stop.install()
    result: RunResult | None = None
    late: LogWriterError | None = None  # a failure found when the file was finished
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
    except BaseException as err:
        if logger is not None:
            logger.close(loop.result(), error=f"{type(err).__name__}: {err}")
        raise
    finally:
        stop.restore()
        if logger is not None:
            if result is not None:
                try:
                    logger.close(result)
                except LogWriterError as err:
                    late = err
            logger.reap()  # the writer process's exit, after the finished file
            if path is not None and task.logging.format == "ros2":
                if logger.failure is None and late is None:
                    write_ros2_bag(path)
                else:
                    log.warning("no ROS 2 bag of %s: the log was not finished", path)
    assert result is not None
    failure = late if late is not None else logger.failure if logger is not None else None
    ending = loop.last_ending
    if failure is not None and failure.outcome == LOG_ERROR:
        if ending is None or ending.outcome != LOG_ERROR:  # found after the job's final
            result = replace(
                result,
                outcome=LOG_ERROR,
                success=False,
                reason=f"{failure} (the job had ended: {result.outcome}, {result.reason})",
            )
    if stop.signum is not None:
        result = replace(result, signal=stop.signum)
    return result, path
