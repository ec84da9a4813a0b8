"""A new job's operator motion is a YAML file: the simulated operator performs it and the
teleoperated robot does it (no Python per task)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.mocap.replay import ReplaySource
from hal.sim.human_operator import HumanOperator, OperatorConfig, RobotReference
from hal.sim.operator.faults import TrackerFaults
from hal.sim.operator.gripper_buttons import GripperButtons, session_events
from hal.sim.operator.motion_file import read_motion
from hal.sim.operator.scene import build_robot, motion_world
from hal.sim.sim_baxter import SimBaxter
from hal.teleop.teach import teach

SCENE = """\
objects:
  table: {shape: box, size: [0.70, 1.40, 0.05], position: [0.80, 0.0, -0.225]}
  bottle: {shape: cylinder, radius: 0.035, height: 0.22, on: table, xy: [0.75, -0.40],
           graspable: true}
  coaster: {shape: cylinder, radius: 0.05, height: 0.01, on: table, xy: [0.70, -0.20]}
"""

MOTION = """\
version: 1
task: place_on_coaster
seed_stream: 7
scene: scenes/coaster.yaml
gripper: right_gripper
start:
  at: {frame: bottle}
  orientation: {axes: {z: +x, x: +z}}
  holding: bottle
steps:
  - move: {to: {frame: start, offset: [0.0, 0.0, 0.08]}, duration: 1.5}
  - move: {to: {frame: coaster, offset: [0.0, 0.0, 0.125]}, duration: 2.5}
  - grip: open
  - hold: 0.5
  - move: {to: {frame: coaster, offset: [0.0, 0.0, 0.2]}, duration: 1.0}
vary:
  positions:
    coaster: [0.03, 0.03]
  durations: 0.1
"""


@pytest.fixture(scope="module")
def place(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("operator")
    (folder / "scenes").mkdir()
    (folder / "scenes" / "coaster.yaml").write_text(SCENE)
    path = folder / "place_on_coaster.yaml"
    path.write_text(MOTION)
    return path


@pytest.mark.parametrize("seed", [0, 1])
def test_the_operator_sets_the_bottle_down_on_the_drawn_coaster_and_lets_go(
    place: Path, seed: int
) -> None:
    motion = read_motion(place)
    reference = RobotReference.of(SimBaxter(scene=motion_world(motion).draw(None)))
    op = HumanOperator(reference, seed, OperatorConfig(faults=TrackerFaults.none()))
    session, scene, path = op.task_session(motion)
    coaster = np.asarray(session.metadata["coaster"])
    assert 0.001 < np.linalg.norm(coaster[:2] - [0.70, -0.20]) <= 0.03 * np.sqrt(2)
    (event,) = session_events(session)
    assert event.gripper == "right_gripper" and event.action == "open"
    robot = build_robot(motion, scene, path)
    assert robot.gripper("right").holding == "bottle"
    source = GripperButtons(ReplaySource(session), robot, session_events(session))
    teach(robot, op.true_calibration(), source, arm="right")
    assert robot.gripper("right").holding is None
    bottle = robot.world.pose("bottle")[:3, 3]
    assert np.linalg.norm(bottle[:2] - robot.world.pose("coaster")[:2, 3]) < 0.005
    assert np.linalg.norm(robot.arm("right").forward_kinematics()[:3, 3] - path.goal) < 0.01


def test_a_session_without_grip_steps_presses_no_button(place: Path) -> None:
    motion = read_motion(place.parent / "place_on_coaster.yaml")
    text = MOTION.replace("  - grip: open\n", "")
    assert text != MOTION
    (place.parent / "still.yaml").write_text(text.replace("place_on_coaster", "still"))
    still = read_motion(place.parent / "still.yaml")
    reference = RobotReference.of(SimBaxter(scene=motion_world(motion).draw(None)))
    session = HumanOperator(reference, 0).task_session(still)[0]
    assert "gripper_events" not in session.metadata and session_events(session) == ()
