"""Demonstrations from the simulated operator: the sessions, the scene and the teaching.

This is the seeded path that produces the shipped demonstrations: for each
demonstration a :class:`~hal.sim.human_operator.HumanOperator` (seeded) performs the
calibration and the task in front of a fresh simulated robot (the type its motion file
names, ``robot:``: Baxter by default, the Panda); the sessions are replayed
through :class:`~hal.mocap.replay.ReplaySource` (optionally via MCAP files on disk) into
:func:`~hal.teleop.teach.teach`.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from hal.mocap.mcap_io import read_session_mcap, write_session_mcap
from hal.mocap.session import MocapSession
from hal.robot import Robot
from hal.sim.human_operator import (
    HumanOperator,
    OperatorConfig,
    RobotReference,
    scene_metadata,
)
from hal.sim.operator.gripper_buttons import session_source
from hal.sim.operator.gripper_path import DemoScene, GripperPath
from hal.sim.operator.motion_file import operator_motion, sim_robot_class
from hal.sim.operator.scene import build_robot, motion_world, pour_world
from hal.sim.operator.session_scene import scene_from_session
from hal.teleop.body_frame import FloatArray
from hal.teleop.calibration import Calibration
from hal.teleop.teach import TeachResult, check_mode, teach


def robot_reference(task: str | None = None) -> RobotReference:
    """What the simulated operator knows of the motion's default simulated robot
    (``robot:``, Baxter by default) in the world of ``task``'s motion
    (``<motions folder>/<task>.yaml``; default: Baxter in the pour world)."""
    if task is None:
        return _reference(None, None, 0)
    motion = operator_motion(task)
    path = motion.file  # one task name in two folders, or an edited file: another robot
    return _reference(task, str(path), path.stat().st_mtime_ns if path else 0)


@lru_cache(maxsize=8)
def _reference(task: str | None, path: str | None, mtime_ns: int) -> RobotReference:
    """:func:`robot_reference`, cached by the motion file and its modification time."""
    if task is None:
        return RobotReference.of(sim_robot_class("sim_baxter")(scene=pour_world().draw(None)))
    motion = operator_motion(task)
    robot = sim_robot_class(motion.robot)(scene=motion_world(motion).draw(None))
    return RobotReference.of(robot)


def check_mode_for(task: str, mode: str) -> None:
    """Refuse ``mode`` for ``task`` before any work when its robot does not take it.

    Raises:
        HalError: an unknown mode, or joint mapping on a robot whose arm does not declare
            it (:func:`hal.teleop.teach.check_mode`: the Panda).
    """
    motion = operator_motion(task)
    _check_mode(motion.robot, mode, motion.side)


@lru_cache(maxsize=16)
def _check_mode(robot_type: str, mode: str, side: str) -> None:
    """:func:`check_mode_for` once per robot type, mode and arm (it builds the robot)."""
    check_mode(sim_robot_class(robot_type)(), mode, (side,))


def demo_seed(seed: int, task: str, index: int) -> int:
    """The seed of demonstration ``index`` of ``task`` in a set seeded by ``seed``."""
    stream = operator_motion(task).seed_stream
    state = np.random.SeedSequence([int(seed), stream, int(index)]).generate_state(1)
    return int(state[0])


def scene_from_metadata(session: MocapSession) -> tuple[str, DemoScene, GripperPath]:
    """Rebuild the task, scene and intended path from a task session's metadata
    (:func:`hal.sim.operator.session_scene.scene_from_session`).

    Raises:
        MocapError: a missing or malformed ``task``, frame position, ``start`` ((3,) m
            each) or ``time_scale`` (names the session and the key).
    """
    motion, scene, path = scene_from_session(session)
    return motion.task, scene, path


def outcome(task: str, scene: DemoScene, path: GripperPath) -> object:
    """``on_finish`` callback: what happened in the world, for the metadata. A motion that
    starts empty-handed and has no grip step ends in a grasp (grasp_bottle): the gripper
    closes after the last frame and ``grasped`` says what it took; otherwise ``holding``."""
    motion = operator_motion(task)
    closes = motion.start.holding is None and not any(s.grip for s in motion.steps)

    def check(robot: Robot) -> dict[str, object]:
        gripper = robot.gripper(motion.side)
        pos: FloatArray = robot.arm(motion.side).forward_kinematics()[:3, 3]
        out: dict[str, object] = {"final_position_error_m": float(np.linalg.norm(pos - path.goal))}
        if closes:  # the arm holds still first (its last velocity command would carry
            # it on for the velocity timeout: out of a narrow hand's reach of the axis)
            robot.arm(motion.side).stop()
            gripper.close()
            for _ in range(int(1.5 * robot.rate_hz)):
                robot.step()
                if not gripper.is_moving:
                    break
            out["grasped"] = gripper.holding
        else:
            out["holding"] = gripper.holding
        if task == "pour":
            snap = robot.snapshot()
            out["poured_ml"] = float(snap.objects["glass"].properties["liquid_ml"])
            out["spilled_ml"] = float(snap.figures["spilled_ml"])
        return out

    return check


def record_simulated(
    task: str,
    seed: int,
    mode: str = "cartesian",
    out_path: str | Path | None = None,
    sessions_dir: str | Path | None = None,
    calibration: Calibration | MocapSession | None = None,
    operator: OperatorConfig | None = None,
    metadata: dict[str, object] | None = None,
) -> TeachResult:
    """One demonstration of ``task`` by the simulated operator seeded with ``seed``.

    Args:
        sessions_dir: if given, the mocap sessions are written there as MCAP and
            replayed from the files (otherwise replayed from memory; same result).
        calibration: use this instead of the operator's own calibration recording.

    Raises:
        CalibrationError: the calibration recording is unusable (nothing is written).
        HalError: ``mode`` does not teach the motion's robot (joint mapping on the Panda).
    """
    check_mode_for(task, mode)
    op = HumanOperator(robot_reference(task), seed, operator)
    cal_session = op.calibration_session()
    session, scene, path = op.task_session(task)
    if sessions_dir is not None:
        d = Path(sessions_dir)
        cal_session = read_session_mcap(
            write_session_mcap(d / f"{cal_session.source}.mcap", cal_session)
        )
        session = read_session_mcap(write_session_mcap(d / f"{session.source}.mcap", session))
    robot = build_robot(task, scene, path)
    meta: dict[str, object] = {
        "task": task,
        "operator": op.config.name,
        "session": Path(session.source).stem,
        "calibration_session": Path(cal_session.source).stem,
        "seed": int(seed),
        **scene_metadata(operator_motion(task), scene, robot_reference(task)),
        "intended_start": path.position[0].tolist(),
        "goal": path.goal.tolist(),
        "time_scale": session.metadata["time_scale"],
        **(metadata or {}),
    }
    return teach(
        robot,
        calibration if calibration is not None else cal_session,
        session_source(session, robot),
        arm=operator_motion(task).side,
        mode=mode,
        out_path=out_path,
        metadata=meta,
        on_finish=outcome(task, scene, path),  # type: ignore[arg-type]
    )
