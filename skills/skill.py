"""The lifecycle every skill implements, and what one control tick returns.

The orchestrator owns the loop (STYLE habit 7). For a skill it:

1. creates it from the registry (:func:`skills.registry.get_or_train`), already trained;
2. calls ``configure(start=current, goal=goal)`` (pose7 ``[x, y, z, qx, qy, qz, qw]`` for
   a pose skill, metres and a unit quaternion);
3. each tick calls ``step(dt=0.01)`` - open loop on the skill's own state - or
   ``step(y=measured, dt=0.01)`` to replace the skill's position/orientation by the measured
   one (its velocity state is kept), and sends ``SkillStep.pose`` / ``SkillStep.twist`` to the
   robot;
4. may call ``set_goal(new_goal)`` at any time (an obstacle, a moved bottle);
5. stops when ``SkillStep.done`` (phase >= 1 and :meth:`Skill.converged`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from pydantic import BaseModel

FloatArray = NDArray[np.float64]


class SkillStep(NamedTuple):
    """The result of one control tick (immutable; a named tuple: one is built every tick).

    Attributes:
        pose: (n_dims,) desired state after the tick; for a pose skill
            ``[x, y, z, qx, qy, qz, qw]`` (metres, unit quaternion).
        twist: desired velocity; for a pose skill (6,) ``[vx, vy, vz, wx, wy, wz]``
            (m/s, world-frame rad/s), else (n_dims,) in data units per second.
        phase: ``t / tau``, 0 at the start, 1 at the demonstrations' mean duration.
        done: phase >= 1 and converged to the goal within the skill's tolerances.
    """

    pose: FloatArray
    twist: FloatArray
    phase: float
    done: bool


class Skill(ABC):
    """A learnable, steppable motion: ``imitate`` -> ``configure`` -> ``step``... -> done."""

    #: the model of the constructor's parameters (task-file schema and checks; its fields
    #: the constructor's parameters, see :func:`skills.registry.params_model`); None: the
    #: parameters are an open mapping the constructor alone checks
    Params: ClassVar[type[BaseModel] | None] = None

    @abstractmethod
    def imitate(self, T: FloatArray | Sequence[FloatArray], Y: Any) -> Skill:
        """Learn from demonstrations; returns ``self``."""

    @abstractmethod
    def configure(self, start: Any = None, goal: Any = None) -> None:
        """Set start and/or goal; the start resets the state."""

    @abstractmethod
    def set_goal(self, goal: Any) -> None:
        """Change the goal, also in the middle of a motion."""

    @abstractmethod
    def step(self, y: Any = None, dt: float | None = None) -> SkillStep:
        """Advance one tick of ``dt`` s; ``y`` optionally feeds back the measured state."""

    @abstractmethod
    def reset(self) -> None:
        """Back to the configured start, time 0."""

    @abstractmethod
    def converged(self, tol_pos: float | None = None, tol_rot: float | None = None) -> bool:
        """At the goal (position, orientation) and nearly still."""

    @abstractmethod
    def get_params(self) -> dict[str, Any]:
        """Constructor parameters, JSON-able."""

    @abstractmethod
    def to_arrays(self) -> dict[str, FloatArray]:
        """The learned model as named float arrays (for NPZ, never pickle)."""

    @classmethod
    @abstractmethod
    def from_arrays(cls, params: dict[str, Any], arrays: dict[str, FloatArray]) -> Skill:
        """Rebuild a trained skill from :meth:`get_params` and :meth:`to_arrays`."""

    def prepare(self, dt: float) -> None:  # noqa: B027 (an optional hook)
        """Get ready to be stepped every ``dt`` s (a skill may tabulate what its steps at
        that period need); the default does nothing."""

    @property
    def duration(self) -> float:
        """The learned motion's duration in s (0: not known)."""
        return 0.0

    @property
    def is_pose(self) -> bool:
        """Whether the trained skill steps pose7 ``[x, y, z, qx, qy, qz, qw]`` with (6,)
        twists - what the robot's control loop needs; a skill says so from what it declares
        and learned, never from the numbers. The default: False."""
        return False
