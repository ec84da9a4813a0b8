"""Grippers, grasping and the world of the simulation, built from scenes as data."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hal.diff_ik import solve_ik
from hal.events import EventKind
from hal.exceptions import HalError
from hal.scene import SceneError, SceneSpec
from hal.sim import SimBaxter, SimBaxterParams
from hal.sim.operator.scene import pour_world
from hal.testing.contract import collect, run

#: the right gripper's grasp orientation: z forward (+x), x up
R_GRASP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _put_right_gripper_at(robot: SimBaxter, position) -> None:
    arm = robot.arm("right")
    q, residual = solve_ik(arm, _pose(R_GRASP, position))
    assert residual < 1e-3
    robot.teleport("right", q)


def _pour_robot(seed: int | None = None) -> SimBaxter:
    return SimBaxter.from_scene(SimBaxterParams(), pour_world().draw(seed))


def _scene(objects: dict, **extra) -> SceneSpec:
    return SceneSpec.model_validate({"objects": objects, **extra})


TABLE = {"shape": "box", "size": [0.7, 1.4, 0.05], "position": [0.8, 0.0, -0.225]}


def test_closing_at_the_bottle_grasps_it_and_it_follows_the_gripper() -> None:
    robot = _pour_robot()
    events = collect(robot)
    bottle = robot.world.locate("bottle")
    _put_right_gripper_at(robot, bottle)
    gripper = robot.gripper("right")
    gripper.close()
    run(robot, 0.1)
    assert gripper.holding is None  # closing takes time
    run(robot, 1.5)
    assert gripper.holding == "bottle" and gripper.is_holding()
    assert gripper.width == pytest.approx(2 * robot.world.dimensions("bottle")["radius"])
    assert robot.world.held_by("bottle") == ("right",)
    assert robot.snapshot().objects["bottle"].held_by == ("right",)
    assert any(e.kind is EventKind.GRASP for e in events)
    offset = robot.world.locate("bottle") - robot.gripper_pose("right")[:3, 3]
    _put_right_gripper_at(robot, bottle + [0.0, 0.05, 0.15])
    moved = robot.world.locate("bottle") - robot.gripper_pose("right")[:3, 3]
    assert np.allclose(offset, moved, atol=1e-9)
    assert robot.world.locate("bottle")[2] == pytest.approx(bottle[2] + 0.15, abs=1e-3)


def test_opening_releases_the_bottle_where_it_is() -> None:
    robot = _pour_robot()
    _put_right_gripper_at(robot, robot.world.locate("bottle"))
    robot.gripper("right").close()
    run(robot, 1.5)
    robot.gripper("right").open()
    assert robot.world.held_by("bottle") == ()
    where = robot.world.locate("bottle")
    _put_right_gripper_at(robot, where + [0.0, 0.0, 0.1])
    assert np.allclose(robot.world.locate("bottle"), where)


def test_closing_on_nothing_closes_fully_and_holds_nothing() -> None:
    robot = _pour_robot()
    events = collect(robot)
    _put_right_gripper_at(robot, robot.world.locate("bottle") + [0.0, 0.08, 0.0])
    robot.gripper("right").close()
    run(robot, 2.0)
    assert robot.gripper("right").holding is None
    assert robot.gripper("right").width == 0.0
    assert any(e.data.get("action") == "closed_empty" for e in events)


def test_an_object_that_is_not_graspable_is_never_grasped() -> None:
    scene = _scene(
        {
            "table": TABLE,
            "crate": {"shape": "box", "size": [0.06, 0.06, 0.1], "on": "table", "xy": [0.75, -0.4]},
        }
    )
    robot = SimBaxter(scene=scene.draw(None))
    _put_right_gripper_at(robot, robot.world.locate("crate"))
    robot.gripper("right").close()
    run(robot, 2.0)
    assert robot.gripper("right").holding is None


def test_a_graspable_box_is_grasped_at_its_smaller_side() -> None:
    scene = _scene(
        {
            "table": TABLE,
            "block": {
                "shape": "box",
                "size": [0.05, 0.07, 0.1],
                "on": "table",
                "xy": [0.75, -0.4],
                "graspable": True,
            },
        }
    )
    robot = SimBaxter(scene=scene.draw(None))
    _put_right_gripper_at(robot, robot.world.locate("block"))
    robot.gripper("right").close()
    run(robot, 2.0)
    assert robot.gripper("right").holding == "block"
    assert robot.gripper("right").width == pytest.approx(0.05)


def test_glass_starts_upright_in_the_left_gripper_and_follows_it() -> None:
    robot = _pour_robot()
    glass = robot.world.pose("glass")
    assert robot.world.held_by("glass") == ("left",)
    assert robot.gripper("left").holding == "glass"
    assert glass[2, 2] == pytest.approx(1.0)
    q = robot.arm("left").state().q
    q[0] += 0.1
    robot.teleport("left", q)
    assert not np.allclose(robot.world.pose("glass"), glass)


def test_objects_rest_on_their_support_and_scenes_are_drawn_deterministically() -> None:
    world = pour_world()
    nominal = world.draw(None)
    bottle = nominal.poses["bottle"]
    assert bottle[2, 3] == pytest.approx(-0.20 + 0.11)  # on the table's top face
    a, b, c = world.draw(7), world.draw(7), world.draw(8)
    assert a.draw_record() == b.draw_record() != c.draw_record()
    dx, dy = (a.poses["bottle"][:2, 3] - bottle[:2, 3]).tolist()
    assert abs(dx) <= 0.10 and abs(dy) <= 0.10 and (dx, dy) != (0.0, 0.0)
    shift = a.held["glass"][1]
    assert np.all(np.abs(shift) <= [0.05, 0.05, 0.0]) and shift[2] == 0.0
    robot = SimBaxter.from_scene(SimBaxterParams(), a)
    left = SimBaxter.from_scene(SimBaxterParams(), nominal).gripper_pose("left")
    assert robot.gripper_pose("left")[:3, 3] == pytest.approx(left[:3, 3] + shift, abs=1e-3)
    assert robot.world.locate("bottle")[:2] == pytest.approx(a.poses["bottle"][:2, 3])


def test_a_scene_names_its_supports_and_grippers() -> None:
    with pytest.raises(SceneError, match=r"on 'tabel': no such object.*did you mean 'table'"):
        _scene(
            {
                "table": TABLE,
                "cup": {"shape": "cylinder", "radius": 0.03, "height": 0.1, "on": "tabel"},
            }
        ).draw(None)
    with pytest.raises(SceneError, match="rest on each other"):
        _scene(
            {
                "a": {"shape": "sphere", "radius": 0.1, "on": "b"},
                "b": {"shape": "sphere", "radius": 0.1, "on": "a"},
            }
        ).draw(None)
    scene = _scene({"cup": {"shape": "sphere", "radius": 0.03, "in": "middle_gripper"}})
    with pytest.raises(HalError, match=r"no such gripper; grippers: left_gripper, right_gripper"):
        SimBaxter(scene=scene.draw(None))


@pytest.mark.parametrize(
    ("obj", "message"),
    [
        ({"shape": "box", "position": [1, 0, 0]}, "a box needs 'size'"),
        (
            {"shape": "sphere", "radius": 0.1, "height": 0.2, "position": [1, 0, 0]},
            "a sphere has no 'height'",
        ),
        ({"shape": "sphere", "radius": 0.1}, "exactly one of position, on, in"),
        (
            {"shape": "sphere", "radius": 0.1, "position": [1, 0, 0], "on": "t"},
            "exactly one of position, on, in",
        ),
        (
            {
                "shape": "cylinder",
                "radius": 0.1,
                "height": 0.1,
                "position": [1, 0, 0],
                "container": {"capacity_ml": 10, "content_ml": 20},
            },
            "more than capacity_ml",
        ),
    ],
)
def test_an_inconsistent_object_is_refused(obj: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _scene({"x": obj})


def test_an_arm_driving_into_a_scene_object_is_refused() -> None:
    post = {"shape": "box", "size": [0.10, 0.10, 0.6], "position": [0.62, -0.25, 0.12]}
    robot = SimBaxter(scene=_scene({"post": post}).draw(None))
    events = collect(robot)
    arm = robot.arm("right")
    start = arm.forward_kinematics()[:3, 3]
    for _ in range(300):  # the gripper sideways toward the post at 0.15 m/s
        arm.set_joint_velocities(np.linalg.pinv(arm.jacobian()[:3]) @ np.array([0.0, 0.15, 0.0]))
        robot.step()
    refused = [e for e in events if e.kind is EventKind.COLLISION_REFUSED]
    assert refused and "post" in refused[0].message
    assert arm.forward_kinematics()[1, 3] - start[1] < 0.2  # it stopped at the post
    assert not robot.collisions.in_collision(robot.snapshot().configuration)  # type: ignore[union-attr]


def test_the_start_may_not_collide_with_an_object() -> None:
    post = {"shape": "box", "size": [0.10, 0.10, 0.6], "position": [0.62, -0.45, 0.12]}
    with pytest.raises(HalError, match=r"initial configuration collides.*post"):
        SimBaxter(scene=_scene({"post": post}).draw(None))


def test_held_objects_collide_with_other_objects_unless_their_contact_is_allowed() -> None:
    robot = _pour_robot()
    checker = robot.collisions
    assert checker is not None
    pairs = {frozenset(p) for p in checker.active_pairs()}
    assert {"table", "bottle", "glass"} <= {n for p in pairs for n in p}
    assert frozenset(("bottle", "glass")) not in pairs  # allowed in the pour scene
    assert frozenset(("glass", "table")) in pairs  # the held glass against the table
    assert frozenset(("bottle", "table")) not in pairs  # two free objects never move
    assert not any("glass" in p and any(n.startswith("l_gripper") for n in p) for p in pairs)
    # grasped, the bottle meets the table and the left arm, not its own hand
    _put_right_gripper_at(robot, robot.world.locate("bottle"))
    robot.gripper("right").close()
    run(robot, 1.5)
    assert robot.world.held_by("bottle") == ("right",)
    pairs = {frozenset(p) for p in checker.active_pairs()}
    assert frozenset(("bottle", "table")) in pairs
    assert frozenset(("bottle", "left_lower_forearm_0")) in pairs
    assert not any("bottle" in p and any(n.startswith("r_gripper") for n in p) for p in pairs)


def test_two_grippers_may_hold_one_object_and_it_stays_held_until_both_let_go() -> None:
    robot = _pour_robot()
    world = robot.world
    world.attach("glass", "right", robot.gripper_pose("right"))
    assert world.held_by("glass") == ("left", "right")
    world.release("glass", "left")
    assert world.held_by("glass") == ("right",)
    before = world.locate("glass")
    _put_right_gripper_at(robot, robot.gripper_pose("right")[:3, 3] + [0.0, 0.0, 0.05])
    assert world.locate("glass")[2] == pytest.approx(before[2] + 0.05, abs=1e-3)


def test_containers_report_their_liquid_in_every_snapshot() -> None:
    robot = _pour_robot()
    snap = robot.step()
    assert snap.objects["bottle"].properties["liquid_ml"] == pytest.approx(200.0)
    assert snap.objects["glass"].properties["liquid_ml"] == 0.0
    assert "liquid_ml" not in snap.objects["table"].properties
    assert snap.figures["liquid_ml"] == pytest.approx(200.0)
    assert snap.figures["spilled_ml"] == 0.0


def _cube_stl(path, half: float) -> None:
    """An ASCII STL cube of half size ``half`` m, centred on its origin."""
    corners = [(x, y, z) for x in (-half, half) for y in (-half, half) for z in (-half, half)]
    faces = [
        (0, 1, 3),
        (0, 3, 2),
        (4, 6, 7),
        (4, 7, 5),
        (0, 4, 5),
        (0, 5, 1),
        (2, 3, 7),
        (2, 7, 6),
        (0, 2, 6),
        (0, 6, 4),
        (1, 5, 7),
        (1, 7, 3),
    ]
    lines = ["solid cube"]
    for a, b, c in faces:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {x} {y} {z}" for x, y, z in (corners[a], corners[b], corners[c])]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join([*lines, "endsolid cube"]) + "\n")


def test_a_mesh_object_is_placed_on_its_support_and_collides(tmp_path) -> None:
    _cube_stl(tmp_path / "crate.stl", 0.05)
    scene = _scene(
        {
            "table": TABLE,
            "crate": {
                "shape": "mesh",
                "mesh": "crate.stl",
                "scale": [1.0, 1.0, 2.0],
                "position": [0.62, -0.25, 0.12],
            },
        }
    )
    robot = SimBaxter(scene=scene.draw(None, base_dir=tmp_path))
    assert robot.world.half_extents("crate") == pytest.approx((0.05, 0.05, 0.10))
    on_table = scene.model_copy(
        update={
            "objects": {
                "table": scene.objects["table"],
                "crate": scene.objects["crate"].model_copy(
                    update={"position": None, "on": "table"}
                ),
            }
        }
    )
    resting = on_table.draw(None, base_dir=tmp_path).poses["crate"]
    assert resting[2, 3] == pytest.approx(-0.20 + 0.10)  # its bottom on the table's top
    events = collect(robot)
    arm = robot.arm("right")
    for _ in range(300):  # the gripper sideways toward the crate at 0.15 m/s
        arm.set_joint_velocities(np.linalg.pinv(arm.jacobian()[:3]) @ np.array([0.0, 0.15, 0.0]))
        robot.step()
    refused = [e for e in events if e.kind is EventKind.COLLISION_REFUSED]
    assert refused and "crate" in refused[0].message


def test_a_missing_mesh_file_is_an_error_naming_it(tmp_path) -> None:
    scene = _scene({"crate": {"shape": "mesh", "mesh": "nope.stl", "position": [1.0, 0, 0]}})
    with pytest.raises(HalError, match=r"object 'crate': mesh file not found: .*nope\.stl"):
        SimBaxter(scene=scene.draw(None, base_dir=tmp_path))


def test_a_mesh_object_and_a_held_object_are_checked_together(tmp_path) -> None:
    _cube_stl(tmp_path / "slab.stl", 0.05)
    scene = _scene(
        {
            "slab": {
                "shape": "mesh",
                "mesh": "slab.stl",
                "scale": [7.0, 14.0, 0.5],
                "position": [0.80, 0.0, -0.225],
            },
            "glass": {
                "shape": "cylinder",
                "radius": 0.045,
                "height": 0.10,
                "in": "left_gripper",
                "graspable": True,
            },
        }
    )
    robot = SimBaxter(scene=scene.draw(None, base_dir=tmp_path))  # no negative margin on a mesh
    assert frozenset(("slab", "glass")) in {frozenset(p) for p in robot.collisions.active_pairs()}
    run(robot, 0.1)


def test_a_drawn_shift_into_a_collision_is_refused() -> None:
    nominal = pour_world().draw(None)
    low = replace(nominal, held={"glass": ("left_gripper", np.array([0.0, 0.0, -0.203]))})
    with pytest.raises(HalError, match="the drawn start collides"):
        SimBaxter.from_scene(SimBaxterParams(), low)


def test_an_object_moved_between_steps_is_checked_at_the_next_step() -> None:
    crate = {"shape": "box", "size": [0.08, 0.08, 0.08], "position": [0.9, 0.6, 0.3]}
    robot = SimBaxter(scene=_scene({"crate": crate}).draw(None))
    pose = np.eye(4)
    pose[:3, 3] = robot.gripper_pose("right")[:3, 3]
    robot.world.set_pose("crate", pose)  # someone drops it onto the gripper
    robot.arm("right").set_joint_velocities(np.full(7, 0.05))
    snap = robot.step()
    assert any(e.kind is EventKind.COLLISION_REFUSED for e in snap.events)


def test_a_held_object_meets_the_other_arms_hand() -> None:
    robot = _pour_robot()
    pairs = {frozenset(p) for p in robot.collisions.active_pairs()}
    assert frozenset(("glass", "r_gripper_l_finger_0")) in pairs  # held by the left
    assert frozenset(("glass", "l_gripper_l_finger_0")) not in pairs  # its own fingers


def test_a_snapshots_velocities_stay_read_only_after_a_teleport() -> None:
    robot = _pour_robot()
    robot.teleport("left", robot.arm("left").positions().tolist())
    with pytest.raises(ValueError):
        robot.snapshot().arms["left"].dq[0] = 1.0


def test_a_gripper_holds_one_object() -> None:
    glass = {"shape": "cylinder", "radius": 0.04, "height": 0.1, "in": "left_gripper"}
    with pytest.raises(ValueError, match="both in 'left_gripper': a gripper holds one object"):
        _scene({"a": glass, "b": glass})
