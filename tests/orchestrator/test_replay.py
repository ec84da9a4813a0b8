"""``run-task replay``: a logged run's world, seed, overrides and models, run again."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from orchestrator.replay import read_logged_run, replay
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

from .conftest import cli, cli_env

OVERRIDES = ["states.pour.timeout=19", "states.pour.dwell=2.5"]


def _robot_time(value: Any, offset: int) -> Any:
    """A message's content with every ``timestamp`` as ns from the run's start (durations,
    e.g. a lifetime, stay as they are)."""
    if isinstance(value, dict):
        return {
            k: v["sec"] * 10**9 + v["nsec"] - offset
            if k == "timestamp" and isinstance(v, dict)
            else _robot_time(v, offset)
            for k, v in value.items()
        }
    if isinstance(value, list):
        return [_robot_time(v, offset) for v in value]
    return value


def _messages(log: Path) -> tuple[list[tuple[str, int, int, Any]], dict[str, dict[str, str]]]:
    with log.open("rb") as stream:
        reader = make_reader(stream)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    offset = int(meta["run"]["time_offset_ns"])
    out = []
    with log.open("rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            content = json.loads(message.data)
            out.append(
                (
                    channel.topic,
                    message.log_time - offset,
                    message.publish_time - offset,
                    _robot_time(content, offset),
                )
            )
    return out, meta


@pytest.fixture(scope="module")
def logged(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A logged run of the pour task in a drawn world, with overrides."""
    log = tmp_path_factory.mktemp("replay") / "run.mcap"
    loaded = load_task_file(pour_task, OVERRIDES, check_world=False)
    result, _ = run_task(loaded, seed=11, log_path=log)
    assert result.success, result.reason
    return log


def test_a_replay_reproduces_the_logged_run_message_for_message(
    logged: Path, tmp_path: Path
) -> None:
    done = replay(logged, log_path=tmp_path / "again.mcap")
    assert done.logged.seed == 11 and done.logged.overrides == OVERRIDES
    first, first_meta = _messages(logged)
    again, again_meta = _messages(tmp_path / "again.mcap")
    assert len(again) == len(first)
    for a, b in zip(first, again):
        assert a == b
    keep = lambda m: {k: v for k, v in m.items() if k != "wall_s"}  # noqa: E731
    assert keep(again_meta["result"]) == keep(first_meta["result"])
    assert again_meta["run"]["world"] == first_meta["run"]["world"]
    assert again_meta["run"]["replay_of"] == str(logged)


def test_the_overrides_are_replayed_not_the_file_defaults(logged: Path, tmp_path: Path) -> None:
    done = replay(logged, log_path="")
    pour = next(c for c in done.result.checks if c["state"] == "pour")  # the run got there
    assert pour["passed"]
    run = read_logged_run(logged)
    assert json.loads(json.dumps(run.overrides)) == OVERRIDES
    text = run.files["pour.yaml"]
    assert "timeout: 20" in text  # the file as it was; the override applied on top


def test_a_replay_with_another_task_file_keeps_the_logged_world(
    logged: Path, pour_task: Path, tmp_path: Path
) -> None:
    other_dir = tmp_path / "other"
    shutil.copytree(pour_task.parent, other_dir, ignore=shutil.ignore_patterns("models"))
    other = other_dir / "pour.yaml"
    # another task file: its states time out later; its scene draws other worlds
    other.write_text(other.read_text().replace("timeout: 20", "timeout: 22"))
    done = replay(logged, task=other, models="logged", log_path=tmp_path / "other.mcap")
    _, meta = _messages(tmp_path / "other.mcap")
    logged_world = json.loads(_messages(logged)[1]["run"]["world"])
    assert json.loads(meta["run"]["world"])["objects"] == logged_world["objects"]
    assert done.result.success


def test_the_cli_prints_both_outcomes_side_by_side(logged: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli.mcap"
    done = subprocess.run(
        [*cli("run_task"), "replay", str(logged), "--log", str(out)],
        capture_output=True,
        text=True,
        env=cli_env(),
        check=False,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].split() == ["logged", "replay"]
    assert lines[1].split() == ["outcome", "done", "done"]
    assert "same outcome" in lines
    assert out.is_file()


@pytest.mark.parametrize("kind", ["not mcap", "truncated", "no run metadata"])
def test_a_log_that_cannot_be_replayed_is_one_line_and_exit_2(
    kind: str, logged: Path, tmp_path: Path
) -> None:
    bad = tmp_path / "bad.mcap"
    if kind == "not mcap":
        bad.write_text("hello")
    elif kind == "truncated":
        bad.write_bytes(logged.read_bytes()[:5000])
    else:
        from mcap.writer import Writer

        with bad.open("wb") as stream:
            writer = Writer(stream)
            writer.start()
            writer.finish()
    done = subprocess.run(
        [*cli("run_task"), "replay", str(bad), "--no-log"],
        capture_output=True,
        text=True,
        env=cli_env(),
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert str(bad) in done.stderr
