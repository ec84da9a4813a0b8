"""Monitors: conditions watched every tick while a state runs.

A monitor is a :class:`Monitor` subclass registered in :data:`MONITORS`
(``monitors: {holding: {object: bottle}}`` in a task file), with its parameters as a
:class:`~orchestrator.plugin.PluginParams` model; an installed package adds one through an
entry point in the group ``baxter_pbd.monitors``. Its lifecycle follows the state's:
created at the state's entry, :meth:`Monitor.initialise` with the entry snapshot,
:meth:`Monitor.update` after every robot step, which may end the state with one of the
monitor's :attr:`Monitor.outcomes`. The ``collision`` and ``tracking_error`` monitors
watch every moving state unless the state configures them otherwise.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from hal.registry import Registry
from hal.snapshot import Snapshot
from orchestrator.plugin import Plugin

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Alarm:
    """A monitor ending its state: the outcome (a trigger of the machine) and why."""

    outcome: str
    reason: str


class MotionView(Protocol):
    """What a monitor may know of one arm's motion this tick (the state's motion runner).

    Attributes:
        tracked: the 7 numbers of the pose7 of the skill's reference the gripper must
            follow now (None: no skill, or the motion is not moving);
        tracking_m: the gripper's distance (m) to that reference's position in this
            tick's snapshot (None when nothing is tracked);
        goal: (4, 4) the motion's goal pose;
        tube_m: the spread (m) of the skill's demonstrations about their mean shape at
            the reference's phase now (:attr:`skills.contract.SkillContract.tube`; None:
            no skill, not moving, or not known).
    """

    @property
    def tracked(self) -> Sequence[float] | None: ...

    @property
    def tracking_m(self) -> float | None: ...

    @property
    def tube_m(self) -> float | None: ...

    @property
    def goal(self) -> FloatArray: ...


class Monitor(Plugin):
    """One monitor of a state (:class:`~orchestrator.plugin.Plugin`: ``params``,
    ``context``; ``outcomes``: what :meth:`update` may end a state with)."""

    def initialise(self, snapshot: Snapshot) -> None:
        """Called with the snapshot at the state's entry."""

    @abstractmethod
    def update(self, snapshot: Snapshot, motions: Mapping[str, MotionView]) -> Alarm | None:
        """After a robot step: an :class:`Alarm` ends the state, None lets it run.

        Args:
            motions: the state's moving arms and their motions, by arm name.
        """

    def terminate(self) -> None:
        """Called when the state ends, whatever the reason."""


#: monitors by name
MONITORS: Registry[type[Monitor]] = Registry("monitor", builtins=("orchestrator.monitors",))
#: monitors every moving state has, with these parameters, unless it sets them itself
DEFAULT_MONITORS: dict[str, dict[str, object]] = {"collision": {}, "tracking_error": {}}
