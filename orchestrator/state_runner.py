"""What one state does each tick: gripper actions, its motions, dwell, checks, monitors.

A :class:`StateRunner` is created when the machine enters a state and follows a small
lifecycle (py_trees' habit): :meth:`~StateRunner.initialise` at the state's first tick
(stops its arms, starts the entry's gripper actions, initialises the monitors; nothing is
commanded before, so the transition is logged first), then every tick
:meth:`~StateRunner.update` before the robot steps (it sends commands) and
:meth:`~StateRunner.check` after (it reads the snapshot; monitors run there), and
:meth:`~StateRunner.terminate` when it ends, whatever the reason (its arms hold).

Phases: ``enter`` (gripper actions on entry) -> ``move`` (every motion toward its goal,
until each has reached it within its tolerances and its learned motion is over) ->
``dwell`` (hold) -> ``exit`` (gripper actions on exit) -> checks -> an outcome.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hal.collision_distance import CollisionDistance
from hal.diff_ik import DifferentialIK
from hal.robot import Robot
from hal.snapshot import Snapshot
from orchestrator.check import CHECKS, Check, CheckResult
from orchestrator.contracts import OUTSIDE_CONTRACT, REFUSED, ContractRecord, judge
from orchestrator.goals import FloatArray, GoalResolver
from orchestrator.monitor import DEFAULT_MONITORS, MONITORS, Monitor
from orchestrator.motion_runner import MotionRunner
from orchestrator.plugin import PluginContext
from orchestrator.schema.models import GripperAction, StateSpec
from orchestrator.skill_runner import Reference, SkillRunner


@dataclass(frozen=True)
class Ending:
    """How a state ended: the outcome (a trigger of the machine) and why."""

    outcome: str
    reason: str


@dataclass(frozen=True)
class CheckRecord:
    """One check's verdict at the end of a state (for the run's result and log)."""

    state: str
    check: str
    result: CheckResult

    def to_dict(self) -> dict[str, Any]:
        return {
            "state": self.state,
            "check": self.check,
            "passed": self.result.passed,
            "reason": self.result.reason,
            "figures": dict(self.result.figures),
        }


class StateRunner:
    """Runs one state of the task on a robot.

    Args:
        name: the state's name; spec: its specification.
        robot: the robot; resolver: resolves goals; runners: the task's skills by name.
        iks: the differential IK of every arm.
        context: what checks and monitors may know (the scene, the state's arms).
        teaching: runs a teaching state (``spec.teach``) in one go and returns its ending.
        avoid: the robot's collision distance: the skills' motions slide along obstacles
            (:class:`~orchestrator.motion_runner.MotionRunner`); None: they do not.
    """

    def __init__(
        self,
        name: str,
        spec: StateSpec,
        robot: Robot,
        resolver: GoalResolver,
        runners: Mapping[str, SkillRunner],
        iks: Mapping[str, DifferentialIK],
        context: PluginContext,
        teaching: Callable[[StateRunner], Ending] | None = None,
        avoid: CollisionDistance | None = None,
    ) -> None:
        self.name = name
        self.spec = spec
        self.robot = robot
        self.resolver = resolver
        self.teaching = teaching
        self.context = context
        self._runners = runners
        self._iks = iks
        #: the robot's collision distance for the skills' motions (None: not avoiding)
        self._avoid = avoid
        self._success_reason = "goal reached"
        self.arms = spec.arms()
        self.started = robot.time
        self._dt = robot.dt
        self.phase = "enter"
        self.phase_started = self.started
        self.ticks = 0
        self.initialised = False
        self.terminated = False
        self.motions: dict[str, MotionRunner] = {}
        self.monitors: list[Monitor] = []
        self.check_records: list[CheckRecord] = []
        self.contract_records: list[ContractRecord] = []
        self._pending: list[GripperAction] = []
        self._pending_since = 0

    # -- the primary motion, for the status line and the log ---------------------------
    @property
    def _primary(self) -> MotionRunner | None:
        return next(iter(self.motions.values()), None)

    @property
    def goal(self) -> FloatArray | None:
        """(4, 4) goal of the state's first motion (None: it moves no arm)."""
        m = self._primary
        return m.goal if m is not None else None

    @property
    def distance(self) -> float:
        """The largest distance of a motion's gripper to its goal, m."""
        return max((m.distance for m in self.motions.values()), default=0.0)

    @property
    def reference(self) -> Reference | None:
        """The first motion's latest skill reference."""
        m = self._primary
        return m.reference if m is not None else None

    # -- lifecycle -----------------------------------------------------------------------
    def initialise(self) -> None:
        """First tick: motions planned, arms held, entry actions started, monitors set."""
        self.initialised = True
        self.started = self.phase_started = self.robot.time
        spec = self.spec
        for arm, motion in spec.motion_list():
            runner = self._runners.get(motion.skill) if motion.skill is not None else None
            avoid = self._avoid if runner is not None else None
            self.motions[arm] = MotionRunner(
                arm, motion, self.robot, self.resolver, runner, self._iks[arm], avoid
            )
        for arm in self.arms:
            self.robot.arm(arm).stop()
        self.monitors = self._make_monitors()
        snapshot = self.resolver.snapshot
        for monitor in self.monitors:
            monitor.initialise(snapshot)
        self._start_actions(spec.on_enter)

    def _make_monitors(self) -> list[Monitor]:
        configured = self.spec.monitors
        chosen: dict[str, Any] = {}
        if self.motions or self.spec.teach is not None:
            chosen.update(
                {n: MONITORS.get(n).Params.model_validate(p) for n, p in DEFAULT_MONITORS.items()}
            )
        for name, params in configured:  # (monitor name, its parameters or None)
            if params is not None:
                chosen[name] = params
        return [MONITORS.get(n)(p, self.context) for n, p in chosen.items()]

    def terminate(self) -> None:
        """The state ends: its arms hold, its monitors are told (once)."""
        if self.terminated:
            return
        self.terminated = True
        for arm in self.arms:
            self.robot.arm(arm).stop()
        for monitor in self.monitors:
            monitor.terminate()

    # -- phases --------------------------------------------------------------------------
    def _gripper_arm(self, action: GripperAction) -> str:
        arm = action.arm or (self.arms[0] if self.arms else None)
        assert arm is not None  # validation: a gripper action names an arm or the state has one
        return arm

    def _start_actions(self, actions: list[GripperAction]) -> None:
        for action in actions:
            gripper = self.robot.gripper(self._gripper_arm(action))
            gripper.open() if action.gripper == "open" else gripper.close()
        self._pending = [a for a in actions if a.wait]
        self._pending_since = self.ticks

    def _actions_done(self) -> bool:
        if not self._pending:
            return True
        if self.ticks <= self._pending_since:  # no snapshot since the command yet
            return False
        grippers = self.resolver.snapshot.grippers
        return not any(grippers[self._gripper_arm(a)].moving for a in self._pending)

    def _set_phase(self, phase: str) -> None:
        self.phase = phase
        self.phase_started = self.robot.time

    def _begin_motion(self) -> Ending | None:
        """The motions start (or the state ends: a request outside a skill's contract)."""
        self._set_phase("move")
        refused = None
        for arm, motion in self.motions.items():
            if motion.runner is None:
                continue
            entry = self.resolver.gripper_pose(arm)
            record = judge(self.name, arm, motion.runner, entry, motion.goal)
            if record is not None:
                self.contract_records.append(record)
                if record.verdict == REFUSED and refused is None:
                    refused = Ending(OUTSIDE_CONTRACT, record.message())
        if refused is not None:
            return refused
        for motion in self.motions.values():
            motion.start()
        return None

    # -- each tick ---------------------------------------------------------------------
    def update(self) -> Ending | None:
        """Send this tick's commands (before the robot steps)."""
        if not self.initialised:
            self.initialise()
        self.ticks += 1
        now = self.resolver.snapshot.time  # the robot's time (its last step's snapshot)
        if now - self.started > self.spec.timeout:
            return Ending(
                "timeout", f"not finished within {self.spec.timeout} s (phase {self.phase})"
            )
        if self.phase == "enter":
            if not self._actions_done():
                return None
            refused = self._begin_motion()
            if refused is not None:
                return refused
        if self.phase == "move" and self.spec.teach is not None and self.teaching is not None:
            self._set_phase("teach")
            ending = self.teaching(self)
            for arm in self.arms:
                self.robot.arm(arm).stop()
            if ending.outcome != "succeeded":
                return ending
            self._success_reason = ending.reason
            self._set_phase("dwell")
            return None
        if self.phase == "move":
            done = True
            for motion in self.motions.values():
                failed = motion.step(self.ticks)
                if failed is not None:
                    return Ending("skill_error", failed)
                done = done and motion.done
            if done:  # every motion (the state ends when all have)
                self._set_phase("dwell")
            return None
        if self.phase == "dwell" and now - self.phase_started >= self.spec.dwell:
            self._set_phase("exit")
            for arm in self.arms:
                self.robot.arm(arm).stop()
            self._start_actions(self.spec.on_exit)
        if self.phase == "exit" and self._actions_done():
            return self._checks()
        return None

    def check(self, snapshot: Snapshot) -> Ending | None:
        """Monitors after the robot stepped (``snapshot``: its result)."""
        motions = self.motions
        for motion in motions.values():
            motion.observe()
        for monitor in self.monitors:
            alarm = monitor.update(snapshot, motions)
            if alarm is not None:
                return Ending(alarm.outcome, alarm.reason)
        return None

    def _checks(self) -> Ending:
        snapshot = self.resolver.snapshot
        failed: CheckResult | None = None
        for spec in self.spec.checks:
            params: Any = spec  # the check's parameter model, tagged with its name
            check: Check = CHECKS.get(spec.check)(params, self.context)
            result = check.evaluate(snapshot)
            self.check_records.append(CheckRecord(self.name, spec.check, result))
            if not result.passed and failed is None:
                failed = result
        if failed is not None:
            return Ending(failed.outcome, failed.reason)
        checked = ", checks passed" if self.spec.checks else ""
        return Ending("succeeded", self._success_reason + checked)
