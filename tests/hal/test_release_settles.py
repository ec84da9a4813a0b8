"""A released object settles onto the support below it, tips over or falls: it never
floats where it was let go (hal/sim/settling.py, SimWorld.release)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.diff_ik import solve_ik
from hal.events import EventKind
from hal.exceptions import HalError
from hal.scene import SceneSpec
from hal.sim import SimBaxter
from hal.testing.contract import collect, run

TABLE = {"shape": "box", "size": [0.7, 1.4, 0.05], "position": [0.8, 0.0, -0.225]}
TABLE_TOP = -0.20
COASTER_TOP = TABLE_TOP + 0.005
BOTTLE = {
    "shape": "cylinder",
    "radius": 0.035,
    "height": 0.22,
    "on": "table",
    "xy": [0.75, -0.44],
    "graspable": True,
}
COASTER = {"shape": "cylinder", "radius": 0.05, "height": 0.005, "on": "table", "xy": [0.72, -0.19]}
#: the right gripper's grasp orientation: z forward (+x), x up
R_GRASP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _robot(**objects: dict) -> SimBaxter:
    scene = {"table": TABLE, "bottle": BOTTLE, "coaster": COASTER, **objects}
    return SimBaxter(scene=SceneSpec.model_validate({"objects": scene}).draw(None))


def _let_go_at(robot: SimBaxter, position, tilt_deg: float = 0.0, yaw_deg: float = 0.0):
    """Put the bottle at ``position`` (tilted about x, turned about z), held by the right
    gripper, and let go; the settling record."""
    world = robot.world
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("zx", [yaw_deg, tilt_deg], degrees=True).as_matrix()
    pose[:3, 3] = position
    world.set_pose("bottle", pose)
    world.attach("bottle", "right", robot.gripper_pose("right"))
    world.release("bottle", "right")
    return world.settling_of("bottle")


def _yaw_deg(pose: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(pose[1, 0], pose[0, 0])))


def test_let_go_above_the_coaster_it_stands_on_it_upright_with_its_yaw() -> None:
    robot = _robot()
    settling = _let_go_at(robot, [0.73, -0.18, -0.04], tilt_deg=6.0, yaw_deg=30.0)
    pose = robot.world.pose("bottle")
    assert settling is not None and settling.outcome == "settled"
    assert settling.support == "coaster"
    assert pose[:3, 3] == pytest.approx([0.73, -0.18, COASTER_TOP + 0.11], abs=1e-9)
    assert pose[:3, 2] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)  # upright
    assert _yaw_deg(pose) == pytest.approx(30.0, abs=1e-6)
    assert settling.drop_m == pytest.approx(-0.04 - (COASTER_TOP + 0.11))
    assert settling.tilt_deg == pytest.approx(6.0)
    assert robot.world.held_by("bottle") == ()
    snap = robot.step()
    assert np.allclose(snap.objects["bottle"].pose, pose)


def test_beside_the_coaster_it_lands_on_the_table() -> None:
    robot = _robot()
    settling = _let_go_at(robot, [0.72, -0.30, 0.0])
    assert settling is not None and (settling.outcome, settling.support) == ("settled", "table")
    assert robot.world.pose("bottle")[2, 3] == pytest.approx(TABLE_TOP + 0.11)


def test_pressed_a_few_mm_into_the_coaster_it_comes_to_rest_on_top_of_it() -> None:
    robot = _robot()
    settling = _let_go_at(robot, [0.72, -0.19, COASTER_TOP + 0.11 - 0.004])
    assert settling is not None and settling.support == "coaster"
    assert settling.drop_m == pytest.approx(-0.004)
    assert robot.world.pose("bottle")[2, 3] == pytest.approx(COASTER_TOP + 0.11)


def test_let_go_past_its_tipping_angle_it_lies_on_its_side() -> None:
    robot = _robot()
    # the bottle tips past atan(0.035 / 0.11) = 17.7 deg
    settling = _let_go_at(robot, [0.72, -0.30, 0.0], tilt_deg=25.0)
    pose = robot.world.pose("bottle")
    assert settling is not None and (settling.outcome, settling.support) == ("tipped", "table")
    assert abs(pose[2, 2]) == pytest.approx(0.0, abs=1e-9)  # its axis horizontal
    assert pose[2, 3] == pytest.approx(TABLE_TOP + 0.035)
    # just inside the tipping angle it stands
    assert _let_go_at(robot, [0.72, -0.30, 0.0], tilt_deg=15.0).outcome == "settled"


def test_with_nothing_under_it_it_falls_below_the_table() -> None:
    robot = _robot()
    settling = _let_go_at(robot, [0.30, -0.30, 0.0])  # the table starts at x = 0.45
    assert settling is not None and (settling.outcome, settling.support) == ("fell", None)
    assert robot.world.pose("bottle")[2, 3] < TABLE_TOP
    assert "fell to the floor" in settling.describe()


def test_a_second_gripper_still_holding_it_keeps_it_where_it_is() -> None:
    robot = _robot()
    world = robot.world
    pose = world.pose("bottle")
    pose[2, 3] += 0.1
    world.set_pose("bottle", pose)
    world.attach("bottle", "left", robot.gripper_pose("left"))
    world.attach("bottle", "right", robot.gripper_pose("right"))
    world.release("bottle", "right")
    assert world.held_by("bottle") == ("left",)
    assert world.pose("bottle") == pytest.approx(pose)
    assert world.settlings == [] and world.settling_of("bottle") is None


def test_the_gripper_opening_above_the_coaster_sets_the_bottle_down_on_it() -> None:
    robot = _robot()
    events = collect(robot)
    arm, gripper = robot.arm("right"), robot.gripper("right")

    def go(position) -> None:
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = R_GRASP, position
        q, residual = solve_ik(arm, target, np.asarray(arm.state().q))
        assert residual < 1e-3
        robot.teleport("right", q)

    go(robot.world.pose("bottle")[:3, 3])
    gripper.close()
    run(robot, 1.5)
    assert gripper.holding == "bottle"
    go([0.72, -0.19, COASTER_TOP + 0.11 + 0.03])  # 3 cm above its place
    gripper.open()
    run(robot, 0.1)
    pose = robot.snapshot().objects["bottle"].pose
    assert pose[:3, 3] == pytest.approx([0.72, -0.19, COASTER_TOP + 0.11], abs=1e-3)
    settling = robot.world.settling_of("bottle")
    assert settling is not None and settling.support == "coaster"
    assert any(e.kind is EventKind.RELEASE and e.data["object"] == "bottle" for e in events)


def test_a_scene_object_placed_inside_another_is_refused_naming_both() -> None:
    with pytest.raises(HalError, match=r"'coaster' is placed inside 'bottle'.*5\.0 mm"):
        _robot(coaster={**COASTER, "xy": [0.75, -0.44]})
    box = {"shape": "box", "size": [0.1, 0.1, 0.1], "position": [0.75, -0.44, -0.1]}
    with pytest.raises(HalError, match="'box' is placed inside 'bottle'"):
        _robot(box=box)
    # resting on one another is touching, not inside
    assert _robot().world.settlings == []
