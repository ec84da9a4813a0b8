"""Checks: what must hold when a state has done its motion, for it to succeed.

A check is a :class:`Check` subclass registered in :data:`CHECKS` under the name a task
file uses (``checks: [{check: placed, object: cup, on: coaster}]``), with its parameters
as a :class:`~orchestrator.plugin.PluginParams` model (fields naming scene objects or
arms use :mod:`orchestrator.references`, so validation checks them). An installed
package adds one through an entry point in the group ``baxter_pbd.checks``.

:meth:`Check.evaluate` reads one snapshot and returns a :class:`CheckResult`: whether it
passed, why, and the figures it measured (``poured_ml``, ``error_m``); the figures go
into the run's result and its log.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, field

from hal.registry import Registry
from hal.snapshot import Snapshot
from orchestrator.plugin import Plugin


@dataclass(frozen=True)
class CheckResult:
    """Attributes:
    passed: whether the check holds; reason: one line saying what was measured;
    figures: the measured values by name (numbers, or strings for names);
    outcome: the state's outcome when it fails (``check_failed`` unless the check says).
    """

    passed: bool
    reason: str
    figures: dict[str, float | str | None] = field(default_factory=dict)
    outcome: str = "check_failed"


class Check(Plugin):
    """One check of a state (:class:`~orchestrator.plugin.Plugin`: ``params``, ``context``;
    ``outcomes``: what :meth:`evaluate` may report besides ``check_failed``)."""

    @abstractmethod
    def evaluate(self, snapshot: Snapshot) -> CheckResult:
        """Whether the check holds in ``snapshot`` (the state's last)."""


#: checks by name
CHECKS: Registry[type[Check]] = Registry("check", builtins=("orchestrator.checks",))
