"""The framework's control loop: one tick per HAL period, the machine fires the outcomes.

Each tick (STYLE habit 7, METHOD §9): the active state sends its commands (skill step ->
feedback -> differential IK -> joint velocities, per moving arm), the robot steps and
returns its snapshot, the state's monitors read it (collisions, dropped objects), an
ending fires the machine's trigger, the tick observers (the MCAP logger, the progress
display) are called with the loop (its :attr:`ControlLoop.snapshot` is the tick's).
Nothing here writes a log: observers subscribe to :meth:`ControlLoop.subscribe_tick` and
to the machine.
"""

from __future__ import annotations

import logging
import time as wall
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from hal.diff_ik import DifferentialIK
from hal.events import Signal
from hal.pose import to_pose7
from hal.robot import Robot
from hal.snapshot import Snapshot
from orchestrator.contracts import ContractRecord
from orchestrator.goals import GoalResolver
from orchestrator.machine import INTERRUPTED, TaskMachine, TransitionRecord
from orchestrator.plugin import PluginContext
from orchestrator.schema.loader import LoadedTask
from orchestrator.skill_runner import SkillRunner
from orchestrator.state_runner import CheckRecord, Ending, StateRunner

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    """How a run ended (also the MCAP ``result`` metadata).

    Attributes:
        outcome: the final outcome; success: whether it is a success final;
        reason: why the last state ended; time: robot time in s; states: the states
        entered, in order; wall_s: wall time of the loop;
        checks: every check evaluated, in order (state, check, passed, reason, figures);
        figures: the checks' figures by name, the last evaluation of each (e.g.
            ``poured_ml``, ``spilled_ml``, ``error_m``).
        contracts: every motion's request against its skill's contract, in order (state,
            arm, skill, start and goal distance in demonstration spreads, verdict:
            :mod:`orchestrator.contracts`).
        signal: the number of the signal that stopped the run (SIGINT, SIGTERM), None
            when none did.
    """

    outcome: str
    success: bool
    reason: str
    time: float
    states: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    checks: list[dict[str, Any]] = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)
    signal: int | None = None
    contracts: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-able data; the figures at the top level (a figure named like
        one of the result's own keys only in ``checks``)."""
        core: dict[str, Any] = {
            "outcome": self.outcome,
            "success": self.success,
            "reason": self.reason,
            "time": round(self.time, 4),
            "states": self.states,
            "wall_s": round(self.wall_s, 3),
            "checks": self.checks,
            "contracts": self.contracts,
        }
        if self.signal is not None:
            core["signal"] = self.signal
        return {**{k: v for k, v in self.figures.items() if k not in core}, **core}


TickObserver = Callable[["ControlLoop"], None]


class ControlLoop:
    """Runs a validated task on a robot.

    Args:
        loaded: the validated task file.
        robot: the robot, already in its world.
        runners: trained skills by the task file's skill names.
    """

    def __init__(self, loaded: LoadedTask, robot: Robot, runners: dict[str, SkillRunner]) -> None:
        self.loaded = loaded
        self.task = loaded.task
        self.robot = robot
        self.runners = runners
        for runner in runners.values():
            runner.prepare(robot.dt)
        self.snapshot: Snapshot = robot.snapshot()
        self.resolver = GoalResolver(robot)
        self.iks = {side: DifferentialIK(robot.arm(side)) for side in robot.arms}
        self.machine = TaskMachine(self.task)
        self.last_ending: Ending | None = None
        self.check_records: list[CheckRecord] = []
        self.contract_records: list[ContractRecord] = []
        #: the robot's collision distance for the skills' motions (robot.avoid_obstacles)
        self._avoid = robot.collision_distance() if self.task.robot.avoid_obstacles else None
        self.ticks: Signal[ControlLoop] = Signal()
        self._should_stop: Callable[[], str | None] | None = None
        self._end: Ending | None = None  # an observer's end_run, until the state ends
        self.machine.subscribe(self._on_transition)
        self.active: StateRunner | None = None
        self._enter(self.task.initial)

    # -- observers -----------------------------------------------------------------------
    def subscribe_tick(self, observer: TickObserver) -> Callable[[], None]:
        """Call ``observer(loop)`` after every tick; returns a function that unsubscribes."""
        return self.ticks.subscribe(observer)

    @property
    def attempts(self) -> Counter[str]:
        """Entries of each state so far (the machine's count)."""
        return self.machine.attempts

    @property
    def visited(self) -> list[str]:
        """The states entered, in order."""
        return self.machine.visited

    def _on_transition(self, record: TransitionRecord) -> None:
        if self.active is not None:
            self.active.terminate()
            self.check_records += self.active.check_records
            self.contract_records += self.active.contract_records
        if record.dest in self.machine.finals:
            self.active = None
            for arm in self.robot.arms.values():
                arm.stop()
            return
        self._enter(record.dest)

    def _enter(self, name: str) -> None:
        spec = self.task.states[name]
        context = PluginContext(
            name, spec.arms(), self.task.scene, self.snapshot, self.loaded.scene_base_dir
        )
        self.active = StateRunner(
            name,
            spec,
            self.robot,
            self.resolver,
            self.runners,
            self.iks,
            context,
            self._teach,
            self._avoid,
        )
        log.info("entered %s (attempt %d)", name, self.machine.attempts[name])

    def _notify_tick(self) -> None:
        self.ticks.emit(self)

    def _teach(self, state: StateRunner) -> Ending:
        from orchestrator.teach_state import TeachingInterrupted, run_teaching

        def on_step() -> None:
            # the teaching pipeline owns its loop while it runs: tick observers (the log)
            # and the stop flag (Ctrl-C) are served from inside it, once per robot step
            self._take(self.robot.snapshot())
            self._notify_tick()
            reason = self._should_stop() if self._should_stop is not None else None
            if self._end is not None:
                reason = self._end.reason
            if reason:
                raise TeachingInterrupted(reason)

        mocap, teach = self.task.robot.mocap, state.spec.teach
        assert mocap is not None and teach is not None
        outcome, reason = run_teaching(
            self.robot,
            state.arms[0],
            teach,
            mocap,
            self.loaded.base_dir,
            on_step,
            {"task": self.task.name, "state": state.name},
        )
        end = self._end
        if end is not None:  # stopped by an observer: the state ends with its outcome
            return end if outcome == INTERRUPTED else Ending(end.outcome, f"{end.reason}; {reason}")
        return Ending(outcome, reason)

    # -- the loop ------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """Name of the current state (or final outcome)."""
        return self.machine.state

    @property
    def finished(self) -> bool:
        return self.machine.finished

    def _take(self, snapshot: Snapshot) -> None:
        self.snapshot = snapshot
        self.resolver.update(snapshot)

    def tick(self) -> None:
        """One control period (none after :meth:`end_run`: the active state ends)."""
        active = self.active
        if active is None:
            return
        if self._end is not None:
            self.end_state(self._end)
            return
        ending = active.update()
        if ending is not None:
            active.terminate()  # hold before the step, not one step later
        snapshot = self.snapshot = self.resolver.snapshot = self.robot.step()  # as _take
        if ending is None:
            ending = active.check(snapshot)
        self.ticks.emit(self)  # as _notify_tick
        if ending is not None:
            self.end_state(ending)

    def end_state(self, ending: Ending) -> None:
        """Leave the active state with ``ending`` (the machine resolves retries)."""
        active = self.active
        if active is None:
            return
        outcome, reason, _, _ = self.machine.resolve(ending.outcome, ending.reason)
        self.last_ending = Ending(outcome, reason)
        log.info("%s: %s (%s)", active.name, outcome, reason)
        goal = active.goal
        self.machine.fire(
            ending.outcome,
            reason=ending.reason,
            time=self.robot.time,
            time_in_state=self.robot.time - active.started,
            goal=None if goal is None else [round(float(v), 6) for v in to_pose7(goal)],
        )

    def interrupt(self, reason: str = "interrupted by the user") -> None:
        """Stop the arms and end in the default failure outcome (Ctrl-C)."""
        if self.active is not None:
            self.end_state(Ending(INTERRUPTED, reason))
        for arm in self.robot.arms.values():
            arm.stop()

    def end_run(self, outcome: str, reason: str) -> None:
        """Stop the arms now and end the run with ``outcome`` at the next tick: the active
        state ends with it, and the machine goes to its default failure final (as
        :meth:`interrupt` does with ``interrupted``). What an observer calls when the run
        cannot go on, e.g. the log's writer failed (``log_error``) or the log is full
        (``log_full``); the first call counts."""
        if self._end is None and not self.finished:
            events = self.machine.machine.events
            if outcome not in events:  # an outcome no state names: the default failure
                for name in self.task.states:
                    self.machine.machine.add_transition(outcome, name, self.machine.default_failure)
            self._end = Ending(outcome, reason)
        for arm in self.robot.arms.values():
            arm.stop()

    def run(
        self,
        realtime: bool = False,
        max_time: float | None = None,
        should_stop: Callable[[], str | None] | None = None,
    ) -> RunResult:
        """Tick until a final outcome (or ``max_time`` s of robot time).

        ``realtime`` paces the ticks to the wall clock; ``should_stop`` is polled every tick
        and, when it returns a reason, the run is interrupted (Ctrl-C).
        """
        start_wall = wall.perf_counter()
        self._should_stop = should_stop
        t0 = self.robot.time
        limit = max_time if max_time is not None else self._time_budget()
        over_budget = False
        while not self.finished:
            if should_stop is not None:
                reason = should_stop()
                if reason:
                    self.interrupt(reason)
                    break
            if self.robot.time - t0 > limit:
                reason = f"the task took longer than {limit:.0f} s"
                if over_budget:  # its timeout led to another state, not to a final: stop
                    self.interrupt(reason)
                    break
                over_budget = True
                self.end_state(Ending("timeout", reason))
                continue
            self.tick()
            if realtime:
                ahead = (self.robot.time - t0) - (wall.perf_counter() - start_wall)
                if ahead > 0:
                    wall.sleep(ahead)
        return self.result(wall.perf_counter() - start_wall)

    def _time_budget(self) -> float:
        return sum(s.timeout * (s.retries + 1) for s in self.task.states.values()) + 1.0

    def result(self, wall_s: float = 0.0) -> RunResult:
        """The run's result so far."""
        ending = self.last_ending
        records = list(self.check_records)
        contracts = list(self.contract_records)
        if self.active is not None:
            records += self.active.check_records
            contracts += self.active.contract_records
        figures: dict[str, Any] = {}
        for record in records:
            figures.update(record.result.figures)
        return RunResult(
            outcome=self.machine.state,
            success=self.machine.is_success,
            reason=ending.reason if ending is not None else "",
            time=self.robot.time,
            states=list(self.visited),
            wall_s=wall_s,
            checks=[r.to_dict() for r in records],
            figures=figures,
            contracts=[c.to_dict() for c in contracts],
        )
