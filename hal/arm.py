"""The arm interface: joints, limits, state, Baxter's control modes, kinematics."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hal.exceptions import CommandError, UnknownNameError

FloatArray = NDArray[np.float64]

#: Baxter's joint names per arm, without the side prefix, base to tip.
BAXTER_JOINTS: tuple[str, ...] = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")


class ControlMode(str, Enum):
    """The control modes of Baxter's SDK that the framework uses.

    ``POSITION``: move to a joint target at a limited speed (Baxter's joint position mode,
    speed ratio 0.3 by default). ``RAW_POSITION``: go to the target as fast as the joint
    velocity limits allow (Baxter's raw mode, no smoothing; limits still apply).
    ``VELOCITY``: joint velocities that must be renewed within the command timeout.
    """

    POSITION = "position"
    RAW_POSITION = "raw_position"
    VELOCITY = "velocity"


@dataclass(frozen=True)
class JointState:
    """Joint state of one arm.

    Attributes:
        q: (7,) joint positions in rad, in :attr:`Arm.joint_names` order.
        dq: (7,) joint velocities in rad/s.
        time: time of the state in s.
    """

    q: FloatArray
    dq: FloatArray
    time: float


class Arm(ABC):
    """One 7-DoF arm.

    Poses are 4x4 homogeneous transforms in the robot base frame (metres); Jacobians are
    (6, 7) with rows ``[v_x, v_y, v_z, w_x, w_y, w_z]``: the linear velocity of the frame's
    origin and the angular velocity, both in base-frame axes.
    """

    #: "left" or "right".
    name: str
    #: full joint names, e.g. ``("right_s0", ..., "right_w2")``.
    joint_names: tuple[str, ...]
    #: the frame used when none is named (the gripper frame).
    default_frame: str

    @property
    @abstractmethod
    def lower(self) -> FloatArray:
        """(7,) lower joint limits in rad."""

    @property
    @abstractmethod
    def upper(self) -> FloatArray:
        """(7,) upper joint limits in rad."""

    @property
    @abstractmethod
    def velocity_limit(self) -> FloatArray:
        """(7,) joint speed limits in rad/s."""

    @property
    @abstractmethod
    def frames(self) -> tuple[str, ...]:
        """Names of the frames of this arm that kinematics can be asked about."""

    @property
    @abstractmethod
    def mode(self) -> ControlMode:
        """The control mode of the last accepted command."""

    @abstractmethod
    def state(self) -> JointState:
        """The current joint state."""

    def positions(self) -> FloatArray:
        """(n,) current joint positions in rad: ``state().q`` (a backend may answer
        without building the whole state)."""
        return np.asarray(self.state().q, dtype=float)

    @abstractmethod
    def set_joint_positions(self, q: ArrayLike | Mapping[str, float], raw: bool = False) -> None:
        """Command joint positions [rad] (``raw=True``: Baxter's raw position mode).

        Targets outside the joint limits are clipped to them (and an event says so).

        Raises:
            CommandError: wrong length, NaN or inf; the arm then holds its position.
            UnknownNameError: a mapping names a joint this arm does not have.
        """

    @abstractmethod
    def set_joint_velocities(self, dq: ArrayLike | Mapping[str, float]) -> None:
        """Command joint velocities [rad/s]; they time out to zero unless renewed.

        Raises:
            CommandError: wrong length, NaN or inf; the arm then holds its position.
        """

    @abstractmethod
    def set_position_speed(self, ratio: float) -> None:
        """Speed of the position mode as a fraction (0, 1] of the velocity limits."""

    @abstractmethod
    def stop(self) -> None:
        """Hold the current position."""

    @abstractmethod
    def forward_kinematics(
        self, frame: str | None = None, q: ArrayLike | None = None
    ) -> FloatArray:
        """(4, 4) pose of ``frame`` (default: the gripper) at ``q`` (default: current)."""

    @abstractmethod
    def jacobian(self, frame: str | None = None, q: ArrayLike | None = None) -> FloatArray:
        """(6, 7) Jacobian of ``frame`` at ``q`` (see the class docstring for its layout)."""

    # -- helpers shared by every backend -------------------------------------------------

    def joint_index(self, joint: str) -> int:
        """Index of ``joint`` (full or short name, e.g. ``"right_e1"`` or ``"e1"``)."""
        for i, name in enumerate(self.joint_names):
            if joint in (name, name.split("_", 1)[-1]):
                return i
        raise UnknownNameError("joint", joint, self.joint_names)

    def check_frame(self, frame: str | None) -> str:
        """Return ``frame`` (or the default) after checking that it exists."""
        if frame is None:
            return self.default_frame
        if frame not in self.frames:
            raise UnknownNameError("frame", frame, self.frames)
        return frame

    def as_joint_vector(
        self, values: ArrayLike | Mapping[str, float], what: str, base: FloatArray
    ) -> FloatArray:
        """Turn a command into a (7,) float vector, checking length and finiteness.

        A mapping may name a subset of the joints; the others keep ``base``'s values.
        """
        if isinstance(values, Mapping):
            vec = np.array(base, dtype=float, copy=True)
            for joint, value in values.items():
                vec[self.joint_index(str(joint))] = float(value)
        else:
            vec = np.asarray(values, dtype=float).reshape(-1) if not np.isscalar(values) else None  # type: ignore[assignment]
            if vec is None or vec.shape != (len(self.joint_names),):
                got = np.shape(values)
                raise CommandError(
                    f"{self.name} arm: expected {what} with {len(self.joint_names)} elements "
                    f"({', '.join(self.joint_names)}), got shape {got}"
                )
        if not np.all(np.isfinite(vec)):
            bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(vec))]
            raise CommandError(
                f"{self.name} arm: {what} must be finite numbers; NaN or inf for {', '.join(bad)}"
            )
        return vec


def side_joint_names(side: str, short: Sequence[str] = BAXTER_JOINTS) -> tuple[str, ...]:
    """``("right_s0", ...)`` for ``side="right"``."""
    return tuple(f"{side}_{j}" for j in short)
