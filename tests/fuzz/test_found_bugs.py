"""The bugs the fuzzers found, one pinned example each (the fix keeps the documented error).

Before the fixes each of these raised something else (a ``yaml.ReaderError``, a
``RecursionError``, a ``ValueError``, a ``CommandError`` or ``TaskRuntimeError`` traceback
out of ``run-task --validate``, a ``UnicodeDecodeError``, a ``json.JSONDecodeError``, an
``IndexError``), or silently accepted a file the rest of the code cannot use (an infinite
frame rate, a NaN in a demonstration, frame numbers that wrote rows in the wrong place).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from hal.demonstration import read_demonstration, write_demonstration
from hal.exceptions import DemonstrationError, MocapError
from hal.mocap import read_session, write_session_mcap, write_vicon_csv
from hal.mocap.session import MocapSession
from orchestrator.cli.run_task import main
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file

from .strategies import POUR, small_demo, small_session, write_mcap_records


@pytest.fixture
def pour(tmp_path: Path) -> Path:
    for skill in ("grasp_bottle", "reach_glass", "pour"):
        (tmp_path / "demos" / skill).mkdir(parents=True)
        (tmp_path / "demos" / skill / "d.mcap").write_bytes(b"")
    path = tmp_path / "pour.yaml"
    path.write_text(yaml.safe_dump(POUR))
    return path


# -- task files ----------------------------------------------------------------------------
def test_an_unprintable_character_is_a_task_file_error_with_its_line(tmp_path: Path) -> None:
    path = tmp_path / "t.yaml"
    path.write_bytes(b"version: 1\nname: \x00pour\n")
    with pytest.raises(TaskFileError, match=r"t\.yaml:2: character 0x0000 is not allowed"):
        load_task_file(path)


@pytest.mark.parametrize(
    "text",
    ["deep: " + "[" * 5000 + "]" * 5000, "deep: " + "{a: " * 300],
    ids=["5000_lists", "300_maps"],
)
def test_deep_nesting_is_refused_with_its_line(tmp_path: Path, text: str) -> None:
    path = tmp_path / "t.yaml"
    path.write_text("version: 1\n" + text + "\n")
    with pytest.raises(TaskFileError, match=r"t\.yaml:2: .*nested more than 100 levels"):
        load_task_file(path)


def test_aliases_nested_in_aliases_are_refused(tmp_path: Path) -> None:
    lines = ["a0: &a0 " + "[" * 90 + "1" + "]" * 90]
    lines += [f"a{i}: &a{i} " + "[" * 90 + f"*a{i - 1}" + "]" * 90 for i in range(1, 5)]
    path = tmp_path / "t.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TaskFileError, match=r"nested more than 100 levels deep \(after aliases\)"):
        load_task_file(path)


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("states.grasp_bottle.goal.offset=[.nan, 0, 0]", "states.grasp_bottle.goal.offset.0"),
        ("states.grasp_bottle.goal.rotate={axis: x, deg: .inf}", "rotate.0.deg"),
        ("scene.objects.bottle.xy=[.nan, 0]", "scene.objects.bottle.xy.0"),
        ("states.pour.timeout=.inf", "states.pour.timeout"),
    ],
)
def test_nan_and_inf_are_invalid_input_not_a_traceback(
    pour: Path, override: str, field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(pour), "--validate", "--set", override]) == 2
    err = capsys.readouterr().err
    assert f"{field}: Input should be a finite number" in err
    assert "Traceback" not in err


def test_initial_joints_outside_the_limits_are_a_task_file_error(
    pour: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(TaskFileError, match=r"field robot: .*outside the joint limits"):
        load_task_file(pour, ["robot.initial.left=[9, 0, 0, 0, 0, 0, 0]"])
    assert main([str(pour), "--validate", "--set", "robot.initial.left=[9, 0, 0, 0, 0, 0, 0]"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_a_goal_outside_the_workspace_prints_plain_numbers(pour: Path) -> None:
    with pytest.raises(TaskFileError, match=r"\(min \[0\.25, -0\.95, -0\.3\], max \[1\.2,"):
        load_task_file(pour, ["scene.objects.bottle.xy=[1.3, 0.0]"])


def test_an_override_of_a_list_item_by_name_is_a_task_file_error(pour: Path) -> None:
    with pytest.raises(TaskFileError, match=r"--set states\.pour\.checks\.x: expected a list"):
        load_task_file(pour, ["states.pour.checks.x=1"])


# -- mocap sessions ------------------------------------------------------------------------
def _mcap_meta(tmp_path: Path, **meta: str) -> Path:
    rows = [{"frame": k, "pose": [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0]} for k in range(3)]
    path = tmp_path / "s.mcap"
    path.write_bytes(write_mcap_records({"body": rows}, {"rate_hz": "100", **meta}))
    return path


@pytest.mark.parametrize(
    ("meta", "pattern"),
    [
        ({"rate_hz": "not json"}, r"metadata 'rate_hz': expected a JSON value"),
        ({"rate_hz": "null"}, r"metadata 'rate_hz': expected the frame rate in Hz, got None"),
        ({"rate_hz": "Infinity"}, r"frame rate must be positive and finite, got inf"),
        ({"operator": "{oops"}, r"metadata 'operator': expected a JSON value"),
    ],
)
def test_bad_mcap_metadata_is_a_mocap_error(
    tmp_path: Path, meta: dict[str, str], pattern: str
) -> None:
    with pytest.raises(MocapError, match=r"s\.mcap: " + pattern):
        read_session(_mcap_meta(tmp_path, **meta))


@pytest.mark.parametrize("frame", [-1, 10**12, 1.5, "3", True])
def test_a_bad_frame_number_is_a_mocap_error(tmp_path: Path, frame: object) -> None:
    rows = [{"frame": 0, "pose": [0, 0, 0, 0, 0, 0, 1.0]}, {"frame": frame, "pose": None}]
    path = tmp_path / "s.mcap"
    path.write_bytes(write_mcap_records({"body": rows}, {"rate_hz": "100"}))
    with pytest.raises(MocapError, match=r"object 'body': expected a frame number from 0 to"):
        read_session(path)


def test_a_partly_nan_row_is_a_dropout_and_survives_the_round_trip(tmp_path: Path) -> None:
    session = small_session(6)
    session.poses["body"][2, 0] = np.nan
    session = MocapSession("s", 100.0, session.poses)
    assert np.isnan(session.poses["body"][2]).all()
    back = read_session(write_session_mcap(tmp_path / "s.mcap", session))
    np.testing.assert_array_equal(back.poses["body"], session.poses["body"])


def test_an_infinite_pose_is_named_as_such(tmp_path: Path) -> None:
    poses = small_session(6).poses
    poses["body"][4, 1] = np.inf
    with pytest.raises(MocapError, match=r"s: object 'body': infinite value at frame 4"):
        MocapSession("s", 100.0, poses)


def _csv(tmp_path: Path) -> tuple[Path, list[str]]:
    path = write_vicon_csv(tmp_path / "s.csv", small_session(8))
    return path, path.read_text().splitlines()


def test_a_csv_that_is_not_utf8_is_a_mocap_error(tmp_path: Path) -> None:
    path, _ = _csv(tmp_path)
    path.write_bytes(path.read_bytes().replace(b"Frame", b"Fr\xffme"))
    with pytest.raises(MocapError, match=r"s\.csv: not UTF-8 text"):
        read_session(path)


def test_a_csv_with_a_byte_order_mark_reads(tmp_path: Path) -> None:
    path, lines = _csv(tmp_path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8-sig")
    assert len(read_session(path)) == 8


@pytest.mark.parametrize("frame", ["1", "0", "100000000"])
def test_csv_frame_numbers_must_increase(tmp_path: Path, frame: str) -> None:
    path, lines = _csv(tmp_path)
    row = lines[8].split(",")  # frame 4
    lines[8] = ",".join([frame, *row[1:]])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MocapError, match=rf"s\.csv: line 9: frame number {frame} after 3"):
        read_session(path)


def test_an_infinite_csv_cell_is_a_mocap_error(tmp_path: Path) -> None:
    path, lines = _csv(tmp_path)
    row = lines[6].split(",")
    row[5] = "inf"
    lines[6] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MocapError, match=r"s\.csv: line 7: object 'body': infinite value"):
        read_session(path)


# -- demonstrations ------------------------------------------------------------------------
def _rewrite(path: Path, topic: str, k: int, change: dict[str, object]) -> None:
    """Rewrite message ``k`` of ``topic`` with ``change`` applied (other records kept)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with path.open("rb") as f:
        reader = make_reader(f)
        records = [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages()]
    out = path.with_name("bad.mcap")
    with out.open("wb") as f:
        writer = Writer(f)
        writer.start()
        sid = writer.register_schema("x", "jsonschema", b"{}")
        ids: dict[str, int] = {}
        seen: dict[str, int] = {}
        for name, ns, data in records:
            ch = ids.setdefault(name, writer.register_channel(name, "json", sid))
            i = seen[name] = seen.get(name, -1) + 1
            if name == topic and i == k:
                data = json.dumps({**json.loads(data), **change}).encode()
            writer.add_message(ch, ns, data, ns)
        writer.finish()
    out.replace(path)


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"linear": [1.0, 2.0]}, r"field 'linear_velocity': expected rows of numbers"),
        ({"angular": ["a", "b", "c"]}, r"field 'angular_velocity': expected rows of numbers"),
        ({"linear": [float("nan"), 0.0, 0.0]}, r"field 'linear_velocity': NaN or inf at sample 3"),
    ],
)
def test_ragged_non_numeric_or_nan_demonstration_rows_are_refused(
    tmp_path: Path, change: dict[str, object], pattern: str
) -> None:
    path = write_demonstration(tmp_path / "d.mcap", small_demo(6))
    _rewrite(path, "/demo/ee_velocity", 3, change)
    with pytest.raises(DemonstrationError, match=r"d\.mcap: " + pattern):
        read_demonstration(path)


# -- teaching task files -------------------------------------------------------------------
TEACH = Path(__file__).resolve().parents[2] / "tasks" / "teach_grasp.yaml"


def test_an_unreadable_teaching_session_is_a_task_file_error_at_load(tmp_path: Path) -> None:
    # before: accepted at load; --validate then died with a TaskRuntimeError traceback
    (tmp_path / "junk.mcap").write_bytes(b"junk")
    with pytest.raises(
        TaskFileError, match=r"teach_grasp\.yaml:\d+: field robot\.mocap\.session: unusable mocap"
    ):
        load_task_file(TEACH, [f"robot.mocap.session={tmp_path / 'junk.mcap'}"])


@pytest.mark.parametrize(
    ("key", "value"), [("bottle", "abc"), ("start", [1, 2]), ("task", "dance"), ("time_scale", -1)]
)
def test_bad_scene_metadata_in_a_teaching_session_is_a_task_file_error(
    tmp_path: Path, key: str, value: object
) -> None:
    # before: a KeyError, ValueError or TypeError out of scene_from_metadata
    session = read_session(TEACH.parent / "sessions" / "grasp_bottle.mcap")
    session.metadata[key] = value
    path = write_session_mcap(tmp_path / "s.mcap", session)
    with pytest.raises(TaskFileError, match=rf"field robot: .*metadata '{key}'"):
        load_task_file(TEACH, [f"robot.mocap.session={path}"])


# before: _validate_goals looked the teaching task's sessions up in the working directory
def test_validate_of_the_shipped_teaching_task_from_another_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main([str(TEACH), "--validate"]) == 0
    assert "Traceback" not in capsys.readouterr().err
