"""Corrections from failures: a demonstration taught in the world where a run failed.

``run-task teach TASK --from-log LOG`` (:func:`teach_correction`) takes a failed run's
log, replays the run (its world, seed, overrides and logged models: deterministic, so
bit for bit the same) up to the entry of the state that failed, and there, with every
object and the robot's configuration as they were, lets the operator demonstrate that
state's motion. The demonstration joins the skill's set (numbered like any other, its
metadata marked ``correction`` with the log and the state); ``run-task replay LOG
--models current`` then runs the failed world again with the skill retrained on it.

The simulated operator performs the skill's motion file (``tasks/operator/<skill>.yaml``)
from where the gripper is to where the motion's goal is in that world.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.control_loop import ControlLoop
from orchestrator.machine import TransitionRecord
from orchestrator.replay import (
    LoggedRun,
    ReplayError,
    logged_runners,
    read_logged_run,
    replayed_task,
)
from orchestrator.schema.loader import LoadedTask


class _Reached(Exception):
    """Raised by the observer when the replay enters the failed state (stops the run)."""


@dataclass(frozen=True)
class Failure:
    """Where a logged run failed: the state, which entry of it (1: the first), its skill
    and arm."""

    state: str
    entry: int
    skill: str
    arm: str


def failure_of(run: LoggedRun, loaded: LoadedTask) -> Failure:
    """The state a failed run ended in and its skill.

    Raises:
        ReplayError: the log is of another task, of a successful run, or its last state
            moves no arm with a skill.
    """
    import json

    name = loaded.task.name
    if run.task != name:
        raise ReplayError(f"{run.path}: a log of task {run.task!r}, not of {name!r}")
    if run.result.get("success") in (None, ""):
        raise ReplayError(f"{run.path}: no result metadata: the run did not finish its log")
    if run.result["success"] == "true":
        raise ReplayError(
            f"{run.path}: the run succeeded ({run.result.get('outcome')}): nothing to correct"
        )
    states = json.loads(run.result.get("states", "[]"))
    if not states:
        raise ReplayError(f"{run.path}: the run entered no state")
    state = states[-1]
    spec = loaded.task.states.get(state)
    if spec is None:
        raise ReplayError(f"{run.path}: state {state!r} is not in {loaded.path}")
    motions = [(arm, m) for arm, m in spec.motion_list() if m.skill is not None]
    if not motions:
        raise ReplayError(f"{run.path}: state {state!r} moves no arm with a skill")
    arm, motion = motions[0]
    return Failure(state, states.count(state), str(motion.skill), arm)


def robot_at_failure(run: LoggedRun, loaded: LoadedTask, failure: Failure) -> Any:
    """The robot of the logged run, replayed to the entry of its failed state.

    Raises:
        ReplayError: the replay never entered the state (the task file changed since).
    """
    from orchestrator.session import run_task

    runners = logged_runners(run)
    held: dict[str, ControlLoop] = {}
    entries = 0

    def watch(record: TransitionRecord) -> None:
        nonlocal entries
        if record.dest == failure.state:
            entries += 1
            if entries == failure.entry:
                raise _Reached

    def attach(loop: ControlLoop) -> None:
        held["loop"] = loop
        if failure.entry == 1 and failure.state == loaded.task.initial:
            raise _Reached  # the first state: its entry is the world as the run began
        loop.machine.subscribe(watch)

    try:
        run_task(loaded, seed=run.seed, log_path="", on_loop=attach, runners=runners)
    except _Reached:
        return held["loop"].robot
    raise ReplayError(
        f"{run.path}: replayed with {loaded.path}, the run never entered {failure.state!r} "
        f"{failure.entry} time(s): the task file differs from the logged one"
    )


def teach_correction(
    loaded: LoadedTask,
    log: Path,
    out: Path | None = None,
    seed: int = 0,
    mode: str = "cartesian",
    announce: Callable[[str], None] | None = None,
) -> Path:
    """Teach the failed state's motion in the world of the failed run ``log``; returns the
    demonstration written (in the skill's demo folder, or ``out``).

    Raises:
        ReplayError: the log cannot be corrected (see :func:`failure_of`), or the
            demonstration failed (nothing written).
    """
    from hal.exceptions import FrameworkError
    from hal.sim.human_operator import HumanOperator, RobotReference
    from hal.sim.operator.gripper_buttons import session_source
    from hal.sim.operator.motion_file import operator_motion
    from hal.teleop.teach import teach
    from orchestrator.teaching import demo_folder, next_index, place_numbered, task_motions

    run = read_logged_run(log)
    failure = failure_of(run, loaded)
    with replayed_task(run) as logged:  # the file that ran rebuilds its world exactly
        robot = robot_at_failure(run, logged, failure)
    folder = demo_folder(loaded, failure.skill) if out is None else out
    try:
        with task_motions(loaded):
            motion = operator_motion(failure.skill)
        operator = HumanOperator(RobotReference.of(robot), seed)
        session, _, _ = operator.session_in(motion, operator.scene_as_is(motion))
        folder.mkdir(parents=True, exist_ok=True)
        temp = folder / f".{failure.skill}.{os.getpid()}.correction.tmp.mcap"
        try:
            teach(
                robot,
                operator.calibration_session(),
                session_source(session, robot),
                arm=failure.arm,
                mode=mode,
                out_path=temp,
                metadata={
                    "task": failure.skill,
                    "correction": True,
                    "correction_of": str(log),
                    "state": failure.state,
                    "state_entry": failure.entry,
                    "operator_seed": seed,
                    "taught_for": loaded.task.name,
                },
            )
            path = place_numbered(temp, folder, failure.skill, next_index(folder, failure.skill))
        finally:
            temp.unlink(missing_ok=True)
    except FrameworkError as err:
        raise ReplayError(f"teaching the correction failed: {err}") from err
    if announce is not None:
        announce(
            f"taught a correction of {failure.skill} (state {failure.state} of {log}): {path}"
        )
    return path
