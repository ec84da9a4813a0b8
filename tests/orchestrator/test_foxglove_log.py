"""The default log opens as it is in Foxglove: published schemas, the URDF and its links,
static and moving transforms, the scene, compressed chunks, plain metadata."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from collections import Counter, defaultdict
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from hal.pose import to_pose7_s
from hal.scene import SceneSpec
from hal.sim import SimBaxter
from orchestrator.logging.foxglove_layout import layout_for_task, layout_json
from orchestrator.logging.log_reader import read_log
from orchestrator.logging.messages import SCHEMAS
from orchestrator.logging.scene_view import SceneView, scene_objects
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

SCHEMA_DIR = Path(__file__).resolve().parents[2] / "orchestrator" / "logging" / "foxglove_schemas"


def _run(pour_task: Path, path: Path, *overrides: str) -> Path:
    result, _ = run_task(load_task_file(pour_task, list(overrides)), seed=3, log_path=path)
    assert result.success
    return path


@pytest.fixture(scope="module")
def log_file(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _run(pour_task, tmp_path_factory.mktemp("foxglove") / "pour.mcap")


def _messages(path: Path) -> dict[str, list[tuple[int, dict]]]:
    out: dict[str, list[tuple[int, dict]]] = defaultdict(list)
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            out[channel.topic].append((message.log_time, json.loads(message.data)))
    return out


def test_every_foxglove_message_validates_against_the_published_schema(log_file: Path) -> None:
    validators = {}
    counts: Counter[str] = Counter()
    with log_file.open("rb") as f:
        for schema, _, message in make_reader(f).iter_messages():
            if not schema.name.startswith("foxglove."):
                continue
            published = json.loads((SCHEMA_DIR / f"{schema.name[9:]}.json").read_text())
            assert json.loads(schema.data) == published  # the log embeds Foxglove's own
            if schema.name not in validators:
                jsonschema.Draft7Validator.check_schema(published)
                validators[schema.name] = jsonschema.Draft7Validator(published)
            validators[schema.name].validate(json.loads(message.data))
            counts[schema.name] += 1
    assert set(counts) == {
        "foxglove.FrameTransforms",
        "foxglove.JointStates",
        "foxglove.PoseInFrame",
        "foxglove.SceneUpdate",
        "foxglove.Log",
    }


def test_a_broken_message_fails_the_published_schema() -> None:
    """The validation above can fail: a joint without a name, a transform without a
    rotation."""
    joints = jsonschema.Draft7Validator(SCHEMAS["foxglove.JointStates"])
    good = {"timestamp": {"sec": 1, "nsec": 2}, "joints": [{"name": "a", "position": 0.1}]}
    joints.validate(good)
    with pytest.raises(jsonschema.ValidationError, match="'name' is a required property"):
        joints.validate({**good, "joints": [{"position": 0.1}]})
    frames = jsonschema.Draft7Validator(SCHEMAS["foxglove.FrameTransforms"])
    with pytest.raises(jsonschema.ValidationError, match="'rotation' is a required property"):
        frames.validate(
            {
                "transforms": [
                    {
                        "timestamp": {"sec": 0, "nsec": 0},
                        "parent_frame_id": "a",
                        "child_frame_id": "b",
                        "translation": {"x": 0, "y": 0, "z": 0},
                    }
                ]
            }
        )


def test_the_urdf_is_attached_and_published_and_names_every_link_on_tf(log_file: Path) -> None:
    run = read_log(log_file)
    urdf = run.attachments["robot/sim_baxter.urdf"].decode()
    described = run.topic("/robot_description")
    assert len(described) == 1 and described[0].data == {"data": urdf}
    links = {link.get("name") for link in ET.fromstring(urdf).iter("link")}
    frames: set[str] = set()
    for topic in ("/tf", "/tf_static"):
        for m in run.topic(topic):
            for t in m.data["transforms"]:
                frames |= {t["parent_frame_id"], t["child_frame_id"]}
    assert len(frames) > 50 and frames <= links
    static = run.topic("/tf_static")
    assert len(static) == 1 and static[0].log_time == described[0].log_time
    moving = {t["child_frame_id"] for m in run.topic("/tf") for t in m.data["transforms"]}
    fixed = {t["child_frame_id"] for t in static[0].data["transforms"]}
    assert not moving & fixed and {"right_wrist", "left_wrist", "head"} <= moving
    # the meshes the URDF names are package:// URIs this machine resolves
    robot = SimBaxter()
    files = robot.model_files()
    uris = {m.get("filename") for m in ET.fromstring(urdf).iter("mesh")}
    assert uris and uris == set(files.assets) and all(p.is_file() for p in files.assets.values())
    for uri, path in files.assets.items():
        rest = uri.removeprefix("package://")
        assert any((Path(root) / rest) == path for root in files.package_paths)


def test_the_scene_draws_every_object_in_its_own_frame(log_file: Path) -> None:
    msgs = _messages(log_file)
    first = msgs["/scene"][0][1]
    shapes = {e["id"]: e for e in first["entities"] if "/" not in e["id"] and e["id"] != "goal"}
    assert set(shapes) == {"table", "bottle", "glass"}
    table = shapes["table"]
    assert table["frame_locked"] and table["frame_id"] == "table"
    assert table["cubes"][0]["size"] == {"x": 0.7, "y": 1.4, "z": 0.05}
    for name in ("bottle", "glass"):
        (cylinder,) = shapes[name]["cylinders"]
        assert cylinder["size"]["x"] == cylinder["size"]["y"] > 0.0
    # the object frames on /world/tf are the objects' poses on /world/objects
    objects = {t: m["objects"] for t, m in msgs["/world/objects"]}
    latest: dict[str, dict] = {}
    checked = 0
    for t, m in msgs["/world/tf"]:
        for tf in m["transforms"]:
            assert tf["parent_frame_id"] == "base"
            latest[tf["child_frame_id"]] = tf
        if t in objects:
            for name, obj in objects[t].items():
                tf = latest[name]
                got = [tf["translation"][k] for k in "xyz"] + [tf["rotation"][k] for k in "xyzw"]
                assert got == pytest.approx(obj["pose"], abs=2e-6)
                checked += 1
    assert checked > 100


def test_container_contents_follow_the_liquid_model(log_file: Path, pour_task: Path) -> None:
    msgs = _messages(log_file)
    shown: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for t, m in msgs["/scene"]:
        for e in m["entities"]:
            if e["id"].endswith("/content"):
                value = float(next(kv["value"] for kv in e["metadata"] if kv["key"] == "fraction"))
                shown[e["id"].removesuffix("/content")].append((t, value))
                assert bool(e["cylinders"]) == (value > 0.0)
    assert set(shown) == {"bottle", "glass"}
    objects = load_task_file(pour_task).task.scene.objects
    liquid = msgs["/world/liquid"]
    for name, fractions in shown.items():
        container = objects[name].container
        assert container is not None
        for at in (0, -1):  # the first and the last volume, over the capacity, to a step
            ml = liquid[at][1]["liquid_ml"][name]
            assert fractions[at][1] == pytest.approx(ml / container.capacity_ml, abs=0.006)
    assert shown["bottle"][0][1] > 0.5 and shown["glass"][0][1] == 0.0
    assert shown["glass"][-1][1] > 0.3  # the glass filled up during the pour


def test_the_goal_is_drawn_while_a_motion_has_one(log_file: Path) -> None:
    msgs = _messages(log_file)
    status = dict(msgs["/task/status"])
    goals = [(t, e) for t, m in msgs["/scene"] for e in m["entities"] if e["id"] == "goal"]
    assert len(goals) >= 3  # a goal per state at least
    for t, e in goals:
        goal = status[t]["goal"]
        assert goal is not None and e["frame_id"] == "base" and len(e["arrows"]) == 3
        first = e["arrows"][0]["pose"]["position"]
        assert [first[k] for k in "xyz"] == pytest.approx(goal[:3], abs=1e-6)
    assert len({json.dumps(e["arrows"]) for _, e in goals}) == len(goals)  # sent on change


def test_chunks_are_zstd_and_five_times_smaller_than_uncompressed(
    log_file: Path, pour_task: Path, tmp_path: Path
) -> None:
    plain = _run(pour_task, tmp_path / "plain.mcap", "logging.compression=none")

    def chunk_bytes(path: Path) -> tuple[set[str], int, int]:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        chunks = summary.chunk_indexes
        stored = sum(c.compressed_size for c in chunks)
        return {c.compression for c in chunks}, stored, sum(c.uncompressed_size for c in chunks)

    kinds, stored, raw = chunk_bytes(log_file)
    plain_kinds, plain_stored, plain_raw = chunk_bytes(plain)
    assert kinds == {"zstd"} and plain_kinds == {""}
    assert plain_raw == pytest.approx(raw, rel=0.01)  # the same messages
    assert plain_stored / stored >= 5.0
    assert read_log(plain).counts() == read_log(log_file).counts()


def test_metadata_values_are_plain_strings(log_file: Path) -> None:
    with log_file.open("rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["run"]["task"] == "pour" and meta["run"]["version"].count(".") == 2
    assert meta["result"]["outcome"] == "done"
    assert json.loads(meta["run"]["world"])["seed"] == 3  # structures stay JSON


def test_embedded_meshes_are_attached_under_their_uris(pour_task: Path, tmp_path: Path) -> None:
    path = _run(pour_task, tmp_path / "meshes.mcap", "logging.meshes=embed")
    run = read_log(path)
    files = SimBaxter().model_files()
    for uri, file in files.assets.items():
        assert run.attachments[uri] == file.read_bytes()


def _cube_stl(path: Path, half: float) -> None:
    c = [(x, y, z) for x in (-half, half) for y in (-half, half) for z in (-half, half)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1)]
    faces += [(2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    lines = ["solid cube"]
    for a, b, d in faces:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {x} {y} {z}" for x, y, z in (c[a], c[b], c[d])]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join([*lines, "endsolid cube"]) + "\n")


def test_a_mesh_object_is_sent_once_with_its_file(tmp_path: Path) -> None:
    _cube_stl(tmp_path / "crate.stl", 0.05)
    scene = SceneSpec.model_validate(
        {
            "objects": {
                "crate": {"shape": "mesh", "mesh": "crate.stl", "position": [0.9, 0.0, 0.1]},
                "ball": {"shape": "sphere", "radius": 0.03, "position": [0.9, 0.3, 0.1]},
                "base": {"shape": "box", "size": [0.1, 0.1, 0.1], "position": [1.2, 0, 0]},
            }
        }
    )
    robot = SimBaxter(scene=scene.draw(None, base_dir=tmp_path))
    objects = scene_objects(robot.world, robot.link_tree().names)
    view = SceneView(objects)
    first = json.loads(view.update(10, {}, None) or b"{}")
    by_id = {e["id"]: e for e in first["entities"]}
    (model,) = by_id["crate"]["models"]
    assert model["media_type"] == "model/stl"
    assert base64.b64decode(model["data"]) == (tmp_path / "crate.stl").read_bytes()
    assert by_id["ball"]["spheres"][0]["size"] == {"x": 0.06, "y": 0.06, "z": 0.06}
    assert by_id["base"]["frame_id"] == "scene/base"  # a robot link is called base
    jsonschema.validate(first, SCHEMAS["foxglove.SceneUpdate"])
    assert view.update(20, {}, None) is None  # nothing changed: nothing sent
    goal = (0.7, -0.1, 0.2, 0.0, 1.0, 0.0, 0.0)
    drawn = json.loads(view.update(21, {}, goal) or b"{}")
    assert [e["id"] for e in drawn["entities"]] == ["goal"] and not drawn["deletions"]
    assert view.update(22, {}, goal) is None
    gone = json.loads(view.update(23, {}, None) or b"{}")
    assert gone["entities"] == [] and gone["deletions"][0]["id"] == "goal"
    jsonschema.validate(gone, SCHEMAS["foxglove.SceneUpdate"])
    poses = {n: robot.world.pose(n) for n in robot.world.object_names}
    frames = json.loads(view.transforms(20, poses) or b"{}")["transforms"]
    assert [f["child_frame_id"] for f in frames] == ["crate", "ball", "scene/base"]
    assert view.transforms(30, poses) is None  # none moved
    moved = dict(poses)
    shifted = np.array(poses["ball"])
    shifted[2, 3] += 0.01
    moved["ball"] = shifted
    again = json.loads(view.transforms(40, moved) or b"{}")["transforms"]
    assert [f["child_frame_id"] for f in again] == ["ball"]
    assert again[0]["translation"]["z"] == pytest.approx(to_pose7_s(shifted)[2])
    everything = json.loads(view.transforms(2_000_000_040, moved) or b"{}")["transforms"]
    assert len(everything) == 3  # all of them once a second


def _values(node: object) -> list[str]:
    """Every message path (``value``, ``topicToRender``) and 3-D topic of a layout."""
    out: list[str] = []
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ("value", "topicToRender") and isinstance(value, str):
                out.append(value)
            elif key == "topics" and isinstance(value, dict):
                out += list(value)
            else:
                out += _values(value)
    elif isinstance(node, list):
        for item in node:
            out += _values(item)
    return out


def test_the_shipped_layout_is_generated_and_reads_what_the_log_has(log_file: Path) -> None:
    root = Path(__file__).resolve().parents[2]
    shipped = (root / "docs" / "foxglove_layout.json").read_text()
    assert shipped == layout_json(layout_for_task(root / "tasks" / "pour.yaml"))
    run = read_log(log_file)
    logged = set(run.counts())
    paths = _values(json.loads(shipped))
    kinds = {"joints": 0, "field": 0}
    for path in paths:
        topic, _, rest = path.partition(".")
        assert topic in logged, path
        if not rest:
            continue
        data = run.topic(topic)[-1].data
        match = re.fullmatch(r'joints\[:\]\{name=="([^"]+)"\}\.(\w+)', rest)
        if match:
            name, field = match.groups()
            joint = next(j for j in data["joints"] if j["name"] == name)
            assert field in joint, path
            kinds["joints"] += 1
        else:
            for key in rest.split("."):
                data = data[key]
            kinds["field"] += 1
    assert kinds["joints"] == 28 and kinds["field"] >= 5  # positions, commands; the rest


@pytest.fixture(scope="session")
def ts_reader(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """MCAP's official TypeScript reader (@mcap/core, from the npm registry) in a folder."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are needed for MCAP's TypeScript reader")
    folder = tmp_path_factory.mktemp("ts_reader")
    for name in ("package.json", "package-lock.json", "read_log.mjs"):
        shutil.copy(Path(__file__).with_name("js") / name, folder / name)
    subprocess.run(
        [npm, "ci", "--no-audit", "--no-fund", "--silent"],
        cwd=folder,
        check=True,
        timeout=600,
        capture_output=True,
    )
    return folder


def test_the_official_typescript_reader_reads_the_log(log_file: Path, ts_reader: Path) -> None:
    out = subprocess.run(
        ["node", str(ts_reader / "read_log.mjs"), str(log_file)],
        check=True,
        timeout=300,
        capture_output=True,
        text=True,
    )
    seen = json.loads(out.stdout)
    run = read_log(log_file)
    schemas = {m.topic: m.schema for m in run.messages}
    assert seen["compressions"] == ["zstd"]
    assert {t: (v["schema"], v["count"]) for t, v in seen["topics"].items()} == {
        t: (schemas[t], n) for t, n in run.counts().items()
    }
    assert sorted(seen["metadata"]) == ["result", "run"]
    assert set(seen["attachments"]) == set(run.attachments)
