"""Calibration of the operator from a calibration recording (METHOD.md §2).

Per arm, in the body frame:

* *shoulder position*: while the operator alternates "upper limb horizontal, forward" and
  "upper limb down", the elbow object is tracked relative to ``body``; the shoulder is,
  per axis, a statistic of those samples. The thesis rule is (mean of x, min of y, max of
  z); with the body frame of :mod:`hal.teleop.body_frame` (y forward) it holds for both
  arms. The rule is configurable per axis and per arm (``"mean"``, ``"median"``, ``"min"``,
  ``"max"``). The rule is exact only if the upper arm is exactly horizontal and exactly
  vertical at the extremes; a person is not (issue 13: 85-92 mm off on a real recording).
  ``shoulder_method="sphere"`` instead fits the centre the elbow turns about
  (:func:`hal.mocap.joint_centre.fit_joint_centre`): the elbow stays at one distance from
  the shoulder whatever the arm does, so any motion of the upper arm over a wide enough
  arc (``min_arc_deg``) gives the shoulder, with no assumed pose.
* *elbow-wrist misalignment* ``R_E,MISS``: the operator holds the arm straight and still;
  the wrist-in-elbow orientation is averaged (hemisphere-aligned, normalised).
* *human arm length* ``H_arm``: mean shoulder-to-wrist distance while straight.

Calibration checks that the straight-arm phase shows what it assumes: the arm straight
(the angle at the elbow between shoulder->elbow and elbow->wrist, from the tracked elbow
and wrist objects and the estimated shoulder, at most ``max_elbow_bend_deg``), still (the
elbow and wrist speed at most ``max_still_speed``) and of human length
(``arm_length_range``). A calibration can also be given explicitly
(:meth:`Calibration.explicit`, :meth:`Calibration.from_dict`), validated the same way.

The two phases are time windows of the recording, taken from the session metadata
(``calibration: {"shoulder": [t0, t1], "straight": [t0, t1]}``) unless given. A recording
that cannot give a trustworthy calibration raises :class:`CalibrationError`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError, did_you_mean
from hal.mocap.joint_centre import fit_joint_centre
from hal.mocap.session import MocapSession
from hal.mocap.skeleton import skeleton_arms
from hal.pose import average_quat, relative_pose
from hal.teleop.body_frame import SIDES, FloatArray, elbow_object, wrist_object
from hal.teleop.filters import filter_array

RULES = ("mean", "median", "min", "max")
DEFAULT_SHOULDER_RULE: tuple[str, str, str] = ("mean", "min", "max")
#: how the shoulder is found: the thesis's per-axis rule, or the elbow's centre of rotation
SHOULDER_METHODS = ("rule", "sphere")
#: the elbow's directions from the fitted shoulder must span this much (sphere method), deg
MIN_ARC_DEG = 30.0
#: largest rms distance of the elbow samples from the fitted sphere (sphere method), m
MAX_FIT_RMS = 0.01
#: plausible human shoulder-to-wrist length, m (CMU subject 131's skeleton: 0.425 m)
ARM_LENGTH_RANGE: tuple[float, float] = (0.40, 0.85)
#: largest angle at the elbow in the straight-arm phase, deg
MAX_ELBOW_BEND_DEG = 15.0
#: largest elbow and wrist speed in the straight-arm phase, m/s
MAX_STILL_SPEED = 0.05
#: speeds are displacements over this lag (s), so marker noise does not count as motion
SPEED_LAG_S = 0.25
#: the speed reported is this percentile of the lagged speeds over the window
SPEED_PERCENTILE = 90.0
#: keys of one arm in :meth:`Calibration.from_dict` (``misalignment`` optional)
ARM_KEYS = ("shoulder", "arm_length", "misalignment")
UNIT_TOLERANCE = 1e-6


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
        """Per arm ``{"shoulder": [x, y, z], "misalignment": [x, y, z, w], "arm_length"}``;
        :meth:`from_dict` reads it back."""
        return {side: arm.to_dict() for side, arm in self.arms.items()}

    @classmethod
    def explicit(
        cls,
        shoulders: Mapping[str, Sequence[float]],
        arm_lengths: Mapping[str, float],
        misalignments: Mapping[str, Sequence[float]] | None = None,
        source: str = "explicit calibration",
        arm_length_range: tuple[float, float] = ARM_LENGTH_RANGE,
    ) -> Calibration:
        """A calibration given by value instead of measured.

        Args:
            shoulders: per side, (3,) shoulder position in the body frame, m.
            arm_lengths: per side, ``H_arm`` shoulder to wrist, m, within
                ``arm_length_range``.
            misalignments: per side, ``R_E,MISS`` as a unit quaternion [x, y, z, w]
                (default: identity, [0, 0, 0, 1]).
            source: where the values come from (named in error messages).

        Raises:
            CalibrationError: a side missing or unknown, a value not finite, of the wrong
                length, not a unit quaternion or an arm length out of range; the message
                names ``source`` and the field (e.g. ``right.arm_length``).
        """
        misalignments = dict(misalignments or {})
        sides = list(shoulders)
        for what, given in (("arm_lengths", arm_lengths), ("misalignments", misalignments)):
            for side in given:
                if side not in shoulders:
                    raise CalibrationError(
                        f"{source}: {what}: side {side!r} has no shoulder; "
                        f"sides given: {', '.join(map(str, sides)) or 'none'}"
                    )
        for side in sides:
            if side not in SIDES:
                raise CalibrationError(
                    f"{source}: unknown side {side!r}; valid sides: {', '.join(SIDES)}"
                )
            if side not in arm_lengths:
                raise CalibrationError(f"{source}: {side}.arm_length: missing")
        arms = {}
        for side in sides:
            shoulder = _vector(source, f"{side}.shoulder", shoulders[side], 3)
            length = float(_vector(source, f"{side}.arm_length", [arm_lengths[side]], 1)[0])
            lo, hi = arm_length_range
            if not lo <= length <= hi:
                raise CalibrationError(
                    f"{source}: {side}.arm_length: {length:.3f} m outside the human range "
                    f"[{lo}, {hi}] m"
                )
            mis = _vector(
                source, f"{side}.misalignment", misalignments.get(side, (0.0, 0.0, 0.0, 1.0)), 4
            )
            norm = float(np.linalg.norm(mis))
            if abs(norm - 1.0) > UNIT_TOLERANCE:
                raise CalibrationError(
                    f"{source}: {side}.misalignment: not a unit quaternion [x, y, z, w] "
                    f"(norm {norm:.6g}, expected 1 within {UNIT_TOLERANCE:g})"
                )
            arms[side] = ArmCalibration(side, shoulder, mis, length)
        return cls(arms, source)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, object],
        source: str = "explicit calibration",
        arm_length_range: tuple[float, float] = ARM_LENGTH_RANGE,
    ) -> Calibration:
        """A calibration from a mapping, as :meth:`to_dict` writes it (a task file's
        ``robot.mocap.calibration``, a demonstration's ``calibration`` metadata)::

            {"right": {"shoulder": [x, y, z],          # body frame, m
                       "arm_length": 0.57,             # shoulder to wrist, m
                       "misalignment": [x, y, z, w]},  # optional, default identity
             "left": {...}}

        Raises:
            CalibrationError: not a mapping, unknown keys, and as :meth:`explicit`; the
                message names ``source`` and the field.
        """
        if not isinstance(data, Mapping) or not data:
            raise CalibrationError(
                f"{source}: expected a mapping of side ({', '.join(SIDES)}) to "
                f"{{{', '.join(ARM_KEYS)}}}, got {data!r}"
            )
        shoulders: dict[str, Sequence[float]] = {}
        lengths: dict[str, float] = {}
        misalignments: dict[str, Sequence[float]] = {}
        for side, arm in data.items():
            if side not in SIDES:
                raise CalibrationError(
                    f"{source}: unknown side {side!r}; valid sides: {', '.join(SIDES)}"
                    f"{did_you_mean(side, SIDES)}"
                )
            if not isinstance(arm, Mapping):
                raise CalibrationError(
                    f"{source}: {side}: expected a mapping with keys {', '.join(ARM_KEYS)}, "
                    f"got {arm!r}"
                )
            for key in arm:
                if key not in ARM_KEYS:
                    raise CalibrationError(
                        f"{source}: {side}.{key}: unknown key; allowed: {', '.join(ARM_KEYS)}"
                        f"{did_you_mean(key, ARM_KEYS)}"
                    )
            for key in ("shoulder", "arm_length"):
                if key not in arm:
                    raise CalibrationError(f"{source}: {side}.{key}: missing")
            shoulders[side] = arm["shoulder"]
            lengths[side] = arm["arm_length"]
            if "misalignment" in arm:
                misalignments[side] = arm["misalignment"]
        return cls.explicit(shoulders, lengths, misalignments, source, arm_length_range)


def _vector(source: str, name: str, value: object, n: int) -> FloatArray:
    """``value`` as a finite (n,) float array, or a CalibrationError naming ``name``."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError("a string")
        out = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise CalibrationError(
            f"{source}: {name}: expected {n} real number(s), got {value!r}"
        ) from err
    if out.shape != (n,):
        raise CalibrationError(
            f"{source}: {name}: expected {n} element(s), got {out.size} ({value!r})"
        )
    if not np.all(np.isfinite(out)):
        raise CalibrationError(f"{source}: {name}: not finite ({value!r})")
    return out


def _elbow_angle_deg(shoulder: FloatArray, elbow: FloatArray, wrist: FloatArray) -> FloatArray:
    """(T,) angle at the elbow between shoulder->elbow and elbow->wrist, deg (0: straight)."""
    upper, fore = elbow - shoulder, wrist - elbow
    cos = np.sum(upper * fore, axis=1) / (
        np.linalg.norm(upper, axis=1) * np.linalg.norm(fore, axis=1)
    )
    return np.asarray(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), dtype=float)


def _speed(times: FloatArray, positions: FloatArray, lag_s: float) -> float:
    """Speed (m/s) of ``positions`` (T, 3), m, at ``times`` (T,), s: the displacement over
    ``lag_s``, its ``SPEED_PERCENTILE``-th percentile over the window (0 if too short)."""
    ends = np.searchsorted(times, times + lag_s - 1e-9)
    ok = ends < len(times)
    if not ok.any():
        return 0.0
    i, j = np.nonzero(ok)[0], ends[ok]
    v = np.linalg.norm(positions[j] - positions[i], axis=1) / (times[j] - times[i])
    return float(np.percentile(v, SPEED_PERCENTILE))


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


def _sphere_shoulder(elbow: FloatArray, where: str, min_arc_deg: float) -> FloatArray:
    """The centre the (N, 3) elbow samples (body frame, m) turn about, checked."""
    try:
        return fit_joint_centre(elbow, min_arc_deg, MAX_FIT_RMS).centre
    except MocapError as err:
        raise CalibrationError(
            f"{where}: {err} (raise and lower the upper arm; a shrug moves the shoulder)"
        ) from err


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
    arm_length_range: tuple[float, float] = ARM_LENGTH_RANGE,
    max_elbow_bend_deg: float = MAX_ELBOW_BEND_DEG,
    max_still_speed: float = MAX_STILL_SPEED,
    shoulder_method: str = "rule",
    min_arc_deg: float = MIN_ARC_DEG,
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
        arm_length_range: plausible ``H_arm`` in m (human range).
        max_elbow_bend_deg: largest mean angle at the elbow (shoulder->elbow against
            elbow->wrist) while the arm is held straight.
        max_still_speed: largest elbow and wrist speed (m/s) while the arm is held still:
            displacement over ``SPEED_LAG_S``, ``SPEED_PERCENTILE``-th percentile.
        shoulder_method: ``"rule"`` (``rules``, the thesis) or ``"sphere"`` (the centre the
            elbow samples of the shoulder window turn about; ``rules`` and
            ``min_elbow_travel`` then do not apply).
        min_arc_deg: sphere method: the elbow's directions from the shoulder must span at
            least this angle in the shoulder window.

    Raises:
        CalibrationError: missing objects, too few samples, poses not performed, arm not
            still or not straight, implausible arm length. The message names the
            recording, the window, the object and the measured and allowed values.
    """
    src = session.source
    if shoulder_method not in SHOULDER_METHODS:
        raise CalibrationError(
            f"{src}: unknown shoulder method {shoulder_method!r}; allowed: "
            f"{', '.join(SHOULDER_METHODS)}{did_you_mean(shoulder_method, SHOULDER_METHODS)}"
        )
    needed = ["body"] + [n for s in sides for n in (elbow_object(s), wrist_object(s))]
    try:
        session.require(needed)
    except MocapError as err:
        raise CalibrationError(str(err)) from err
    sw = _window(session, "shoulder", shoulder_window)
    tw = _window(session, "straight", straight_window)
    t = session.times
    filtered = {n: filter_array(session.object(n), session.rate_hz) for n in needed}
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
        if shoulder_method == "sphere":
            at = f"{src}: shoulder window [{sw[0]:.2f}, {sw[1]:.2f}] s: {side} arm: {e_name!r}"
            shoulder = _sphere_shoulder(pe, at, min_arc_deg)
            found_by = "the fitted shoulder"
        else:
            travel = float(pe[:, 2].max() - pe[:, 2].min())
            if travel < min_elbow_travel:
                raise CalibrationError(
                    f"{src}: {side} arm: object {e_name!r} moved {100 * travel:.1f} cm "
                    f"vertically during the shoulder phase; the operator must alternate 'upper "
                    f"limb horizontal, forward' and 'upper limb down' "
                    f"(>= {100 * min_elbow_travel:.0f} cm)"
                )
            shoulder = np.array([_statistic(pe[:, i], rule[i]) for i in range(3)])
            found_by = f"the shoulder rule {rule}"
        p_w = relative_pose(filtered["body"][mt], filtered[w_name][mt])[:, :3]
        p_e = relative_pose(filtered["body"][mt], filtered[e_name][mt])[:, :3]
        where = f"{src}: straight window [{tw[0]:.2f}, {tw[1]:.2f}] s: {side} arm"
        bend = float(_elbow_angle_deg(shoulder, p_e, p_w).mean())
        if bend > max_elbow_bend_deg:  # straightness first: a bent arm is the usual mistake
            raise CalibrationError(
                f"{where}: elbow {e_name!r} bent {bend:.1f} deg (shoulder->elbow against "
                f"elbow->{w_name!r}); the arm must be held straight "
                f"(max {max_elbow_bend_deg} deg), or {found_by} put the shoulder off"
            )
        for name, p in ((e_name, p_e), (w_name, p_w)):
            speed = _speed(t[mt], p, SPEED_LAG_S)
            if speed > max_still_speed:
                raise CalibrationError(
                    f"{where}: object {name!r} moved at {speed:.3f} m/s; the arm must be held "
                    f"still (max {max_still_speed} m/s)"
                )
        q_we = relative_pose(filtered[e_name][mt], filtered[w_name][mt])[:, 3:]
        mis = average_quat(q_we)
        spread = np.degrees((Rotation.from_quat(mis).inv() * Rotation.from_quat(q_we)).magnitude())
        if spread.max() > max_straight_spread_deg:
            raise CalibrationError(
                f"{where}: object {w_name!r} turned {spread.max():.1f} deg relative "
                f"to {e_name!r} while the arm should be held straight and still "
                f"(max {max_straight_spread_deg} deg)"
            )
        length = float(np.linalg.norm(p_w - shoulder, axis=1).mean())
        if not arm_length_range[0] <= length <= arm_length_range[1]:
            raise CalibrationError(
                f"{where}: shoulder-to-{w_name!r} length {length:.3f} m outside the human "
                f"range [{arm_length_range[0]}, {arm_length_range[1]}] m (wrong units or "
                f"wrong objects?)"
            )
        arms[side] = ArmCalibration(side, shoulder, mis, length)
    return Calibration(arms, src, rules)


def skeleton_calibration(
    session: MocapSession,
    sides: Sequence[str] = SIDES,
    window: Sequence[float] | None = None,
    arm_length_range: tuple[float, float] = ARM_LENGTH_RANGE,
) -> Calibration:
    """The calibration a skeleton recording knows (:func:`hal.mocap.skeleton.skeleton_arms`:
    the shoulders in the body frame, the bone lengths), no calibration motion needed. The
    misalignment is the identity: the mapping's ``rotation_deg`` makes the skeleton's rest
    pose, a straight arm, the project's limb frames for elbow and wrist alike.

    Raises:
        CalibrationError: a missing ``shoulder_<side>``, elbow or wrist object (named), an
            empty window, or an arm length outside ``arm_length_range``.
    """
    try:
        arms = skeleton_arms(session, sides, window)
    except MocapError as err:
        raise CalibrationError(str(err)) from err
    return Calibration.from_dict(arms, f"{session.source} (skeleton)", arm_length_range)
