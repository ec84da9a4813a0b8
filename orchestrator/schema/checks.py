"""Semantic checks of a validated task file: names, the state graph, files, goals.

Run after the pydantic models accept the file. Cheap checks first (names and the graph
need nothing but the models); the goal check builds the nominal simulated world, the skill
type check imports the skill registry.
"""

from __future__ import annotations

import glob
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from orchestrator.schema.models import RETRY, TaskFile

if TYPE_CHECKING:
    from orchestrator.schema.loader import LoadedTask


def _names(values: object) -> str:
    return ", ".join(sorted(str(v) for v in values))  # type: ignore[attr-defined]


def demo_files(loaded: LoadedTask, skill: str) -> list[Path]:
    """The demonstration files of ``skill``: its globs, relative to the task file, sorted."""
    spec = loaded.task.skills[skill]
    files: set[Path] = set()
    for i, pattern in enumerate(spec.demos):
        full = pattern if Path(pattern).is_absolute() else str(loaded.base_dir / pattern)
        found = [Path(p) for p in glob.glob(full)]
        if not found:
            raise loaded.error(
                ("skills", skill, "demos", i),
                f"no demonstration file matches {pattern!r} (relative to {loaded.base_dir})",
            )
        files.update(p for p in found if p.is_file())
    return sorted(files)


def check_graph(loaded: LoadedTask) -> None:
    """States, skills, outcome targets, the initial state, reachability."""
    task: TaskFile = loaded.task
    states, finals = set(task.states), set(task.final)
    clash = states & finals
    if clash:
        name = sorted(clash)[0]
        raise loaded.error(("final", name), f"{name!r} is both a state and a final outcome")
    if task.initial not in states:
        raise loaded.error(
            ("initial",), f"unknown initial state {task.initial!r} (allowed: {_names(states)})"
        )
    targets = states | finals | {RETRY}
    for name, state in task.states.items():
        if state.skill is not None and state.skill not in task.skills:
            raise loaded.error(
                ("states", name, "skill"),
                f"unknown skill {state.skill!r} "
                f"(allowed: {_names(task.skills) or 'none declared'})",
            )
        if state.skill is not None and state.goal is None:
            raise loaded.error(("states", name), "a state with a skill needs a goal")
        if state.teach is not None and state.skill is not None:
            raise loaded.error(
                ("states", name, "teach"), "a state teaches or runs a skill, not both"
            )
        if state.teach is not None and task.robot.mocap is None:
            raise loaded.error(
                ("states", name, "teach"), "a teaching state needs robot.mocap (the sessions)"
            )
        for outcome, target in state.on.items():
            if target not in targets:
                raise loaded.error(
                    ("states", name, "on", outcome),
                    f"unknown target {target!r} (allowed: {_names(targets)})",
                )
            if target == RETRY and state.retries == 0:
                raise loaded.error(
                    ("states", name, "on", outcome), "target 'retry' needs retries >= 1"
                )
    seen, todo = {task.initial}, deque([task.initial])
    while todo:
        state = task.states[todo.popleft()]
        for target in state.on.values():
            if target in states and target not in seen:
                seen.add(target)
                todo.append(target)
    unreachable = sorted(states - seen)
    if unreachable:
        raise loaded.error(
            ("states", unreachable[0]),
            f"state {unreachable[0]!r} is unreachable from the initial state {task.initial!r}",
        )
    if "success" not in task.final.values():
        raise loaded.error(("final",), "expected at least one final outcome marked success")


def check_files(loaded: LoadedTask) -> None:
    """Every skill's demonstration globs match files; the mocap sessions exist."""
    for skill in loaded.task.skills:
        demo_files(loaded, skill)
    mocap = loaded.task.robot.mocap
    if mocap is not None:
        for key in ("calibration", "session"):
            path = loaded.base_dir / getattr(mocap, key)
            if not path.is_file():
                raise loaded.error(("robot", "mocap", key), f"mocap session not found: {path}")


def check_goals(loaded: LoadedTask) -> None:
    """Resolve every goal in the nominal world; each must lie in the workspace box."""
    from orchestrator.exceptions import TaskRuntimeError
    from orchestrator.goals import GoalResolver
    from orchestrator.world_setup import build_robot

    task = loaded.task
    if all(state.goal is None for state in task.states.values()):
        return
    try:
        robot = build_robot(task.robot, seed=None, base_dir=loaded.base_dir)
    except TaskRuntimeError as err:  # initial joints outside the limits, glass out of reach
        raise loaded.error(("robot",), str(err)) from err
    resolver = GoalResolver(robot)
    box_min, box_max = np.asarray(task.robot.workspace.min), np.asarray(task.robot.workspace.max)
    predicted = {side: resolver.gripper_pose(side) for side in ("left", "right")}
    order = _success_path(task)
    for name in order + [n for n in task.states if n not in order]:
        state = task.states[name]
        if state.goal is None:
            continue
        goal = resolver.resolve(state.goal, predicted[state.arm])
        p = goal[:3, 3]
        if np.any(p < box_min) or np.any(p > box_max):
            raise loaded.error(
                ("states", name, "goal"),
                f"goal position {[round(float(v), 3) for v in p]} m is outside the workspace "
                f"(min {box_min.tolist()}, max {box_max.tolist()})",
            )
        predicted[state.arm] = goal


def _success_path(task: TaskFile) -> list[str]:
    out, name = [], task.initial
    while name in task.states and name not in out:
        out.append(name)
        name = task.states[name].on.get("succeeded", "")
    return out


def check_mocap(loaded: LoadedTask) -> None:
    """A teaching task's sessions read (MCAP or Vicon CSV) and, with
    ``scene_from_session``, the scene they describe can be set up."""
    from hal.exceptions import MocapError
    from orchestrator.exceptions import TaskRuntimeError
    from orchestrator.world_setup import build_robot

    mocap = loaded.task.robot.mocap
    if mocap is None:
        return
    from hal.mocap.session import read_session

    for key in ("calibration", "session"):
        try:
            read_session(loaded.base_dir / getattr(mocap, key))
        except MocapError as err:
            raise loaded.error(("robot", "mocap", key), f"unusable mocap session: {err}") from err
    if mocap.scene_from_session:
        try:
            build_robot(loaded.task.robot, seed=None, base_dir=loaded.base_dir)
        except TaskRuntimeError as err:
            raise loaded.error(("robot", "mocap", "session"), str(err)) from err


def check_skill_types(loaded: LoadedTask) -> None:
    """Every skill type is registered (imports the skill registry)."""
    from skills import skill_types

    known = skill_types()
    for name, spec in loaded.task.skills.items():
        if spec.type not in known:
            raise loaded.error(
                ("skills", name, "type"),
                f"unknown skill type {spec.type!r} (allowed: {_names(known)})",
            )


def check_task(loaded: LoadedTask, check_world: bool = True) -> None:
    """All checks, cheapest first."""
    check_graph(loaded)
    check_files(loaded)
    if check_world:
        check_mocap(loaded)
        check_goals(loaded)
        check_skill_types(loaded)
