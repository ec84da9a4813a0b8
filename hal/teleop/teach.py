"""The teaching pipeline: calibrate, align, teleoperate and record one demonstration.

``teach`` is a library function so that a task file (orchestrator) can call it as a state;
``python -m hal.teleop record`` wraps it for the simulated operator. The pipeline owns the
control loop: per 50 Hz tick it feeds the tracker frames of that period (two at 100 Hz)
to the teleoperation, ticks it, steps the robot twice (100 Hz) and samples the recorded
arm with the tick's target (after scaling and saturation); a
:class:`~hal.teleop.session_report.SessionMonitor` makes the session's report, stored in
the demonstration's metadata (``teleop_report``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hal.demonstration import Demonstration, write_demonstration
from hal.diff_ik import solve_ik
from hal.exceptions import HalError
from hal.mocap.session import MocapSession
from hal.mocap_source import MocapFrame, MocapSource
from hal.pose import to_pose7_s
from hal.robot import Robot
from hal.teleop.body_frame import SIDES, elbow_object, wrist_object
from hal.teleop.calibration import Calibration, calibrate
from hal.teleop.cartesian import CartesianConfig, CartesianTeleop, teleop_arm, teleop_arms
from hal.teleop.joint_mapping import JointMappingConfig, JointMappingTeleop
from hal.teleop.recorder import DemoRecorder
from hal.teleop.saturation import ArmSaturation
from hal.teleop.session_report import SessionMonitor, SessionReport

logger = logging.getLogger(__name__)

MODES = ("cartesian", "joint_mapping")


@dataclass(frozen=True)
class TeachResult:
    """What :func:`teach` produced: the demonstration, the calibration, the file (or None),
    the session's report."""

    demonstration: Demonstration
    calibration: Calibration
    path: Path | None
    report: SessionReport | None = None


def tracked_objects(sides: Sequence[str] = SIDES) -> tuple[str, ...]:
    """The tracked objects teaching ``sides`` reads: ``body``, then per side the elbow and
    the wrist (``elbow_right``, ``wrist_right``, ...)."""
    return ("body", *(n for s in sides for n in (elbow_object(s), wrist_object(s))))


def teleop_sides(robot: Robot, sides: Sequence[str] | None = None) -> tuple[str, ...]:
    """The robot arms teaching teleoperates: ``sides``, or every arm whose robot
    description has a ``teleop`` block (Baxter's left and right, the Panda's arm).

    Raises:
        HalError: the robot declares no teleoperated arm; UnknownNameError: an arm of
            ``sides`` is not one.
    """
    if sides is None:
        return tuple(teleop_arms(robot))
    for side in sides:
        teleop_arm(robot, side)
    return tuple(sides)


def hands(robot: Robot, sides: Sequence[str] | None = None) -> tuple[str, ...]:
    """The operator's hands that steer ``sides`` (:func:`teleop_sides`), in their order:
    the hands a calibration must cover."""
    return tuple(teleop_arm(robot, s).hand for s in teleop_sides(robot, sides))


def make_teleop(
    robot: Robot,
    calibration: Calibration,
    mode: str,
    sides: Sequence[str] | None = None,
    config: CartesianConfig | JointMappingConfig | None = None,
) -> CartesianTeleop | JointMappingTeleop:
    """The teleoperation of ``mode`` ("cartesian" or "joint_mapping") of ``sides`` (None:
    :func:`teleop_sides`).

    Raises:
        HalError: joint mapping on an arm that does not take it (it maps the human joint
            angles onto Baxter's S/E/W joints: ``teleop.joint_mapping`` in the robot's
            description); an unknown mode.
    """
    arms = check_mode(robot, mode, sides)
    if mode == "cartesian":
        assert config is None or isinstance(config, CartesianConfig)
        return CartesianTeleop(robot, calibration, config, arms)
    assert config is None or isinstance(config, JointMappingConfig)
    return JointMappingTeleop(robot, calibration, config, arms)


def check_mode(robot: Robot, mode: str, sides: Sequence[str] | None = None) -> tuple[str, ...]:
    """The arms ``mode`` teleoperates on ``robot`` (:func:`teleop_sides`), checked.

    Raises:
        HalError: an unknown mode; joint mapping on an arm that does not take it.
    """
    arms = teleop_sides(robot, sides)
    if mode not in MODES:
        raise HalError(f"unknown teleoperation mode {mode!r}; allowed: {', '.join(MODES)}")
    refused = [
        a for a in arms if mode == "joint_mapping" and not teleop_arm(robot, a).joint_mapping
    ]
    if refused:
        from hal.sim.sim_robot import SimRobot

        where = (
            f"hal/sim/robots/{robot.description.name}.yaml"
            if isinstance(robot, SimRobot)
            else "its robot description"
        )
        raise HalError(
            f"joint_mapping teleoperation maps the operator's joint angles onto Baxter's "
            f"S/E/W joints; the {type(robot).__name__} arm {refused[0]!r} does not take it "
            f"(teleop.joint_mapping in {where}); allowed here: cartesian"
        )
    return arms


def align(
    robot: Robot,
    teleop: CartesianTeleop | JointMappingTeleop,
    source: MocapSource,
    frames: int = 5,
    timeout_s: float = 10.0,
    tolerance: float = 1e-3,
    on_step: Callable[[], None] | None = None,
) -> dict[str, str]:
    """Bring the arms to where the operator's first pose puts them, before recording.

    Feeds the first ``frames`` tracker frames (the operator holds still at the start),
    then moves each arm in joint-position mode to the mapped pose and waits until it is
    within ``tolerance`` rad (``on_step`` is called after every robot step). The source
    is rewound afterwards.

    If an arm's mapped pose, or the way to it, collides (the operator's first pose maps
    into the table or across the other arm), the arms go one after the other along a
    safe path instead (:func:`safe_path`): straight toward the mapped configuration,
    sliding along what is in the way, to the nearest collision-free configuration along
    it.

    Returns:
        per arm, "direct" or "saturated" (it stopped short of a colliding pose).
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
            q, residual = solve_ik(arm, target, arm.state().q)
            if residual > 1e-3:  # out of reach: the saturation's nearest pose instead
                q = _saturated_start(teleop, side, target, q)
        else:
            jt = teleop.joint_targets(side)
            if jt is None:
                continue
            q = jt
        goals[side] = q
    distance = teleop.distance
    blocked = distance is not None and any(
        not distance.segment_free(side, robot.arm(side).state().q, q) for side, q in goals.items()
    )
    if blocked:
        outcome = _align_safely(robot, teleop, goals, timeout_s, tolerance, on_step)
        source.reset()
        teleop.reset()
        return outcome
    for side, q in goals.items():
        arm = robot.arm(side)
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
    return dict.fromkeys(goals, "direct")


def _saturated_start(
    teleop: CartesianTeleop, side: str, target: np.ndarray, q: np.ndarray, ticks: int = 50
) -> np.ndarray:
    """The reference configuration (7,) of the saturation for the unreachable ``target``
    (4, 4), from ``q`` (``ticks`` ticks of it; collisions are the alignment's concern)."""
    saturation = ArmSaturation(teleop.arms[side], None, teleop.config.saturation)
    desired = list(to_pose7_s(target))
    for _ in range(ticks):
        q = saturation.pose(desired, q).q_ref
    return q


def safe_path(
    teleop: CartesianTeleop | JointMappingTeleop,
    side: str,
    start: np.ndarray,
    goal: np.ndarray,
    period: float,
    others: dict[str, np.ndarray] | None = None,
    max_steps: int = 1000,
    tolerance: float = 1e-4,
) -> list[np.ndarray]:
    """Configurations (7,) rad from ``start`` toward ``goal``, one robot period ``period``
    s apart (at most 0.9 of the velocity limits), each step made safe
    (:meth:`~hal.teleop.saturation.ArmSaturation.safe_step`); it ends at ``goal`` or where
    no safe step gets closer (the nearest safe configuration along the way)."""
    saturation = teleop.saturation[side]
    limit = saturation.arm.velocity_limit * period * 0.9
    q = np.array(start, dtype=float)
    path = []
    for _ in range(max_steps):
        delta = goal - q
        if float(np.max(np.abs(delta))) < tolerance:
            break
        step, _ = saturation.safe_step(q, np.clip(delta, -limit, limit), period, 1, others)
        if float(np.max(np.abs(step))) < 1e-6:
            break
        q = q + step
        path.append(q)
    return path


def _align_safely(
    robot: Robot,
    teleop: CartesianTeleop | JointMappingTeleop,
    goals: dict[str, np.ndarray],
    timeout_s: float,
    tolerance: float,
    on_step: Callable[[], None] | None,
) -> dict[str, str]:
    """:func:`align` along safe paths, one arm after the other (raw joint positions)."""
    outcome = {}
    others: dict[str, np.ndarray] = {}
    for side, goal in goals.items():
        arm = robot.arm(side)
        path = safe_path(
            teleop, side, arm.state().q, goal, robot.dt, others, int(timeout_s * robot.rate_hz)
        )
        for q in path:
            arm.set_joint_positions(q, raw=True)
            robot.step()
            if on_step is not None:
                on_step()
        final = arm.state().q
        others[side] = final
        reached = float(np.max(np.abs(final - goal))) < max(tolerance, 1e-3)
        outcome[side] = "direct" if reached else "saturated"
        if not reached:
            logger.info(
                "%s arm: the operator's first pose collides; aligned to the nearest safe "
                "configuration along the way (%.3f rad from it)",
                side,
                float(np.max(np.abs(final - goal))),
            )
    return outcome


def teach(
    robot: Robot,
    calibration: Calibration | MocapSession,
    source: MocapSource,
    arm: str = "right",
    mode: str = "cartesian",
    out_path: str | Path | None = None,
    metadata: dict[str, object] | None = None,
    config: CartesianConfig | JointMappingConfig | None = None,
    sides: Sequence[str] | None = None,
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
        mode: "cartesian" or "joint_mapping" (Baxter's arms only); every arm in ``sides``
            is teleoperated.
        out_path: where to write the demonstration MCAP (None: not written).
        metadata: stored with the demonstration (task, operator, session, seed, ...);
            mode, arm, the calibration and the tracker rejection count are added.
        config: settings of the teleoperation mode.
        sides: the robot arms teleoperated (None: every arm with a ``teleop`` block in
            the robot's description), each by its hand.
        align_first: move the arms to the operator's start pose before recording.
        on_finish: called after the last tick; its dict is added to the metadata.
        on_step: called after every robot step (a log, a stop flag: it may raise to
            abandon the run, and then nothing is written).

    Raises:
        CalibrationError: the calibration recording is unusable (nothing is recorded).
        HalError: joint mapping on a robot that does not take it (nothing is recorded).
    """
    sides = teleop_sides(robot, sides)
    check_mode(robot, mode, sides)  # before the calibration's work
    cal = (
        calibration
        if isinstance(calibration, Calibration)
        else calibrate(calibration, hands(robot, sides))
    )
    teleop = make_teleop(robot, cal, mode, sides, config)
    teleop.use_tracker_rate(source.rate_hz)
    if align_first:
        align(robot, teleop, source, on_step=on_step)
    steps_per_tick = round(robot.rate_hz / teleop.config.rate_hz)
    period = teleop.config.period
    recorder = DemoRecorder(robot.arm(arm), period)
    monitor = SessionMonitor(robot, teleop.sides, mode, teleop.config.rate_hz)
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
        recorder.sample(teleop.last_ticks.get(arm))
        monitor.tick(teleop.last_ticks)
    rejected = {n: f.total_rejected for n, f in teleop.filters.filters.items()}
    report = monitor.report(rejected)
    for line in report.lines():
        logger.info("teleoperation: %s", line)
    meta: dict[str, object] = dict(metadata or {})
    meta.update(
        {
            "mode": mode,
            "arm": arm,
            "rate_hz": teleop.config.rate_hz,
            "mocap_source": Path(source.name).name,
            "calibration": cal.to_dict(),
            "rejected_samples": rejected,
            "teleop_report": report.to_dict(),
        }
    )
    if on_finish is not None:
        meta.update(on_finish(robot))
    demo = recorder.demonstration(meta)
    path = write_demonstration(out_path, demo) if out_path is not None else None
    if path is not None:
        logger.info("wrote %s (%d samples)", path, len(demo))
    return TeachResult(demo, cal, path, report)
