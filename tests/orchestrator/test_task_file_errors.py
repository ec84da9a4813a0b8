"""Malformed task files: each ends with exit 2 and one message naming the file and line."""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import pytest

from orchestrator.cli.run_task import main
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file

from .conftest import cli, cli_env

GOOD = """\
version: 1
name: t
skills:
  s: {type: gmr_dmp, demos: [demo.mcap]}
states:
  a:
    skill: s
    goal: {from: bottle}
    timeout: 5
    on: {succeeded: b}
  b:
    goal: {from: entry, offset: [0, 0, 0.05]}
    on: {succeeded: done}
initial: a
final: {done: success, failed: failure}
"""

# (name, text, expected line, message pattern)
CASES = [
    ("yaml_syntax", GOOD.replace("timeout: 5", "timeout: [5"), 10, r"YAML syntax error"),
    ("empty", "", 1, r"empty"),
    (
        "unknown_key",
        GOOD.replace("timeout: 5", "timeout: 5\n    colour: red"),
        10,
        r"unknown key 'colour' \(allowed: .*timeout",
    ),
    (
        "unknown_skill",
        GOOD.replace("skill: s", "skill: nope"),
        7,
        r"unknown skill 'nope' \(allowed: s\)",
    ),
    (
        "missing_state",
        GOOD.replace("succeeded: b}", "succeeded: zz}"),
        10,
        r"unknown target 'zz' \(allowed: .*retry",
    ),
    (
        "unreachable",
        GOOD.replace("on: {succeeded: b}", "on: {succeeded: done}"),
        11,
        r"state 'b' is unreachable",
    ),
    ("missing_initial", GOOD.replace("initial: a\n", ""), 1, r"field initial: required"),
    (
        "unknown_initial",
        GOOD.replace("initial: a", "initial: q"),
        14,
        r"unknown initial state 'q' \(allowed: a, b\)",
    ),
    (
        "wrong_type",
        GOOD.replace("timeout: 5", "timeout: soon"),
        9,
        r"states.a.timeout: Input should be a valid number",
    ),
    (
        "negative_timeout",
        GOOD.replace("timeout: 5", "timeout: -1"),
        9,
        r"states.a.timeout: Input should be greater than 0",
    ),
    (
        "outside_workspace",
        GOOD.replace("offset: [0, 0, 0.05]", "offset: [0, 0, 3.0]"),
        12,
        r"goal position .* is outside the workspace",
    ),
    (
        "duplicate_key",
        GOOD.replace("timeout: 5", "timeout: 5\n    timeout: 6"),
        10,
        r"duplicate key 'timeout' \(first at line 9\)",
    ),
    (
        "python_tag",
        GOOD.replace("name: t", "name: !!python/object/apply:os.system [ls]"),
        2,
        r"YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed",
    ),
    (
        "alias_bomb",
        "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
        + "".join(
            f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")
        )
        + GOOD,
        1,
        r"more than 100000 nodes \(alias bomb\?\)",
    ),
    (
        "many_aliases",
        "a: &a x\nb: [" + ", ".join(["*a"] * 150) + "]\n" + GOOD,
        2,
        r"more than 100 aliases",
    ),
    (
        "bad_literal",
        GOOD.replace("arm", "arm").replace(
            "goal: {from: bottle}", "goal: {from: bottle}\n    arm: middle"
        ),
        9,
        r"states.a.arm: Input should be 'left' or 'right'",
    ),
]


@pytest.fixture
def task_dir(tmp_path: Path) -> Path:
    (tmp_path / "demo.mcap").write_bytes(b"")
    return tmp_path


def _write(task_dir: Path, name: str, text: str) -> Path:
    path = task_dir / f"{name}.yaml"
    path.write_text(text)
    return path


def test_the_good_file_is_valid(task_dir: Path) -> None:
    loaded = load_task_file(_write(task_dir, "good", GOOD))
    assert loaded.task.initial == "a"
    assert loaded.line("states", "a", "timeout") == 9


@pytest.mark.parametrize(("name", "text", "line", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_malformed_file_raises_task_file_error_with_file_and_line(
    task_dir: Path, name: str, text: str, line: int, pattern: str
) -> None:
    path = _write(task_dir, name, text)
    with pytest.raises(TaskFileError, match=pattern) as info:
        load_task_file(path)
    assert str(info.value).startswith(f"{path}:{line}: ")


@pytest.mark.parametrize(("name", "text", "line", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_run_task_exits_2_with_one_line_and_no_traceback(
    task_dir: Path,
    name: str,
    text: str,
    line: int,
    pattern: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = _write(task_dir, name, text)
    assert main([str(path), "--no-log"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert re.search(pattern, err)
    assert f"{path}:{line}:" in err


def test_missing_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    assert main([str(missing)]) == 2
    assert capsys.readouterr().err.strip() == f"run-task: {missing}: task file not found"


@pytest.mark.parametrize("name", ["yaml_syntax", "python_tag", "outside_workspace"])
def test_cli_subprocess_fails_fast_without_traceback(task_dir: Path, name: str) -> None:
    text = next(c[1] for c in CASES if c[0] == name)
    path = _write(task_dir, name, text)
    start = time.perf_counter()
    proc = subprocess.run(
        [*cli("run_task"), str(path)], capture_output=True, text=True, env=cli_env(), timeout=30
    )
    elapsed = time.perf_counter() - start
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith(f"run-task: {path}:")
    assert elapsed < 2.0  # one second of our own work plus the interpreter's start-up
