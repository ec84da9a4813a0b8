"""The ROS 2 profile: a run log exported as a rosbag2 bag reads in two independent ROS 2
readers and reads back through ``read_log`` as the log it came from."""

from __future__ import annotations

import base64
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer

from orchestrator.cli import task_log
from orchestrator.logging.log_reader import LogError, RunLog, read_log
from orchestrator.logging.ros2 import export_ros2
from orchestrator.logging.ros2_mapping import ROS_TYPES

OFFSET = 1_700_000_000_000_000_000
STRING = "std_msgs/msg/String"
#: each topic of the source log: its schema there and its ROS 2 type in the bag
TOPICS = {
    "/robot_description": (STRING, STRING),
    "/tf_static": ("foxglove.FrameTransforms", "tf2_msgs/msg/TFMessage"),
    "/tf": ("foxglove.FrameTransforms", "tf2_msgs/msg/TFMessage"),
    "/robot/joint_states": ("foxglove.JointStates", "sensor_msgs/msg/JointState"),
    "/robot/joint_commands": ("foxglove.JointStates", "sensor_msgs/msg/JointState"),
    "/robot/right/ee_pose": ("foxglove.PoseInFrame", "geometry_msgs/msg/PoseStamped"),
    "/robot/left/ee_pose": ("foxglove.PoseInFrame", "geometry_msgs/msg/PoseStamped"),
    "/scene": ("foxglove.SceneUpdate", "visualization_msgs/msg/MarkerArray"),
    "/events": ("foxglove.Log", "rcl_interfaces/msg/Log"),
    "/task/transitions": ("task.Transition", STRING),
    "/task/status": ("task.Status", STRING),
    "/robot/grippers": ("robot.Grippers", STRING),
    "/world/objects": ("world.Objects", STRING),
    "/world/liquid": ("world.Liquid", STRING),
    "/lab/notes": ("lab.Notes", STRING),  # a topic the mapping does not know
}
JSON_TOPICS = [t for t, (schema, ros) in TOPICS.items() if ros == STRING and schema != STRING]
JOINTS = ["right_s0", "right_s1", "right_e0"]
RUN = {"task": "pour", "seed": "3", "argv": '["run-task", "pour.yaml"]'}
RESULT = {"outcome": "done", "success": "true", "poured_ml": "182.5"}
MESH = b"solid m\nendsolid m\n"


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(x: float, y: float, z: float, w: float = 1.0) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": w},
    }


def _color(r: float, g: float, b: float, a: float) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(ns: int, eid: str, frame: str, **prims: list[dict[str, Any]]) -> dict[str, Any]:
    kinds = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
    return {
        "timestamp": _stamp(ns),
        "frame_id": frame,
        "id": eid,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame != "base",
        "metadata": [{"key": "shape", "value": eid}],
        **{k: prims.get(k, []) for k in kinds},
    }


def _arrow(x: float) -> dict[str, Any]:
    return {
        "pose": _pose(x, 0.25, 0.125),
        "shaft_length": 0.056,
        "shaft_diameter": 0.006,
        "head_length": 0.024,
        "head_diameter": 0.014,
        "color": _color(1.0, 0.1, 0.1, 1.0),
    }


def _scene(k: int, ns: int) -> dict[str, Any]:
    """Shapes, then the goal and an empty content, fewer arrows, a deletion, a clear."""
    if k == 0:
        table = {"pose": _pose(0.0, 0.0, 0.0), "size": {"x": 0.8, "y": 1.2, "z": 0.05}}
        glass = {
            "pose": _pose(0.0, 0.0, 0.01),
            "size": {"x": 0.07, "y": 0.07, "z": 0.12},
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": _color(0.2, 0.6, 0.3, 0.9),
        }
        model = {
            "pose": _pose(0.1, 0.2, 0.3),
            "scale": {"x": 1.0, "y": 1.0, "z": 1.0},
            "color": _color(0.55, 0.55, 0.6, 1.0),
            "override_color": True,
            "url": "",
            "media_type": "model/stl",
            "data": base64.b64encode(MESH).decode(),
        }
        line = {
            "type": 0,
            "pose": _pose(0.0, 0.0, 0.0),
            "thickness": 0.01,
            "scale_invariant": False,
            "points": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.3, "y": 0.1, "z": 0.2}],
            "color": _color(0.1, 0.3, 1.0, 1.0),
            "colors": [],
            "indices": [],
        }
        text = {
            "pose": _pose(0.0, 0.0, 0.2),
            "billboard": True,
            "font_size": 0.05,
            "scale_invariant": False,
            "color": _color(1.0, 1.0, 1.0, 1.0),
            "text": "glass",
        }
        table["color"] = _color(0.8, 0.7, 0.6, 1.0)
        sphere = {**table, "size": {"x": 0.1, "y": 0.1, "z": 0.1}}
        entities = [
            _entity(ns, "table", "table", cubes=[table], spheres=[sphere]),
            _entity(ns, "glass", "glass", cylinders=[glass], lines=[line], texts=[text]),
            _entity(ns, "bottle", "bottle", models=[model]),
        ]
        return {"deletions": [], "entities": entities}
    if k == 1:
        goal = _entity(ns, "goal", "base", arrows=[_arrow(0.5), _arrow(0.6), _arrow(0.7)])
        return {"deletions": [], "entities": [goal, _entity(ns, "glass/content", "glass")]}
    if k == 2:
        return {"deletions": [], "entities": [_entity(ns, "goal", "base", arrows=[_arrow(0.4)])]}
    if k == 3:
        return {"deletions": [{"timestamp": _stamp(ns), "type": 0, "id": "goal"}], "entities": []}
    return {"deletions": [{"timestamp": _stamp(ns), "type": 1, "id": ""}], "entities": []}


def _message(topic: str, k: int, ns: int) -> dict[str, Any]:
    """Message ``k`` of ``topic`` in the default profile's JSON shape."""
    t = (ns - OFFSET) * 1e-9
    q = [0.1 * k + 0.123456789, -0.987654321 + k, 2.5e-7 * k]
    if topic == "/robot_description":
        return {"data": '<robot name="baxter"><link name="base"/></robot>'}
    if topic in ("/tf_static", "/tf"):
        frames = (
            [("base", "torso"), ("torso", "head")]
            if topic == "/tf_static"
            else [("torso", "right_upper_shoulder")]
        )
        return {
            "transforms": [
                {
                    "timestamp": _stamp(ns),
                    "parent_frame_id": parent,
                    "child_frame_id": child,
                    "translation": {"x": 0.0640272 + i, "y": -0.259027 * k, "z": 0.129626},
                    "rotation": {"x": 0.0, "y": 0.0, "z": -0.3826834, "w": 0.9238795},
                }
                for i, (parent, child) in enumerate(frames)
            ]
        }
    if topic == "/robot/joint_states":
        joints = [
            {"name": n, "position": q[i], "velocity": -q[i] / 3} for i, n in enumerate(JOINTS)
        ]
        return {"timestamp": _stamp(ns), "joints": joints}
    if topic == "/robot/joint_commands":
        return {
            "timestamp": _stamp(ns),
            "joints": [{"name": n, "velocity": 0.5 * q[i]} for i, n in enumerate(JOINTS)],
        }
    if topic.endswith("/ee_pose"):
        pose = _pose(0.6200681 + k, -0.449530, 0.120161 * k, 0.7071068)
        pose["orientation"]["y"] = 0.7071068
        return {"timestamp": _stamp(ns), "frame_id": "base", "pose": pose}
    if topic == "/scene":
        return _scene(k, ns)
    if topic == "/events":
        texts = [
            ("[gripper] right gripper opening", {"action": "open", "width": 0.09}),
            ("velocity clipped", {}),
            ('refused {"joint": "right_s0"}', {}),  # a text that ends with JSON itself
        ]
        text, data = texts[k % 3]
        return {
            "timestamp": _stamp(ns),
            "level": 2 + k,
            "message": text,
            "name": "right",
            "file": "hal/sim/sim_baxter.py",
            "line": 40 + k,
            "data": data,
        }
    if topic == "/task/transitions":
        return {
            "time": t,
            "trigger": "succeeded",
            "source": f"s{k}",
            "dest": f"s{k + 1}",
            "outcome": "succeeded",
            "reason": "goal reached",
            "time_in_state": 1.25,
            "goal": [0.6, -0.4, 0.1, 0.0, 0.0, 0.0, 1.0],
            "attempt": 1,
        }
    if topic == "/task/status":
        return {
            "t": t,
            "state": "grasp_bottle",
            "phase": "move",
            "arms": ["right"],
            "distance": 0.18623,
            "goal": None,
            "reference": [0.62, -0.45, 0.12, 0.7071, 0.0, 0.7071, 0.0],
        }
    if topic == "/robot/grippers":
        return {
            "t": t,
            "right": {"width": 0.09, "holding": None if k == 0 else "bottle", "moving": False},
        }
    if topic == "/world/objects":
        return {
            "t": t,
            "objects": {
                "bottle": {"pose": [0.667, -0.452, -0.09, 0.0, 0.0, 0.0, 1.0], "held_by": ["right"]}
            },
        }
    if topic == "/world/liquid":
        return {
            "t": t,
            "liquid_ml": {"bottle": 200.0 - k, "glass": float(k)},
            "figures": {"spilled_ml": 0.0},
        }
    return {"note": f"lab note {k}", "values": [1, 2.5, None]}


def _count(topic: str) -> int:
    return {"/robot_description": 1, "/tf_static": 1, "/scene": 5}.get(topic, 3)


def write_source_log(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """A default-profile log of every topic of :data:`TOPICS`; returns each topic's log
    times and JSON texts."""
    sent: dict[str, list[tuple[int, bytes]]] = {t: [] for t in TOPICS}
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        w.add_metadata("run", {**RUN, "time_offset_ns": str(OFFSET)})
        channels = {}
        for topic, (schema, _) in TOPICS.items():
            sid = w.register_schema(schema, "jsonschema", b'{"type": "object"}')
            channels[topic] = w.register_channel(topic, "json", sid)
        for k in range(5):
            for topic in TOPICS:
                if k < _count(topic):
                    ns = OFFSET + 10_000_000 * k + 7
                    data = json.dumps(_message(topic, k, ns)).encode()
                    w.add_message(channels[topic], ns, data, ns)
                    sent[topic].append((ns, data))
        w.add_attachment(OFFSET, OFFSET, "task/pour.yaml", "application/yaml", b"# pour\n")
        w.add_metadata("result", RESULT)
        w.finish()
    return sent


@pytest.fixture
def source(tmp_path: Path) -> tuple[Path, dict[str, list[tuple[int, bytes]]]]:
    path = tmp_path / "run.mcap"
    return path, write_source_log(path)


@pytest.fixture
def bag(source: tuple[Path, Any], tmp_path: Path) -> Path:
    return export_ros2(source[0], tmp_path / "bag")


# -- the two readers ---------------------------------------------------------------------
Messages = dict[str, tuple[str, list[tuple[int, Any]]]]


def read_with_rosbags(bag: Path) -> Messages:
    """topic -> (type, [(log time, message)]) through rosbags' rosbag2 reader and the
    Jazzy typestore."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    out: Messages = {}
    with Reader(bag) as reader:
        for c in reader.connections:
            out[c.topic] = (c.msgtype, [])
        for c, t, raw in reader.messages():
            out[c.topic][1].append((t, store.deserialize_cdr(raw, c.msgtype)))
    return out


def read_with_mcap_ros2(bag: Path) -> Messages:
    """The same through the mcap library and mcap_ros2's decoder (the bag's own
    definitions)."""
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = bag.glob("*.mcap")
    out: Messages = {}
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert schema is not None
            entry = out.setdefault(channel.topic, (schema.name, []))
            entry[1].append((message.log_time, decoded))
    return out


READERS = [
    pytest.param(read_with_rosbags, id="rosbags"),
    pytest.param(read_with_mcap_ros2, id="mcap_ros2"),
]


def _xyz(v: Any, keys: str = "xyz") -> list[float]:
    return [getattr(v, k) for k in keys]


@pytest.mark.parametrize("read", READERS)
def test_every_message_of_every_topic_deserialises_with_its_type_and_count(
    read: Callable[[Path], Messages], source: tuple[Path, Any], bag: Path
) -> None:
    sent = source[1]
    got = read(bag)
    assert {t: msgtype for t, (msgtype, _) in got.items()} == {t: r for t, (_, r) in TOPICS.items()}
    assert {t: len(m) for t, (_, m) in got.items()} == {t: len(m) for t, m in sent.items()}
    for topic, (_, messages) in got.items():
        assert [t for t, _ in messages] == [ns for ns, _ in sent[topic]]  # the log times


@pytest.mark.parametrize("read", READERS)
def test_values_survive_the_export(
    read: Callable[[Path], Messages], source: tuple[Path, Any], bag: Path
) -> None:
    sent = {t: [json.loads(d) for _, d in m] for t, m in source[1].items()}
    got = {t: [m for _, m in ms] for t, (_, ms) in read(bag).items()}
    for src, js in zip(sent["/robot/joint_states"], got["/robot/joint_states"]):
        assert list(js.name) == JOINTS
        assert list(js.position) == [j["position"] for j in src["joints"]]
        assert list(js.velocity) == [j["velocity"] for j in src["joints"]]
        assert len(js.effort) == 0
        assert (js.header.stamp.sec, js.header.stamp.nanosec) == tuple(src["timestamp"].values())
    for src, cmd in zip(sent["/robot/joint_commands"], got["/robot/joint_commands"]):
        assert len(cmd.position) == 0
        assert list(cmd.velocity) == [j["velocity"] for j in src["joints"]]
    for topic in ("/tf_static", "/tf"):
        for src, tf in zip(sent[topic], got[topic]):
            assert len(tf.transforms) == len(src["transforms"])
            for a, b in zip(src["transforms"], tf.transforms):
                assert (b.header.frame_id, b.child_frame_id) == (
                    a["parent_frame_id"],
                    a["child_frame_id"],
                )
                assert _xyz(b.transform.translation) == list(a["translation"].values())
                assert _xyz(b.transform.rotation, "xyzw") == list(a["rotation"].values())
    for src, ps in zip(sent["/robot/right/ee_pose"], got["/robot/right/ee_pose"]):
        assert ps.header.frame_id == "base"
        assert _xyz(ps.pose.position) == list(src["pose"]["position"].values())
        assert _xyz(ps.pose.orientation, "xyzw") == list(src["pose"]["orientation"].values())
    levels = [(m.level, m.msg, m.name, m.file, m.line) for m in got["/events"]]
    assert levels == [
        (
            20,
            '[gripper] right gripper opening {"action": "open", "width": 0.09}',
            "right",
            "hal/sim/sim_baxter.py",
            40,
        ),
        (30, "velocity clipped", "right", "hal/sim/sim_baxter.py", 41),
        (40, 'refused {"joint": "right_s0"} {}', "right", "hal/sim/sim_baxter.py", 42),
    ]
    texts = {t: [d.decode() for _, d in m] for t, m in source[1].items()}
    for topic in JSON_TOPICS:
        assert [m.data for m in got[topic]] == texts[topic]  # the JSON text, unchanged
    assert got["/robot_description"][0].data == sent["/robot_description"][0]["data"]


@pytest.mark.parametrize("read", READERS)
def test_the_scene_becomes_markers_one_per_primitive(
    read: Callable[[Path], Messages], bag: Path
) -> None:
    shapes, goal, fewer, deleted, cleared = [m for _, m in read(bag)["/scene"][1]]
    by_key = {(m.ns, m.id): m for m in shapes.markers}
    assert sorted(by_key) == [
        ("bottle", 0),
        ("glass", 0),
        ("glass", 1),
        ("glass", 2),
        ("table", 0),
        ("table", 1),
    ]
    cube, sphere = by_key["table", 0], by_key["table", 1]
    assert (cube.type, cube.action, cube.frame_locked) == (1, 0, True)
    assert cube.header.frame_id == "table"
    assert _xyz(cube.scale) == [0.8, 1.2, 0.05] and sphere.type == 2
    assert _xyz(cube.color, "rgba") == pytest.approx([0.8, 0.7, 0.6, 1.0], abs=1e-7)
    assert (cube.lifetime.sec, cube.lifetime.nanosec) == (0, 0)  # forever
    assert json.loads(cube.text) == {"shape": "table"}  # the entity's metadata
    cylinder, line, text = by_key["glass", 0], by_key["glass", 1], by_key["glass", 2]
    assert (cylinder.type, line.type, text.type) == (3, 4, 9)
    assert _xyz(cylinder.scale) == [0.07, 0.07, 0.12]
    assert _xyz(cylinder.color, "rgba") == pytest.approx([0.2, 0.6, 0.3, 0.9], abs=1e-7)
    assert [_xyz(p) for p in line.points] == [[0.0, 0.0, 0.0], [0.3, 0.1, 0.2]]
    assert (text.text, text.scale.z) == ("glass", 0.05)
    mesh = by_key["bottle", 0]
    assert (mesh.type, mesh.mesh_resource, mesh.mesh_use_embedded_materials) == (10, "", False)
    assert bytes(mesh.mesh_file.data) == MESH and mesh.mesh_file.filename == "bottle_0.stl"
    arrows = [m for m in goal.markers if m.ns == "goal"]
    assert [(m.type, m.action, m.id) for m in arrows] == [(0, 0, 0), (0, 0, 1), (0, 0, 2)]
    assert _xyz(arrows[0].scale) == [0.006, 0.014, 0.024]  # shaft, head diameter; head length
    assert _xyz(arrows[0].points[1]) == pytest.approx([0.08, 0.0, 0.0], abs=1e-12)
    (empty,) = [m for m in goal.markers if m.ns == "glass/content"]
    assert (empty.action, empty.header.frame_id) == (2, "glass")  # an entity without shapes
    extra_arrows_go = [(0, 0), (1, 2), (2, 2)]
    assert [(m.id, m.action) for m in fewer.markers] == extra_arrows_go
    assert [(m.ns, m.id, m.action) for m in deleted.markers] == [("goal", 0, 2)]
    assert [m.action for m in cleared.markers] == [3]  # DELETEALL


def test_the_bag_is_a_ros2_mcap_with_the_logs_metadata_attachments_and_latched_qos(
    bag: Path,
) -> None:
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    with (bag / "bag_0.mcap").open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        channel_qos = {
            c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"])
            for c in summary.channels.values()
        }
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: (a.media_type, a.data) for a in reader.iter_attachments()}
    assert meta["run"] == {**RUN, "time_offset_ns": str(OFFSET)} and meta["result"] == RESULT
    assert "serialized_metadata" in meta["rosbag2"]
    assert meta["source_schemas"] == {t: schema for t, (schema, _) in TOPICS.items()}
    assert attachments == {"task/pour.yaml": ("application/yaml", b"# pour\n")}
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["relative_file_paths"] == ["bag_0.mcap"]
    assert (
        info["custom_data"]["run.task"] == "pour"
        and info["custom_data"]["result.outcome"] == "done"
    )
    assert info["message_count"] == sum(_count(t) for t in TOPICS)
    yaml_qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in info["topics_with_message_count"]
    }
    for qos in (yaml_qos, channel_qos):
        durability = {topic: profiles[0]["durability"] for topic, profiles in qos.items()}
        assert (
            durability.pop("/robot_description")
            == durability.pop("/tf_static")
            == "transient_local"
        )
        assert set(durability.values()) == {"volatile"}


def _same(a: Any, b: Any, where: str) -> None:
    """``a == b`` with floats to 1e-9."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert b == pytest.approx(a, abs=1e-9), where
    else:
        assert a == b, where


def assert_same_log(bag_log: RunLog, log: RunLog) -> None:
    assert bag_log.counts() == log.counts()
    assert bag_log.metadata == log.metadata and bag_log.attachments == log.attachments
    assert bag_log.complete and log.complete
    for topic in log.counts():
        for m, n in zip(log.topic(topic), bag_log.topic(topic)):
            assert (n.schema, n.log_time, n.t) == (
                m.schema,
                m.log_time,
                pytest.approx(m.t, abs=1e-9),
            )
            _same(m.data, n.data, f"{topic}@{m.log_time}")


def test_read_log_of_the_bag_gives_the_source_log_back(source: tuple[Path, Any], bag: Path) -> None:
    log = read_log(source[0])
    assert set(log.counts()) == set(TOPICS)
    assert_same_log(read_log(bag), log)
    assert_same_log(read_log(bag / "bag_0.mcap"), log)  # its MCAP file alone
    assert read_log(bag).transitions == log.transitions


def test_a_cut_bag_file_reads_up_to_the_damage(bag: Path, tmp_path: Path) -> None:
    data = (bag / "bag_0.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 40])  # the summary and footer gone
    log = read_log(cut)
    assert not log.complete and log.counts()["/robot/joint_states"] == 3


def test_export_of_chosen_topics_into_an_empty_folder(
    source: tuple[Path, Any], tmp_path: Path
) -> None:
    out = tmp_path / "empty"
    out.mkdir()
    export_ros2(source[0], out, ["/tf_static", "/events"])
    assert set(read_log(out).counts()) == {"/tf_static", "/events"}
    with pytest.raises(LogError, match=r"run.mcap: no topic '/nope' \(topics: /events, "):
        export_ros2(source[0], tmp_path / "other", ["/nope"])
    assert not (tmp_path / "other").exists()


def test_export_refuses_a_folder_that_is_not_empty_and_a_bag(
    source: tuple[Path, Any], bag: Path
) -> None:
    with pytest.raises(
        LogError, match=r"bag: the folder exists and is not empty; choose a new or empty one"
    ):
        export_ros2(source[0], bag)
    with pytest.raises(LogError, match=r"bag_0.mcap: already a ROS 2 bag \(MCAP profile 'ros2'\)"):
        export_ros2(bag / "bag_0.mcap", bag.parent / "again")


def test_a_message_that_does_not_fit_its_schema_fails_the_export_and_leaves_no_bag(
    tmp_path: Path,
) -> None:
    log = tmp_path / "bad.mcap"
    with log.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        sid = w.register_schema("foxglove.JointStates", "jsonschema", b"{}")
        cid = w.register_channel("/robot/joint_states", "json", sid)
        w.add_message(cid, 5, b'{"timestamp": {"sec": 0, "nsec": 5}}', 5)
        w.finish()
    with pytest.raises(
        LogError,
        match=r"bad.mcap: the foxglove.JointStates message on /robot/joint_states at log time 5 "
        r"does not make a sensor_msgs/msg/JointState \(KeyError: 'joints'\)",
    ):
        export_ros2(log, tmp_path / "bag")
    assert not (tmp_path / "bag").exists()


def test_cli_exports_a_bag_that_the_other_commands_read(
    source: tuple[Path, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli_bag"
    assert task_log.main(["export", str(source[0]), "--ros2", "-o", str(out)]) == 0
    assert (out / "metadata.yaml").is_file() and (out / "cli_bag_0.mcap").is_file()
    capsys.readouterr()
    assert task_log.main([str(out), "summary", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["task"] == "pour" and summary["result"]["outcome"] == "done"
    assert summary["topics"] == {t: _count(t) for t in sorted(TOPICS)}
    csv_path = tmp_path / "liquid.csv"
    assert (
        task_log.main(["export", str(out), "--topics", "/world/liquid", "-o", str(csv_path)]) == 0
    )
    assert (
        csv_path.read_text().splitlines()[0]
        == "t,liquid_ml.bottle,liquid_ml.glass,figures.spilled_ml"
    )


@pytest.mark.parametrize("bad", ["text", "missing", "not_empty"])
def test_cli_export_of_a_bad_log_or_folder_exits_2_with_one_line(
    bad: str, source: tuple[Path, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log, out = source[0], tmp_path / "out"
    if bad == "text":
        log = tmp_path / "notes.txt"
        log.write_text("not a log\n")
    elif bad == "missing":
        log = tmp_path / "none.mcap"
    else:
        out.mkdir()
        (out / "keep.txt").write_text("x")
    assert task_log.main(["export", str(log), "--ros2", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert str(out if bad == "not_empty" else log) in err
    assert "Traceback" not in err


def test_cli_export_without_topics_or_ros2_exits_2(
    source: tuple[Path, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert task_log.main(["export", str(source[0]), "-o", str(tmp_path / "x.csv")]) == 2
    assert "export needs --topics (or --ros2)" in capsys.readouterr().err


# -- a real run --------------------------------------------------------------------------
NEW_TOPICS = ("/robot_description", "/tf_static", "/robot/joint_commands", "/scene")


@pytest.fixture(scope="module")
def real_log(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from orchestrator.schema.loader import load_task_file
    from orchestrator.session import run_task

    path = tmp_path_factory.mktemp("ros2_real") / "pour.mcap"
    result, _ = run_task(load_task_file(pour_task), seed=3, log_path=path)
    assert result.success
    return path


def test_a_real_pour_log_exports_and_reads_back_in_both_readers(
    real_log: Path, tmp_path: Path
) -> None:
    log = read_log(real_log)
    assert set(NEW_TOPICS) <= set(log.counts())
    assert {m.schema for m in log.topic("/robot/joint_states")} == {"foxglove.JointStates"}
    bag = export_ros2(real_log, tmp_path / "pour_bag")
    schemas = {m.topic: m.schema for m in log.messages}
    types = {topic: ROS_TYPES.get(schema, STRING) for topic, schema in schemas.items()}
    for read in (read_with_rosbags, read_with_mcap_ros2):
        got = read(bag)
        assert {t: msgtype for t, (msgtype, _) in got.items()} == types
        assert {t: len(m) for t, (_, m) in got.items()} == dict(log.counts())
        first = got["/robot/joint_states"][1][0][1]
        src = log.topic("/robot/joint_states")[0].data
        assert list(first.position) == [j["position"] for j in src["joints"]]
    assert_same_log(read_log(bag), log)


def test_a_run_with_the_ros2_format_writes_the_bag_beside_its_log(
    pour_task: Path, tmp_path: Path
) -> None:
    from orchestrator.schema.loader import load_task_file
    from orchestrator.session import ros2_bag_path, run_task

    loaded = load_task_file(pour_task, ["logging.format=ros2", "states.pour.timeout=0.5"])
    log_path = tmp_path / "short.mcap"
    for _ in range(2):  # the second run replaces the first run's bag
        result, _ = run_task(loaded, seed=1, log_path=log_path)
        assert not result.success  # the pour times out: the bag still holds the run
        bag = ros2_bag_path(log_path)
        assert bag == tmp_path / "short_ros2" and (bag / "metadata.yaml").is_file()
        log = read_log(log_path)
        for read in (read_with_rosbags, read_with_mcap_ros2):
            got = read(bag)
            assert {t: len(m) for t, (_, m) in got.items()} == dict(log.counts())
        assert read_log(bag).result["outcome"] == log.result["outcome"] == result.outcome
