"""What one state does each tick: gripper actions, the skill's motion, dwell, checks.

A :class:`StateRunner` is created when the machine enters a state and goes through the
phases ``enter`` (gripper actions on entry) -> ``move`` (the skill toward the goal, until
the goal is reached within the tolerances and the learned motion is over) -> ``dwell``
(hold at the goal) -> ``exit`` (gripper actions on exit) -> checks -> an outcome.
``update`` runs before the robot steps (it sends commands), ``check`` after (it reads the
result); either may return an :class:`Ending`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hal.diff_ik import DifferentialIK, pose_error
from hal.robot import Robot
from orchestrator.goals import FloatArray, GoalResolver
from orchestrator.pose import from_pose7, rotation_angle, to_pose7
from orchestrator.schema.models import GripperAction, PouredCheck, SpilledCheck, StateSpec
from orchestrator.skill_runner import Reference, SkillRunner

#: feedback gains from the skill's reference to the measured pose [1/s].
GAIN_POSITION = 8.0
GAIN_ROTATION = 6.0
#: re-resolve a following goal every n ticks.
FOLLOW_EVERY = 5


@dataclass(frozen=True)
class Ending:
    """How a state ended: the outcome (a trigger of the machine) and why."""

    outcome: str
    reason: str


class StateRunner:
    """Runs one state of the task on a robot.

    Args:
        name: the state's name; spec: its specification.
        robot: the robot; resolver: resolves the goal; runner: the state's skill or None.
        ik: the differential IK of the state's arm.
        teaching: runs a teaching state (``spec.teach``) in one go and returns its ending.
    """

    def __init__(
        self,
        name: str,
        spec: StateSpec,
        robot: Robot,
        resolver: GoalResolver,
        runner: SkillRunner | None,
        ik: DifferentialIK,
        teaching: Callable[[StateRunner], Ending] | None = None,
    ) -> None:
        self.name = name
        self.spec = spec
        self.robot = robot
        self.resolver = resolver
        self.runner = runner
        self.ik = ik
        self.teaching = teaching
        self._success_reason = "goal reached"
        self.arm = robot.arm(spec.arm)
        self.started = robot.time
        self.entry = resolver.gripper_pose(spec.arm)
        self.goal = (
            self.entry.copy() if spec.goal is None else resolver.resolve(spec.goal, self.entry)
        )
        self.phase = "enter"
        self.phase_started = self.started
        self.reference: Reference | None = None
        self.command = np.zeros(7)
        self.ticks = 0
        self._pending: list[GripperAction] = []
        self._tol_rot = math.radians(spec.tolerances.orientation_deg)
        self._last_pos = self.entry[:3, 3].copy()
        self.speed = 0.0
        self.distance = float(np.linalg.norm(self.goal[:3, 3] - self.entry[:3, 3]))
        self.arm.stop()
        self._start_actions(spec.on_enter)

    # -- phases --------------------------------------------------------------------------
    def _start_actions(self, actions: list[GripperAction]) -> None:
        for action in actions:
            gripper = self.robot.gripper(action.side or self.spec.arm)
            gripper.open() if action.gripper == "open" else gripper.close()
        self._pending = [a for a in actions if a.wait]

    def _actions_done(self) -> bool:
        return not any(self.robot.gripper(a.side or self.spec.arm).is_moving for a in self._pending)

    def _set_phase(self, phase: str) -> None:
        self.phase = phase
        self.phase_started = self.robot.time

    def _begin_motion(self) -> None:
        self._set_phase("move")
        if self.runner is not None:
            self.runner.start(
                to_pose7(self.resolver.gripper_pose(self.spec.arm)), to_pose7(self.goal)
            )

    # -- each tick ---------------------------------------------------------------------
    def update(self) -> Ending | None:
        """Send this tick's commands (before the robot steps)."""
        self.ticks += 1
        if self.robot.time - self.started > self.spec.timeout:
            self.arm.stop()
            return Ending(
                "timeout", f"not finished within {self.spec.timeout} s (phase {self.phase})"
            )
        if self.phase == "enter":
            if not self._actions_done():
                return None
            self._begin_motion()
        if self.phase == "move" and self.spec.teach is not None and self.teaching is not None:
            self._set_phase("teach")
            ending = self.teaching(self)
            self.arm.stop()
            if ending.outcome != "succeeded":
                return ending
            self._success_reason = ending.reason
            self._set_phase("dwell")
            return None
        if self.phase == "move":
            return self._move()
        if self.phase == "dwell" and self.robot.time - self.phase_started >= self.spec.dwell:
            self._set_phase("exit")
            self.arm.stop()
            self._start_actions(self.spec.on_exit)
        if self.phase == "exit" and self._actions_done():
            return self._checks()
        return None

    def _move(self) -> Ending | None:
        spec = self.spec
        current = self.resolver.gripper_pose(spec.arm)
        if spec.goal is not None and spec.goal.follow and self.ticks % FOLLOW_EVERY == 0:
            goal = self.resolver.resolve(spec.goal, self.entry)
            if np.abs(goal - self.goal).max() > 1e-4:
                self.goal = goal
                if self.runner is not None:
                    self.runner.set_goal(to_pose7(goal))
        dt = self.robot.dt
        if self.runner is not None:
            ref = self.runner.step(dt)
            self.reference = ref
            if not ref.finite():
                self.arm.stop()
                return Ending("skill_error", f"skill {self.runner.name!r} returned NaN or inf")
            target = from_pose7(ref.pose)
            track = float(np.linalg.norm(target[:3, 3] - current[:3, 3]))
            if track > spec.monitors.max_tracking_error_m:
                self.arm.stop()
                return Ending(
                    "tracking_error",
                    f"gripper {track:.3f} m from the skill's reference "
                    f"(limit {spec.monitors.max_tracking_error_m} m)",
                )
            err = pose_error(current, target)
            twist = ref.twist + np.concatenate([GAIN_POSITION * err[:3], GAIN_ROTATION * err[3:]])
            done_phase = ref.phase >= 1.0
        else:
            err = pose_error(current, self.goal)
            twist = np.concatenate([GAIN_POSITION * err[:3], GAIN_ROTATION * err[3:]])
            done_phase = True
        q = self.arm.state().q
        self.command = self.ik.joint_velocities(twist, dt, q=q)
        self.arm.set_joint_velocities(self.command)
        if done_phase and self._at_goal(current):
            self.arm.stop()
            self.command = np.zeros(7)
            self._set_phase("dwell")
        return None

    def _at_goal(self, current: FloatArray) -> bool:
        tol = self.spec.tolerances
        return (
            self.distance <= tol.position_m
            and rotation_angle(current[:3, :3], self.goal[:3, :3]) <= self._tol_rot
            and self.speed <= tol.speed_m_s
        )

    def check(self, collided: bool) -> Ending | None:
        """Monitors after the robot stepped; ``collided``: the arm's motion was refused."""
        current = self.resolver.gripper_pose(self.spec.arm)
        p = current[:3, 3]
        self.speed = float(np.linalg.norm(p - self._last_pos)) / self.robot.dt
        self._last_pos = p.copy()
        self.distance = float(np.linalg.norm(self.goal[:3, 3] - p))
        if collided:
            self.arm.stop()
            return Ending("collision", f"the {self.spec.arm} arm's motion was refused (collision)")
        held = self.spec.monitors.holding
        if held is not None and self.robot.gripper(self.spec.arm).holding != held:
            self.arm.stop()
            return Ending("dropped", f"the {self.spec.arm} gripper no longer holds {held!r}")
        return None

    def _checks(self) -> Ending:
        liquid = self.robot.world.liquid()
        for check in self.spec.checks:
            if isinstance(check, PouredCheck):
                if liquid.poured < check.min_ml:
                    return Ending(
                        "check_failed",
                        f"poured {liquid.poured:.1f} ml, expected at least {check.min_ml} ml",
                    )
            elif isinstance(check, SpilledCheck):
                if liquid.spilled > check.max_fraction * liquid.initial:
                    return Ending(
                        "check_failed",
                        f"spilled {liquid.spilled:.1f} ml, more than "
                        f"{check.max_fraction:.0%} of {liquid.initial:.0f} ml",
                    )
            else:
                side = check.side or self.spec.arm
                if self.robot.gripper(side).holding != check.object:
                    return Ending(
                        "check_failed", f"the {side} gripper does not hold {check.object!r}"
                    )
        checked = ", checks passed" if self.spec.checks else ""
        return Ending("succeeded", self._success_reason + checked)
