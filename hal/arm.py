"""The arm interface: joints, limits, state, Baxter's control modes, kinematics."""

from __future__ import annotations

import math
import numbers
import operator
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hal.exceptions import CommandError, UnknownJointError, UnknownNameError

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
        ``q``: what :meth:`as_joint_vector` allows; ``raw``: True or False.

        Raises:
            CommandError: anything else (wrong length, NaN or inf, not real numbers, a
                masked array, ``raw`` not a bool); the command is refused, a
                ``command_rejected`` event says so and the arm holds its position.
            UnknownJointError: a mapping names a joint this arm does not have (a
                :class:`CommandError` and an :class:`UnknownNameError`; refused the same).
        """

    @abstractmethod
    def set_joint_velocities(self, dq: ArrayLike | Mapping[str, float]) -> None:
        """Command joint velocities [rad/s]; they time out to zero unless renewed.

        ``dq``: what :meth:`as_joint_vector` allows.

        Raises:
            CommandError: anything else (as :meth:`set_joint_positions`); the command is
                refused, a ``command_rejected`` event says so and the arm holds its
                position (velocity zero).
        """

    @abstractmethod
    def set_position_speed(self, ratio: float) -> None:
        """Speed of the position mode as a fraction (0, 1] of the velocity limits.

        Raises:
            CommandError: ``ratio`` is not a real number in (0, 1] (a bool, NaN, a
                string, ...); refused like a bad joint command: the arm holds.
        """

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
        """Turn a command into a (n,) float64 vector of finite real numbers (a new array).

        Allowed (:data:`ALLOWED_VECTOR`): a sequence (list, tuple, ...) of n real numbers;
        a 1-D array of n integers or floats (or an object numpy turns into one through
        ``__array__``); a mapping from joint names (full or short, each joint at most once)
        to real numbers, the joints it leaves out keeping ``base``'s values. Real numbers
        are ints and floats (Python's or numpy's), never bools, complex numbers, strings
        or None; masked arrays are refused (a masked entry is not a number).

        Raises:
            UnknownJointError: a mapping names a joint this arm does not have (the
                message lists the valid joints).
            CommandError: anything else that is not allowed; the message names the arm,
                ``what`` and what is allowed.
        """
        n = len(self.joint_names)
        if isinstance(values, Mapping):
            vec = self._mapping_vector(values, what, base)
        elif isinstance(values, np.ndarray) or (
            hasattr(values, "__array__")
            and not isinstance(values, (Sequence, str, bytes, bytearray))
        ):
            vec = self._array_vector(values, what)
        elif isinstance(values, Sequence) and not isinstance(values, (str, bytes, bytearray)):
            if len(values) != n:
                raise CommandError(f"{self._expected(what)}, got {len(values)}")
            floats = []
            for name, value in zip(self.joint_names, values):
                number = real_number(value)
                if number is None:
                    raise CommandError(self._not_a_number(what, name, value))
                floats.append(number)
            vec = np.array(floats, dtype=np.float64)
        else:
            raise CommandError(
                f"{self.name} arm: {what} must be {ALLOWED_VECTOR.format(n=n)}; "
                f"got {describe(values)}"
            )
        if not np.all(np.isfinite(vec)):
            bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(vec))]
            raise CommandError(
                f"{self.name} arm: {what} must be finite numbers; NaN or inf for {', '.join(bad)}"
            )
        return vec

    def _expected(self, what: str) -> str:
        return (
            f"{self.name} arm: expected {what} with {len(self.joint_names)} elements "
            f"({', '.join(self.joint_names)})"
        )

    def _not_a_number(self, what: str, joint: str, value: object) -> str:
        return (
            f"{self.name} arm: {what} must be real numbers (int or float; not bool, complex, "
            f"str or None); {joint} is {describe(value)}"
        )

    def _array_vector(self, values: object, what: str) -> FloatArray:
        """An array command (or one numpy converts) as a new (n,) float64 vector."""
        if isinstance(values, np.ma.MaskedArray):
            raise CommandError(
                f"{self.name} arm: {what} must not be a masked array (a masked entry is not "
                f"a number); allowed: {ALLOWED_VECTOR.format(n=len(self.joint_names))}"
            )
        if isinstance(values, np.ndarray):
            array = values
        else:
            try:
                array = np.asarray(values)
            except (TypeError, ValueError, OverflowError) as err:
                raise CommandError(
                    f"{self.name} arm: {what}: {describe(values)} is not an array of real "
                    f"numbers ({err})"
                ) from err
        if array.dtype.kind not in _REAL_KINDS:
            raise CommandError(
                f"{self.name} arm: {what} must be real numbers (an array of integers or "
                f"floats), got an array of dtype {array.dtype}"
            )
        if array.shape != (len(self.joint_names),):
            raise CommandError(f"{self._expected(what)}, got shape {array.shape}")
        with np.errstate(over="ignore"):  # a long double beyond float64: inf, refused below
            return np.array(array, dtype=np.float64)

    def _mapping_vector(
        self, values: Mapping[Any, object], what: str, base: FloatArray
    ) -> FloatArray:
        """A mapping command (joint name to value) as a new (n,) float64 vector."""
        index: dict[str, int] = {}
        for k, name in enumerate(self.joint_names):
            index[name] = index[name.split("_", 1)[-1]] = k
        vec = np.array(base, dtype=np.float64)
        named: dict[int, object] = {}
        for key, value in values.items():
            i = index.get(key, -1) if isinstance(key, str) else -1
            if i < 0:
                raise UnknownJointError(self.name, what, key, self.joint_names)
            if i in named:
                raise CommandError(
                    f"{self.name} arm: {what} name {self.joint_names[i]} twice "
                    f"(as {named[i]!r} and {key!r}); name each joint once"
                )
            named[i] = key
            number = real_number(value)
            if number is None:
                raise CommandError(self._not_a_number(what, self.joint_names[i], value))
            vec[i] = number
        return vec


#: what a joint-vector command may be (:meth:`Arm.as_joint_vector`), ``n`` the joints
ALLOWED_VECTOR = (
    "{n} real numbers: a sequence, a 1-D array of integers or floats, or a mapping "
    "from joint names to numbers"
)

#: numpy dtype kinds of real numbers: signed and unsigned integers, floats
_REAL_KINDS = frozenset("iuf")


def real_number(value: object) -> float | None:
    """``value`` as a float when it is a real number (an int or float, Python's or
    numpy's, any :class:`numbers.Real`) and not a bool; else None. An int too large for a
    float becomes +-inf (refused as not finite)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return None
    try:
        return float(value)
    except OverflowError:  # an int beyond float's range
        return math.inf if operator.gt(value, 0) else -math.inf
    except (TypeError, ValueError):
        return None


def describe(value: object) -> str:
    """A bad value as a message shows it: ``'abc' (str)`` (its repr, cut to 40 characters)."""
    text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{text} ({type(value).__name__})"


def side_joint_names(side: str, short: Sequence[str] = BAXTER_JOINTS) -> tuple[str, ...]:
    """``("right_s0", ...)`` for ``side="right"``."""
    return tuple(f"{side}_{j}" for j in short)
