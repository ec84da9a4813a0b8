"""One arm of a simulated robot: a view on the robot's joint vector."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence, Set
from typing import TYPE_CHECKING, TypeGuard

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from hal.arm import (
    Arm,
    ControlMode,
    FloatArray,
    JointState,
    describe,
    real_number,
)
from hal.events import Event, EventKind
from hal.exceptions import CommandError, HalError

if TYPE_CHECKING:
    from hal.sim.sim_robot import SimRobot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_VELOCITY = ControlMode.VELOCITY  # set every step: a global, not the enum's class attribute


def _plain_vector(values: object) -> TypeGuard[FloatArray]:
    """Whether ``values`` is a plain (7,) float64 numpy array of finite numbers, the
    control loop's commands and queries, which need no further validation (checked in
    about 1 us: a sum is finite iff every term is, unless finite terms overflow; then
    the caller's full validation decides)."""
    return (
        type(values) is np.ndarray
        and values.shape == (7,)
        and values.dtype == np.float64
        and math.isfinite(sum(values.tolist()))
    )


class SimArm(Arm):
    """An arm of a :class:`~hal.sim.sim_robot.SimRobot`.

    Commands are stored here and applied by the robot's :meth:`~SimRobot.step`, which
    processes them like the robot's motor controller (see there).

    Args:
        robot: the robot it belongs to.
        side: the arm's name.
        joints: its 7 joints, base to tip (joints of the robot's model).
        modes: the control modes it accepts (a command of another is refused).
        position_speed: the position mode's speed, a fraction of the velocity limits.
    """

    def __init__(
        self,
        robot: SimRobot,
        side: str,
        joints: Sequence[str],
        modes: Set[ControlMode] = frozenset(ControlMode),
        position_speed: float = 0.3,
    ) -> None:
        self._robot = robot
        self.name = side
        self.joint_names = tuple(joints)
        self.modes = frozenset(modes)
        self._velocity_mode = ControlMode.VELOCITY in self.modes
        model = robot.model
        joint_ids = [model.getJointId(j) for j in self.joint_names]
        self.idx_q = np.array([model.joints[j].idx_q for j in joint_ids])
        self.idx_v = np.array([model.joints[j].idx_v for j in joint_ids])
        v0 = int(self.idx_v[0])
        contiguous_v = np.array_equal(self.idx_v, np.arange(v0, v0 + 7))
        #: the arm's columns of the robot's Jacobians (a slice when contiguous: no gather)
        self._cols: slice | FloatArray = slice(v0, v0 + 7) if contiguous_v else self.idx_v
        if not np.array_equal(self.idx_q, np.arange(self.idx_q[0], self.idx_q[0] + 7)):
            raise HalError(f"{side} arm joints are not contiguous in the model")
        #: the arm's slice of the robot's configuration vector
        self.sl = slice(int(self.idx_q[0]), int(self.idx_q[0]) + 7)
        self._lower = np.array(model.lowerPositionLimit[self.idx_q], dtype=float)
        self._upper = np.array(model.upperPositionLimit[self.idx_q], dtype=float)
        self._vmax = np.array(model.velocityLimit[self.idx_v], dtype=float)
        self._lower.flags.writeable = False
        self._upper.flags.writeable = False
        self._vmax.flags.writeable = False
        self.default_frame = f"{side}_gripper"
        arm_joints = set(joint_ids)
        self._frames = tuple(f.name for f in model.frames if f.parentJoint in arm_joints)
        self._frame_ids = {name: model.getFrameId(name) for name in self._frames}
        self.default_frame_id = self._frame_ids[self.default_frame]
        # command state (applied by SimRobot.step)
        self._mode = ControlMode.POSITION
        self.target = np.array(robot.q[self.idx_q], dtype=float)
        self.velocity_command = np.zeros(7)
        self.velocity_stamp = -np.inf
        self.timed_out = False
        self.position_speed = position_speed
        self.dq = np.zeros(7)
        self.dq.flags.writeable = False  # shared with the robot's snapshots

    # -- description -----------------------------------------------------------------
    @property
    def lower(self) -> FloatArray:
        return self._lower

    @property
    def upper(self) -> FloatArray:
        return self._upper

    @property
    def velocity_limit(self) -> FloatArray:
        return self._vmax

    @property
    def frames(self) -> tuple[str, ...]:
        return self._frames

    @property
    def mode(self) -> ControlMode:
        return self._mode

    # -- state -------------------------------------------------------------------------
    @property
    def q(self) -> FloatArray:
        """(7,) current joint positions in rad (a copy)."""
        return np.array(self._robot.q[self.sl])

    def state(self) -> JointState:
        return JointState(q=self.q, dq=self.dq.copy(), time=self._robot.time)

    def positions(self) -> FloatArray:
        return np.array(self._robot.q[self.sl])

    # -- commands ----------------------------------------------------------------------
    def reject(self, err: CommandError) -> None:
        """Refuse a command: hold the arm where it is (velocity zero, position target the
        current position) and report ``err`` (a ``command_rejected`` event)."""
        self.stop()
        self._robot.events.emit(
            Event(self._robot.time, EventKind.COMMAND_REJECTED, self.name, str(err))
        )

    def set_joint_positions(self, q: ArrayLike | Mapping[str, float], raw: bool = False) -> None:
        # a mapping changes some joints of the position target; under velocity control
        # the last target is stale: the others hold where they are
        base = self.q if self._mode is ControlMode.VELOCITY else self.target
        try:
            target = self.as_joint_vector(q, "joint positions", base)
            if not isinstance(raw, (bool, np.bool_)):
                raise CommandError(
                    f"{self.name} arm: raw (the position mode) must be True or False, "
                    f"got {describe(raw)}"
                )
            self._check_mode(ControlMode.RAW_POSITION if raw else ControlMode.POSITION)
        except CommandError as err:
            self.reject(err)
            raise
        clipped = np.clip(target, self._lower, self._upper)
        if np.any(clipped != target):
            bad = [self.joint_names[i] for i in np.flatnonzero(clipped != target)]
            self._robot.events.emit(
                Event(
                    self._robot.time,
                    EventKind.POSITION_CLIPPED,
                    self.name,
                    f"{self.name} arm: position target outside the joint limits for "
                    f"{', '.join(bad)}; clipped to the limits",
                    {"joints": bad, "requested": target.tolist(), "applied": clipped.tolist()},
                )
            )
        self.target = clipped
        self._mode = ControlMode.RAW_POSITION if raw else ControlMode.POSITION

    def set_joint_velocities(self, dq: ArrayLike | Mapping[str, float]) -> None:
        if not self._velocity_mode:
            err = self._mode_error(ControlMode.VELOCITY)
            self.reject(err)
            raise err
        if _plain_vector(dq):  # the control loop's case
            command = dq.copy()
        else:
            try:
                command = self.as_joint_vector(dq, "joint velocities", np.zeros(7))
            except CommandError as err:
                self.reject(err)
                raise
        self.velocity_command = command
        self.velocity_stamp = self._robot.time
        self.timed_out = False
        self._mode = _VELOCITY

    def _mode_error(self, mode: ControlMode) -> CommandError:
        allowed = ", ".join(m.value for m in ControlMode if m in self.modes)
        return CommandError(
            f"{self.name} arm: the {mode.value} control mode is not available (allowed: {allowed})"
        )

    def _check_mode(self, mode: ControlMode) -> None:
        if mode not in self.modes:
            raise self._mode_error(mode)

    def set_position_speed(self, ratio: float) -> None:
        value = real_number(ratio)
        if value is None or not 0.0 < value <= 1.0:  # NaN fails the comparison too
            err = CommandError(
                f"{self.name} arm: position speed (ratio) must be a real number in (0, 1] "
                f"(a fraction of the velocity limits), got {describe(ratio)}"
            )
            self.reject(err)
            raise err
        self.position_speed = value

    def stop(self) -> None:
        self.target = self.q
        self.velocity_command = np.zeros(7)
        self._mode = ControlMode.POSITION

    # -- kinematics --------------------------------------------------------------------
    def _full_q(self, q: ArrayLike | None) -> FloatArray | None:
        """The robot's configuration (nq,) with this arm's joints at ``q`` (a new array),
        or None for ``q`` None (the robot's own configuration)."""
        if q is None:
            return None
        full = np.array(self._robot.q)
        if _plain_vector(q):  # the control loop's case: the validated copy has these bits
            full[self.sl] = q
        else:
            full[self.sl] = self.as_joint_vector(q, "joint positions", self.q)  # type: ignore[arg-type]
        return full

    def forward_kinematics(
        self, frame: str | None = None, q: ArrayLike | None = None
    ) -> FloatArray:
        frame_id = self._frame_ids[self.check_frame(frame)]
        full = self._full_q(q)
        robot = self._robot
        if full is None:
            return np.array(robot.frame_placement(frame_id))
        data = robot.scratch_data
        pin.forwardKinematics(robot.model, data, full)
        return np.array(pin.updateFramePlacement(robot.model, data, frame_id).homogeneous)

    def jacobian(self, frame: str | None = None, q: ArrayLike | None = None) -> FloatArray:
        if frame is None:
            frame_id = self.default_frame_id
        else:
            frame_id = self._frame_ids[self.check_frame(frame)]
        full = None if q is None else self._full_q(q)  # the control loop's case: no call
        robot = self._robot
        J = pin.computeFrameJacobian(
            robot.model,
            robot.scratch_data,
            robot.q if full is None else full,
            frame_id,
            _LWA,
        )
        # column-major, like a gather of columns: the IK's products then give the same bits
        return J[:, self._cols].copy(order="F")
