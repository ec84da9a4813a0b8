"""The framework's control loop: one tick per HAL period, the machine fires the outcomes.

Each tick (STYLE habit 7, METHOD §9): the active state sends its commands (skill step ->
feedback -> differential IK -> joint velocities), the robot steps, the state's monitors
read the result (collisions, dropped objects), an ending fires the machine's trigger, the
tick observers (the MCAP logger, the progress display) are called. Nothing here writes a
log: observers subscribe to :meth:`ControlLoop.subscribe_tick` and to the machine.
"""

from __future__ import annotations

import logging
import time as wall
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from hal.diff_ik import DifferentialIK
from hal.events import Event, EventKind
from hal.robot import Robot
from orchestrator.goals import GoalResolver
from orchestrator.machine import INTERRUPTED, TaskMachine, TransitionRecord
from orchestrator.pose import to_pose7
from orchestrator.schema.loader import LoadedTask
from orchestrator.schema.models import RETRY
from orchestrator.skill_runner import SkillRunner
from orchestrator.state_runner import Ending, StateRunner

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    """How a run ended (also the MCAP ``result`` metadata)."""

    outcome: str
    success: bool
    reason: str
    time: float
    poured_ml: float
    spilled_ml: float
    in_bottle_ml: float
    states: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "outcome": self.outcome,
            "success": self.success,
            "reason": self.reason,
            "time": round(self.time, 4),
            "poured_ml": round(self.poured_ml, 3),
            "spilled_ml": round(self.spilled_ml, 3),
            "in_bottle_ml": round(self.in_bottle_ml, 3),
            "states": self.states,
            "wall_s": round(self.wall_s, 3),
        }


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
        self.resolver = GoalResolver(robot)
        self.iks = {side: DifferentialIK(robot.arm(side)) for side in robot.arms}
        self.machine = TaskMachine(self.task)
        self.attempts: Counter[str] = Counter()
        self.visited: list[str] = []
        self.last_ending: Ending | None = None
        self._collided: set[str] = set()
        self._tick_observers: list[TickObserver] = []
        self._should_stop: Callable[[], str | None] | None = None
        robot.events.subscribe(self._on_event)
        self.machine.subscribe(self._on_transition)
        self.active: StateRunner | None = None
        self._enter(self.task.initial)

    # -- observers -----------------------------------------------------------------------
    def subscribe_tick(self, observer: TickObserver) -> None:
        """Call ``observer(loop)`` after every tick."""
        self._tick_observers.append(observer)

    def _on_event(self, event: Event) -> None:
        if event.kind is EventKind.COLLISION_REFUSED:
            self._collided.add(event.source)

    def _on_transition(self, record: TransitionRecord) -> None:
        if record.dest in self.machine.finals:
            self.active = None
            for arm in self.robot.arms.values():
                arm.stop()
            return
        self._enter(record.dest)

    def _enter(self, name: str) -> None:
        spec = self.task.states[name]
        self.attempts[name] += 1
        self.visited.append(name)
        runner = self.runners.get(spec.skill) if spec.skill is not None else None
        self.active = StateRunner(
            name, spec, self.robot, self.resolver, runner, self.iks[spec.arm], self._teach
        )
        log.info("entered %s (attempt %d)", name, self.attempts[name])

    def _notify_tick(self) -> None:
        for observer in self._tick_observers:
            observer(self)

    def _teach(self, state: StateRunner) -> Ending:
        from orchestrator.teach_state import TeachingInterrupted, run_teaching

        def on_step() -> None:
            # the teaching pipeline owns its loop while it runs: tick observers (the log)
            # and the stop flag (Ctrl-C) are served from inside it, once per robot step
            self._notify_tick()
            reason = self._should_stop() if self._should_stop is not None else None
            if reason:
                raise TeachingInterrupted(reason)

        mocap, teach = self.task.robot.mocap, state.spec.teach
        assert mocap is not None and teach is not None
        outcome, reason = run_teaching(
            self.robot,
            state.spec.arm,
            teach,
            mocap,
            self.loaded.base_dir,
            on_step,
            {"task": self.task.name, "state": state.name},
        )
        return Ending(outcome, reason)

    # -- the loop ------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """Name of the current state (or final outcome)."""
        return self.machine.state

    @property
    def finished(self) -> bool:
        return self.machine.finished

    def tick(self) -> None:
        """One control period."""
        active = self.active
        if active is None:
            return
        ending = active.update()
        self._collided.clear()
        self.robot.step()
        if ending is None:
            ending = active.check(active.spec.arm in self._collided)
        self._notify_tick()
        if ending is not None:
            self.end_state(ending)

    def end_state(self, ending: Ending) -> None:
        """Leave the active state with ``ending`` (honouring retries)."""
        active = self.active
        if active is None:
            return
        outcome = ending.outcome
        name = active.name
        if (
            self.machine.target(name, outcome) == RETRY
            and self.attempts[name] > active.spec.retries
        ):
            outcome = "retries_exhausted"
            ending = Ending(outcome, f"{ending.reason}; no retries left ({active.spec.retries})")
        self.last_ending = ending
        dest = self.machine.target(name, outcome)
        attempt = self.attempts[name] + 1 if dest in (RETRY, name) else self.attempts[dest] + 1
        log.info("%s: %s (%s)", name, outcome, ending.reason)
        self.machine.fire(
            outcome,
            time=self.robot.time,
            reason=ending.reason,
            time_in_state=self.robot.time - active.started,
            goal=[round(float(v), 6) for v in to_pose7(active.goal)],
            attempt=attempt,
        )

    def interrupt(self, reason: str = "interrupted by the user") -> None:
        """Stop the arms and end in the default failure outcome (Ctrl-C)."""
        if self.active is not None:
            self.end_state(Ending(INTERRUPTED, reason))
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
        while not self.finished:
            if should_stop is not None:
                reason = should_stop()
                if reason:
                    self.interrupt(reason)
                    break
            if self.robot.time - t0 > limit:
                self.end_state(Ending("timeout", f"the task took longer than {limit:.0f} s"))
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
        liquid = self.robot.world.liquid()
        ending = self.last_ending
        return RunResult(
            outcome=self.machine.state,
            success=self.machine.is_success,
            reason=ending.reason if ending is not None else "",
            time=self.robot.time,
            poured_ml=liquid.poured,
            spilled_ml=liquid.spilled,
            in_bottle_ml=liquid.in_bottle,
            states=list(self.visited),
            wall_s=wall_s,
        )
