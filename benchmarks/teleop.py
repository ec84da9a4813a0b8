"""Teleoperation benchmark: prints ONE JSON object.

``python benchmarks/teleop.py`` measures, on the simulated operator:

* ``joint_mapping_max_error_rad``: largest error of the recovered human joint angles
  t1..t5 over 500 random noise-free poses (target 1e-6);
* ``cartesian_tracking_rms_mm``: worst RMS, over the three tasks (noise-free sessions),
  of the gripper's distance to the scaled, saturated wrist target (target 5);
* ``shoulder_calibration_error_mm`` / ``misalignment_error_deg`` /
  ``arm_length_error_mm``: worst over 10 operators, with tracker noise, dropouts and
  jumps (targets 10 mm, 1 deg);
* ``tick_us_median`` / ``tick_us_p95``: one 50 Hz teleoperation tick, both arms: filter
  two 100 Hz frames, map, one IK step, send the commands (target 200; robot steps
  excluded); the fastest of five passes over the three tasks (the machine may be shared);
* ``record_42_demos_s``: recording the pour job's 42 shipped demonstrations (target 30);
* ``joint_mapping_tick_us_median``: the peer of ``tick_us_median``, measured the same way
  on the same sessions: one tick of the thesis's other method, joint-mapping teleoperation
  (filter two frames, shoulder/elbow/wrist angles remapped, joint position commands), and
  its ``joint_mapping_tick_us_p95``, with ``ratio_tick_vs_joint_mapping`` = Cartesian /
  joint mapping.
"""

from __future__ import annotations

import json
import tempfile
import time

import numpy as np
from scipy.spatial.transform import Rotation

from hal.mocap import ReplaySource
from hal.sim import SimBaxter, SimBaxterConfig
from hal.sim.human_operator import HumanOperator, OperatorConfig
from hal.sim.operator.faults import TrackerFaults
from hal.sim.operator.scene import build_robot
from hal.teleop import CartesianTeleop, JointMappingTeleop, calibrate
from hal.teleop.cli import main as cli_main
from hal.teleop.simulated import robot_reference
from hal.teleop.teach import align

CLEAN = OperatorConfig(faults=TrackerFaults.none())
BODY = np.array([1.0, 2.0, 1.3, *Rotation.from_euler("z", 0.7).as_quat()])


def joint_mapping_error() -> float:
    op = HumanOperator(robot_reference(), 3, CLEAN)
    teleop = JointMappingTeleop(
        SimBaxter(SimBaxterConfig(check_collisions=False)), op.true_calibration()
    )
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(500):
        q = {
            s: np.r_[
                rng.uniform(-1.2, 1.2, 3),
                rng.uniform(0.1, 2.0),
                rng.uniform(-1.2, 1.2),
                rng.uniform(-0.8, 0.8),
                0.0,
            ]
            for s in ("left", "right")
        }
        teleop.reset()
        teleop.feed(op.frame_for_angles(q, BODY))
        for side in q:
            got = teleop.human_angles(side)
            assert got is not None
            worst = max(worst, float(np.max(np.abs(np.asarray(got) - q[side][:5]))))
    return worst


def _replay(mode: str, seed: int) -> tuple[list[float], list[float]]:
    """Teleoperate the three tasks of operator ``seed`` (seed 1: noise-free) in ``mode``;
    returns the tick times (us: filter, map, IK, both arms) and, per tick, the Cartesian
    tracking error (m) of the right gripper (Cartesian mode only)."""
    ticks: list[float] = []
    errors: list[float] = []
    for task in ("grasp_bottle", "reach_glass", "pour"):
        op = HumanOperator(robot_reference(), seed, CLEAN if seed == 1 else OperatorConfig())
        session, scene, path = op.task_session(task)
        robot = build_robot(task, scene, path)
        teleop: CartesianTeleop | JointMappingTeleop
        if mode == "cartesian":
            teleop = CartesianTeleop(robot, op.true_calibration())
        else:
            teleop = JointMappingTeleop(robot, op.true_calibration())
        source = ReplaySource(session)
        if mode == "cartesian":
            align(robot, teleop, source)
        task_errors = []
        while True:
            a, b = source.next_frame(), source.next_frame()
            if b is None or a is None:
                break
            t0 = time.perf_counter()
            teleop.feed(a)
            teleop.feed(b)
            teleop.tick()
            ticks.append((time.perf_counter() - t0) * 1e6)
            robot.step()
            robot.step()
            if isinstance(teleop, CartesianTeleop):
                ee = robot.arm("right").forward_kinematics()[:3, 3]
                task_errors.append(float(np.linalg.norm(ee - teleop.last_targets["right"][:3, 3])))
        if task_errors:
            errors.append(float(np.sqrt(np.mean(np.square(task_errors)))))
    return ticks, errors


def cartesian(seed: int = 1) -> tuple[float, list[float]]:
    """Worst tracking RMS (mm) over the tasks, and the tick times (us) of the runs."""
    ticks, rms = _replay("cartesian", seed)
    return max(rms) * 1000.0, ticks


def joint_mapping_ticks(seed: int = 2) -> list[float]:
    """Tick times (us) of joint-mapping teleoperation on the sessions ``cartesian`` times."""
    return _replay("joint_mapping", seed)[0]


def calibration_errors() -> dict[str, float]:
    sh, mis, length = 0.0, 0.0, 0.0
    for seed in range(10):
        op = HumanOperator(robot_reference(), 100 + seed)
        cal = calibrate(op.calibration_session())
        for side, arm in op.arms.items():
            sh = max(sh, float(np.linalg.norm(cal[side].shoulder - arm.shoulder)))
            rel = Rotation.from_quat(cal[side].misalignment).inv() * arm.misalignment_rotation
            mis = max(mis, float(np.degrees(rel.magnitude())))
            length = max(length, abs(cal[side].arm_length - arm.length))
    return {
        "shoulder_calibration_error_mm": round(sh * 1000, 3),
        "misalignment_error_deg": round(mis, 4),
        "arm_length_error_mm": round(length * 1000, 3),
    }


#: the pour job's skills: the 42 demonstrations the recording target was set for (the
#: other jobs' sets came later; ``--task all`` records every one)
POUR_SKILLS = ("grasp_bottle", "reach_glass", "pour")


def record_all() -> float:
    """s to record the pour job's 42 demonstrations, as the shipped ones are recorded."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for task in POUR_SKILLS:
            out = f"{tmp}/{task}"
            cli_main(["record", "--task", task, "--out", out, "--n", "14", "--seed", "0"])
        return time.perf_counter() - t0


def main() -> None:
    import contextlib
    import io

    result: dict[str, object] = {"joint_mapping_max_error_rad": joint_mapping_error()}
    rms, _ = cartesian(seed=1)
    # with tracker faults (the realistic tick); the machine is shared, so the fastest of
    # five passes is reported (as timeit does), each pass's median over about 250 ticks
    passes = [cartesian(seed=2)[1] for _ in range(5)]
    ticks = min(passes, key=lambda p: float(np.median(p)))
    result["cartesian_tracking_rms_mm"] = round(rms, 3)
    result.update(calibration_errors())
    result["tick_us_median"] = round(float(np.median(ticks)), 1)
    result["tick_us_p95"] = round(float(np.percentile(ticks, 95)), 1)
    jm = min((joint_mapping_ticks(seed=2) for _ in range(5)), key=lambda p: float(np.median(p)))
    result["joint_mapping_tick_us_median"] = round(float(np.median(jm)), 1)
    result["joint_mapping_tick_us_p95"] = round(float(np.percentile(jm, 95)), 1)
    result["ratio_tick_vs_joint_mapping"] = round(float(np.median(ticks)) / float(np.median(jm)), 3)
    with contextlib.redirect_stdout(io.StringIO()):
        result["record_42_demos_s"] = round(record_all(), 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
