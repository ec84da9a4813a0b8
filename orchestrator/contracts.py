"""Skill contracts at run time: how far a state asks a skill outside its demonstrations.

When a state's motion starts (and for ``--validate``, along the success path) its
requested start (the gripper now) and goal are measured against the region the skill's
demonstrations covered (:class:`skills.contract.SkillContract`, in demonstration
spreads). Past the skill's ``contract.warn`` (task file) the record says ``warn`` and a
warning is logged; past ``contract.refuse`` it says ``refused`` and the state ends with the
outcome ``outside_contract`` before the arm moves. Every record goes into the run's result
(``contracts``) and the log's ``result`` metadata.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from hal.robot import Robot
from orchestrator.exceptions import TaskFileError
from orchestrator.goals import FloatArray
from orchestrator.schema.loader import LoadedTask
from orchestrator.schema.models import ContractSpec
from orchestrator.skill_runner import SkillRunner
from skills.contract import SkillContract

log = logging.getLogger(__name__)

INSIDE, WARN, REFUSED = "inside", "warn", "refused"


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


def check_contracts(loaded: LoadedTask, robot: Robot) -> list[ContractRecord]:
    """``--validate``'s contracts: every motion of the success path with a skill, from
    where the previous motion of its arm ended to its goal resolved on ``robot``, against
    the region of the skill's demonstration files (nothing is trained).

    Raises:
        TaskFileError: a request past its skill's ``contract.refuse`` (naming the state's
            goal in the file), or demonstrations that cannot be read.
    """
    from orchestrator.schema.validation import demo_files, planned_motions
    from skills import SkillError
    from skills.model_cache import demonstration_contract

    contracts: dict[str, SkillContract] = {}
    records, problems = [], []
    for planned in planned_motions(loaded, robot):
        skill = planned.motion.skill
        if skill is None or planned.goal is None:
            continue
        if skill not in contracts:
            try:
                contracts[skill] = demonstration_contract(demo_files(loaded, skill))
            except SkillError as err:
                raise loaded.error(("skills", skill), str(err)) from err
        limits = loaded.task.skills[skill].contract
        record = measure(
            planned.state, planned.arm, skill, contracts[skill], limits, planned.start, planned.goal
        )
        records.append(record)
        if record.verdict == REFUSED:
            problems.append(loaded.problem(planned.where, record.message()))
    if problems:
        raise TaskFileError.of(problems)
    return records
