"""The per-session report on a constructed session: a known stall, saturation, refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hal.events import Event, EventKind
from hal.pose import to_pose7_s
from hal.sim.sim_baxter import SimBaxter
from hal.teleop.saturation import TickTarget
from hal.teleop.session_report import SessionMonitor, SessionReport, Stall, stalls


def _target(pose: tuple[float, ...], kind: str = "none", offset: float = 0.0) -> TickTarget:
    shifted = (pose[0] + offset, *pose[1:])
    return TickTarget(shifted, shifted, kind, np.zeros(7))


def test_a_constructed_session_gives_its_known_figures() -> None:
    robot = SimBaxter()
    monitor = SessionMonitor(robot, ["right"], "cartesian", 50.0)
    here = to_pose7_s(robot.arm("right").forward_kinematics())
    # 0.8 s: the arm holds still, 5 cm from a reachable target: a stall
    for _ in range(40):
        monitor.tick({"right": _target(here, offset=0.05)})
    # 0.2 s at its target; 0.6 s saturated 5 cm away (not a stall: out of reach)
    for _ in range(10):
        monitor.tick({"right": _target(here)})
    for _ in range(30):
        monitor.tick({"right": _target(here, "reach", 0.05)})
    robot.events.emit(Event(1.0, EventKind.COLLISION_REFUSED, "right", "refused"))
    robot.events.emit(Event(1.0, EventKind.COLLISION_REFUSED, "left", "not teleoperated"))
    report = monitor.report({"wrist_right": 3, "body": 0})
    arm = report.arm("right")
    assert arm.ticks == 80
    assert arm.tracking_fraction == pytest.approx(10 / 80)
    assert arm.saturated_s == pytest.approx(0.6)
    assert arm.saturated_reach_s == pytest.approx(0.6) and arm.saturated_collision_s == 0.0
    assert arm.refusals == 1
    assert len(arm.stalls) == 1
    # from the second tick: the first has no previous pose to say the arm is still
    assert arm.stalls[0].start_s == pytest.approx(0.02)
    assert arm.stalls[0].duration_s == pytest.approx(0.78)
    assert arm.position_error_rms_m == pytest.approx(0.05 * np.sqrt(70 / 80))
    assert report.filter_rejections == {"wrist_right": 3, "body": 0}
    assert "filter rejections: 3 (wrist_right 3)" in report.lines()


def test_the_report_round_trips_through_json() -> None:
    robot = SimBaxter()
    monitor = SessionMonitor(robot, ["left", "right"], "joint_mapping", 50.0)
    here = {s: to_pose7_s(robot.arm(s).forward_kinematics()) for s in ("left", "right")}
    for _ in range(5):
        monitor.tick({s: _target(p, "collision", 0.02) for s, p in here.items()})
    report = monitor.report({})
    again = SessionReport.from_dict(json.loads(json.dumps(report.to_dict())))
    assert again == report


def test_stalls_are_runs_longer_than_the_threshold() -> None:
    flags = [True] * 25 + [False] + [True] * 26 + [False] * 3 + [True] * 30
    assert stalls(flags, 0.02) == (Stall(26 * 0.02, 26 * 0.02), Stall(55 * 0.02, 30 * 0.02))
