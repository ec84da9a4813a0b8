"""The teaching pipeline: calibrate, align, teleoperate and record one demonstration.

``teach`` is a library function so that a task file (orchestrator) can call it as a state;
``python -m hal.teleop record`` wraps it for the simulated operator. The pipeline owns the
control loop: per 50 Hz tick it feeds the tracker frames of that period (two at 100 Hz)
to the teleoperation, ticks it, steps the robot twice (100 Hz) and samples the recorded
arm.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hal.demonstration import Demonstration, write_demonstration
from hal.diff_ik import solve_ik
from hal.mocap.session import MocapSession
from hal.mocap_source import MocapFrame, MocapSource
from hal.robot import Robot
from hal.teleop.body_frame import SIDES, elbow_object, wrist_object
from hal.teleop.calibration import Calibration, calibrate
from hal.teleop.cartesian import CartesianConfig, CartesianTeleop
from hal.teleop.joint_mapping import JointMappingConfig, JointMappingTeleop
from hal.teleop.recorder import DemoRecorder

logger = logging.getLogger(__name__)

MODES = ("cartesian", "joint_mapping")


@dataclass(frozen=True)
class TeachResult:
    """What :func:`teach` produced: the demonstration, the calibration, the file (or None)."""

    demonstration: Demonstration
    calibration: Calibration
    path: Path | None


def tracked_objects(sides: Sequence[str] = SIDES) -> tuple[str, ...]:
    """The tracked objects teaching ``sides`` reads: ``body``, then per side the elbow and
    the wrist (``elbow_right``, ``wrist_right``, ...)."""
    return ("body", *(n for s in sides for n in (elbow_object(s), wrist_object(s))))


def make_teleop(
    robot: Robot,
    calibration: Calibration,
    mode: str,
    sides: Sequence[str] = SIDES,
    config: CartesianConfig | JointMappingConfig | None = None,
) -> CartesianTeleop | JointMappingTeleop:
    """The teleoperation of ``mode`` ("cartesian" or "joint_mapping")."""
    if mode == "cartesian":
        assert config is None or isinstance(config, CartesianConfig)
        return CartesianTeleop(robot, calibration, config, sides)
    if mode == "joint_mapping":
        assert config is None or isinstance(config, JointMappingConfig)
        return JointMappingTeleop(robot, calibration, config, sides)
    raise ValueError(f"unknown teleoperation mode {mode!r}; allowed: {', '.join(MODES)}")


def align(
    robot: Robot,
    teleop: CartesianTeleop | JointMappingTeleop,
    source: MocapSource,
    frames: int = 5,
    timeout_s: float = 10.0,
    tolerance: float = 1e-3,
    on_step: Callable[[], None] | None = None,
) -> None:
    """Bring the arms to where the operator's first pose puts them, before recording.

    Feeds the first ``frames`` tracker frames (the operator holds still at the start),
    then moves each arm in joint-position mode to the mapped pose and waits until it is
    within ``tolerance`` rad (``on_step`` is called after every robot step). The source
    is rewound afterwards.
    """
    for _ in range(frames):
        frame = source.next_frame()
        if frame is None:
            break
        teleop.feed(frame)
    goals = {}
    for side in teleop.sides:
        arm = robot.arm(side)
        if isinstance(teleop, CartesianTeleop):
            target = teleop.target(side)
            if target is None:
                continue
            q, _ = solve_ik(arm, target, arm.state().q)
        else:
            jt = teleop.joint_targets(side)
            if jt is None:
                continue
            q = jt
        goals[side] = q
        arm.set_position_speed(1.0)
        arm.set_joint_positions(q)
    for _ in range(int(timeout_s * robot.rate_hz)):
        if all(np.max(np.abs(robot.arm(s).state().q - q)) < tolerance for s, q in goals.items()):
            break
        robot.step()
        if on_step is not None:
            on_step()
    source.reset()
    teleop.reset()


def teach(
    robot: Robot,
    calibration: Calibration | MocapSession,
    source: MocapSource,
    arm: str = "right",
    mode: str = "cartesian",
    out_path: str | Path | None = None,
    metadata: dict[str, object] | None = None,
    config: CartesianConfig | JointMappingConfig | None = None,
    sides: Sequence[str] = SIDES,
    align_first: bool = True,
    on_finish: Callable[[Robot], dict[str, object]] | None = None,
    on_step: Callable[[], None] | None = None,
) -> TeachResult:
    """Record one demonstration of ``arm`` teleoperated from ``source``.

    Args:
        robot: the robot, stepped here at its rate (twice per 50 Hz teleoperation tick).
        calibration: a calibration, or the calibration recording to compute it from
            (:func:`hal.teleop.calibration.calibrate`; a failure raises before anything
            is recorded or written).
        source: the task's tracker stream (100 Hz).
        arm: the arm whose demonstration is recorded.
        mode: "cartesian" or "joint_mapping"; both arms in ``sides`` are teleoperated.
        out_path: where to write the demonstration MCAP (None: not written).
        metadata: stored with the demonstration (task, operator, session, seed, ...);
            mode, arm, the calibration and the tracker rejection count are added.
        config: settings of the teleoperation mode.
        align_first: move the arms to the operator's start pose before recording.
        on_finish: called after the last tick; its dict is added to the metadata.
        on_step: called after every robot step (a log, a stop flag: it may raise to
            abandon the run, and then nothing is written).

    Raises:
        CalibrationError: the calibration recording is unusable (nothing is recorded).
    """
    cal = calibration if isinstance(calibration, Calibration) else calibrate(calibration, sides)
    teleop = make_teleop(robot, cal, mode, sides, config)
    teleop.use_tracker_rate(source.rate_hz)
    if align_first:
        align(robot, teleop, source, on_step=on_step)
    steps_per_tick = round(robot.rate_hz / teleop.config.rate_hz)
    period = teleop.config.period
    recorder = DemoRecorder(robot.arm(arm), period)
    # each tick feeds the frames recorded before it ends, by their time stamps: two per
    # tick at 100 Hz, 2.4 on average at 120 Hz, one every other tick at 25 Hz (a count
    # of frames per tick replayed 120 Hz sessions 20 % slow and never ended below 25 Hz)
    pending: MocapFrame | None = None
    start: float | None = None  # time of the first frame (a source may start later)
    frame_dt = 1.0 / source.rate_hz
    done = False
    ticks = 0
    while not done:
        ticks += 1
        due = ticks * period - 1e-9
        last = None  # time of the last frame fed this tick
        while True:
            frame = pending if pending is not None else source.next_frame()
            pending = None
            if frame is None:
                done = True
                break
            start = frame.time if start is None else start
            if frame.time - start >= due:
                pending = frame
                break
            teleop.feed(frame)
            last = frame.time - start
        # the stream ended: a tick whose period is covered still runs, a partial one not
        complete = last is not None and last + frame_dt >= due
        if done and len(recorder) and not complete:
            break
        teleop.tick()
        for _ in range(steps_per_tick):
            robot.step()
            if on_step is not None:
                on_step()
        recorder.sample()
    meta: dict[str, object] = dict(metadata or {})
    meta.update(
        {
            "mode": mode,
            "arm": arm,
            "rate_hz": teleop.config.rate_hz,
            "mocap_source": Path(source.name).name,
            "calibration": cal.to_dict(),
            "rejected_samples": {n: f.total_rejected for n, f in teleop.filters.filters.items()},
        }
    )
    if on_finish is not None:
        meta.update(on_finish(robot))
    demo = recorder.demonstration(meta)
    path = write_demonstration(out_path, demo) if out_path is not None else None
    if path is not None:
        logger.info("wrote %s (%d samples)", path, len(demo))
    return TeachResult(demo, cal, path)
