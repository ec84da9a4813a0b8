"""The per-session report of a teleoperation: how well the robot followed its saturated
target, how long it was saturated, what the robot refused, when it stalled, what the
filters rejected.

:class:`SessionMonitor` observes the teaching loop (one :meth:`SessionMonitor.tick` per
teleoperation tick, after the robot steps; the robot's events through its bus) and makes
a :class:`SessionReport`, printed by the teaching CLI and stored in the demonstration's
metadata (``teleop_report``).

Definitions, per arm and tick (period ``T``):

* *tracking*: the gripper within :data:`TRACKING_POSITION_M` and
  :data:`TRACKING_ROTATION_RAD` of the tick's saturated target;
* *saturated*: the target was changed by the saturation (reach or collision);
* *stall*: the robot not moving (gripper slower than :data:`MOVING_SPEED_M_S` and every
  joint slower than :data:`MOVING_JOINT_SPEED`) while the target is reachable (not
  saturated) and the robot is not tracking it; stalls longer than :data:`STALL_S` are
  listed;
* *refusals*: the robot's ``collision_refused`` events naming the arm (one per refused
  episode), and its ``position_clipped`` / ``velocity_clipped`` events likewise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from hal.events import Event, EventKind
from hal.pose import from_pose7, rotation_angle
from hal.robot import Robot
from hal.teleop.body_frame import FloatArray
from hal.teleop.saturation import TickTarget

TRACKING_POSITION_M = 0.01
TRACKING_ROTATION_RAD = math.radians(5.0)
STALL_S = 0.5
MOVING_SPEED_M_S = 0.005
MOVING_JOINT_SPEED = 0.01


@dataclass(frozen=True)
class Stall:
    """A stall: from ``start_s`` (session time, s) for ``duration_s`` s."""

    start_s: float
    duration_s: float


@dataclass(frozen=True)
class ArmReport:
    """One arm's figures of a session.

    Attributes:
        arm: the arm; ticks: teleoperation ticks; duration_s: ticks times the period.
        tracking_fraction: share of the ticks tracking the saturated target (1 cm, 5 deg).
        position_error_rms_m: RMS distance to the saturated target, m.
        desired_error_rms_m: RMS distance to the target before saturation, m (what the
            saturation and the lag cost together).
        saturated_s: time with the target saturated (reach or collision), s;
        saturated_reach_s, saturated_collision_s: the two causes, s.
        refusals: collision refusals; position_clips, velocity_clips: the robot's clips.
        stalls: the stalls longer than :data:`STALL_S`.
    """

    arm: str
    ticks: int
    duration_s: float
    tracking_fraction: float
    position_error_rms_m: float
    desired_error_rms_m: float
    saturated_s: float
    saturated_reach_s: float
    saturated_collision_s: float
    refusals: int
    position_clips: int
    velocity_clips: int
    stalls: tuple[Stall, ...] = ()


@dataclass(frozen=True)
class SessionReport:
    """The report of one teleoperation session.

    Attributes:
        mode: "cartesian" or "joint_mapping"; rate_hz: the teleoperation rate.
        arms: per teleoperated arm.
        filter_rejections: per tracked object, the samples its filter rejected.
    """

    mode: str
    rate_hz: float
    arms: tuple[ArmReport, ...]
    filter_rejections: Mapping[str, int] = field(default_factory=dict)

    def arm(self, name: str) -> ArmReport:
        for report in self.arms:
            if report.arm == name:
                return report
        raise KeyError(f"no arm {name!r} in the report; arms: {[a.arm for a in self.arms]}")

    def to_dict(self) -> dict[str, object]:
        """JSON-able (the demonstration's metadata)."""
        out = asdict(self)
        out["filter_rejections"] = dict(self.filter_rejections)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> SessionReport:
        """The report stored by :meth:`to_dict`."""
        arms = []
        for raw in data["arms"]:  # type: ignore[attr-defined]
            values = dict(raw)
            values["stalls"] = tuple(Stall(**s) for s in values.get("stalls", ()))
            arms.append(ArmReport(**values))
        return cls(
            str(data["mode"]),
            float(data["rate_hz"]),  # type: ignore[arg-type]
            tuple(arms),
            dict(data.get("filter_rejections", {})),  # type: ignore[call-overload]
        )

    def lines(self) -> list[str]:
        """The report as text, one line per arm and one for the filters."""
        out = []
        for a in self.arms:
            stalls = ", ".join(f"{s.duration_s:.2f} s at {s.start_s:.2f} s" for s in a.stalls)
            out.append(
                f"{a.arm}: tracking {100 * a.tracking_fraction:.1f} % of {a.ticks} ticks "
                f"(1 cm / 5 deg of the saturated target, RMS {1000 * a.position_error_rms_m:.1f}"
                f" mm, {1000 * a.desired_error_rms_m:.1f} mm of the unsaturated one); "
                f"saturated {a.saturated_s:.2f} s (reach {a.saturated_reach_s:.2f}, "
                f"collision {a.saturated_collision_s:.2f}); refusals {a.refusals}; clips "
                f"{a.position_clips} position, {a.velocity_clips} velocity; stalls > "
                f"{STALL_S:g} s: {len(a.stalls)}{' (' + stalls + ')' if stalls else ''}"
            )
        rejected = sum(self.filter_rejections.values())
        detail = ", ".join(f"{k} {v}" for k, v in self.filter_rejections.items() if v)
        out.append(f"filter rejections: {rejected}{' (' + detail + ')' if detail else ''}")
        return out


@dataclass
class _ArmLog:
    errors: list[tuple[float, float]] = field(default_factory=list)
    desired_errors: list[float] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    moving: list[bool] = field(default_factory=list)
    last_pose: FloatArray | None = None
    counts: dict[EventKind, int] = field(default_factory=dict)


class SessionMonitor:
    """Collects a session's figures (an observer of the teaching loop).

    Args:
        robot: the robot (its events are subscribed to until :meth:`report`).
        sides: the teleoperated arms; mode, rate_hz: of the teleoperation.
    """

    def __init__(self, robot: Robot, sides: Sequence[str], mode: str, rate_hz: float) -> None:
        self.robot = robot
        self.mode = mode
        self.rate_hz = rate_hz
        self._logs = {s: _ArmLog() for s in sides}
        self._counted = (
            EventKind.COLLISION_REFUSED,
            EventKind.POSITION_CLIPPED,
            EventKind.VELOCITY_CLIPPED,
        )
        self._unsubscribe = robot.events.subscribe(self._on_event)

    def _on_event(self, event: Event) -> None:
        log = self._logs.get(event.source)
        if log is not None and event.kind in self._counted:
            log.counts[event.kind] = log.counts.get(event.kind, 0) + 1

    def tick(self, targets: Mapping[str, TickTarget]) -> None:
        """One tick: the arms' targets of the tick, read after the robot stepped."""
        period = 1.0 / self.rate_hz
        for side, log in self._logs.items():
            target = targets.get(side)
            if target is None:
                continue
            arm = self.robot.arm(side)
            pose = arm.forward_kinematics()
            goal = from_pose7(target.target)
            log.errors.append(
                (
                    float(np.linalg.norm(pose[:3, 3] - goal[:3, 3])),
                    rotation_angle(pose[:3, :3], goal[:3, :3]),
                )
            )
            log.desired_errors.append(float(np.linalg.norm(pose[:3, 3] - target.desired[:3])))
            log.kinds.append(target.kind)
            speed = (
                float(np.linalg.norm(pose[:3, 3] - log.last_pose[:3, 3])) / period
                if log.last_pose is not None
                else math.inf
            )
            joints = float(np.max(np.abs(arm.state().dq)))
            log.moving.append(speed >= MOVING_SPEED_M_S or joints >= MOVING_JOINT_SPEED)
            log.last_pose = pose

    def report(self, filter_rejections: Mapping[str, int] | None = None) -> SessionReport:
        """The figures so far (and stop listening to the robot's events)."""
        self._unsubscribe()
        period = 1.0 / self.rate_hz
        arms = []
        for side, log in self._logs.items():
            n = len(log.errors)
            err = np.array(log.errors).reshape(n, 2)
            tracking = (err[:, 0] <= TRACKING_POSITION_M) & (err[:, 1] <= TRACKING_ROTATION_RAD)
            kinds = np.array(log.kinds, dtype=object)
            stalled = ~np.array(log.moving, dtype=bool) & (kinds == "none") & ~tracking
            arms.append(
                ArmReport(
                    arm=side,
                    ticks=n,
                    duration_s=n * period,
                    tracking_fraction=float(tracking.mean()) if n else 1.0,
                    position_error_rms_m=_rms(err[:, 0]),
                    desired_error_rms_m=_rms(np.array(log.desired_errors)),
                    saturated_s=float(np.sum(kinds != "none")) * period,
                    saturated_reach_s=float(np.sum(kinds == "reach")) * period,
                    saturated_collision_s=float(np.sum(kinds == "collision")) * period,
                    refusals=log.counts.get(EventKind.COLLISION_REFUSED, 0),
                    position_clips=log.counts.get(EventKind.POSITION_CLIPPED, 0),
                    velocity_clips=log.counts.get(EventKind.VELOCITY_CLIPPED, 0),
                    stalls=stalls(stalled, period),
                )
            )
        return SessionReport(self.mode, self.rate_hz, tuple(arms), dict(filter_rejections or {}))


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2))) if len(values) else 0.0


def stalls(
    stalled: Sequence[bool] | FloatArray, period: float, longer_than: float = STALL_S
) -> tuple[Stall, ...]:
    """The runs of ``stalled`` ticks (period ``period`` s) longer than ``longer_than`` s."""
    out = []
    start: int | None = None
    flags = [bool(v) for v in stalled] + [False]
    for k, flag in enumerate(flags):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            duration = (k - start) * period
            if duration > longer_than + 1e-9:
                out.append(Stall(start * period, duration))
            start = None
    return tuple(out)
