"""The run log: readable by the mcap library and by an independent parser, crash-safe."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

from orchestrator.logging.log_reader import read_log
from orchestrator.logging.recover import recover_log
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

from .conftest import cli, cli_env
from .mcap_parser import parse_mcap

TOPICS = {
    "/task/transitions": "task.Transition",
    "/task/status": "task.Status",
    "/robot/joint_states": "baxter.JointState",
    "/robot/right/ee_pose": "foxglove.PoseInFrame",
    "/robot/left/ee_pose": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransforms",
    "/events": "foxglove.Log",
    "/world/objects": "world.Objects",
    "/world/liquid": "world.Liquid",
    "/robot/grippers": "baxter.Grippers",
}


@pytest.fixture(scope="module")
def log_file(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "pour.mcap"
    result, _ = run_task(load_task_file(pour_task), seed=3, log_path=path)
    assert result.success
    return path


def test_log_reads_back_in_the_mcap_reader_with_schemas_and_metadata(log_file: Path) -> None:
    with log_file.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == TOPICS
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name for a in reader.iter_attachments()}
        transitions = [
            json.loads(m.data) for _, ch, m in reader.iter_messages(topics=["/task/transitions"])
        ]
    assert json.loads(meta["run"]["seed"]) == 3
    assert json.loads(meta["run"]["task"]) == "pour"
    result = {k: json.loads(v) for k, v in meta["result"].items()}
    assert result["outcome"] == "done" and result["poured_ml"] > 100
    assert {"outcome", "poured_ml", "spilled_ml"} <= set(result)
    assert attachments == {
        "task/pour.yaml",
        "skills/grasp_bottle.json",
        "skills/reach_glass.json",
        "skills/pour.json",
    }
    assert [(t["source"], t["dest"]) for t in transitions] == [
        ("grasp_bottle", "reach_glass"),
        ("reach_glass", "pour"),
        ("pour", "done"),
    ]
    assert {
        "time",
        "trigger",
        "source",
        "dest",
        "outcome",
        "reason",
        "time_in_state",
        "goal",
    } <= set(transitions[0])


def test_log_reads_back_in_an_independent_parser(log_file: Path) -> None:
    parsed = parse_mcap(log_file.read_bytes())
    assert parsed.complete
    by_topic = Counter(parsed.channels[cid][0] for cid, _, _ in parsed.messages)
    with log_file.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert sum(by_topic.values()) == summary.statistics.message_count
    assert by_topic["/task/transitions"] == 3
    assert by_topic["/robot/joint_states"] == by_topic["/task/status"] > 500
    for _cid, _, data in parsed.messages:
        json.loads(data)  # every message is JSON
    tf = next(json.loads(d) for c, _, d in parsed.messages if parsed.channels[c][0] == "/tf")
    assert len(tf["transforms"]) > 40
    assert json.loads(parsed.metadata["result"]["outcome"]) == "done"
    assert parsed.attachments["task/pour.yaml"].startswith(b"#")


def test_recover_of_a_finished_log_loses_nothing(log_file: Path, tmp_path: Path) -> None:
    report = recover_log(log_file, tmp_path / "copy.mcap")
    assert report.complete
    assert read_log(tmp_path / "copy.mcap").counts() == read_log(log_file).counts()


def test_a_truncated_log_is_recovered_up_to_the_damage(log_file: Path, tmp_path: Path) -> None:
    data = log_file.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    report = recover_log(cut, tmp_path / "fixed.mcap")
    assert not report.complete
    fixed = parse_mcap((tmp_path / "fixed.mcap").read_bytes())
    assert fixed.complete and 0 < len(fixed.messages) == report.messages


def _start(pour_task: Path, log: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*cli("run_task"), str(pour_task), "--log", str(log), "--realtime", "--quiet"],
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_log(log: Path, seconds: float) -> None:
    deadline = time.monotonic() + 20.0
    while not (log.exists() and log.stat().st_size > 0) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(seconds)


def test_sigkill_leaves_everything_but_the_last_second(pour_task: Path, tmp_path: Path) -> None:
    log = tmp_path / "killed.mcap"
    proc = _start(pour_task, log)
    _wait_for_log(log, 3.0)
    proc.kill()
    proc.communicate(timeout=10)
    run = read_log(log)
    assert not run.complete
    times = [m.t for m in run.topic("/task/status")]
    assert times and max(times) >= 3.0 - 1.0 - 0.5  # realtime: at most ~1 s lost
    assert run.transitions[0]["source"] == "grasp_bottle"  # flushed at the transition
    report = recover_log(log, tmp_path / "fixed.mcap")
    assert not report.complete


def test_ctrl_c_finishes_a_valid_log_with_a_named_outcome(pour_task: Path, tmp_path: Path) -> None:
    log = tmp_path / "interrupted.mcap"
    proc = _start(pour_task, log)
    _wait_for_log(log, 1.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    parsed = parse_mcap(log.read_bytes())
    assert parsed.complete
    run = read_log(log)
    assert run.result["outcome"] == "failed"
    assert run.transitions[-1]["trigger"] == "interrupted"
    assert "SIGINT" in run.transitions[-1]["reason"]
