"""The motion-capture source interface: frames of tracked-object poses at a fixed rate.

A tracker (Vicon-like, METHOD.md §1) reports, per frame, the pose of every tracked object
as ``[x, y, z, qx, qy, qz, qw]`` in the tracker's world frame (metres, scalar-last unit
quaternion). An object the tracker lost in a frame is reported as *missing*: its pose is
``None`` in :attr:`MocapFrame.poses` (its visible flag is False). The consumer decides what
a missing sample means (the teleoperation filters hold the last accepted pose).

Implementations: :class:`hal.mocap.replay.ReplaySource` (recorded sessions, stepped by the
control loop or paced to the wall clock).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

@dataclass(frozen=True)
class MocapFrame:
    """One tracker frame.

    Attributes:
        index: frame number from the start of the stream (0, 1, ...).
        time: time of the frame in s from the start of the stream.
        poses: per object, a pose ``[x, y, z, qx, qy, qz, qw]`` (7 floats: metres, unit
            quaternion; a list or a (7,) array) or None when the object was not visible.
    """

    index: int
    time: float
    poses: Mapping[str, Sequence[float] | FloatArray | None]

    def visible(self, name: str) -> bool:
        """Whether object ``name`` was seen in this frame."""
        return self.poses.get(name) is not None


class MocapSource(ABC):
    """A stream of :class:`MocapFrame` at :attr:`rate_hz`.

    The owner of the control loop pulls frames with :meth:`next_frame`; a source that is
    exhausted returns None. Sources never raise on a missing object in one frame: that is a
    dropout, reported as a None pose.
    """

    @property
    @abstractmethod
    def objects(self) -> tuple[str, ...]:
        """Names of the tracked objects this source reports."""

    @property
    @abstractmethod
    def rate_hz(self) -> float:
        """Frame rate in Hz (100 for the Vicon set-up)."""

    @property
    @abstractmethod
    def name(self) -> str:
        """Where the frames come from (a file name, a session name), for messages."""

    @abstractmethod
    def next_frame(self) -> MocapFrame | None:
        """The next frame, or None when the stream has ended."""

    @abstractmethod
    def reset(self) -> None:
        """Start again from the first frame."""

    def frames(self) -> Iterator[MocapFrame]:
        """Iterate over the remaining frames."""
        while (frame := self.next_frame()) is not None:
            yield frame

    @property
    def period(self) -> float:
        """Frame period in s."""
        return 1.0 / self.rate_hz
