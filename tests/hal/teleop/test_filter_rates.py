"""The filter's thresholds and window are rates and durations: the same motion is filtered
the same at 30, 50, 100, 120 and 200 Hz (METHOD.md §1, "other frame rates")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.teleop.filters import (
    THESIS_RATE_HZ,
    FilterBank,
    FilterSettings,
    PoseFilter,
    filter_array,
    samples_in,
)

RATES = (30.0, 50.0, 100.0, 120.0, 200.0)
DURATION_S = 4.0
EPS = 1e-9  # s: sample times k / rate are not exact
IDENTITY = [0.0, 0.0, 0.0, 1.0]
#: Injected faults: start (s), duration (s), position offset (m) or rotation (rad) about x.
#: 0.6 m and 2 rad are jumps at every rate (0.6 m > 10 m/s / 30 Hz = 0.33 m).
POSITION_JUMPS = ((0.71, 0.05, 0.6), (2.23, 0.06, -0.6))
ROTATION_JUMPS = ((1.52, 0.04, 2.0), (3.14, 0.05, -2.0))


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, q: list[float] = IDENTITY) -> list[float]:
    return [x, y, z, *q]


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


class Motion:
    """A smooth wrist motion (seeded): sums of slow sines, at most ~0.5 m/s per element and
    ~1.5 rad/s, defined at any time so that it can be sampled at any rate."""

    def __init__(self, seed: int = 7) -> None:
        rng = np.random.default_rng(seed)
        self.freq = rng.uniform(0.2, 0.6, size=(3, 2))  # Hz
        self.amp = rng.uniform(0.03, 0.06, size=(3, 2))  # m: peak speed <= 2 pi 0.6 0.12
        self.phase = rng.uniform(0.0, 2 * math.pi, size=(3, 2))
        axis = rng.normal(size=3)
        self.axis = axis / np.linalg.norm(axis)
        self.angle_freq = rng.uniform(0.2, 0.4)  # Hz; angle amplitude 0.6 rad
        self.centre = np.array([0.3, -0.2, 0.4])

    def __call__(self, t: float) -> np.ndarray:
        arg = 2 * math.pi * self.freq * t + self.phase
        p = self.centre + (self.amp * np.sin(arg)).sum(axis=1)
        angle = 0.6 * math.sin(2 * math.pi * self.angle_freq * t)
        q = np.array([*(self.axis * math.sin(angle / 2)), math.cos(angle / 2)])
        return np.concatenate([p, q])


def faulty(t: float, true: np.ndarray) -> tuple[np.ndarray, bool]:
    """The tracked pose at ``t`` with the injected faults, and whether one is active."""
    out = true.copy()
    for start, length, offset in POSITION_JUMPS:
        if start <= t < start + length:
            out[0] += offset
            return out, True
    for start, length, angle in ROTATION_JUMPS:
        if start <= t < start + length:
            dq = np.array([math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2)])
            out[3:] = _quat_mul(true[3:], dq)
            return out, True
    return out, False


def run(rate_hz: float, motion: Motion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), whether each sample was rejected, whether a fault was active."""
    f = PoseFilter.at_rate(rate_hz)
    times = np.arange(round(DURATION_S * rate_hz)) / rate_hz
    rejected = np.zeros(len(times), dtype=bool)
    fault = np.zeros(len(times), dtype=bool)
    for k, t in enumerate(times):
        sample, fault[k] = faulty(float(t), motion(float(t)))
        rejected[k] = not f.accept(sample.tolist())
    return times, rejected, fault


def intervals(times: np.ndarray, flags: np.ndarray) -> list[tuple[float, float]]:
    """(first, last) time of each run of True in ``flags``."""
    out: list[tuple[float, float]] = []
    start = None
    for k, flag in enumerate(flags):
        if flag and start is None:
            start = float(times[k])
        if not flag and start is not None:
            out.append((start, float(times[k - 1])))
            start = None
    if start is not None:
        out.append((start, float(times[-1])))
    return out


@pytest.mark.parametrize("seed", [0, 7, 13])
@pytest.mark.parametrize("rate_hz", RATES)
def test_injected_jumps_and_only_they_are_rejected_at_every_rate(rate_hz: float, seed: int) -> None:
    times, rejected, fault = run(rate_hz, Motion(seed))
    assert fault.any()
    assert (rejected == fault).all(), (
        f"genuine rejected at {times[rejected & ~fault]}, missed faults at "
        f"{times[fault & ~rejected]}"
    )
    assert len(intervals(times, rejected)) == len(POSITION_JUMPS) + len(ROTATION_JUMPS)


def test_rejections_line_up_in_time_across_rates_within_one_sample() -> None:
    motion = Motion()
    runs = {r: intervals(*run(r, motion)[:2]) for r in RATES}
    truth = sorted((s, s + d) for s, d, _ in (*POSITION_JUMPS, *ROTATION_JUMPS))
    for rate, found in runs.items():
        assert len(found) == len(truth)
        for (first, last), (start, end) in zip(found, truth, strict=True):
            assert start - EPS <= first < start + 1 / rate + EPS
            assert end - 1 / rate - EPS <= last < end + EPS
    for a in RATES:
        for b in RATES:
            period = max(1 / a, 1 / b)
            for (fa, la), (fb, lb) in zip(runs[a], runs[b], strict=True):
                assert abs(fa - fb) <= period + EPS
                assert abs(la - lb) <= period + EPS


def test_fast_genuine_motion_at_30_hz_passes_the_rate_threshold_not_the_per_sample_one() -> None:
    # 4 m/s is 0.133 m per sample at 30 Hz: over the thesis's 0.10 m per sample at 100 Hz
    rate = 30.0
    samples = [pose(4.0 * k / rate) for k in range(30)]
    per_sample = PoseFilter()
    at_rate = PoseFilter.at_rate(rate)
    assert sum(not per_sample.accept(s) for s in samples) > 0
    assert sum(not at_rate.accept(s) for s in samples) == 0


def ramp_lag_s(rate_hz: float, speed: float = 0.5) -> float:
    """Lag of the moving average behind a ramp at ``speed`` (m/s), s."""
    f = PoseFilter.at_rate(rate_hz)
    times = np.arange(round(1.0 * rate_hz)) / rate_hz
    out = None
    for t in times:
        out = f.update(pose(speed * float(t)))
    assert out is not None
    return (speed * float(times[-1]) - out[0]) / speed


def test_moving_average_lags_the_same_time_at_every_rate_within_one_sample() -> None:
    reference = ramp_lag_s(THESIS_RATE_HZ)
    assert reference == pytest.approx(0.02)  # (5 - 1) / 2 samples at 100 Hz
    for rate in RATES:
        lag = ramp_lag_s(rate)
        assert abs(lag - reference) <= 1 / rate, (rate, lag)
        n = samples_in(0.05, rate)
        assert lag == pytest.approx((n - 1) / (2 * rate))


@pytest.mark.parametrize(
    ("rate_hz", "position_jump", "window", "reacquire_after"),
    [
        (30.0, 10.0 / 30.0, 2, 6),
        (50.0, 0.2, 3, 10),
        (100.0, 0.1, 5, 20),
        (120.0, 10.0 / 120.0, 6, 24),
        (200.0, 0.05, 10, 40),
    ],
)
def test_settings_convert_to_per_sample_values_at_the_rate(
    rate_hz: float, position_jump: float, window: int, reacquire_after: int
) -> None:
    f = PoseFilter.at_rate(rate_hz)
    assert f.position_jump == position_jump
    assert f.quaternion_jump == position_jump  # 10 per second as well
    assert f.window == window
    assert f.reacquire_after == reacquire_after


def test_at_100_hz_the_per_sample_values_are_exactly_the_thesis_defaults() -> None:
    f, thesis = PoseFilter.at_rate(100.0), PoseFilter()
    assert (f.position_jump, f.quaternion_jump, f.window, f.reacquire_after) == (
        thesis.position_jump,
        thesis.quaternion_jump,
        thesis.window,
        thesis.reacquire_after,
    )
    bank = FilterBank(["wrist_right"])
    assert bank.rate_hz == 100.0
    assert bank.filters["wrist_right"].position_jump == 0.1


def test_position_jump_threshold_is_10_m_per_s() -> None:
    # 10 m/s: 0.05 m per sample at 200 Hz, 1/3 m at 30 Hz
    f = PoseFilter.at_rate(200.0, FilterSettings(window_s=0.001))
    f.update(pose(0.0))
    assert not f.accept(pose(0.0501))
    assert f.accept(pose(0.0499))
    f = PoseFilter.at_rate(30.0, FilterSettings(window_s=0.001))
    f.update(pose(0.0))
    assert not f.accept(pose(0.334))
    assert f.accept(pose(0.333))
    # a slower threshold: 2 m/s at 50 Hz is 0.04 m per sample
    f = PoseFilter.at_rate(50.0, FilterSettings(max_position_speed=2.0))
    f.update(pose(0.0))
    assert not f.accept(pose(0.041))
    assert f.accept(pose(0.039))


def test_quaternion_threshold_is_10_per_s_per_element() -> None:
    f = PoseFilter.at_rate(50.0)  # 0.2 per sample
    f.update(pose())
    a = 0.45  # qz jumps by sin(a / 2) = 0.223
    assert not f.accept(pose(q=[0.0, 0.0, math.sin(a / 2), math.cos(a / 2)]))
    a = 0.35  # 0.174: accepted
    assert f.accept(pose(q=[0.0, 0.0, math.sin(a / 2), math.cos(a / 2)]))


def test_filter_array_and_bank_take_the_rate() -> None:
    arr = np.array([pose(0.0), pose(0.3), pose(0.3)])
    assert filter_array(arr, rate_hz=30.0, settings=FilterSettings(window_s=0.001))[1][0] == 0.3
    assert filter_array(arr, settings=FilterSettings(window_s=0.001))[1][0] == 0.0
    bank = FilterBank(["body"], rate_hz=200.0)
    assert bank.filters["body"].window == 10


def test_invalid_rate_or_settings_are_refused() -> None:
    with pytest.raises(ValueError, match=r"rate_hz must be positive, got 0\.0"):
        PoseFilter.at_rate(0.0)
    with pytest.raises(ValueError, match="window_s must be positive, got -1"):
        FilterSettings(window_s=-1)
    with pytest.raises(ValueError, match="reacquire_after_s must be non-negative or None"):
        FilterSettings(reacquire_after_s=-0.1)


@pytest.mark.parametrize("mode", ["cartesian", "joint_mapping"])
def test_teleoperation_filters_at_the_trackers_rate(mode: str) -> None:
    """teach() tells the teleoperation the tracker's rate: its filters' per-sample
    thresholds and windows are those of that rate (at 100 Hz, the thesis's)."""
    from hal.sim import SimBaxter
    from hal.teleop.calibration import Calibration
    from hal.teleop.teach import make_teleop

    cal = Calibration.explicit(
        shoulders={"left": (0.0, 0.17, 0.0), "right": (0.0, -0.17, 0.0)},
        arm_lengths={"left": 0.57, "right": 0.57},
    )
    teleop = make_teleop(SimBaxter(), cal, mode)
    assert teleop.filters.rate_hz == 100.0
    teleop.use_tracker_rate(30.0)
    assert teleop.filters.rate_hz == 30.0
    at_30 = FilterBank(["body"], rate_hz=30.0).filters["body"]
    assert all(
        vars(f) == vars(at_30) for f in teleop.filters.filters.values()
    )  # every object's filter, as built at 30 Hz
