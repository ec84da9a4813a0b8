"""Fault rejection and smoothing of tracked poses (METHOD.md §1).

Per object and per sample ``[x, y, z, qx, qy, qz, qw]``:

1. *Fault rejection*: if any position element moved more than ``position_jump`` (0.10 m
   at 100 Hz) or any quaternion element more than ``quaternion_jump`` (0.1 at 100 Hz) from
   the previous accepted sample, the sample is replaced by the previous accepted one
   (hold-last). A dropout (None, NaN) is handled the same way.
2. *Smoothing*: simple moving average of the last ``window`` (5 at 100 Hz) samples, per
   element; quaternions are first flipped into the hemisphere of the newest one and the
   average is re-normalised.

The thesis gives these per sample at its tracker's 100 Hz. :class:`FilterSettings` holds
them as rates and durations (10 m/s, 10 per second, 0.05 s; METHOD.md §1 "other frame
rates") and converts them to per-sample values at a stream's rate, so that the same motion
is filtered the same at 30-200 Hz; at 100 Hz the per-sample values are exactly the
thesis's (0.1, 0.1, 5, 20).

Additions (documented, not in the thesis): before the jump test the new quaternion is
flipped into the hemisphere of the last accepted one (``q`` and ``-q`` are the same
rotation, a sign flip is not a jump); and after ``reacquire_after`` consecutive rejected
valid samples (0.2 s; dropouts in between do not count) the next valid sample is accepted
(otherwise one real fast motion during a dropout would freeze the stream for ever).
Set ``reacquire_after=None`` for the strict thesis rule.

This is on the control loop's hot path: plain Python floats, no numpy per sample.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The rate the thesis's per-sample thresholds and window were given for, Hz.
THESIS_RATE_HZ = 100.0


def samples_in(duration_s: float, rate_hz: float) -> int:
    """Number of samples spanning ``duration_s`` (s) at ``rate_hz`` (Hz): rounded half up,
    at least 1 (``0.05 s`` is 2 samples at 30 Hz, 3 at 50 Hz, 5 at 100 Hz, 10 at 200 Hz)."""
    return max(1, math.floor(duration_s * rate_hz + 0.5))


@dataclass(frozen=True)
class FilterSettings:
    """The filter's thresholds and window in physical units, independent of the frame rate.

    Attributes:
        max_position_speed: largest accepted change of a position element from the last
            accepted sample, per sample period, m/s (thesis: 0.10 m per sample at 100 Hz).
        max_quaternion_rate: the same for a quaternion element, 1/s (thesis: 0.1 per
            sample at 100 Hz). Not rad/s: the test is per element, as in the thesis; an
            element of a unit quaternion changes at most half as fast as the rotation
            angle, so only rotations faster than 20 rad/s can trip it.
        window_s: moving-average length, s (thesis: 5 samples at 100 Hz = 0.05 s).
        reacquire_after_s: accept a valid sample after this long of rejected valid ones
            in a row, s (0.2 s = 20 samples at 100 Hz; None: never, the strict rule).
    """

    max_position_speed: float = 10.0
    max_quaternion_rate: float = 10.0
    window_s: float = 0.05
    reacquire_after_s: float | None = 0.2

    def __post_init__(self) -> None:
        for name in ("max_position_speed", "max_quaternion_rate", "window_s"):
            value = getattr(self, name)
            if not value > 0.0:
                raise ValueError(f"{name} must be positive, got {value}")
        if self.reacquire_after_s is not None and self.reacquire_after_s < 0.0:
            raise ValueError(
                f"reacquire_after_s must be non-negative or None, got {self.reacquire_after_s}"
            )


class PoseFilter:
    """Jump rejection, hold-last and moving average for one tracked object.

    The arguments are per sample and their defaults are the thesis's at 100 Hz; for a
    stream at another rate build it with :meth:`at_rate`.

    Args:
        position_jump: largest accepted change of a position element per sample, m.
        quaternion_jump: largest accepted change of a quaternion element per sample.
        window: moving-average length k (samples).
        reacquire_after: accept a valid sample after this many rejected valid ones in a row
            (None: never).
    """

    def __init__(
        self,
        position_jump: float = 0.10,
        quaternion_jump: float = 0.1,
        window: int = 5,
        reacquire_after: int | None = 20,
    ) -> None:
        if window < 1:
            raise ValueError(f"window must be at least 1, got {window}")
        self.position_jump = position_jump
        self.quaternion_jump = quaternion_jump
        self.window = window
        self.reacquire_after = reacquire_after
        self.reset()

    @classmethod
    def at_rate(cls, rate_hz: float, settings: FilterSettings | None = None) -> PoseFilter:
        """The filter for a stream at ``rate_hz`` (Hz) with ``settings`` (default: the
        thesis's values as rates and durations): thresholds per sample ``speed / rate_hz``
        (exactly 0.1 at 100 Hz), lengths in samples by :func:`samples_in`."""
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        s = settings or FilterSettings()
        reacquire = s.reacquire_after_s
        return cls(
            position_jump=s.max_position_speed / rate_hz,
            quaternion_jump=s.max_quaternion_rate / rate_hz,
            window=samples_in(s.window_s, rate_hz),
            reacquire_after=None if reacquire is None else samples_in(reacquire, rate_hz),
        )

    def reset(self) -> None:
        """Forget every sample."""
        self._last: list[float] | None = None
        self._buffer: deque[list[float]] = deque(maxlen=self.window)
        self._value: list[float] | None = None  # cache of value() until the next sample
        self.rejected = 0  #: consecutive rejected or missing samples
        self._jumps = 0  # consecutive rejected valid samples (dropouts do not count)
        self.total_rejected = 0  #: rejected or missing samples since the reset

    @property
    def last_accepted(self) -> list[float] | None:
        """The last accepted raw sample (7 floats) or None."""
        return self._last

    def accept(self, pose: Sequence[float] | FloatArray | None) -> bool:
        """Run fault rejection on ``pose`` (7,) or None; push the result. True if accepted."""
        last = self._last
        p: list[float] = []
        ok = False
        if pose is not None:
            p = pose.tolist() if isinstance(pose, np.ndarray) else [float(v) for v in pose]
            if len(p) == 7 and math.isfinite(sum(p)):  # NaN or inf anywhere: a dropout
                if last is None:
                    ok = True
                else:
                    if p[3] * last[3] + p[4] * last[4] + p[5] * last[5] + p[6] * last[6] < 0.0:
                        p[3], p[4], p[5], p[6] = -p[3], -p[4], -p[5], -p[6]
                    pj, qj = self.position_jump, self.quaternion_jump
                    ok = (
                        abs(p[0] - last[0]) <= pj
                        and abs(p[1] - last[1]) <= pj
                        and abs(p[2] - last[2]) <= pj
                        and abs(p[3] - last[3]) <= qj
                        and abs(p[4] - last[4]) <= qj
                        and abs(p[5] - last[5]) <= qj
                        and abs(p[6] - last[6]) <= qj
                    )
                    if not ok and self.reacquire_after is not None:
                        ok = self._jumps >= self.reacquire_after
                    self._jumps = 0 if ok else self._jumps + 1
        if ok:
            self._last = p
            self.rejected = 0
        else:
            self.rejected += 1
            self.total_rejected += 1
        if self._last is not None:
            self._buffer.append(self._last)
        self._value = None
        return ok

    def value(self) -> list[float] | None:
        """Moving average of the buffered samples (7 floats, unit quaternion) or None."""
        if self._value is not None:
            return self._value
        buf = self._buffer
        n = len(buf)
        if n == 0:
            return None
        newest = buf[-1]
        sx = sy = sz = qx = qy = qz = qw = 0.0
        for s in buf:
            sx += s[0]
            sy += s[1]
            sz += s[2]
            if s[3] * newest[3] + s[4] * newest[4] + s[5] * newest[5] + s[6] * newest[6] < 0.0:
                qx -= s[3]
                qy -= s[4]
                qz -= s[5]
                qw -= s[6]
            else:
                qx += s[3]
                qy += s[4]
                qz += s[5]
                qw += s[6]
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        inv = 1.0 / n
        self._value = [sx * inv, sy * inv, sz * inv, qx / norm, qy / norm, qz / norm, qw / norm]
        return self._value

    def update(self, pose: Sequence[float] | None) -> list[float] | None:
        """:meth:`accept` then :meth:`value`: the filtered pose after this sample."""
        self.accept(pose)
        return self.value()


class FilterBank:
    """One :class:`PoseFilter` per tracked object, fed frame by frame.

    Args:
        names: the objects to filter.
        rate_hz: the tracker's frame rate, Hz (the session's ``rate_hz``).
        settings: thresholds and window in physical units (default: the thesis's).
    """

    def __init__(
        self,
        names: Sequence[str],
        rate_hz: float = THESIS_RATE_HZ,
        settings: FilterSettings | None = None,
    ) -> None:
        self.rate_hz = rate_hz
        self.settings = settings or FilterSettings()
        self.filters = {name: PoseFilter.at_rate(rate_hz, self.settings) for name in names}

    def update(self, poses: Mapping[str, FloatArray | Sequence[float] | None]) -> None:
        """Feed one frame (objects absent from ``poses`` count as dropouts)."""
        for name, f in self.filters.items():
            f.accept(poses.get(name))  # type: ignore[arg-type]

    def value(self, name: str) -> list[float] | None:
        """Filtered pose of ``name`` (7 floats) or None before its first sample."""
        return self.filters[name].value()

    def ready(self) -> bool:
        """Whether every object has had at least one accepted sample."""
        return all(f.last_accepted is not None for f in self.filters.values())

    def reset(self) -> None:
        for f in self.filters.values():
            f.reset()


def filter_array(
    poses: FloatArray,
    rate_hz: float = THESIS_RATE_HZ,
    settings: FilterSettings | None = None,
) -> FloatArray:
    """Filter a (T, 7) pose array sampled at ``rate_hz`` (Hz; NaN rows: dropouts); rows
    before the first valid sample stay NaN. Offline convenience for calibration and tests."""
    f = PoseFilter.at_rate(rate_hz, settings)
    out = np.full(poses.shape, np.nan)
    for k, row in enumerate(poses):
        v = f.update(None if np.isnan(row).any() else row.tolist())
        if v is not None:
            out[k] = v
    return out
