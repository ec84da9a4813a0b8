"""The orchestrator's view of a skill: start at a pose, follow a goal, step, report.

One adapter around the skills library (:mod:`skills.registry`), so the control loop
depends on this small protocol only: switching skill libraries changes this module.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from orchestrator.schema.loader import LoadedTask
from orchestrator.schema.models import ContractSpec
from orchestrator.schema.validation import demo_files
from skills.contract import SkillContract
from skills.skill import Skill

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)
#: what is trained, and where it went: the commands show it (a first run trains for
#: seconds; it should not look hung)
training_log = logging.getLogger("orchestrator.training")


class Reference(NamedTuple):
    """One step of a skill (immutable; a named tuple: one is built every tick).

    Attributes:
        pose: (7,) desired pose7 after the tick (m, unit quaternion xyzw).
        twist: (6,) desired twist ``[v (m/s), w (rad/s)]``, base frame.
        phase: 0 at the start, 1 at the end of the learned motion.
    """

    pose: FloatArray
    twist: FloatArray
    phase: float

    def finite(self) -> bool:
        """Whether every number is finite (a NaN from a skill means a safe stop)."""
        # a sum of floats is finite when every term is (cheap); only if it is not (a NaN,
        # an inf, or finite terms that overflow) are the elements checked one by one
        if math.isfinite(sum(self.pose.tolist()) + sum(self.twist.tolist())):
            return True
        return bool(np.isfinite(self.pose).all() and np.isfinite(self.twist).all())


class SkillRunner:
    """A trained pose skill stepped by the control loop.

    Args:
        name: the skill's name in the task file.
        skill: a trained :class:`skills.Skill` (pose7 data).
        skill_type: its registry type.
    """

    def __init__(
        self,
        name: str,
        skill: Skill,
        skill_type: str,
        model_stem: Path | None = None,
        contract: SkillContract | None = None,
        limits: ContractSpec | None = None,
    ) -> None:
        self.name = name
        self.skill = skill
        self.skill_type = skill_type
        #: the stem of its model files in the cache (None: not from the cache)
        self.model_stem = model_stem
        #: the region its demonstrations covered (None: unknown), and the task's limits
        self.contract = contract
        self.limits = limits if limits is not None else ContractSpec()

    def prepare(self, dt: float) -> None:
        """Get ready to be stepped every ``dt`` s (the robot's control period): a skill
        that can tabulates what its steps at that period need."""
        self.skill.prepare(dt)

    def start(self, current: FloatArray, goal: FloatArray) -> None:
        """Start the motion at pose7 ``current`` toward pose7 ``goal``."""
        self.skill.configure(start=current, goal=goal)

    def set_goal(self, goal: FloatArray) -> None:
        """Move the goal (pose7) during the motion."""
        self.skill.set_goal(goal)

    def step(self, dt: float) -> Reference:
        """Advance ``dt`` s (open loop on the skill's own state)."""
        out = self.skill.step(dt=dt)
        return Reference(np.asarray(out.pose, dtype=float), np.asarray(out.twist), out.phase)

    @property
    def duration(self) -> float:
        """The learned motion's duration in s (the demonstrations' mean)."""
        return self.skill.duration

    def params(self) -> dict[str, Any]:
        """The learned model for the log: constructor parameters and learned arrays."""
        arrays = self.skill.to_arrays()
        return {
            "name": self.name,
            "type": self.skill_type,
            "params": self.skill.get_params(),
            "arrays": {k: np.asarray(v).tolist() for k, v in arrays.items()},
            "contract": self.contract.to_dict() if self.contract is not None else None,
        }


def models_dir(loaded: LoadedTask) -> Path:
    """Where trained models are cached (``models_dir`` relative to the task file)."""
    path = Path(loaded.task.models_dir)
    return path if path.is_absolute() else loaded.base_dir / path


def train_runners(loaded: LoadedTask) -> dict[str, SkillRunner]:
    """A runner for every skill of the task, trained on demand or loaded from the cache.

    Raises:
        TaskFileError: training failed (names the skill in the file and the cause), or the
            skill is not a pose skill (the control loop steps pose7 skills): before the
            robot moves, not in the middle of a motion.
    """
    from skills import Skill, SkillError
    from skills.model_cache import fetch_model

    runners = {}
    for name, spec in loaded.task.skills.items():
        files = demo_files(loaded, name)
        try:
            cached = fetch_model(
                name, spec.type, dict(spec.params), files, models_dir(loaded), training_log.info
            )
            skill = cached.skill
        except SkillError as err:
            raise loaded.error(("skills", name), f"cannot train the skill: {err}") from err
        if not (isinstance(skill, Skill) and skill.is_pose):
            raise loaded.error(
                ("skills", name),
                f"the trained {spec.type!r} skill is not a pose skill (pose7 "
                "[x, y, z, qx, qy, qz, qw]); the robot's control loop steps pose skills only",
            )
        log.info("skill %s ready (%d demonstrations)", name, len(files))
        stem = cached.stem if cached.saved else None
        runners[name] = SkillRunner(name, skill, spec.type, stem, cached.contract, spec.contract)
    return runners
