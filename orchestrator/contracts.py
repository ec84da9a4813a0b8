"""Skill contracts: how far a state asks a skill outside its demonstrations.

When a state's motion starts, its requested start (the gripper now) and goal are measured
against the region the skill's demonstrations covered
(:class:`skills.contract.SkillContract`, in demonstration spreads). Past the skill's
``contract.warn`` (task file) the record says ``warn`` and a warning is logged; past
``contract.refuse`` it says ``refused`` and the state ends with the outcome
``outside_contract`` before the arm moves. Every record goes into the run's result
(``contracts``) and the log's ``result`` metadata.

The same measure is made before anything moves, along the success path
(:func:`check_contracts`): ``run-task --validate`` and a sweep's parent on the nominal
robot (:func:`validate_world`, with the goal checks, every problem at once), a run on the
robot it then runs with the contracts of its trained skills; a request past ``refuse`` is
a :class:`~orchestrator.exceptions.TaskFileError` at the state's goal (exit 2).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hal.robot import Robot
from orchestrator.exceptions import Problem, TaskFileError
from orchestrator.goals import FloatArray
from orchestrator.schema.loader import LoadedTask
from orchestrator.schema.models import ContractSpec
from orchestrator.skill_runner import SkillRunner
from skills.contract import SkillContract

log = logging.getLogger(__name__)

INSIDE, WARN, REFUSED = "inside", "warn", "refused"
#: the outcome of a state whose request its skill's contract refuses
OUTSIDE_CONTRACT = "outside_contract"


@dataclass(frozen=True)
class ContractRecord:
    """One motion's request measured against its skill's contract.

    Attributes:
        state, arm, skill: where; start_spreads, goal_spreads: distances (spreads);
        verdict: ``inside``, ``warn`` or ``refused``; warn, refuse: the limits used.
    """

    state: str
    arm: str
    skill: str
    start_spreads: float
    goal_spreads: float
    verdict: str
    warn: float
    refuse: float | None

    @property
    def spreads(self) -> float:
        """The larger of the two distances."""
        return max(self.start_spreads, self.goal_spreads)

    def message(self) -> str:
        limit = self.refuse if self.verdict == REFUSED else self.warn
        return (
            f"state {self.state}: the {self.arm} arm's request lies {self.spreads:.1f} "
            f"demonstration spreads from where skill {self.skill} was demonstrated (start "
            f"{self.start_spreads:.1f}, goal {self.goal_spreads:.1f}; "
            f"{'refused' if self.verdict == REFUSED else 'warning'} past {limit:g})"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "state": self.state,
            "arm": self.arm,
            "skill": self.skill,
            "start_spreads": round(self.start_spreads, 3),
            "goal_spreads": round(self.goal_spreads, 3),
            "verdict": self.verdict,
        }


def judge(
    state: str, arm: str, runner: SkillRunner, start: FloatArray, goal: FloatArray
) -> ContractRecord | None:
    """The record of a motion of ``runner``'s skill from pose ``start`` to pose ``goal``
    ((4, 4) each, base frame), None when the skill has no contract; logged past ``warn``."""
    if runner.contract is None:
        return None
    record = measure(state, arm, runner.name, runner.contract, runner.limits, start, goal)
    if record.verdict != INSIDE:
        log.warning("%s", record.message())
    return record


def measure(
    state: str,
    arm: str,
    skill: str,
    contract: SkillContract,
    limits: ContractSpec,
    start: FloatArray,
    goal: FloatArray,
) -> ContractRecord:
    """The record of a motion of ``skill`` (its ``contract`` and the task's ``limits``)
    from pose ``start`` to pose ``goal`` ((4, 4) each, base frame)."""
    d = contract.distance(np.asarray(start)[:3, 3], np.asarray(goal)[:3, 3])
    worst = max(d.start, d.goal)
    verdict = INSIDE
    if limits.refuse is not None and worst > limits.refuse:
        verdict = REFUSED
    elif worst > limits.warn:
        verdict = WARN
    return ContractRecord(state, arm, skill, d.start, d.goal, verdict, limits.warn, limits.refuse)


def check_contracts(
    loaded: LoadedTask, robot: Robot, runners: Mapping[str, SkillRunner] | None = None
) -> list[ContractRecord]:
    """The contracts of every motion of the success path with a skill (then of the states
    off it), from where the previous motion of its arm ended to its goal resolved on
    ``robot``; nothing moves, nothing is logged.

    Args:
        runners: the trained skills a run will step: their contracts and limits, the
            ones the run judges with. None (``--validate``): the region of each skill's
            demonstration files (nothing is trained) and the task file's limits.

    Raises:
        ContractRefused: every request past its skill's ``contract.refuse`` (each naming
            the state's goal in the file; a :class:`TaskFileError`).
        TaskFileError: demonstrations that cannot be read.
    """
    from orchestrator.schema.validation import demo_files, planned_motions
    from skills import SkillError
    from skills.model_cache import demonstration_contract

    contracts: dict[str, tuple[SkillContract, ContractSpec] | None] = {}
    records, problems = [], []
    for planned in planned_motions(loaded, robot):
        skill = planned.motion.skill
        if skill is None or planned.goal is None:
            continue
        if skill not in contracts:
            if runners is not None:
                runner = runners.get(skill)
                contracts[skill] = (
                    None
                    if runner is None or runner.contract is None
                    else (runner.contract, runner.limits)
                )
            else:
                try:
                    region = demonstration_contract(demo_files(loaded, skill))
                except SkillError as err:
                    raise loaded.error(("skills", skill), str(err)) from err
                contracts[skill] = (region, loaded.task.skills[skill].contract)
        found = contracts[skill]
        if found is None:  # a skill without a contract is never judged (as in the run)
            continue
        contract, limits = found
        record = measure(
            planned.state, planned.arm, skill, contract, limits, planned.start, planned.goal
        )
        records.append(record)
        if record.verdict == REFUSED:
            problems.append(loaded.problem(planned.where, record.message()))
    if problems:
        refused = ContractRefused.of(problems)
        assert isinstance(refused, ContractRefused)
        refused.records = tuple(records)
        raise refused
    return records


class ContractRefused(TaskFileError):
    """Requests past their skills' ``contract.refuse``, found before anything moved
    (:func:`check_contracts`): a task-file error for a run (exit 2 at each state's goal),
    the outcome ``outside_contract`` for a world of a sweep.

    Attributes:
        records: every contract record of the check, the refused ones among them.
    """

    records: tuple[ContractRecord, ...] = ()

    @property
    def first_refused(self) -> ContractRecord | None:
        """The first refused record along the path (None: none)."""
        return next((r for r in self.records if r.verdict == REFUSED), None)


def validate_world(loaded: LoadedTask) -> tuple[Robot, list[ContractRecord]]:
    """``run-task --validate``'s checks on a built robot: the robot built once in the
    nominal scene, every goal checked on it
    (:func:`~orchestrator.schema.validation.check_goals`) and every skill's contract
    (:func:`check_contracts`, from the demonstration files), the problems of both at once;
    the records past ``warn`` logged as warnings. The robot does not move.

    Returns:
        the robot (for what else needs the nominal world, e.g. a sweep's footprint) and
        the contract records.

    Raises:
        TaskFileError: the robot cannot be built there (at the object to blame, or at
            ``robot``), or the goals' and the contracts' problems, all of them.
    """
    from orchestrator.schema.validation import check_goals, nominal_robot

    robot = nominal_robot(loaded)
    problems: list[Problem] = []
    records: list[ContractRecord] = []
    try:
        check_goals(loaded, robot)
    except TaskFileError as err:
        problems += err.problems
    try:
        records = check_contracts(loaded, robot)
    except TaskFileError as err:
        problems += err.problems
    if problems:
        raise TaskFileError.of(problems)
    for record in records:
        if record.verdict != INSIDE:
            log.warning("%s", record.message())
    return robot, records
