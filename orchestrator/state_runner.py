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
from orchestrator.pose import rotation_angle, to_pose7
from orchestrator.schema.models import GripperAction, PouredCheck, SpilledCheck, StateSpec
from orchestrator.skill_runner import Reference, SkillRunner
from skills.quaternion import error_rotvec_s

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
        self._dt = robot.dt
        self._max_track = spec.monitors.max_tracking_error_m
        self._holding = spec.monitors.holding
        # looked up once, and only for a holding monitor (an arm may have no gripper)
        self._gripper = robot.gripper(spec.arm) if self._holding is not None else None
        self._follow = spec.goal is not None and spec.goal.follow
        self.phase = "enter"
        self.phase_started = self.started
        self.reference: Reference | None = None
        self.command = np.zeros(7)
        self.ticks = 0
        self._pending: list[GripperAction] = []
        self._tol_rot = math.radians(spec.tolerances.orientation_deg)
        self._last_pos: tuple[float, ...] = tuple(self.entry[:3, 3].tolist())
        self.speed = 0.0
        self.distance = float(np.linalg.norm(self.goal[:3, 3] - self.entry[:3, 3]))
        self.arm.stop()
        self._start_actions(spec.on_enter)

    @property
    def goal(self) -> FloatArray:
        """(4, 4) the state's goal pose (re-resolved while a ``follow`` goal moves)."""
        return self._goal

    @goal.setter
    def goal(self, pose: FloatArray) -> None:
        self._goal = pose
        self.goal7 = to_pose7(pose)  # for the skill and the log
        self._goal_p = tuple(self.goal7[:3].tolist())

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
                to_pose7(self.resolver.gripper_pose(self.spec.arm)), self.goal7.copy()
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
        side = spec.arm
        if self._follow and self.ticks % FOLLOW_EVERY == 0:
            goal = self.resolver.resolve(spec.goal, self.entry)  # type: ignore[arg-type]
            if goal is not self.goal and np.abs(goal - self.goal).max() > 1e-4:
                self.goal = goal
                if self.runner is not None:
                    self.runner.set_goal(self.goal7.copy())
        dt = self._dt
        runner = self.runner
        if runner is not None:
            ref = runner.step(dt)
            self.reference = ref
            pose, velocity = ref.pose.tolist(), ref.twist.tolist()
            # a sum is finite when every term is (and only then needs the full check)
            if not math.isfinite(sum(pose) + sum(velocity)) and not ref.finite():
                self.arm.stop()
                return Ending("skill_error", f"skill {runner.name!r} returned NaN or inf")
            # feedback from the reference to the measured pose, on plain floats
            px, py, pz, qx, qy, qz, qw = pose
            n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)  # as quat_to_matrix does
            q_ref = (qx / n, qy / n, qz / n, qw / n)
            cx, cy, cz, *q_cur = self.resolver.gripper_pose7(side)
            dx, dy, dz = px - cx, py - cy, pz - cz
            track = math.sqrt(dx * dx + dy * dy + dz * dz)
            if track > self._max_track:
                self.arm.stop()
                return Ending(
                    "tracking_error",
                    f"gripper {track:.3f} m from the skill's reference "
                    f"(limit {spec.monitors.max_tracking_error_m} m)",
                )
            rx, ry, rz = error_rotvec_s(q_ref, q_cur)  # type: ignore[arg-type]
            vx, vy, vz, wx, wy, wz = velocity
            twist = np.array(
                [
                    vx + GAIN_POSITION * dx,
                    vy + GAIN_POSITION * dy,
                    vz + GAIN_POSITION * dz,
                    wx + GAIN_ROTATION * rx,
                    wy + GAIN_ROTATION * ry,
                    wz + GAIN_ROTATION * rz,
                ]
            )
            done_phase = ref.phase >= 1.0
        else:
            err = pose_error(self.resolver.gripper_pose(side), self.goal)
            twist = np.concatenate([GAIN_POSITION * err[:3], GAIN_ROTATION * err[3:]])
            done_phase = True
        arm = self.arm
        ik = self.ik
        J = arm.jacobian(ik.frame)  # at the current configuration, like the IK's own
        self.command = ik.joint_velocities(twist, dt, q=arm.positions(), jacobian=J)
        arm.set_joint_velocities(self.command)
        if done_phase and self._at_goal(self.resolver.gripper_pose(side)):
            arm.stop()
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
        x, y, z = self.resolver.gripper_pose7(self.spec.arm)[:3]
        lx, ly, lz = self._last_pos
        self.speed = math.sqrt((x - lx) ** 2 + (y - ly) ** 2 + (z - lz) ** 2) / self._dt
        self._last_pos = (x, y, z)
        gx, gy, gz = self._goal_p
        self.distance = math.sqrt((gx - x) ** 2 + (gy - y) ** 2 + (gz - z) ** 2)
        if collided:
            self.arm.stop()
            return Ending("collision", f"the {self.spec.arm} arm's motion was refused (collision)")
        held = self._holding
        if held is not None and self._gripper is not None and self._gripper.holding != held:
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
