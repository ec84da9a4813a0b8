"""ROS 2 bags as mocap sessions: the mapping file, the three message layouts, resampling,
units and axes, the errors, and a teaching task taught from bags."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from hal.demonstration import read_demonstration
from hal.exceptions import MocapError
from hal.mocap import MocapSession, read_mapping, read_session
from hal.mocap.mapping import MocapMapping
from hal.teleop.teach import tracked_objects
from hal.yaml_loader import load_yaml

ROOT = Path(__file__).resolve().parents[2]
TASKS = ROOT / "tasks"
SESSIONS = TASKS / "sessions"
EPOCH_NS = 1_700_000_000_123_456_789  # header stamps are wall-clock times in a real bag
#: session axis: recorded axis, for a Y-up recording (recorded y is up)
Y_UP = {"x": "x", "y": "-z", "z": "y"}
LAYOUTS = ("pose", "tf", "transform")


def frame_name(obj: str) -> str:
    """The child_frame_id a bridge would give object ``obj`` (``wrist_right`` -> WristRight)."""
    return "".join(part.capitalize() for part in obj.split("_"))


def topic(layout: str, obj: str) -> str:
    return {"pose": f"/vrpn/{frame_name(obj)}/pose", "tf": "/tf"}.get(layout, f"/mocap/{obj}")


def write_bag(
    path: Path,
    session: MocapSession,
    layout: str,
    units: str = "m",
    y_up: bool = False,
    zero_stamps: bool = False,
    jitter_ns: int = 0,
    storage: str = "mcap",
    extra_topics: dict[str, Any] | None = None,
    parents: dict[str, str] | None = None,
) -> Path:
    """``session`` as a mocap bridge would record it: unseen frames not published, poses in
    ``units`` and (``y_up``) in Y-up axes, the metadata as custom_data (JSON values)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    T = ts.types
    scale = {"m": 1.0, "cm": 100.0, "mm": 1000.0}[units]
    # recorded = A^T session for the Y-up mapping (A: session from recorded)
    a_t = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]) if y_up else np.eye(3)
    msgtype = {
        "pose": "geometry_msgs/msg/PoseStamped",
        "tf": "tf2_msgs/msg/TFMessage",
        "transform": "geometry_msgs/msg/TransformStamped",
    }[layout]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns: dict[str, Any] = {}
        for obj in session.objects:
            name = topic(layout, obj)
            if name not in {c.topic for c in conns.values()}:
                conns[obj] = writer.add_connection(name, msgtype, typestore=ts)
            else:
                conns[obj] = next(c for c in conns.values() if c.topic == name)
        extra = {
            name: (writer.add_connection(name, msg.__msgtype__, typestore=ts), msg)
            for name, msg in (extra_topics or {}).items()
        }
        jitter = np.random.default_rng(0).integers(-jitter_ns, jitter_ns + 1, len(session))
        for k in range(len(session)):
            log_ns = EPOCH_NS + round(k * 1e9 / session.rate_hz)
            stamp_ns = 0 if zero_stamps else log_ns + int(jitter[k])
            stamp = T["builtin_interfaces/msg/Time"](
                sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
            )
            transforms = []
            for obj in session.objects:
                row = session.poses[obj][k]
                if np.isnan(row).any():
                    continue  # not seen: the bridge publishes nothing
                parent = (parents or {}).get(obj, "world")
                header = T["std_msgs/msg/Header"](stamp=stamp, frame_id=parent)
                p = a_t @ row[:3] * scale
                v = a_t @ row[3:6]
                if layout == "pose":
                    pose = T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                        orientation=T["geometry_msgs/msg/Quaternion"](
                            x=v[0], y=v[1], z=v[2], w=row[6]
                        ),
                    )
                    msg = T[msgtype](header=header, pose=pose)
                    writer.write(conns[obj], log_ns, ts.serialize_cdr(msg, msgtype))
                    continue
                tf = T["geometry_msgs/msg/TransformStamped"](
                    header=header,
                    child_frame_id=frame_name(obj),
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2]),
                        rotation=T["geometry_msgs/msg/Quaternion"](
                            x=v[0], y=v[1], z=v[2], w=row[6]
                        ),
                    ),
                )
                if layout == "transform":
                    writer.write(conns[obj], log_ns, ts.serialize_cdr(tf, msgtype))
                else:
                    transforms.append(tf)
            if layout == "tf":
                msg = T[msgtype](transforms=transforms)
                writer.write(conns[session.objects[0]], log_ns, ts.serialize_cdr(msg, msgtype))
            for conn, other in extra.values():
                writer.write(conn, log_ns, ts.serialize_cdr(other, conn.msgtype))
        for key, value in session.metadata.items():
            writer.set_custom_data(key, json.dumps(value))
    return path


def mapping_data(
    session: MocapSession, layout: str, units: str = "m", y_up: bool = False, **extra: object
) -> dict[str, object]:
    objects: dict[str, dict[str, str]] = {}
    for obj in session.objects:
        objects[obj] = {"topic": topic(layout, obj)}
        if layout != "pose":
            objects[obj]["frame"] = frame_name(obj)
    data: dict[str, object] = {"version": 1, "source": "ros2_bag", "rate_hz": 100}
    data.update({"units": units, "axes": Y_UP if y_up else {"x": "x", "y": "y", "z": "z"}})
    data["objects"] = objects
    data.update(extra)
    return data


def write_mapping(path: Path, data: dict[str, object]) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def assert_same_poses(back: MocapSession, original: MocapSession) -> None:
    assert back.rate_hz == original.rate_hz
    assert len(back) == len(original)
    assert set(back.objects) == set(original.objects)
    for obj in original.objects:
        a, b = back.poses[obj], original.poses[obj]
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=obj)
        seen = ~np.isnan(b[:, 0])
        np.testing.assert_allclose(a[seen, :3], b[seen, :3], rtol=0, atol=1e-9, err_msg=obj)
        dots = np.abs(np.sum(a[seen, 3:] * b[seen, 3:], axis=1))  # q and -q: one rotation
        np.testing.assert_allclose(dots, 1.0, rtol=0, atol=1e-9, err_msg=obj)


@pytest.fixture(scope="module")
def grasp() -> MocapSession:
    session = read_session(SESSIONS / "grasp_bottle.mcap")
    assert any((~session.visible(o)).any() for o in session.objects)  # has dropouts
    return session


# -- reading back what a bridge recorded -----------------------------------------------


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize(("units", "y_up"), [("m", False), ("mm", False), ("m", True)])
def test_a_bag_of_the_shipped_session_reads_back_as_the_session(
    tmp_path: Path, grasp: MocapSession, layout: str, units: str, y_up: bool
) -> None:
    bag = write_bag(tmp_path / "bag", grasp, layout, units, y_up)
    mapping = write_mapping(tmp_path / "map.yaml", mapping_data(grasp, layout, units, y_up))
    back = read_session(bag, mapping)
    assert_same_poses(back, grasp)
    assert back.metadata["format"] == "rosbag2"
    assert back.metadata["task"] == "grasp_bottle"  # custom_data, JSON-decoded
    assert back.metadata["bottle"] == grasp.metadata["bottle"]
    mapped = back.metadata["mapping"]
    assert isinstance(mapped, dict) and mapped["file"] == str(mapping)
    assert mapped["units"] == units


def test_a_sqlite3_bag_and_a_lone_ros2_mcap_file_read_too(
    tmp_path: Path, grasp: MocapSession
) -> None:
    mapping = write_mapping(tmp_path / "map.yaml", mapping_data(grasp, "tf"))
    db3 = write_bag(tmp_path / "db3", grasp, "tf", storage="sqlite3")
    assert_same_poses(read_session(db3, mapping), grasp)
    mcap = write_bag(tmp_path / "mcap", grasp, "tf")
    (lone,) = mcap.glob("*.mcap")
    back = read_session(lone, read_mapping(mapping))
    assert_same_poses(back, grasp)
    assert back.metadata["task"] == "grasp_bottle"  # the rosbag2 record in the file


def test_the_rate_defaults_to_the_median_rate_of_the_recording(
    tmp_path: Path, grasp: MocapSession
) -> None:
    bag = write_bag(tmp_path / "bag", grasp, "pose")
    data = mapping_data(grasp, "pose")
    del data["rate_hz"]
    back = read_session(bag, write_mapping(tmp_path / "map.yaml", data))
    assert back.rate_hz == 100.0
    assert_same_poses(back, grasp)


def test_zero_header_stamps_fall_back_to_the_log_times(tmp_path: Path, grasp: MocapSession) -> None:
    bag = write_bag(tmp_path / "bag", grasp, "transform", zero_stamps=True)
    mapping = write_mapping(tmp_path / "map.yaml", mapping_data(grasp, "transform"))
    assert_same_poses(read_session(bag, mapping), grasp)


def test_stamps_jittered_around_a_steady_clock_land_on_their_frames(
    tmp_path: Path, grasp: MocapSession
) -> None:
    # up to 3 ms either way at 100 Hz: two samples may be 6 ms off each other, more than
    # half a period, so the grid must not start at the first (jittered) sample
    bag = write_bag(tmp_path / "bag", grasp, "pose", jitter_ns=3_000_000)
    mapping = write_mapping(tmp_path / "map.yaml", mapping_data(grasp, "pose"))
    assert_same_poses(read_session(bag, mapping), grasp)


def test_resampling_to_half_the_rate_takes_every_other_sample_and_keeps_gaps(
    tmp_path: Path, grasp: MocapSession
) -> None:
    bag = write_bag(tmp_path / "bag", grasp, "pose")
    data = mapping_data(grasp, "pose", rate_hz=50)
    back = read_session(bag, write_mapping(tmp_path / "map.yaml", data))
    assert back.rate_hz == 50.0 and len(back) == (len(grasp) - 1) // 2 + 1
    for obj in grasp.objects:
        a, b = back.poses[obj], grasp.poses[obj]
        for k in range(len(back)):
            # the sample at 2k is the nearest; when it is missing, 2k-1 and 2k+1 are one
            # half period (10 ms) away: the earlier is taken, nothing is interpolated
            near = [j for j in (2 * k, 2 * k - 1, 2 * k + 1) if 0 <= j < len(b)]
            seen = [j for j in near if not np.isnan(b[j, 0])]
            if not seen:
                assert np.isnan(a[k]).all(), (obj, k)
            else:
                np.testing.assert_array_equal(a[k], b[seen[0]], err_msg=f"{obj} {k}")


# -- errors -------------------------------------------------------------------------------


@pytest.fixture()
def pose_bag(tmp_path: Path, grasp: MocapSession) -> Path:
    from rosbags.typesys import Stores, get_typestore

    string = get_typestore(Stores.LATEST).types["std_msgs/msg/String"](data="hello")
    return write_bag(
        tmp_path / "bag", grasp.slice(0.0, 0.2), "pose", extra_topics={"/chatter": string}
    )


def test_a_bag_without_a_mapping_is_refused(pose_bag: Path) -> None:
    with pytest.raises(MocapError, match=r"a ROS 2 bag needs a mapping file"):
        read_session(pose_bag)


def test_a_missing_topic_names_the_bag_the_topic_and_the_topics_found(
    tmp_path: Path, pose_bag: Path, grasp: MocapSession
) -> None:
    data = mapping_data(grasp, "pose")
    data["objects"]["body"] = {"topic": "/vrpn/Torso/pose"}  # type: ignore[index]
    mapping = write_mapping(tmp_path / "map.yaml", data)
    with pytest.raises(
        MocapError,
        match=r"bag: object 'body' \(.*map\.yaml:\d+\): topic '/vrpn/Torso/pose' is not in "
        r"the bag; topics found: /chatter \(std_msgs/msg/String\), /vrpn/Body/pose "
        r"\(geometry_msgs/msg/PoseStamped\)",
    ):
        read_session(pose_bag, mapping)


def test_a_topic_of_an_unsupported_type_names_its_type_and_the_supported_ones(
    tmp_path: Path, pose_bag: Path, grasp: MocapSession
) -> None:
    data = mapping_data(grasp, "pose")
    data["objects"]["body"] = {"topic": "/chatter"}  # type: ignore[index]
    mapping = write_mapping(tmp_path / "map.yaml", data)
    with pytest.raises(
        MocapError,
        match=r"bag: object 'body' .*topic '/chatter' has type std_msgs/msg/String; "
        r"supported: geometry_msgs/msg/PoseStamped, geometry_msgs/msg/TransformStamped, "
        r"tf2_msgs/msg/TFMessage",
    ):
        read_session(pose_bag, mapping)


def test_a_frame_not_on_the_tf_topic_lists_the_frames_found(
    tmp_path: Path, grasp: MocapSession
) -> None:
    bag = write_bag(tmp_path / "bag", grasp.slice(0.0, 0.2), "tf")
    data = mapping_data(grasp, "tf")
    data["objects"]["body"]["frame"] = "Torso"  # type: ignore[index]
    with pytest.raises(
        MocapError,
        match=r"no transform with child_frame_id 'Torso' on '/tf'; child frames found: Body, "
        r"ElbowLeft",
    ):
        read_session(bag, write_mapping(tmp_path / "map.yaml", data))
    data["objects"]["body"] = {"topic": "/tf"}  # type: ignore[index]
    with pytest.raises(MocapError, match=r"is a tf2_msgs/msg/TFMessage: give the object's 'frame'"):
        read_session(bag, write_mapping(tmp_path / "map.yaml", data))


def test_objects_in_different_parent_frames_are_refused(
    tmp_path: Path, grasp: MocapSession
) -> None:
    bag = write_bag(tmp_path / "bag", grasp.slice(0.0, 0.2), "pose", parents={"body": "map"})
    mapping = write_mapping(tmp_path / "map.yaml", mapping_data(grasp, "pose"))
    with pytest.raises(
        MocapError, match=r"poses are in different frames \(body: map; elbow_right: world;"
    ):
        read_session(bag, mapping)


def test_a_bad_mapping_key_names_the_file_line_field_and_allowed_keys(tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text(
        "version: 1\n"
        "source: ros2_bag\n"
        "objects:\n"
        "  body: {topic: /vrpn/Body/pose}\n"
        "  wrist_right:\n"
        "    topc: /vrpn/WristRight/pose\n"
    )
    with pytest.raises(
        MocapError,
        match=r"map\.yaml:6: field objects\.wrist_right\.topc: unknown key 'topc'; allowed: "
        r"topic, frame; did you mean 'topic'\?",
    ):
        read_mapping(path)
    path.write_text("version: 1\nsource: ros2_bag\nrate: 100\nobjects: {}\n")
    with pytest.raises(
        MocapError,
        match=r"map\.yaml:3: field rate: unknown key 'rate'; "
        r"allowed: version, source, rate_hz, units, axes, objects",
    ):
        read_mapping(path)
    path.write_text("version: 1\nsource: ros2_bag\nsource: ros2_bag\n")
    with pytest.raises(
        MocapError,
        match=r"map\.yaml:3: field source: duplicate key 'source' "
        r"\(first at line 2\)",
    ):
        read_mapping(path)
    path.write_text("version: 1\nsource: ros2_bag\nunits: inch\nobjects: {b: {topic: /b}}\n")
    with pytest.raises(
        MocapError,
        match=r"map\.yaml:3: field units: unknown value 'inch'; "
        r"allowed: m, cm, mm",
    ):
        read_mapping(path)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("bvhh", r"unknown value 'bvhh'; allowed: ros2_bag, bvh, c3d; did you mean 'bvh'\?"),
        (
            "ros2bag",
            r"unknown value 'ros2bag'; allowed: ros2_bag, bvh, c3d; did you mean 'ros2_bag'\?",
        ),
    ],
)
def test_an_unknown_source_is_refused_with_the_allowed_ones(
    tmp_path: Path, source: str, message: str
) -> None:
    path = tmp_path / "map.yaml"
    path.write_text(f"version: 1\nsource: {source}\nobjects: {{body: {{topic: /b}}}}\n")
    with pytest.raises(MocapError, match=r"map\.yaml:2: field source: " + message):
        read_mapping(path)


@pytest.mark.parametrize(
    ("axes", "message"),
    [
        ("{x: x, y: x, z: z}", r"is not a rotation: each of x, y, z must appear exactly once"),
        ("{x: -x, y: y, z: z}", r"is a mirror \(determinant -1\), not a rotation"),
        ("{x: x, y: z, z: y}", r"is a mirror \(determinant -1\), not a rotation"),
        ("{x: x, y: up, z: z}", r"\.y: unknown value 'up'; allowed: x, y, z, -x, -y, -z"),
    ],
)
def test_axes_that_are_not_a_rotation_are_refused(tmp_path: Path, axes: str, message: str) -> None:
    path = tmp_path / "map.yaml"
    path.write_text(f"version: 1\nsource: ros2_bag\naxes: {axes}\nobjects: {{b: {{topic: /b}}}}\n")
    with pytest.raises(MocapError, match=r"map\.yaml:3: field axes.*" + message):
        read_mapping(path)


def test_a_proper_axes_rotation_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text(
        "version: 1\nsource: ros2_bag\naxes: {x: x, y: -z, z: y}\nobjects: {b: {topic: /b}}\n"
    )
    mapping = read_mapping(path)
    assert np.linalg.det(mapping.axes.matrix()) == pytest.approx(1.0)
    np.testing.assert_array_equal(mapping.axes.matrix() @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])


def test_a_mapping_for_teaching_must_map_every_object_teaching_reads(tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text("version: 1\nsource: ros2_bag\nobjects:\n  body: {topic: /b}\n")
    mapping = read_mapping(path)
    assert isinstance(mapping, MocapMapping)
    with pytest.raises(
        MocapError,
        match=r"map\.yaml:3: field objects: no 'elbow_left', 'wrist_left', 'elbow_right', "
        r"'wrist_right'; teaching needs body, elbow_left, wrist_left, elbow_right, wrist_right",
    ):
        mapping.require(tracked_objects(), "teaching")


def test_the_project_files_still_read_without_a_mapping(
    tmp_path: Path, grasp: MocapSession
) -> None:
    from hal.mocap import write_vicon_csv

    assert read_session(SESSIONS / "grasp_bottle.mcap").metadata == grasp.metadata
    back = read_session(write_vicon_csv(tmp_path / "s.csv", grasp))
    assert back.objects == grasp.objects
    with pytest.raises(MocapError, match=r"not a ROS 2 bag \(no metadata.yaml\)"):
        read_session(tmp_path)


# -- teaching from bags ---------------------------------------------------------------------


def _run_task(task: Path, demo: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from orchestrator.cli.run_task import main

    log = demo.with_name(demo.stem + "-log.mcap")
    args = [str(task), "--log", str(log), "--quiet", "--set", f"states.teach.teach.record={demo}"]
    code = main(args)
    return code, capsys.readouterr().err


def test_a_teaching_task_taught_from_bags_records_the_demonstration_of_the_mcap_session(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "tasks"
    (work / "sessions").mkdir(parents=True)
    shutil.copy(TASKS / "teach_grasp.yaml", work / "teach_grasp.yaml")
    shutil.copytree(TASKS / "scenes", work / "scenes")
    spec = load_yaml((work / "teach_grasp.yaml").read_text())
    for key in ("calibration", "session"):
        original = read_session(TASKS / spec["robot"]["mocap"][key])
        name = Path(spec["robot"]["mocap"][key]).stem
        write_bag(work / "sessions" / name, original, "tf", units="mm", y_up=True)
        spec["robot"]["mocap"][key] = f"sessions/{name}"
    session = read_session(SESSIONS / "grasp_bottle.mcap")
    write_mapping(work / "vrpn.yaml", mapping_data(session, "tf", units="mm", y_up=True))
    spec["robot"]["mocap"]["mapping"] = "vrpn.yaml"
    bag_task = work / "teach_grasp_bag.yaml"
    bag_task.write_text(yaml.safe_dump(spec, sort_keys=False))

    code, err = _run_task(TASKS / "teach_grasp.yaml", tmp_path / "from_mcap.mcap", capsys)
    assert code == 0, err
    code, err = _run_task(bag_task, tmp_path / "from_bag.mcap", capsys)
    assert code == 0, err
    want = read_demonstration(tmp_path / "from_mcap.mcap")
    got = read_demonstration(tmp_path / "from_bag.mcap")
    assert len(got) == len(want) > 50
    for name in ("t", "position", "orientation", "linear_velocity", "angular_velocity", "q", "dq"):
        np.testing.assert_allclose(
            getattr(got, name), getattr(want, name), rtol=0, atol=1e-6, err_msg=name
        )
    assert got.metadata["session"] == want.metadata["session"] == "grasp_bottle"
    for side, arm in want.metadata["calibration"].items():  # type: ignore[attr-defined]
        for key, value in arm.items():
            np.testing.assert_allclose(
                got.metadata["calibration"][side][key],  # type: ignore[index]
                value,
                rtol=0,
                atol=1e-9,
                err_msg=f"{side} {key}",
            )
    for key in ("operator", "seed", "bottle", "glass", "start", "goal", "task", "mode", "arm"):
        assert got.metadata[key] == want.metadata[key], key


def test_the_teach_command_teaches_from_bags_as_from_the_mcap_sessions(tmp_path: Path) -> None:
    from hal.teleop.cli import main as teleop

    bags = {}
    for name in ("grasp_bottle-calibration", "grasp_bottle"):
        original = read_session(SESSIONS / f"{name}.mcap")
        bags[name] = write_bag(tmp_path / name, original, "pose", units="cm")
    session = read_session(SESSIONS / "grasp_bottle.mcap")
    mapping = write_mapping(tmp_path / "vrpn.yaml", mapping_data(session, "pose", units="cm"))
    common = ["teach", "--out"]
    assert (
        teleop(
            [
                *common,
                str(tmp_path / "from_mcap.mcap"),
                "--calibration",
                str(SESSIONS / "grasp_bottle-calibration.mcap"),
                "--session",
                str(SESSIONS / "grasp_bottle.mcap"),
            ]
        )
        == 0
    )
    assert (
        teleop(
            [
                *common,
                str(tmp_path / "from_bag.mcap"),
                "--calibration",
                str(bags["grasp_bottle-calibration"]),
                "--session",
                str(bags["grasp_bottle"]),
                "--mapping",
                str(mapping),
            ]
        )
        == 0
    )
    want = read_demonstration(tmp_path / "from_mcap.mcap")
    got = read_demonstration(tmp_path / "from_bag.mcap")
    assert len(got) == len(want) > 50
    np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.position, want.position, rtol=0, atol=1e-6)


def test_the_teach_command_refuses_a_mapping_without_the_teaching_objects(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hal.teleop.cli import main as teleop

    mapping = tmp_path / "vrpn.yaml"
    mapping.write_text("version: 1\nsource: ros2_bag\nobjects:\n  body: {topic: /b}\n")
    args = ["teach", "--out", str(tmp_path / "d.mcap"), "--mapping", str(mapping)]
    assert teleop([*args, "--calibration", "c", "--session", "s"]) == 2
    assert "teaching needs body, elbow_left" in capsys.readouterr().err
    assert not (tmp_path / "d.mcap").exists()
