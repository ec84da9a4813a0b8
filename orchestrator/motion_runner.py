"""One arm's motion in a state: the skill's reference, feedback, differential IK.

Each tick (before the robot steps) :meth:`MotionRunner.step` steps the skill (or, with no
skill, servos to the goal), adds feedback from the reference to the measured gripper pose
and turns the twist into joint velocities for the arm; after the step
:meth:`MotionRunner.observe` measures the distance to the goal and the gripper's speed.
The motion is done when the skill's motion is over and the gripper rests at the goal
within the tolerances; the arm then holds. A goal with ``free_yaw_deg`` takes, when the
motion is planned, the turn about the vertical the arm reaches free
(:func:`~orchestrator.goal_yaw.choose_yaw`) and keeps it while it follows its source.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from hal.collision_distance import CollisionDistance
from hal.diff_ik import DifferentialIK
from hal.pose import error_rotvec_s, pose_error, rotation_angle, to_pose7
from hal.robot import Robot
from orchestrator.goal_yaw import choose_yaw, turned
from orchestrator.goals import FloatArray, GoalResolver
from orchestrator.schema.models import MotionSpec
from orchestrator.skill_runner import Reference, SkillRunner

#: feedback gains from the skill's reference to the measured pose [1/s].
GAIN_POSITION = 8.0
GAIN_ROTATION = 6.0
#: re-resolve a following goal every n ticks.
FOLLOW_EVERY = 5

log = logging.getLogger(__name__)


class MotionRunner:
    """Runs one arm's motion toward a goal.

    Args:
        arm: the arm's name; spec: the motion; robot: the robot; resolver: resolves the
        goal; runner: the motion's skill, or None (servo to the goal); ik: the arm's IK;
        avoid: the robot's collision distance: near the scene's geometry a step that
        would collide is made safe instead of being refused
        (:meth:`~hal.collision_distance.CollisionDistance.constrained_step`: projected so
        that no close pair comes closer than 2 mm, sliding along the obstacle, then cut
        at its free fraction); None: steps go as commanded.
    """

    def __init__(
        self,
        arm: str,
        spec: MotionSpec,
        robot: Robot,
        resolver: GoalResolver,
        runner: SkillRunner | None,
        ik: DifferentialIK,
        avoid: CollisionDistance | None = None,
    ) -> None:
        self.arm_name = arm
        self.avoid = avoid
        self.spec = spec
        self.resolver = resolver
        self.runner = runner
        self.ik = ik
        self.arm = robot.arm(arm)
        self._dt = robot.dt
        self.entry = resolver.gripper_pose(arm)
        #: the goal's turn about world z, degrees (``free_yaw_deg``; 0: as written)
        self.yaw_deg = 0.0
        goal = resolver.resolve(spec.goal, self.entry)
        if spec.goal.free_yaw_deg > 0.0:
            distance = avoid if avoid is not None else robot.collision_distance()
            choice = choose_yaw(
                self.arm,
                goal,
                self.arm.positions(),
                spec.goal.free_yaw_deg,
                None if distance is None else lambda q: distance.in_collision(arm, q),
            )
            self.yaw_deg = choice.yaw_deg
            if choice.yaw_deg != 0.0:
                log.info(
                    "the %s arm's goal turned %+g deg about z (reached free, residual %.2g)",
                    arm,
                    choice.yaw_deg,
                    choice.residual,
                )
        self.goal = turned(goal, self.yaw_deg)
        self._follow = spec.goal.follow
        self._tol_rot = math.radians(spec.tolerances.orientation_deg)
        self.reference: Reference | None = None
        #: the 7 numbers of the reference pose7 the gripper follows now (None: no skill,
        #: or not moving)
        self.tracked: list[float] | None = None
        #: the gripper's distance (m) to the tracked reference's position after the last
        #: step (:meth:`observe`; None: nothing tracked)
        self.tracking_m: float | None = None
        self.command = np.zeros(7)
        self.done = False
        self._last_pos: tuple[float, ...] = tuple(self.entry[:3, 3].tolist())
        self.speed = 0.0
        self.distance = float(np.linalg.norm(self.goal[:3, 3] - self.entry[:3, 3]))

    @property
    def goal(self) -> FloatArray:
        """(4, 4) the motion's goal pose (re-resolved while a ``follow`` goal moves)."""
        return self._goal

    @goal.setter
    def goal(self, pose: FloatArray) -> None:
        self._goal = pose
        self.goal7 = to_pose7(pose)  # for the skill and the log
        self._goal_p = tuple(self.goal7[:3].tolist())

    @property
    def tube_m(self) -> float | None:
        """The demonstrated tube's spread (m) at the reference's phase now (None: no
        skill, not moving, or a skill without a tube)."""
        runner, ref = self.runner, self.reference
        if runner is None or ref is None or self.tracked is None or runner.contract is None:
            return None
        return runner.contract.tube_at(ref.phase)

    def start(self) -> None:
        """Start the skill at the gripper's pose now."""
        if self.runner is not None:
            self.runner.start(
                to_pose7(self.resolver.gripper_pose(self.arm_name)), self.goal7.copy()
            )

    def step(self, tick: int) -> str | None:
        """Send this tick's joint velocities (``tick``: the state's tick count); a message
        when the skill failed (NaN)."""
        if self.done:
            return None
        dt = self._dt
        side = self.arm_name
        resolver = self.resolver
        if self._follow and tick % FOLLOW_EVERY == 0:
            goal = turned(resolver.resolve(self.spec.goal, self.entry), self.yaw_deg)
            if goal is not self.goal and np.abs(goal - self.goal).max() > 1e-4:
                self.goal = goal
                if self.runner is not None:
                    self.runner.set_goal(self.goal7.copy())
        runner = self.runner
        if runner is not None:
            ref = runner.step(dt)
            self.reference = ref
            pose, velocity = ref.pose.tolist(), ref.twist.tolist()
            self.tracked = pose
            # a sum is finite when every term is (and only then needs the full check)
            if not math.isfinite(sum(pose) + sum(velocity)) and not ref.finite():
                self.arm.stop()
                return f"skill {runner.name!r} returned NaN or inf"
            # feedback from the reference to the measured pose, on plain floats
            px, py, pz, qx, qy, qz, qw = pose
            n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)  # the reference, normalised
            q_ref = (qx / n, qy / n, qz / n, qw / n)
            cx, cy, cz, *q_cur = resolver.gripper_pose7(side)
            dx, dy, dz = px - cx, py - cy, pz - cz
            rx, ry, rz = error_rotvec_s(q_ref, q_cur)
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
            err = pose_error(resolver.snapshot.arms[side].gripper_pose, self.goal)
            twist = np.concatenate([GAIN_POSITION * err[:3], GAIN_ROTATION * err[3:]])
            done_phase = True
        arm = self.arm
        ik = self.ik
        J = arm.jacobian(ik.frame)  # at the current configuration, like the IK's own
        q = arm.positions()
        self.command = ik.joint_velocities(twist, dt, q=q, jacobian=J)
        avoid = self.avoid
        if avoid is not None and avoid.near():  # near something: a step that would collide
            step = self.command * dt  # is made safe (slid along), a free one goes as it is
            if not avoid.segment_free(side, q, q + step):
                self.command = avoid.constrained_step(side, q, step).step / dt
        arm.set_joint_velocities(self.command)
        if done_phase and self._at_goal(resolver.snapshot.arms[side].gripper_pose):
            arm.stop()
            self.command = np.zeros(7)
            self.done = True
            self.tracked = None
        return None

    def _at_goal(self, current: FloatArray) -> bool:
        tol = self.spec.tolerances
        return (
            self.distance <= tol.position_m
            and rotation_angle(current[:3, :3], self.goal[:3, :3]) <= self._tol_rot
            and self.speed <= tol.speed_m_s
        )

    def observe(self) -> None:
        """After the robot stepped: the gripper's speed, its distance to the goal and to
        the tracked reference (:attr:`tracking_m`, what the monitors read)."""
        T = self.resolver.snapshot.arms[self.arm_name].gripper_pose
        x, y, z = T[:3, 3].tolist()  # no quaternion needed
        lx, ly, lz = self._last_pos
        self.speed = math.sqrt((x - lx) ** 2 + (y - ly) ** 2 + (z - lz) ** 2) / self._dt
        self._last_pos = (x, y, z)
        gx, gy, gz = self._goal_p
        self.distance = math.sqrt((gx - x) ** 2 + (gy - y) ** 2 + (gz - z) ** 2)
        ref = self.tracked
        if ref is None:
            self.tracking_m = None
        else:
            dx, dy, dz = ref[0] - x, ref[1] - y, ref[2] - z
            self.tracking_m = math.sqrt(dx * dx + dy * dy + dz * dz)
