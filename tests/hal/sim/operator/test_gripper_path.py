"""Motion files sampled as gripper paths: the pour job's three paths as they were written in
Python before (their formulas restated here), and the shipped sessions bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap.mcap_io import write_session_mcap
from hal.sim.human_operator import HumanOperator
from hal.sim.operator.gripper_buttons import session_events
from hal.sim.operator.gripper_path import DemoScene, gripper_path
from hal.sim.operator.min_jerk import min_jerk
from hal.sim.operator.motion import Move, Orientation, Place, Step, Turn
from hal.sim.operator.motion_file import operator_motion
from hal.sim.operator.session_scene import scene_from_session
from hal.teleop.simulated import demo_seed, robot_reference

ROOT = Path(__file__).resolve().parents[4]
GRASP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
RATE = 100.0


def _scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3)


def _times(total: float) -> np.ndarray:
    return np.arange(round(total * RATE)) / RATE


@pytest.mark.parametrize("k", range(5))
def test_grasp_descends_from_a_pregrasp_point_14_cm_above_the_bottle(k: int) -> None:
    rng = np.random.default_rng(k)
    bottle, glass, start = _scene(rng)
    s = 1.0 + rng.uniform(-0.15, 0.15)
    path = gripper_path(
        operator_motion("grasp_bottle"),
        DemoScene({"bottle": bottle, "glass": glass, "right_gripper": start}, start),
        s,
        RATE,
    )
    t = _times(sum([2.2 * s, 1.6 * s]) + sum([0.5, 0.15 * s]) + 0.5)
    pre = bottle + np.array([0.0, 0.0, 0.14])
    first = start + min_jerk((t - 0.5) / (2.2 * s))[:, None] * (pre - start)
    t1 = 0.5 + 2.2 * s + 0.15 * s
    second = pre + min_jerk((t - t1) / (1.6 * s))[:, None] * (bottle - pre)
    expected = np.where((t >= t1)[:, None], second, first)
    np.testing.assert_array_equal(path.t, t)
    np.testing.assert_array_equal(path.position, expected)
    constant = Rotation.from_matrix(np.repeat(GRASP[None], len(t), axis=0))
    np.testing.assert_array_equal(path.rotation.as_quat(), constant.as_quat())
    np.testing.assert_array_equal(path.goal, bottle)
    assert path.events == ()


@pytest.mark.parametrize("k", range(5))
def test_reach_rises_first_to_beside_and_above_the_glass(k: int) -> None:
    rng = np.random.default_rng(10 + k)
    bottle, glass, _ = _scene(rng)
    s = 1.0 + rng.uniform(-0.15, 0.15)
    scene = DemoScene({"bottle": bottle, "glass": glass}, bottle)
    path = gripper_path(operator_motion("reach_glass"), scene, s, RATE)
    goal = glass + np.array([0.0, -0.13, 0.12])
    t = _times(0.5 + 3.5 * s + 0.5)
    phase = (t - 0.5) / (3.5 * s)
    expected = bottle + min_jerk(phase)[:, None] * (goal - bottle)
    expected[:, 2] = bottle[2] + min_jerk(phase / 0.6) * (goal[2] - bottle[2])
    np.testing.assert_array_equal(path.position, expected)
    np.testing.assert_array_equal(path.goal, goal)


@pytest.mark.parametrize("k", range(5))
def test_pour_turns_the_gripper_minus_90_degrees_about_its_own_z(k: int) -> None:
    rng = np.random.default_rng(20 + k)
    bottle, glass, start = _scene(rng)
    s = 1.0 + rng.uniform(-0.15, 0.15)
    path = gripper_path(
        operator_motion("pour"), DemoScene({"bottle": bottle, "glass": glass}, start), s, RATE
    )
    t = _times(0.5 + 2.5 * s + 1.5)
    angle = np.radians(-90.0) * min_jerk((t - 0.5) / (2.5 * s))
    expected = Rotation.from_matrix(GRASP) * Rotation.from_euler("z", angle[:, None])
    np.testing.assert_array_equal(path.rotation.as_quat(), expected.as_quat())
    np.testing.assert_array_equal(path.position, np.repeat(start[None], len(t), 0))
    np.testing.assert_array_equal(path.goal, start)


@pytest.mark.parametrize("task", ["grasp_bottle", "reach_glass", "pour"])
def test_the_shipped_sessions_regenerate_byte_for_byte(task: str, tmp_path: Path) -> None:
    op = HumanOperator(robot_reference(), demo_seed(0, task, 14))
    for name, session in ((f"{task}-calibration", op.calibration_session()), (task, None)):
        session = session or op.task_session(task)[0]
        new = write_session_mcap(tmp_path / f"{name}.mcap", session)
        assert new.read_bytes() == (ROOT / "tasks" / "sessions" / f"{name}.mcap").read_bytes()


@pytest.mark.parametrize("task", ["grasp_bottle", "reach_glass", "pour"])
def test_a_session_replayed_from_its_metadata_gives_the_operators_path(task: str) -> None:
    session, _, path = HumanOperator(robot_reference(), 5).task_session(task)
    motion, _, replayed = scene_from_session(session)
    assert motion.task == task
    for name in ("t", "position", "goal"):
        np.testing.assert_array_equal(getattr(replayed, name), getattr(path, name))
    np.testing.assert_array_equal(replayed.rotation.as_quat(), path.rotation.as_quat())


@pytest.mark.parametrize(
    ("key", "value", "pattern"),
    [
        ("task", "dance", r"metadata 'task': expected one of grasp_bottle, reach_glass, pour"),
        ("bottle", [1, 2], r"metadata 'bottle': expected a position \[x, y, z\] in m"),
        ("gripper_events", [[1.0, "right_gripper", "wave"]], r"'gripper_events' entry 0"),
    ],
)
def test_bad_session_metadata_names_the_key(key: str, value: object, pattern: str) -> None:
    session = HumanOperator(robot_reference(), 5).task_session("pour")[0]
    session.metadata[key] = value
    with pytest.raises(MocapError, match=pattern):
        scene_from_session(session)
        session_events(session)


def test_a_move_to_an_explicit_orientation_slerps_with_the_positions_phase() -> None:
    motion = operator_motion("grasp_bottle").model_copy(
        update={
            "steps": [
                Step(
                    move=Move(
                        to=Place(frame="start", offset=(0.1, 0.0, 0.0)),
                        duration=2.0,
                        orientation=Orientation(rpy_deg=(0.0, 0.0, 90.0)),
                    )
                ),
                Step(turn=Turn(axis="x", deg=30.0, duration=1.0)),
            ]
        }
    )
    scene = DemoScene({"right_gripper": np.zeros(3)}, np.zeros(3))
    path = gripper_path(motion, scene, 1.0, RATE)
    start = Rotation.from_matrix(GRASP)
    middle = int(np.searchsorted(path.t, 0.5 + 1.0))  # half way: phase 1/2
    progress = path.position[middle, 0] / 0.1
    target = Rotation.from_euler("z", 90.0, degrees=True)
    expected = start * Rotation.from_rotvec(progress * (start.inv() * target).as_rotvec())
    assert (path.rotation[middle] * expected.inv()).magnitude() < 1e-9
    end_of_move = int(np.searchsorted(path.t, 2.5))
    assert (path.rotation[end_of_move] * target.inv()).magnitude() < 1e-9
    turned = target * Rotation.from_euler("x", 30.0, degrees=True)
    assert (path.rotation[-1] * turned.inv()).magnitude() < 1e-9
