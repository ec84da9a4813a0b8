"""Joint-mapping teleoperation (METHOD.md §4): human joint angles drive Baxter's joints.

Per arm, every tick:

* shoulder angles from the elbow object relative to the calibrated shoulder,
  ``A_E^S = (A_S^B)^-1 A_E^B`` (a pure translation, so the rotation is the elbow object's
  rotation in the body frame), decomposed as ``R = Rz(t1) Rx(t2) Ry(t3)``:
  ``t1 = atan2(-r12, r22)``, ``t2 = atan2(r32, sqrt(r12^2 + r22^2))``,
  ``t3 = atan2(-r31, r33)``;
* elbow flexion ``t4`` and pronation-supination ``t5`` from the corrected wrist-in-elbow
  rotation ``R_E,MISS^-1 R_W^E`` as intrinsic X-Z-Y Euler angles;
* each angle's human interval is remapped linearly onto the Baxter joint's interval
  (S0 <- t1, S1 <- t2, E0 <- t3, E1 <- t4, W0 <- t5), then saturated to the joint limits;
* W1 from the wrist's velocity (forward ``v_x`` and vertical ``v_z`` in the body frame):
  ``v_xz = atan(v_z / |v_x|)``, ``t6 += K_f v_xz`` ("coherent") or ``-= K_f v_xz``
  ("opposed"), from 0, only while the wrist moves faster than ``w1_deadband`` (this also
  guards ``v_x = 0``); W2 is held at ``w2``.

The joint targets are saturated to the nearest safe configuration along the way
(:mod:`hal.teleop.saturation`: a target across the other arm or in the table stops the
arm at the obstacle, sliding along it, and it resumes once the target is free again), then
sent as raw joint positions, rate-limited to ``max_speed`` times the velocity limits so
that a tracking fault cannot make the arm jump, each step made safe by the collision
distance.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hal.checker_distance import collision_distance
from hal.mocap_source import MocapFrame
from hal.pose import conjugate_s, multiply_s, quat_to_matrix, relative_pose_s
from hal.robot import Robot
from hal.teleop.body_frame import SIDES, FloatArray, elbow_object, wrist_object
from hal.teleop.calibration import Calibration
from hal.teleop.filters import FilterBank
from hal.teleop.saturation import ArmSaturation, SaturationConfig, TickTarget

W1_RULES = ("coherent", "opposed")
Interval = tuple[float, float]

#: Human angle intervals (rad) of t1..t5 and the Baxter intervals they map onto.
DEFAULT_HUMAN: tuple[Interval, ...] = (
    (-1.7, 1.7),
    (-2.1, 1.0),
    (-3.0, 3.0),
    (0.0, 2.6),
    (-3.0, 3.0),
)
DEFAULT_ROBOT: tuple[Interval, ...] = (
    (-1.7, 1.7),
    (-2.1, 1.0),
    (-3.0, 3.0),
    (0.0, 2.6),
    (-3.0, 3.0),
)


def shoulder_angles(R: FloatArray) -> tuple[float, float, float]:
    """(t1, t2, t3) of ``R = Rz(t1) Rx(t2) Ry(t3)`` (3, 3), rad (METHOD §4)."""
    r12, r22, r32, r31, r33 = R[0, 1], R[1, 1], R[2, 1], R[2, 0], R[2, 2]
    return (
        math.atan2(-r12, r22),
        math.atan2(r32, math.sqrt(r12 * r12 + r22 * r22)),
        math.atan2(-r31, r33),
    )


def xzy_angles(R: FloatArray) -> tuple[float, float, float]:
    """(a, b, c) of ``R = Rx(a) Rz(b) Ry(c)`` (intrinsic X-Z-Y), rad."""
    return (
        math.atan2(R[2, 1], R[1, 1]),
        math.atan2(-R[0, 1], math.sqrt(R[0, 0] ** 2 + R[0, 2] ** 2)),
        math.atan2(R[0, 2], R[0, 0]),
    )


def remap(value: float, human: Interval, robot: Interval) -> float:
    """Linear map of ``value`` from the ``human`` interval onto the ``robot`` one."""
    return robot[0] + (value - human[0]) * (robot[1] - robot[0]) / (human[1] - human[0])


@dataclass(frozen=True)
class JointMappingConfig:
    """Settings of :class:`JointMappingTeleop`.

    Attributes:
        rate_hz: teleoperation rate, Hz.
        human_intervals, robot_intervals: per arm, five intervals (rad) for t1..t5 and for
            S0, S1, E0, E1, W0.
        w1_rule: "coherent" or "opposed"; w1_gain: ``K_f``; w1_deadband: m/s.
        w2: W2 position, rad.
        max_speed: rate limit as a fraction of the joint velocity limits.
        saturation: the collision-aware saturation's settings.
        collision_aware: saturate at obstacles and make each step safe with the robot's
            collision distance (if it has one).
    """

    rate_hz: float = 50.0
    human_intervals: Mapping[str, tuple[Interval, ...]] = field(
        default_factory=lambda: {s: DEFAULT_HUMAN for s in SIDES}
    )
    robot_intervals: Mapping[str, tuple[Interval, ...]] = field(
        default_factory=lambda: {s: DEFAULT_ROBOT for s in SIDES}
    )
    w1_rule: str = "opposed"
    w1_gain: float = 0.01
    w1_deadband: float = 0.02
    w2: float = 0.0
    max_speed: float = 1.0
    saturation: SaturationConfig = field(default_factory=SaturationConfig)
    collision_aware: bool = True

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz


class JointMappingTeleop:
    """Maps the operator's arm angles onto both arms (or ``sides``) of ``robot``."""

    def __init__(
        self,
        robot: Robot,
        calibration: Calibration,
        config: JointMappingConfig | None = None,
        sides: Sequence[str] = SIDES,
    ) -> None:
        self.robot = robot
        self.calibration = calibration
        self.config = config or JointMappingConfig()
        if self.config.w1_rule not in W1_RULES:
            raise ValueError(
                f"unknown W1 rule {self.config.w1_rule!r}; allowed: {', '.join(W1_RULES)}"
            )
        self.sides = tuple(sides)
        self.arms = {s: robot.arm(s) for s in self.sides}
        names = ["body"] + [n for s in self.sides for n in (elbow_object(s), wrist_object(s))]
        self.filters = FilterBank(names)  # at the thesis's 100 Hz until told the tracker's
        self._mis_inv = {s: conjugate_s(calibration[s].misalignment.tolist()) for s in self.sides}
        self._w1 = dict.fromkeys(self.sides, 0.0)
        self._prev_wrist: dict[str, tuple[float, ...] | None] = dict.fromkeys(self.sides)
        self.last_angles: dict[str, tuple[float, ...]] = {}
        self.distance = collision_distance(robot) if self.config.collision_aware else None
        self.saturation = {
            s: ArmSaturation(a, self.distance, self.config.saturation) for s, a in self.arms.items()
        }
        #: robot steps per tick (the robot checks each; so are the safe steps)
        self.substeps = max(1, round(robot.rate_hz / self.config.rate_hz))
        #: per arm, the target of the last tick (desired, saturated, kind)
        self.last_ticks: dict[str, TickTarget] = {}

    def use_tracker_rate(self, rate_hz: float) -> None:
        """Filter at the tracker's rate ``rate_hz`` (Hz): the filters' thresholds are
        speeds and their windows durations (:mod:`hal.teleop.filters`). Before the first
        frame."""
        old = self.filters
        self.filters = FilterBank(list(old.filters), rate_hz=rate_hz, settings=old.settings)

    def feed(self, frame: MocapFrame) -> None:
        """Filter one tracker frame (call at the tracker rate)."""
        self.filters.update(frame.poses)

    def ready(self) -> bool:
        return self.filters.ready()

    def human_angles(self, side: str) -> tuple[float, float, float, float, float] | None:
        """(t1, ..., t5) in rad from the filtered poses, or None before the first sample."""
        body = self.filters.value("body")
        elbow = self.filters.value(elbow_object(side))
        wrist = self.filters.value(wrist_object(side))
        if body is None or elbow is None or wrist is None:
            return None
        q_e = relative_pose_s(body, elbow)[3:]
        t1, t2, t3 = shoulder_angles(quat_to_matrix(q_e))
        q_we = relative_pose_s(elbow, wrist)[3:]
        t4, t5, _ = xzy_angles(quat_to_matrix(multiply_s(self._mis_inv[side], q_we)))
        return t1, t2, t3, t4, t5

    def joint_targets(self, side: str) -> FloatArray | None:
        """(7,) Baxter joint targets (rad), saturated to the limits, or None."""
        angles = self.human_angles(side)
        if angles is None:
            return None
        c = self.config
        arm = self.arms[side]
        human, robot = c.human_intervals[side], c.robot_intervals[side]
        q = np.empty(7)
        for i in range(5):
            q[i] = remap(angles[i], human[i], robot[i])
        q[5] = self._update_w1(side, arm.lower[5], arm.upper[5])
        q[6] = c.w2
        self.last_angles[side] = angles
        return np.minimum(np.maximum(q, arm.lower), arm.upper)

    def _update_w1(self, side: str, lo: float, hi: float) -> float:
        c = self.config
        body = self.filters.value("body")
        wrist = self.filters.value(wrist_object(side))
        assert body is not None and wrist is not None
        p = relative_pose_s(body, wrist)[:3]
        prev = self._prev_wrist[side]
        self._prev_wrist[side] = p
        if prev is not None:
            vx = (p[1] - prev[1]) / c.period  # forward is body y
            vz = (p[2] - prev[2]) / c.period
            if math.hypot(vx, vz) > c.w1_deadband:
                v_xz = math.copysign(math.pi / 2, vz) if vx == 0.0 else math.atan(vz / abs(vx))
                sign = 1.0 if c.w1_rule == "coherent" else -1.0
                self._w1[side] = min(max(self._w1[side] + sign * c.w1_gain * v_xz, lo), hi)
        return self._w1[side]

    def tick(self) -> dict[str, FloatArray]:
        """One teleoperation period: sends raw joint targets; returns them per arm."""
        out = {}
        others: dict[str, FloatArray] = {}  # the arms commanded already this tick
        starts: dict[str, FloatArray] = {}
        period = self.config.period
        for side in self.sides:
            target = self.joint_targets(side)
            if target is None:
                continue
            arm = self.arms[side]
            q = arm.state().q
            step = arm.velocity_limit * self.config.max_speed * period
            sat = self.saturation[side].joints(target, q, others, step)
            self.last_ticks[side] = sat
            goal = sat.q_ref if sat.saturated else target
            command = np.minimum(np.maximum(goal, q - step), q + step)
            safe, changed = self.saturation[side].safe_step(
                q, command - q, period, self.substeps, others, raw=True
            )
            if changed:
                command = q + safe
            others[side] = command
            starts[side] = q
            out[side] = command
        if self.distance is not None and len(out) > 1:
            # the arms move together: their joint motion checked as the robot checks it
            limits = {s: self.arms[s].velocity_limit * (period / self.substeps) for s in out}
            fraction = self.distance.motion_fraction(starts, out, self.substeps, limits)
            if fraction < 1.0:
                out = {s: starts[s] + (c - starts[s]) * fraction for s, c in out.items()}
        for side, command in out.items():
            self.arms[side].set_joint_positions(command, raw=True)
        return out

    def reset(self) -> None:
        self.filters.reset()
        self._w1 = dict.fromkeys(self.sides, 0.0)
        self._prev_wrist = dict.fromkeys(self.sides)
        for saturation in self.saturation.values():
            saturation.reset()
