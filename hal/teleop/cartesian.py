"""Cartesian teleoperation (METHOD.md §3): the robot's gripper follows the scaled wrist.

Per arm, every tick of period ``T`` (50 Hz):

1. wrist pose relative to ``body`` from the filtered tracker poses; its orientation is
   corrected for the elbow-wrist misalignment: ``R_E * R_E,MISS^-1 * R_W^E`` (METHOD §2);
2. scaling about the shoulders: ``p_R = s_R + A (p_H - s_H) R_arm / H_arm`` with ``A`` the
   body-to-base rotation, ``s_H`` the calibrated shoulder, ``s_R`` the robot's shoulder
   (the frame its robot description names, ``teleop.shoulder``: Baxter's ``<side>_s1``,
   the Panda's ``panda_joint2``, at the zero configuration) and ``R_arm`` the robot's
   shoulder-to-gripper length at full stretch;
3. saturation of ``p_R`` to the arm's workspace box (``X_sat``, ``Y_sat``, ``Z_sat``, its
   description's ``teleop.workspace``), then to
   the nearest safe pose along the way (:mod:`hal.teleop.saturation`: out of reach, across
   the other arm, into the table), which is the target tracked below;
4. inverse differential kinematics (:class:`hal.diff_ik.DifferentialIK`: weighted,
   damped pseudo-inverse, never past a joint limit) on the twist
   ``v_e = feedforward + K * pose error``, the feed-forward being the target's own motion
   over the last period; while the target is saturated, the arm goes straight (in joint
   space, within the velocity limits) to the saturation's reference configuration, which
   reaches the saturated target;
5. the step ``qdot T`` made safe by the collision distance (projected along a close
   obstacle, cut at the last free configuration: the robot never has to refuse it);
6. Euler integration ``q_k = q_{k-1} + qdot T``, sent as a raw joint-position command
   (or ``qdot`` as a velocity command).

Each robot arm is steered by one of the operator's hands (``teleop.hand`` in the robot's
description: Baxter's arms by the hands of their side, the Panda's ``arm`` by the right
hand); the arms without a ``teleop`` block are not teleoperated.

The owner of the loop feeds every tracker frame (:meth:`CartesianTeleop.feed`, 100 Hz)
and calls :meth:`CartesianTeleop.tick` every second frame; it steps the robot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hal.arm import Arm
from hal.checker_distance import collision_distance
from hal.diff_ik import DifferentialIK
from hal.exceptions import HalError, UnknownNameError
from hal.mocap_source import MocapFrame
from hal.pose import (
    conjugate_s,
    error_rotvec_s,
    from_pose7,
    multiply_s,
    quat_to_matrix,
    relative_pose_s,
    rotation_error,
    to_pose7_s,
)
from hal.robot import Robot
from hal.sim.robot_description import TeleopSpec
from hal.teleop.body_frame import (
    BODY_TO_BASE,
    BODY_TO_BASE_QUAT,
    HAND_TO_GRIPPER_QUAT,
    FloatArray,
    elbow_object,
    wrist_object,
)
from hal.teleop.calibration import Calibration
from hal.teleop.filters import FilterBank
from hal.teleop.saturation import ArmSaturation, SaturationConfig, TickTarget

Box = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]

COMMANDS = ("raw_position", "velocity")


@dataclass(frozen=True)
class CartesianConfig:
    """Settings of :class:`CartesianTeleop`.

    Attributes:
        rate_hz: teleoperation rate (period ``T``), Hz.
        gain_position, gain_rotation: ``K`` of the pose error, 1/s.
        feedforward: add the target's own velocity to the twist.
        feedforward_smoothing: ``a`` of the first-order low-pass on the feed-forward,
            ``v_k = a v_{k-1} + (1 - a) (target_k - target_{k-1}) / T`` (tracker noise
            would otherwise reach the joints amplified by ``1 / T``).
        workspace: per arm, the saturation box (base frame, m); an arm not in it (and
            by default every arm) takes its description's (``teleop.workspace``).
        command: ``"raw_position"`` (integrated joint positions) or ``"velocity"``.
        correct_misalignment: apply ``R_E,MISS^-1`` to the wrist orientation.
        robot_arm_length: ``R_arm`` in m for every arm; None: the description's
            (``teleop.arm_length``), else measured on the robot model.
        max_speed: the position target moves at most this fast, m/s (None: no limit). A
            safety limit, not in the thesis: a catch-up after a tracker dropout or a
            misdetection that outlasts the jump filter would otherwise reach the robot as
            a step; 0.8 m/s is above the fastest shipped demonstration (0.72 m/s, a reach).
        saturation: the collision-aware saturation's settings.
        collision_aware: saturate at obstacles and make each step safe with the robot's
            collision distance (if it has one; off: out-of-reach saturation only).
    """

    rate_hz: float = 50.0
    gain_position: float = 15.0
    gain_rotation: float = 8.0
    feedforward: bool = True
    feedforward_smoothing: float = 0.8
    workspace: Mapping[str, Box] = field(default_factory=dict)
    command: str = "velocity"
    correct_misalignment: bool = True
    robot_arm_length: float | None = None
    max_speed: float | None = 0.8
    saturation: SaturationConfig = field(default_factory=SaturationConfig)
    collision_aware: bool = True

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class RobotShoulder:
    """The robot's shoulder of one arm: position (3,) in the base frame (m), ``R_arm`` (m)."""

    position: FloatArray
    arm_length: float

    @classmethod
    def of(cls, arm: Arm, frame: str, arm_length: float | None = None) -> RobotShoulder:
        """The shoulder at the origin of ``frame`` at the zero configuration; ``R_arm``
        ``arm_length`` (None: from there to the gripper at the zero configuration)."""
        zero = np.zeros(7)
        s1 = arm.forward_kinematics(frame, zero)[:3, 3]
        if arm_length is None:
            arm_length = float(np.linalg.norm(arm.forward_kinematics(None, zero)[:3, 3] - s1))
        return cls(np.array(s1), float(arm_length))


def teleop_arms(robot: Robot) -> dict[str, TeleopSpec]:
    """The arms of ``robot`` an operator steers, with how (``teleop`` in its description).

    Raises:
        HalError: the robot declares no teleoperated arm.
    """
    from hal.sim.sim_robot import SimRobot

    arms = robot.description.teleop_arms if isinstance(robot, SimRobot) else {}
    if not arms:
        raise HalError(
            f"{type(robot).__name__}: no arm declares a teleoperation (an arm's teleop: "
            "hand, shoulder, workspace in its robot description: docs/hal.md)"
        )
    return arms


def teleop_arm(robot: Robot, arm: str) -> TeleopSpec:
    """How the operator steers ``arm`` of ``robot``.

    Raises:
        UnknownNameError: ``arm`` is not teleoperated (the message lists the arms that are).
    """
    arms = teleop_arms(robot)
    if arm not in arms:
        raise UnknownNameError("teleoperated arm", arm, tuple(arms))
    return arms[arm]


_A: list[list[float]] = BODY_TO_BASE.tolist()
#: a saturated target is followed at up to this times ``max_speed``: ``max_speed`` is the
#: teleoperation's speed limit, and the gripper, which tracks the capped reference within
#: a few percent between two robot steps, must stay under it (along the boundary of what
#: it can reach, a demonstration never moves faster than the operator's target may). Not
#: while catching up with a target that is reachable again (a free way to a configuration
#: reaching it, :attr:`hal.teleop.resume.StuckResume.catching_up`): the arm goes there at
#: its joint velocity limits, a cap tied to the target's speed would never close the gap
_CATCH_UP = 0.95


class CartesianTeleop:
    """The teleoperated arms (or ``sides``) of ``robot`` follow the operator's wrists.

    Args:
        robot: the robot (commands through its arms, the caller steps it).
        calibration: the operator's calibration (shoulders, misalignment, arm lengths) of
            the hands that steer ``sides``.
        config: settings.
        sides: the robot arms to teleoperate (None: every arm with a ``teleop`` block in
            the robot's description); each follows its hand (``teleop.hand``).
    """

    def __init__(
        self,
        robot: Robot,
        calibration: Calibration,
        config: CartesianConfig | None = None,
        sides: Sequence[str] | None = None,
    ) -> None:
        self.robot = robot
        self.calibration = calibration
        self.config = config or CartesianConfig()
        if self.config.command not in COMMANDS:
            raise ValueError(f"unknown command {self.config.command!r}; allowed: {COMMANDS}")
        specs = teleop_arms(robot)
        self.sides = tuple(specs if sides is None else sides)
        specs = {s: teleop_arm(robot, s) for s in self.sides}
        #: per robot arm, the operator's hand that steers it
        self.hands = {s: specs[s].hand for s in self.sides}
        self.arms = {s: robot.arm(s) for s in self.sides}
        self.ik = {s: DifferentialIK(a) for s, a in self.arms.items()}
        self.distance = collision_distance(robot) if self.config.collision_aware else None
        self.saturation = {
            s: ArmSaturation(a, self.distance, self.config.saturation) for s, a in self.arms.items()
        }
        #: robot steps per tick (the robot checks each; so are the safe steps)
        self.substeps = max(1, round(robot.rate_hz / self.config.rate_hz))
        #: per arm, the target of the last tick (desired, saturated, kind)
        self.last_ticks: dict[str, TickTarget] = {}
        self.shoulders = {
            s: RobotShoulder.of(
                a,
                specs[s].shoulder,
                self.config.robot_arm_length
                if self.config.robot_arm_length is not None
                else specs[s].arm_length,
            )
            for s, a in self.arms.items()
        }
        hands = self.hands
        names = ["body"] + [
            n for s in self.sides for n in (elbow_object(hands[s]), wrist_object(hands[s]))
        ]
        self.filters = FilterBank(names)  # at the thesis's 100 Hz until told the tracker's
        self._mis_inv = {
            s: conjugate_s(calibration[hands[s]].misalignment.tolist()) for s in self.sides
        }
        self._scale = {
            s: self.shoulders[s].arm_length / calibration[hands[s]].arm_length for s in self.sides
        }
        boxes = {s: self.config.workspace.get(s, specs[s].workspace) for s in self.sides}
        self._lo = {s: np.array([b[0] for b in boxes[s]]) for s in self.sides}
        self._hi = {s: np.array([b[1] for b in boxes[s]]) for s in self.sides}
        self._previous_pq: dict[str, list[float] | None] = {s: None for s in self.sides}
        self._previous_tracked: dict[str, list[float] | None] = {s: None for s in self.sides}
        self._ff = {s: [0.0] * 6 for s in self.sides}
        # p_R = s_R + A (p_H - s_H) k  ==  M p_H + o, with M = k A, o = s_R - M s_H
        self._affine = {}
        for s in self.sides:
            M = BODY_TO_BASE * self._scale[s]
            o = self.shoulders[s].position - M @ calibration[hands[s]].shoulder
            self._affine[s] = (M.tolist(), o.tolist())
        self._lo_l = {s: self._lo[s].tolist() for s in self.sides}
        self._hi_l = {s: self._hi[s].tolist() for s in self.sides}
        self._last_pq: dict[str, list[float]] = {}

    # -- input ---------------------------------------------------------------------------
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

    def target(self, side: str) -> FloatArray | None:
        """(4, 4) gripper target in the base frame from the filtered poses, or None."""
        pq = self._target(side)
        return None if pq is None else from_pose7(pq)

    def _target(self, side: str) -> list[float] | None:
        """The target as ``[x, y, z, qx, qy, qz, qw]`` (plain floats: the hot path)."""
        body = self.filters.value("body")
        wrist = self.filters.value(wrist_object(self.hands[side]))
        if body is None or wrist is None:
            return None
        w = relative_pose_s(body, wrist)
        q = w[3:]
        if self.config.correct_misalignment:
            elbow = self.filters.value(elbow_object(self.hands[side]))
            if elbow is not None:
                qe = relative_pose_s(body, elbow)[3:]
                q_mis = multiply_s(self._mis_inv[side], multiply_s(conjugate_s(qe), q))
                q = multiply_s(qe, q_mis)
        return self._map(side, w[:3], q)

    def _map(self, side: str, p_body: Sequence[float], q_body: Sequence[float]) -> list[float]:
        (m0, m1, m2), (o0, o1, o2) = self._affine[side]
        x, y, z = p_body[0], p_body[1], p_body[2]
        lo, hi = self._lo_l[side], self._hi_l[side]
        return [
            min(max(o0 + m0[0] * x + m0[1] * y + m0[2] * z, lo[0]), hi[0]),
            min(max(o1 + m1[0] * x + m1[1] * y + m1[2] * z, lo[1]), hi[1]),
            min(max(o2 + m2[0] * x + m2[1] * y + m2[2] * z, lo[2]), hi[2]),
            *multiply_s(BODY_TO_BASE_QUAT, multiply_s(q_body, HAND_TO_GRIPPER_QUAT)),
        ]

    def map_to_robot(self, side: str, p_body: FloatArray, q_body: Sequence[float]) -> FloatArray:
        """(4, 4) gripper pose for a wrist at ``p_body`` (3,) m and ``q_body`` (4,) in the
        body frame: scaling about the shoulders, then workspace saturation."""
        return from_pose7(self._map(side, [float(v) for v in p_body], [float(v) for v in q_body]))

    def wrist_for(self, side: str, gripper: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Inverse of :meth:`map_to_robot` without saturation: the wrist position (3,) and
        rotation (3, 3) in the body frame that put the gripper at ``gripper`` (4, 4)."""
        cal = self.calibration[self.hands[side]]
        p = (
            cal.shoulder
            + BODY_TO_BASE.T
            @ (gripper[:3, 3] - self.shoulders[side].position)
            / (self._scale[side])
        )
        R = BODY_TO_BASE.T @ gripper[:3, :3] @ quat_to_matrix(HAND_TO_GRIPPER_QUAT).T
        return p, R

    @property
    def last_targets(self) -> dict[str, FloatArray]:
        """(4, 4) gripper target of the last tick per arm (base frame)."""
        return {side: from_pose7(pq) for side, pq in self._last_pq.items()}

    # -- control -------------------------------------------------------------------------
    def tick(self) -> dict[str, FloatArray]:
        """One teleoperation period for every arm; returns the commanded qdot per arm."""
        c = self.config
        T = c.period
        kp, kr, a = c.gain_position, c.gain_rotation, c.feedforward_smoothing
        out = {}
        others: dict[str, FloatArray] = {}  # the arms commanded already this tick
        starts: dict[str, FloatArray] = {}
        for side in self.sides:
            pq = self._target(side)
            if pq is None:
                continue
            desired_prev = prev = self._previous_pq[side]
            if c.max_speed is not None and prev is not None:
                pq = _rate_limited(pq, prev, c.max_speed * T)
            self._previous_pq[side] = desired = pq
            arm = self.arms[side]
            q = arm.state().q
            saturation = self.saturation[side]
            sat = saturation.pose(pq, q, others, arm.velocity_limit * T)
            catching_up = sat.saturated and saturation.resume.catching_up
            if sat.saturated and c.max_speed is not None and not catching_up:
                sat = self._capped(arm, q, sat, _CATCH_UP * c.max_speed * T)
            self.last_ticks[side] = sat
            if sat.saturated:
                pq = list(sat.target)
            prev = self._previous_tracked[side]
            # the feed-forward follows the target's own motion: not the catch-up's
            p0, p1 = (desired_prev, desired) if catching_up else (prev, pq)
            target_r = quat_to_matrix(pq[3:])
            current = arm.forward_kinematics()
            cp = current[:3, 3].tolist()
            rot = rotation_error(current[:3, :3], target_r).tolist()
            twist = [kp * (pq[0] - cp[0]), kp * (pq[1] - cp[1]), kp * (pq[2] - cp[2])]
            twist += [kr * rot[0], kr * rot[1], kr * rot[2]]
            if c.feedforward and p0 is not None:
                w = error_rotvec_s(p1[3:], p0[3:])  # rotation from p0 to p1
                raw = [(p1[i] - p0[i]) / T for i in range(3)] + [v / T for v in w]
                old = self._ff[side]
                ff = [a * old[i] + (1.0 - a) * raw[i] for i in range(6)]
                self._ff[side] = ff
                twist = [twist[i] + ff[i] for i in range(6)]
            self._previous_tracked[side] = pq
            self._last_pq[side] = pq
            if sat.saturated:  # the reference reaches the saturated target: go there
                qdot = _within(sat.q_ref - q, arm.velocity_limit * T) * (1.0 / T)
            else:
                qdot = self.ik[side].joint_velocities(
                    np.array(twist), T, q=q, jacobian=arm.jacobian()
                )
            if self.distance is not None and not sat.saturated:  # (the saturation's is safe)
                step, changed = self.saturation[side].safe_step(
                    q, qdot * T, T, self.substeps, others
                )
                if changed:
                    qdot = step * (1.0 / T)
                others[side] = q + qdot * T
            starts[side] = q
            out[side] = qdot
        if self.distance is not None and len(out) > 1:
            # the arms move together: their joint motion checked as the robot checks it
            ends = {s: starts[s] + out[s] * T for s in out}
            fraction = self.distance.motion_fraction(starts, ends, self.substeps)
            if fraction < 1.0:
                out = {s: v * fraction for s, v in out.items()}
        for side, qdot in out.items():
            if c.command == "velocity":
                self.arms[side].set_joint_velocities(qdot)
            else:
                self.arms[side].set_joint_positions(starts[side] + qdot * T, raw=True)
        return out

    @staticmethod
    def _capped(arm: Arm, q: FloatArray, sat: TickTarget, cap: float) -> TickTarget:
        """``sat`` with its reference moved back toward ``q`` so that the gripper moves at
        most ``cap`` m (first order) going there: no faster than the target may move."""
        step = sat.q_ref - q
        moved = float(np.linalg.norm(arm.jacobian()[:3] @ step))
        if moved <= cap:
            return sat
        q_ref = q + step * (cap / moved)
        target = to_pose7_s(arm.forward_kinematics(None, q_ref))
        return TickTarget(sat.desired, target, sat.kind, q_ref)

    def reset(self) -> None:
        """Forget the filter state and the previous targets."""
        self.filters.reset()
        self._previous_pq = {s: None for s in self.sides}
        self._previous_tracked = {s: None for s in self.sides}
        self._ff = {s: [0.0] * 6 for s in self.sides}
        for saturation in self.saturation.values():
            saturation.reset()


def _within(step: FloatArray, limit: FloatArray) -> FloatArray:
    """``step`` (7,) scaled down uniformly to at most ``limit`` (7,) per joint."""
    ratio = float(np.max(np.abs(step) / limit))
    return step / ratio if ratio > 1.0 else step


def _rate_limited(pq: list[float], prev: list[float], step: float) -> list[float]:
    """``pq`` with its position moved at most ``step`` (m) from ``prev``'s."""
    dx, dy, dz = pq[0] - prev[0], pq[1] - prev[1], pq[2] - prev[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d <= step:
        return pq
    k = step / d
    return [prev[0] + k * dx, prev[1] + k * dy, prev[2] + k * dz, *pq[3:]]
