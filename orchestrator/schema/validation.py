"""Semantic checks of a validated task file, all of them reported at once.

After the pydantic models accept a file, :func:`check_task` checks what the models alone
cannot: the names that become file names (the task's, the skills': names, not paths), the
state graph, the outcomes, every name (skills, arms, scene objects, robot frames, the names
inside checks' and monitors' parameters), the skills' types and parameters, the files it
names. :func:`check_goals` checks the goals on a built robot: each must lie in the
workspace and be reachable (inverse kinematics); the skills' contracts are checked on it
too (:func:`orchestrator.contracts.check_contracts`). ``run-task --validate`` and a plain
``run-task`` run the same checks, each on one robot: ``--validate`` on the nominal one
(:func:`nominal_robot`), a run on the very robot it then runs. Every problem names the
file, the line and the field, the bad value and the allowed ones.
"""

from __future__ import annotations

import glob
import itertools
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hal.exceptions import FrameworkError, did_you_mean
from orchestrator.exceptions import Problem, TaskFileError
from orchestrator.references import references
from orchestrator.schema.models import RETRY, TaskFile, known_outcomes
from orchestrator.schema.problems import bounded

#: demonstration files one skill's glob may match
MAX_DEMO_FILES = 10_000

if TYPE_CHECKING:
    from hal.robot import Robot, RobotDescription
    from orchestrator.schema.loader import LoadedTask


def _names(values: Iterable[object]) -> str:
    return ", ".join(sorted(str(v) for v in values)) or "none"


def _unknown(kind: str, name: str, allowed: Iterable[str]) -> str:
    allowed = list(allowed)
    return f"unknown {kind} {name!r} (allowed: {_names(allowed)}){did_you_mean(name, allowed)}"


def demo_files(loaded: LoadedTask, skill: str) -> list[Path]:
    """The demonstration files of ``skill``: its globs, relative to the task file, sorted.

    Raises:
        TaskFileError: a glob matches nothing.
    """
    files, problems = _demo_files(loaded, skill)
    if problems:
        raise TaskFileError.of(problems)
    return files


def _demo_files(loaded: LoadedTask, skill: str) -> tuple[list[Path], list[Problem]]:
    spec = loaded.task.skills[skill]
    files: set[Path] = set()
    problems = []
    for i, pattern in enumerate(spec.demos):
        full = pattern if Path(pattern).is_absolute() else str(loaded.base_dir / pattern)
        found = [Path(p) for p in itertools.islice(glob.iglob(full), MAX_DEMO_FILES + 1)]
        if len(found) > MAX_DEMO_FILES:
            problems.append(
                loaded.problem(
                    ("skills", skill, "demos", i),
                    f"{pattern!r} matches more than {MAX_DEMO_FILES} files",
                )
            )
            continue
        if not found:
            problems.append(
                loaded.problem(
                    ("skills", skill, "demos", i),
                    f"no demonstration file matches {pattern!r} (relative to {loaded.base_dir})",
                )
            )
        files.update(p for p in found if p.is_file())  # regular files: never a FIFO
    return sorted(files), problems


def check_file_names(loaded: LoadedTask) -> list[Problem]:
    """The names that become file names are names, not paths: the task's (its logs'
    names start with it) and every skill's (its model files' stem in ``models_dir``);
    see :mod:`skills.names` for what is allowed."""
    from skills.names import name_problem

    out: list[Problem] = []
    problem = name_problem(loaded.task.name)
    if problem is not None:
        out.append(loaded.problem(("name",), f"task name: {problem}"))
    for name in loaded.task.skills:
        problem = name_problem(name)
        if problem is not None:
            out.append(loaded.problem(("skills", name), f"skill name: {problem}"))
    return out


def check_graph(loaded: LoadedTask) -> list[Problem]:
    """States, skills, outcomes and their targets, the initial state, reachability."""
    task: TaskFile = loaded.task
    out: list[Problem] = []
    states, finals = set(task.states), set(task.final)
    for name in sorted(states & finals):
        out.append(loaded.problem(("final", name), f"{name!r} is both a state and a final outcome"))
    if task.initial not in states:
        out.append(loaded.problem(("initial",), _unknown("initial state", task.initial, states)))
    targets = states | finals | {RETRY}
    outcomes = known_outcomes()
    for name, state in task.states.items():
        where = ("states", name)
        skills = [(("skill",), state.skill)] + [
            (("motions", arm, "skill"), m.skill) for arm, m in state.motions.items()
        ]
        for key, skill in skills:
            if skill is not None and skill not in task.skills:
                out.append(loaded.problem((*where, *key), _unknown("skill", skill, task.skills)))
        if state.skill is not None and state.goal is None:
            out.append(loaded.problem(where, "a state with a skill needs a goal"))
        if state.goal is not None and state.arm is None:
            out.append(loaded.problem(where, "a state with a goal needs the arm that moves"))
        if state.teach is not None and (state.skill is not None or state.motions):
            out.append(loaded.problem((*where, "teach"), "a state teaches or moves, not both"))
        if state.teach is not None and state.arm is None:
            out.append(loaded.problem((*where, "teach"), "a teaching state needs its arm"))
        if state.teach is not None and task.robot.mocap is None:
            out.append(
                loaded.problem(
                    (*where, "teach"), "a teaching state needs robot.mocap (the sessions)"
                )
            )
        for when, actions in (("on_enter", state.on_enter), ("on_exit", state.on_exit)):
            for i, action in enumerate(actions):
                if action.arm is None and not state.arms():
                    out.append(
                        loaded.problem(
                            (*where, when, i), "name the gripper's arm (the state has none)"
                        )
                    )
        for outcome, target in state.on.items():
            if outcome not in outcomes:
                out.append(
                    loaded.problem((*where, "on", outcome), _unknown("outcome", outcome, outcomes))
                )
            if target not in targets:
                out.append(
                    loaded.problem((*where, "on", outcome), _unknown("target", target, targets))
                )
            elif target == RETRY and outcome == "retries_exhausted":
                out.append(
                    loaded.problem(
                        (*where, "on", outcome),
                        "retries_exhausted cannot retry (it would never end); name a state or "
                        "a final",
                    )
                )
            elif target == RETRY and state.retries == 0:
                out.append(
                    loaded.problem((*where, "on", outcome), "target 'retry' needs retries >= 1")
                )
    if task.initial in states:
        seen, todo = {task.initial}, deque([task.initial])
        while todo:
            for target in task.states[todo.popleft()].on.values():
                if target in states and target not in seen:
                    seen.add(target)
                    todo.append(target)
        for name in sorted(states - seen):
            out.append(
                loaded.problem(
                    ("states", name),
                    f"state {name!r} is unreachable from the initial state {task.initial!r}",
                )
            )
    if "success" not in task.final.values():
        out.append(loaded.problem(("final",), "expected at least one final outcome marked success"))
    return out


def check_names(loaded: LoadedTask, robot: RobotDescription) -> list[Problem]:
    """Every arm, scene object and frame a state, goal, check or monitor names exists."""
    task = loaded.task
    out: list[Problem] = []
    objects = list(task.scene.objects)
    frames = sorted({*objects, *robot.frames, "entry"})
    allowed = {"object": objects, "arm": list(robot.arms), "frame": frames}
    for name, state in task.states.items():
        for arm in state.motions:  # keys: arm names
            if arm not in robot.arms:
                out.append(
                    loaded.problem(
                        ("states", name, "motions", arm), _unknown("arm", arm, robot.arms)
                    )
                )
        skills = [m.skill for m in state.motions.values() if m.skill is not None]
        for skill in sorted({k for k in skills if skills.count(k) > 1}):
            out.append(
                loaded.problem(
                    ("states", name, "motions"),
                    f"skill {skill!r} moves two arms in one state; a skill moves one arm at a time",
                )
            )
        entries: list[tuple[str, str | int, Any]] = [
            ("checks", i, c) for i, c in enumerate(state.checks)
        ] + [("monitors", n, p) for n, p in state.monitors if p is not None]
        for key, index, params in entries:
            if "arm" in type(params).model_fields and params.arm is None and not state.arms():
                out.append(
                    loaded.problem(
                        ("states", name, key, index),
                        "name the arm (the state moves none)",
                    )
                )
            for message in params.problems(task.scene):
                out.append(loaded.problem(("states", name, key, index), message))
        for path, kind, value in references(state):
            if value in allowed[kind]:
                continue
            if kind == "frame":  # the links are many: name the usual sources, suggest any
                links = len(robot.frames) - len(robot.grippers)
                hands = _names(f"{g}_gripper" for g in robot.grippers)
                message = (
                    f"unknown object or frame {value!r} (allowed: the scene's objects "
                    f"{_names(objects)}; the grippers {hands}; entry; or one of the "
                    f"robot's {links} links){did_you_mean(value, frames)}"
                )
            else:
                message = _unknown(kind, value, allowed[kind])
            out.append(loaded.problem(("states", name, *path), message))
        for i, action in enumerate([*state.on_enter, *state.on_exit]):
            actor = action.arm or (state.arms()[0] if state.arms() else None)
            if actor is not None and actor in robot.arms and actor not in robot.grippers:
                when = "on_enter" if i < len(state.on_enter) else "on_exit"
                index = i if i < len(state.on_enter) else i - len(state.on_enter)
                out.append(
                    loaded.problem(("states", name, when, index), f"the {actor} arm has no gripper")
                )
    grippers = [f"{g}_gripper" for g in robot.grippers]
    for name, obj in task.scene.objects.items():
        if obj.held_in is not None and obj.held_in not in grippers:
            out.append(
                loaded.problem(
                    ("scene", "objects", name, "in"), _unknown("gripper", obj.held_in, grippers)
                )
            )
        if obj.on is not None and obj.on not in objects:
            out.append(
                loaded.problem(
                    ("scene", "objects", name, "on"), _unknown("object", obj.on, objects)
                )
            )
    return out


def check_plugins(loaded: LoadedTask) -> list[Problem]:
    """Skill types registered, skill parameters known to their type and valid, world
    plug-ins registered with valid parameters."""
    from hal.sim.world_plugin import WORLD_PLUGINS
    from skills import SkillError, create_skill, skill_types

    out: list[Problem] = []
    known = skill_types()
    for name, spec in loaded.task.skills.items():
        if spec.type not in known:
            out.append(
                loaded.problem(("skills", name, "type"), _unknown("skill type", spec.type, known))
            )
            continue
        try:
            create_skill(spec.type, spec.params)
        except SkillError as err:
            out.append(loaded.problem(("skills", name, "params"), str(err)))
    for i, plugin in enumerate(loaded.task.scene.plugins):
        where = ("scene", "plugins", i)
        if plugin.plugin not in WORLD_PLUGINS:
            out.append(
                loaded.problem(
                    (*where, "plugin"),
                    _unknown("world plugin", plugin.plugin, WORLD_PLUGINS.names()),
                )
            )
            continue
        from pydantic import ValidationError

        try:
            WORLD_PLUGINS.get(plugin.plugin).Params.model_validate(plugin.model_extra or {})
        except ValidationError as err:
            first = err.errors()[0]
            out.append(loaded.problem((*where, *first["loc"]), first["msg"]))
    return out


def check_files(loaded: LoadedTask, demos: bool = True) -> list[Problem]:
    """Every skill's demonstration globs match files (unless not ``demos``); the mocap
    sessions exist and read."""
    out: list[Problem] = []
    for skill in loaded.task.skills if demos else ():
        out += _demo_files(loaded, skill)[1]
    mocap = loaded.task.robot.mocap
    if mocap is not None:
        from hal.exceptions import MocapError
        from hal.mocap.session import read_session

        mapping = None if mocap.mapping is None else loaded.base_dir / mocap.mapping
        sessions = [("session", mocap.session)]
        if isinstance(mocap.calibration, str):
            sessions.insert(0, ("calibration", mocap.calibration))
        else:  # given by value: validated field by field
            from hal.teleop.calibration import Calibration, CalibrationError

            try:
                Calibration.from_dict(mocap.calibration, source="robot.mocap.calibration")
            except CalibrationError as err:
                out.append(loaded.problem(("robot", "mocap", "calibration"), str(err)))
        for key, name in sessions:
            path = loaded.base_dir / name
            if not path.exists():  # a file, or a ROS 2 bag's directory
                out.append(
                    loaded.problem(("robot", "mocap", key), f"mocap session not found: {path}")
                )
                continue
            try:
                read_session(path, mapping)
            except MocapError as err:
                out.append(
                    loaded.problem(("robot", "mocap", key), f"unusable mocap session: {err}")
                )
    for name, obj in loaded.task.scene.objects.items():
        if obj.mesh is not None:
            path = Path(obj.mesh)
            path = path if path.is_absolute() else loaded.scene_base_dir / path
            if not path.is_file():
                out.append(
                    loaded.problem(
                        ("scene", "objects", name, "mesh"), f"mesh file not found: {path}"
                    )
                )
    return out


def check_task(loaded: LoadedTask, demos: bool = True) -> None:
    """Every check that needs no robot: the graph, the names, the plug-ins, the files
    (the demonstration files too, unless not ``demos``).

    Raises:
        TaskFileError: with every problem found.
    """
    from orchestrator.world_setup import describe_robot

    problems = check_file_names(loaded) + check_graph(loaded)
    try:
        description = describe_robot(loaded.task.robot)
    except FrameworkError as err:
        problems.append(loaded.problem(("robot",), str(err)))
    else:
        problems += check_names(loaded, description)
    problems += check_plugins(loaded)
    problems += check_files(loaded, demos)
    if problems:
        raise TaskFileError.of(bounded(problems))


@dataclass(frozen=True)
class PlannedMotion:
    """A motion of the success path, resolved before anything moves: the state, the arm,
    the motion, where its field is in the file, and its start and goal poses ((4, 4),
    base frame; the start is where the arm's previous motion ended). ``problem``: why the
    goal could not be resolved (then ``goal`` is None)."""

    state: str
    arm: str
    motion: Any
    where: tuple[Any, ...]
    start: Any
    goal: Any
    problem: str | None = None


def planned_motions(loaded: LoadedTask, robot: Robot) -> list[PlannedMotion]:
    """Every motion's goal, resolved on ``robot`` along the states' success path (then the
    states off it), each starting where the previous motion of its arm ended."""
    from orchestrator.goals import GoalResolver

    task = loaded.task
    resolver = GoalResolver(robot)
    predicted: dict[str, Any] = {side: resolver.gripper_pose(side) for side in robot.arms}
    out = []
    order = _success_path(task)
    for name in order + [n for n in task.states if n not in order]:
        for arm, motion in task.states[name].motion_list():
            where = (
                ("states", name, "goal")
                if task.states[name].goal is not None
                else ("states", name, "motions", arm, "goal")
            )
            start = predicted[arm]
            try:
                goal = resolver.resolve(motion.goal, start)
            except FrameworkError as err:
                out.append(PlannedMotion(name, arm, motion, where, start, None, str(err)))
                continue
            out.append(PlannedMotion(name, arm, motion, where, start, goal))
            predicted[arm] = goal
    return out


def nominal_robot(loaded: LoadedTask) -> Robot:
    """The task's robot built in its nominal scene, the one robot ``--validate`` (and a
    sweep's parent) checks the goals and the contracts on.

    Raises:
        TaskFileError: it cannot be built there, at the scene object to blame (an object
            placed inside another) or at ``robot``
            (:func:`~orchestrator.world_setup.robot_error`).
    """
    from orchestrator.exceptions import TaskRuntimeError
    from orchestrator.world_setup import build_robot, robot_error

    try:
        return build_robot(loaded)
    except TaskRuntimeError as err:
        raise robot_error(loaded, err) from err


def check_goals(loaded: LoadedTask, robot: Robot) -> None:
    """Every goal, resolved on ``robot`` along the states' success path (each motion
    starting where the previous one of its arm ended), lies in the workspace and is
    reachable by its arm (inverse kinematics residual below 5 mm). The robot does not
    move.

    Raises:
        TaskFileError: with every goal that fails.
    """
    from hal.diff_ik import solve_ik
    from orchestrator.goal_yaw import REACH_LIMIT, choose_yaw

    task = loaded.task
    box_min, box_max = np.asarray(task.robot.workspace.min), np.asarray(task.robot.workspace.max)
    q = {side: robot.arm(side).positions() for side in robot.arms}
    distance = robot.collision_distance()

    def free_of(arm: str) -> Callable[[Any], bool] | None:
        if distance is None:
            return None
        return lambda qa: distance.in_collision(arm, qa)

    problems = []
    for planned in planned_motions(loaded, robot):
        where, arm, goal = planned.where, planned.arm, planned.goal
        if planned.problem is not None:
            problems.append(loaded.problem(where, planned.problem))
            continue
        p = goal[:3, 3]
        rounded = [round(float(v), 3) for v in p]
        if np.any(p < box_min) or np.any(p > box_max):
            problems.append(
                loaded.problem(
                    where,
                    f"goal position {rounded} m is outside the workspace "
                    f"(min {box_min.tolist()}, max {box_max.tolist()})",
                )
            )
        elif planned.motion.goal.free_yaw_deg > 0.0:  # the turn the run will take
            free_yaw = planned.motion.goal.free_yaw_deg
            choice = choose_yaw(robot.arm(arm), goal, q[arm], free_yaw, free_of(arm))
            if choice.residual > REACH_LIMIT:
                problems.append(
                    loaded.problem(
                        where,
                        f"the {arm} arm cannot reach {rounded} m at any turn within "
                        f"+-{free_yaw:g} deg about z (smallest IK residual "
                        f"{choice.best_residual:.3g})",
                    )
                )
            q[arm] = choice.q
        else:
            sol, residual = solve_ik(robot.arm(arm), goal, q0=q[arm])
            if residual > REACH_LIMIT:
                problems.append(
                    loaded.problem(
                        where,
                        f"the {arm} arm cannot reach {rounded} m (IK residual {residual:.3g})",
                    )
                )
            q[arm] = sol
    if problems:
        raise TaskFileError.of(problems)


def _success_path(task: TaskFile) -> list[str]:
    out, name = [], task.initial
    while name in task.states and name not in out:
        out.append(name)
        name = task.states[name].on.get("succeeded", "")
    return out
