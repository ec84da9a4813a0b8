"""Calibration of the operator from a calibration recording (METHOD.md §2).

Per arm, in the body frame:

* *shoulder position*: while the operator alternates "upper limb horizontal, forward" and
  "upper limb down", the elbow object is tracked relative to ``body``; the shoulder is,
  per axis, a statistic of those samples. The thesis rule is (mean of x, min of y, max of
  z); with the body frame of :mod:`hal.teleop.body_frame` (y forward) it holds for both
  arms. The rule is configurable per axis and per arm (``"mean"``, ``"median"``, ``"min"``,
  ``"max"``).
* *elbow-wrist misalignment* ``R_E,MISS``: the operator holds the arm straight and still;
  the wrist-in-elbow orientation is averaged (hemisphere-aligned, normalised).
* *human arm length* ``H_arm``: mean shoulder-to-wrist distance while straight.

The two phases are time windows of the recording, taken from the session metadata
(``calibration: {"shoulder": [t0, t1], "straight": [t0, t1]}``) unless given. A recording
that cannot give a trustworthy calibration raises :class:`CalibrationError`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap.session import MocapSession
from hal.pose import average_quat, relative_pose
from hal.teleop.body_frame import SIDES, FloatArray, elbow_object, wrist_object
from hal.teleop.filters import filter_array

RULES = ("mean", "median", "min", "max")
DEFAULT_SHOULDER_RULE: tuple[str, str, str] = ("mean", "min", "max")


class CalibrationError(MocapError):
    """A calibration recording that does not give a usable calibration."""


@dataclass(frozen=True)
class ArmCalibration:
    """Calibration of one arm.

    Attributes:
        side: "left" or "right".
        shoulder: (3,) shoulder position in the body frame, m.
        misalignment: (4,) ``R_E,MISS`` as a unit quaternion [x, y, z, w].
        arm_length: ``H_arm``, shoulder to wrist, m.
    """

    side: str
    shoulder: FloatArray
    misalignment: FloatArray
    arm_length: float

    def to_dict(self) -> dict[str, object]:
        return {
            "shoulder": [float(v) for v in self.shoulder],
            "misalignment": [float(v) for v in self.misalignment],
            "arm_length": float(self.arm_length),
        }


@dataclass(frozen=True)
class Calibration:
    """Calibration of both arms, from one recording (``source``)."""

    arms: Mapping[str, ArmCalibration]
    source: str = ""
    rules: Mapping[str, tuple[str, str, str]] = field(default_factory=dict)

    def __getitem__(self, side: str) -> ArmCalibration:
        return self.arms[side]

    def to_dict(self) -> dict[str, object]:
        return {side: arm.to_dict() for side, arm in self.arms.items()}


def _window(session: MocapSession, key: str, given: Sequence[float] | None) -> tuple[float, float]:
    if given is not None:
        return float(given[0]), float(given[1])
    phases = session.metadata.get("calibration")
    if not isinstance(phases, Mapping) or key not in phases:
        raise CalibrationError(
            f"{session.source}: no '{key}' calibration window given and none in the "
            f"session metadata ('calibration': {{'shoulder': [t0, t1], 'straight': [t0, t1]}})"
        )
    t0, t1 = phases[key]
    return float(t0), float(t1)


def _statistic(values: FloatArray, rule: str) -> float:
    if rule not in RULES:
        raise ValueError(f"unknown shoulder rule {rule!r}; allowed: {', '.join(RULES)}")
    return float(getattr(np, rule)(values))


def calibrate(
    session: MocapSession,
    sides: Sequence[str] = SIDES,
    shoulder_window: Sequence[float] | None = None,
    straight_window: Sequence[float] | None = None,
    rules: Mapping[str, tuple[str, str, str]] | None = None,
    min_visible: float = 0.5,
    min_elbow_travel: float = 0.10,
    max_straight_spread_deg: float = 10.0,
    arm_length_range: tuple[float, float] = (0.3, 1.0),
) -> Calibration:
    """Calibrate ``sides`` from a calibration recording (filtered as in METHOD §1 first).

    Args:
        session: the recording with ``body``, ``elbow_<side>`` and ``wrist_<side>``.
        shoulder_window, straight_window: (t0, t1) in s; default from the metadata.
        rules: per side, per-axis statistic of the elbow samples (default thesis rule).
        min_visible: fraction of each window in which the objects must be seen.
        min_elbow_travel: the elbow must move at least this much (m) vertically during the
            shoulder phase (both poses performed).
        max_straight_spread_deg: largest deviation of a wrist-in-elbow sample from the mean
            while the arm is held straight (held still).
        arm_length_range: plausible ``H_arm`` in m.

    Raises:
        CalibrationError: missing objects, too few samples, poses not performed, arm not
            still, implausible arm length. The message names the recording and object.
    """
    src = session.source
    needed = ["body"] + [n for s in sides for n in (elbow_object(s), wrist_object(s))]
    try:
        session.require(needed)
    except MocapError as err:
        raise CalibrationError(str(err)) from err
    sw = _window(session, "shoulder", shoulder_window)
    tw = _window(session, "straight", straight_window)
    t = session.times
    filtered = {n: filter_array(session.object(n)) for n in needed}
    rules = dict(rules or {})
    arms = {}
    for side in sides:
        rule = rules.setdefault(side, DEFAULT_SHOULDER_RULE)
        e_name, w_name = elbow_object(side), wrist_object(side)
        raw_seen = session.visible("body") & session.visible(e_name) & session.visible(w_name)
        ok = ~np.isnan(filtered["body"][:, 0]) & ~np.isnan(filtered[e_name][:, 0])
        ok &= ~np.isnan(filtered[w_name][:, 0])
        in_s = (t >= sw[0]) & (t < sw[1])
        in_t = (t >= tw[0]) & (t < tw[1])
        for label, mask in (("shoulder", in_s), ("straight", in_t)):
            frac = raw_seen[mask].mean() if mask.any() else 0.0
            if frac < min_visible:
                raise CalibrationError(
                    f"{src}: {side} arm: objects {e_name!r}/{w_name!r}/'body' seen in only "
                    f"{100 * frac:.0f}% of the {label} phase [{label} window "
                    f"{sw if label == 'shoulder' else tw} s]; need {100 * min_visible:.0f}%"
                )
        ms, mt = in_s & ok, in_t & ok
        pe = relative_pose(filtered["body"][ms], filtered[e_name][ms])[:, :3]
        travel = float(pe[:, 2].max() - pe[:, 2].min())
        if travel < min_elbow_travel:
            raise CalibrationError(
                f"{src}: {side} arm: object {e_name!r} moved {100 * travel:.1f} cm vertically "
                f"during the shoulder phase; the operator must alternate 'upper limb "
                f"horizontal, forward' and 'upper limb down' (>= {100 * min_elbow_travel:.0f} cm)"
            )
        shoulder = np.array([_statistic(pe[:, i], rule[i]) for i in range(3)])
        p_w = relative_pose(filtered["body"][mt], filtered[w_name][mt])[:, :3]
        q_we = relative_pose(filtered[e_name][mt], filtered[w_name][mt])[:, 3:]
        mis = average_quat(q_we)
        spread = np.degrees((Rotation.from_quat(mis).inv() * Rotation.from_quat(q_we)).magnitude())
        if spread.max() > max_straight_spread_deg:
            raise CalibrationError(
                f"{src}: {side} arm: object {w_name!r} turned {spread.max():.1f} deg relative "
                f"to {e_name!r} while the arm should be held straight and still "
                f"(max {max_straight_spread_deg} deg)"
            )
        length = float(np.linalg.norm(p_w - shoulder, axis=1).mean())
        if not arm_length_range[0] <= length <= arm_length_range[1]:
            raise CalibrationError(
                f"{src}: {side} arm: shoulder-to-{w_name!r} length {length:.3f} m outside "
                f"{arm_length_range} m (wrong units or wrong objects?)"
            )
        arms[side] = ArmCalibration(side, shoulder, mis, length)
    return Calibration(arms, src, rules)
