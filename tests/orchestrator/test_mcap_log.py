"""The run log: readable by the mcap library and by an independent parser, crash-safe."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from hal.events import Event, EventKind
from orchestrator.control_loop import ControlLoop
from orchestrator.logging import mcap_logger
from orchestrator.logging.log_batch import LogWriterError
from orchestrator.logging.log_reader import read_log
from orchestrator.logging.mcap_logger import McapLogger
from orchestrator.logging.recover import recover_log
from orchestrator.logging.writer_process import ProcessWriter
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task
from orchestrator.skill_runner import train_runners
from orchestrator.world_setup import build_robot

from .conftest import cli, cli_env
from .mcap_parser import parse_mcap

TOPICS = {
    "/robot_description": "std_msgs/msg/String",
    "/tf_static": "foxglove.FrameTransforms",
    "/tf": "foxglove.FrameTransforms",
    "/task/transitions": "task.Transition",
    "/task/status": "task.Status",
    "/robot/joint_states": "foxglove.JointStates",
    "/robot/joint_commands": "foxglove.JointStates",
    "/robot/right/ee_pose": "foxglove.PoseInFrame",
    "/robot/left/ee_pose": "foxglove.PoseInFrame",
    "/scene": "foxglove.SceneUpdate",
    "/world/tf": "foxglove.FrameTransforms",
    "/events": "foxglove.Log",
    "/world/objects": "world.Objects",
    "/world/liquid": "world.Liquid",
    "/robot/grippers": "robot.Grippers",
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
    assert meta["run"]["seed"] == "3"
    assert meta["run"]["task"] == "pour"  # strings as they are, the rest as JSON
    assert meta["result"]["outcome"] == "done" and meta["result"]["success"] == "true"
    result = read_log(log_file).result
    assert result["outcome"] == "done" and result["poured_ml"] > 100
    assert {"outcome", "checks", "poured_ml", "spilled_ml"} <= set(result)
    assert [(c["state"], c["check"], c["passed"]) for c in result["checks"]] == [
        ("grasp_bottle", "holding", True),
        ("pour", "poured", True),
        ("pour", "spilled", True),
    ]
    assert attachments == {
        "robot/sim_baxter.urdf",
        "task/pour.yaml",
        "task/scenes/pour.yaml",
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
    static = [json.loads(d) for c, _, d in parsed.messages if parsed.channels[c][0] == "/tf_static"]
    assert len(static) == 1 and len(static[0]["transforms"]) + len(tf["transforms"]) == 56
    assert parsed.metadata["result"]["outcome"] == "done"
    assert parsed.compressions and set(parsed.compressions) == {"zstd"}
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
    assert proc.returncode == 130, err  # 128 + SIGINT
    assert "Traceback" not in err
    parsed = parse_mcap(log.read_bytes())
    assert parsed.complete
    run = read_log(log)
    assert run.result["outcome"] == "failed"
    assert run.transitions[-1]["trigger"] == "interrupted"
    assert "SIGINT" in run.transitions[-1]["reason"]


# -- the writer process ----------------------------------------------------------------------
def _run_with_writer(
    task: Path, path: Path, writer: str, seed: int, compression: str = ""
) -> McapLogger:
    loaded = load_task_file(task)
    loop = ControlLoop(loaded, build_robot(loaded, seed), train_runners(loaded))
    info = {"task": loaded.task.name, "seed": seed}
    logger = McapLogger.from_task(path, loop, info, loaded.task.logging, compression, writer=writer)
    logger.attach("task/pour.yaml", "application/yaml", loaded.text.encode())
    logger.close(loop.run())
    return logger


def _everything(path: Path) -> tuple[list[tuple[object, ...]], dict[str, dict[str, str]], Any]:
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        messages: list[tuple[object, ...]] = [
            (
                ch.topic,
                s.name if s else None,
                ch.message_encoding,
                m.log_time,
                m.publish_time,
                m.data,
            )
            for s, ch, m in reader.iter_messages(log_time_order=False)
        ]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = [(a.name, a.log_time, a.data) for a in reader.iter_attachments()]
    return messages, meta, (attachments, summary.statistics.channel_message_counts)


def test_the_writer_process_logs_exactly_the_messages_of_the_inline_writer(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_000_000_000)  # one offset
    inline = _run_with_writer(pour_task, tmp_path / "inline.mcap", "inline", seed=5)
    process = _run_with_writer(pour_task, tmp_path / "process.mcap", "process", seed=5)
    assert (inline.writer_kind, process.writer_kind) == ("inline", "process")
    a_msgs, a_meta, a_rest = _everything(tmp_path / "inline.mcap")
    b_msgs, b_meta, b_rest = _everything(tmp_path / "process.mcap")
    assert len(a_msgs) > 3000 and {m[0] for m in a_msgs} == set(TOPICS)
    assert a_msgs == b_msgs  # topics, schemas, encodings, log/publish times, bytes, order
    assert a_rest == b_rest  # attachments, message counts per channel
    assert a_meta["run"] == b_meta["run"]
    a_res, b_res = dict(a_meta["result"]), dict(b_meta["result"])
    assert a_res.pop("wall_s") and b_res.pop("wall_s")
    assert a_res == b_res


@pytest.mark.parametrize(("compression", "writer"), [("zstd", "process"), ("lz4", "inline")])
def test_compressed_logs_read_back_in_the_mcap_reader_with_the_same_messages(
    pour_task: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    compression: str,
    writer: str,
) -> None:
    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_000_000_000)
    plain, packed = tmp_path / "plain.mcap", tmp_path / f"{compression}.mcap"
    _run_with_writer(pour_task, plain, writer, seed=2)
    _run_with_writer(pour_task, packed, writer, seed=2, compression=compression)
    with packed.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.chunk_indexes
    assert {c.compression for c in summary.chunk_indexes} == {compression}
    assert packed.stat().st_size < plain.stat().st_size / 3
    assert _everything(packed)[0] == _everything(plain)[0]
    assert read_log(packed).counts() == read_log(plain).counts()  # streamed too
    parsed = parse_mcap(packed.read_bytes())
    assert parsed.complete and set(parsed.compressions) == {compression}
    assert parsed.messages == parse_mcap(plain.read_bytes()).messages


def test_an_unknown_compression_is_refused_before_anything_is_written(
    pour_task: Path, tmp_path: Path
) -> None:
    loaded = load_task_file(pour_task)
    loop = ControlLoop(loaded, build_robot(loaded), train_runners(loaded))
    with pytest.raises(ValueError, match="unknown compression 'gzip'; valid: '', 'lz4', 'zstd'"):
        McapLogger(tmp_path / "x.mcap", loop, {}, compression="gzip", writer="process")
    assert not (tmp_path / "x.mcap").exists()


def test_the_log_holds_the_snapshots_numbers(log_file: Path) -> None:
    run = read_log(log_file)
    status = run.topic("/task/status")
    assert {m.data["state"] for m in status} == {"grasp_bottle", "reach_glass", "pour"}
    assert {tuple(m.data["arms"]) for m in status} == {("right",)}
    assert all(len(m.data["goal"]) == 7 for m in status if m.data["phase"] == "move")
    moving = [m for m in status if m.data["reference"] is not None]
    assert moving and all(len(m.data["reference"]) == 7 for m in moving)
    joints = run.topic("/robot/joint_states")
    names = [j["name"] for j in joints[0].data["joints"]]
    assert len(names) == 14 and names[0].startswith("left_") and names[7].startswith("right_")
    sent = run.topic("/robot/joint_commands")
    assert [j["name"] for j in sent[0].data["joints"]] == names
    commands = np.array([[j["velocity"] for j in m.data["joints"]] for m in sent])
    assert not commands[:, :7].any()  # the left arm is never moved by a state
    assert np.abs(commands[:, 7:]).max() > 0.05
    objects = run.topic("/world/objects")
    assert set(objects[0].data["objects"]) == {"table", "bottle", "glass"}
    last = objects[-1].data["objects"]
    assert (last["bottle"]["held_by"], last["glass"]["held_by"], last["table"]["held_by"]) == (
        ["right"],
        ["left"],
        [],
    )
    assert all(len(o["pose"]) == 7 for o in last.values())
    liquid = run.topic("/world/liquid")
    first, end = liquid[0].data, liquid[-1].data
    assert first["liquid_ml"] == {"bottle": 200.0, "glass": 0.0}
    assert set(end["figures"]) == {"spilled_ml", "liquid_ml"} and end["figures"]["liquid_ml"] == 200
    assert end["liquid_ml"]["glass"] == pytest.approx(run.result["poured_ml"], abs=1.0)
    grasp = [m.data for m in run.topic("/events") if m.data["message"].startswith("[grasp]")]
    assert grasp == [
        {
            "timestamp": grasp[0]["timestamp"],
            "level": 2,
            "message": "[grasp] right gripper grasped bottle",
            "name": "right",
            "file": "",
            "line": 0,
            "data": {"object": "bottle"},
        }
    ]
    grippers = run.topic("/robot/grippers")[-1].data
    assert grippers["right"]["holding"] == "bottle" and grippers["left"]["holding"] == "glass"


def test_hal_events_of_each_step_are_logged_once_by_either_writer(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An event's free-form data (arrays, keys the batch format uses) comes out as JSON,
    the same from both writers; each step's events once, those before the log not at all."""
    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_000_000_000)
    data = {"q": np.array([0.5, -1.0]), "n": np.int64(3), "odd": {"$b": [0, 1]}}
    events = []
    for writer in ("inline", "process"):
        loaded = load_task_file(pour_task)
        robot = build_robot(loaded)
        robot.events.emit(Event(0.0, EventKind.GRIPPER, "left", "before the log", {}))
        loop = ControlLoop(loaded, robot, train_runners(loaded))
        robot.step()  # its events are in the loop's next snapshot, not the log's
        loop.snapshot = robot.snapshot()
        path = tmp_path / f"{writer}.mcap"
        logger = McapLogger(path, loop, {}, writer=writer)
        for tick in range(30):
            if tick == 10:
                robot.events.emit(Event(loop.snapshot.time, EventKind.GRIPPER, "left", "x", data))
            loop.tick()
        logger.close(loop.result())
        events.append([(m.log_time, m.data) for m in read_log(path).topic("/events")])
    assert events[0] == events[1]
    logged = [d for _, d in events[0] if d["message"] == "[gripper] x"]
    assert [d["data"] for d in logged] == [{"q": [0.5, -1.0], "n": 3, "odd": {"$b": [0, 1]}}]
    assert not any(d["message"] == "[gripper] before the log" for _, d in events[0])


def test_a_scene_without_containers_logs_its_objects_and_no_liquid(
    pour_task: Path, tmp_path: Path
) -> None:
    loaded = load_task_file(pour_task, ["scene.plugins=[]", "states.pour.checks=[]"])
    loop = ControlLoop(loaded, build_robot(loaded), train_runners(loaded))
    path = tmp_path / "dry.mcap"
    logger = McapLogger.from_task(path, loop, {"task": "pour"}, loaded.task.logging)
    logger.close(loop.run(max_time=2.0))
    run = read_log(path)
    assert "/world/liquid" not in run.counts()
    assert set(run.topic("/world/objects")[0].data["objects"]) == {"table", "bottle", "glass"}
    assert "poured_ml" not in run.result and run.result["checks"] == []


def test_run_task_logs_through_a_writer_process_that_is_gone_afterwards(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    writers: list[ProcessWriter] = []

    class Recorded(ProcessWriter):
        def __init__(self, *args: Any) -> None:
            super().__init__(*args)
            writers.append(self)

    monkeypatch.setattr(mcap_logger, "ProcessWriter", Recorded)
    result, path = run_task(load_task_file(pour_task), seed=1, log_path=tmp_path / "r.mcap")
    assert len(writers) == 1
    assert not writers[0].process.is_alive() and writers[0].process.exitcode == 0
    assert multiprocessing.active_children() == []
    assert path is not None and read_log(path).result["outcome"] == result.outcome


def _process_log_after(
    pour_task: Path, log: Path, ticks: int
) -> tuple[ControlLoop, McapLogger, ProcessWriter]:
    """The pour job's loop after ``ticks`` ticks logged by a writer process, flushed."""
    loaded = load_task_file(pour_task)
    loop = ControlLoop(loaded, build_robot(loaded), train_runners(loaded))
    logger = McapLogger(log, loop, {"task": "pour"}, writer="process")
    assert isinstance(logger.writer, ProcessWriter)
    for _ in range(ticks):
        loop.tick()
    logger.flush()  # everything sent
    return loop, logger, logger.writer


def test_a_writer_whose_control_process_vanishes_keeps_what_it_received(
    pour_task: Path, tmp_path: Path
) -> None:
    log = tmp_path / "orphaned.mcap"
    _, _, writer = _process_log_after(pour_task, log, 150)
    writer.conn.close()  # as when the control process dies: the pipe ends
    writer.process.join(10.0)
    assert writer.process.exitcode == 0
    run = read_log(log)
    assert not run.complete and "result" not in run.metadata
    assert len(run.topic("/robot/joint_states")) == 150
    assert not recover_log(log, tmp_path / "fixed.mcap").complete


def test_a_killed_writer_process_is_reported_when_the_log_closes(
    pour_task: Path, tmp_path: Path
) -> None:
    log = tmp_path / "killed.mcap"
    loop, logger, writer = _process_log_after(pour_task, log, 120)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not read_log(log).topic("/robot/joint_states"):
        time.sleep(0.01)  # until the chunk is out
    process = writer.process
    assert process.pid is not None
    os.kill(process.pid, signal.SIGKILL)  # the writer dies; the control loop goes on
    process.join(10.0)
    # reported from its exit status, not waited out ("did not finish the file in N s")
    with pytest.raises(LogWriterError, match=r"died \(signal 9, SIGKILL\) before the file was"):
        logger.close(loop.result())
    assert len(read_log(log).topic("/robot/joint_states")) > 0  # what it wrote is kept


def test_the_writer_process_falls_back_to_inline_when_threads_run(
    pour_task: Path, tmp_path: Path
) -> None:
    loaded = load_task_file(pour_task)
    loop = ControlLoop(loaded, build_robot(loaded), train_runners(loaded))
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        logger = McapLogger(tmp_path / "t.mcap", loop, {"task": "pour"}, writer="process")
    finally:
        stop.set()
        other.join()
    assert logger.writer_kind == "inline"
    logger.close(loop.run())
    assert read_log(tmp_path / "t.mcap").result["outcome"] == "done"


def test_an_unknown_writer_is_refused(pour_task: Path, tmp_path: Path) -> None:
    loaded = load_task_file(pour_task)
    loop = ControlLoop(loaded, build_robot(loaded), train_runners(loaded))
    with pytest.raises(ValueError, match="unknown log writer 'thread'; valid: 'inline', 'process'"):
        McapLogger(tmp_path / "x.mcap", loop, {}, writer="thread")


def test_ctrl_c_on_the_terminal_group_spares_the_writer_process(
    pour_task: Path, tmp_path: Path
) -> None:
    # a terminal's Ctrl-C goes to the whole process group, the writer process included
    log = tmp_path / "group.mcap"
    proc = subprocess.Popen(
        [*cli("run_task"), str(pour_task), "--log", str(log), "--realtime", "--quiet"],
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    _wait_for_log(log, 1.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err  # 128 + SIGINT
    assert "Traceback" not in err
    assert parse_mcap(log.read_bytes()).complete
    run = read_log(log)
    assert run.result["outcome"] == "failed"
    assert "SIGINT" in run.transitions[-1]["reason"]


def test_writer_pipe_batches_round_trip_bytes_arrays_and_every_float_bit() -> None:
    from orchestrator.logging.log_batch import decode_batch, encode_batch, escape

    records = np.array([0.1, -0.0, 1e-300, np.pi]).tobytes()
    placements = np.arange(32, dtype=np.float64).reshape(2, 4, 4) / 3.0
    items = [
        [0, 3, [0.1 + 0.2, float("nan"), np.int64(7), np.bool_(True), None]],
        [1, 4, [b"\x00\xffpose", "bottle", {"width": np.float64(0.0125)}]],
        [1, 5, [[2, 5], placements]],
    ]
    got_records, got = decode_batch(encode_batch(bytearray(records), items))
    assert got_records == records
    first = got[0][2]
    assert first[0] == 0.1 + 0.2 and np.isnan(first[1]) and first[2:] == [7, True, None]
    assert got[1][2] == [b"\x00\xffpose", "bottle", {"width": 0.0125}]
    assert got[2][2][0] == [2, 5]
    np.testing.assert_array_equal(got[2][2][1], placements)
    with pytest.raises(TypeError, match="cannot send set"):
        encode_batch(b"", [{1, 2}])
    # event data that happens to use the format's own keys comes back as it was sent
    odd = {"x": {"$b": 1}, "y": b"raw", "z": {"$d": [1]}, "w": [{"$a": 5, "shape": 2}]}
    assert decode_batch(encode_batch(b"", [[0, 3, escape(odd)]]))[1] == [[0, 3, odd]]
    assert escape(first) is first  # the framework's own items pass as they are
    # a reference outside the batch's raw bytes is refused, not read
    batch = encode_batch(b"", [[0, 3, [b"abc"]]])
    for bad in (b'"$b":[-3,2]', b'"$b":[0,99]', b'"$b":[0.5,1]'):
        with pytest.raises(ValueError, match="reference"):
            decode_batch(batch.replace(b'"$b":[0,3]', bad))
