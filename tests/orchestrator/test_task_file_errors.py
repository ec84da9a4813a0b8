"""Malformed task files: each ends with exit 2 and one message naming the file and line."""

from __future__ import annotations

import re
import subprocess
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
    goal: {from: bottle, orientation_from: right_gripper}
    timeout: 5
    on: {succeeded: b}
    arm: right
  b:
    goal: {from: entry, offset: [0, 0, 0.05]}
    on: {succeeded: done}
    arm: right
initial: a
final: {done: success, failed: failure}
scene:
  objects:
    bottle: {shape: cylinder, radius: 0.035, height: 0.22, position: [0.70, -0.45, 0.05]}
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
        12,
        r"state 'b' is unreachable",
    ),
    ("missing_initial", GOOD.replace("initial: a\n", ""), 1, r"field initial: required"),
    (
        "unknown_initial",
        GOOD.replace("initial: a", "initial: q"),
        16,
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
        13,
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
        "unknown_arm",
        GOOD.replace("arm: right", "arm: middle", 1),
        11,
        r"states.a.arm: unknown arm 'middle' \(allowed: left, right\)$",
    ),
    (
        "unknown_object",
        GOOD.replace("goal: {from: bottle,", "goal: {from: bottel,"),
        8,
        r"states.a.goal.from: unknown object or frame 'bottel' .*; did you mean 'bottle'\?$",
    ),
    (
        "unknown_check",
        GOOD.replace("timeout: 5", "timeout: 5\n    checks: [{check: placd, object: bottle}]"),
        10,
        r"unknown check 'placd' \(allowed: .*placed.*\); did you mean 'placed'\?",
    ),
    (
        "unknown_check_parameter",
        GOOD.replace("timeout: 5", "timeout: 5\n    checks: [{check: upright, objet: bottle}]"),
        10,
        r"unknown key 'objet' .*; did you mean 'object'\?",
    ),
    (
        "unknown_skill_parameter",
        GOOD.replace("demos: [demo.mcap]}", "demos: [demo.mcap], params: {n_component: 3}}"),
        4,
        r"field skills\.s\.params\.n_component: unknown key 'n_component' \(allowed: "
        r"alpha_z, .*\); did you mean 'n_components'\?",
    ),
    (
        "unknown_outcome",
        GOOD.replace("on: {succeeded: b}", "on: {succeeded: b, droped: b}"),
        10,
        r"unknown outcome 'droped' \(allowed: .*\); did you mean 'dropped'\?",
    ),
    (
        "unknown_monitor",
        GOOD.replace("timeout: 5", "timeout: 5\n    monitors: {holdin: {object: bottle}}"),
        10,
        r"unknown key 'holdin' .*; did you mean 'holding'\?",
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
def test_run_task_exits_2_with_a_line_per_problem_and_no_traceback(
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
    lines = err.splitlines()
    assert all(ln.startswith(f"run-task: {path}:") for ln in lines), err  # a line a problem
    assert "Traceback" not in err
    assert re.search(pattern, err, re.MULTILINE)
    assert f"{path}:{line}:" in err


def test_missing_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    assert main([str(missing)]) == 2
    assert capsys.readouterr().err.strip() == f"run-task: {missing}: task file not found"


@pytest.mark.parametrize("name", ["yaml_syntax", "python_tag", "outside_workspace"])
def test_cli_subprocess_fails_fast_without_traceback(task_dir: Path, name: str) -> None:
    text = next(c[1] for c in CASES if c[0] == name)
    path = _write(task_dir, name, text)
    proc = subprocess.run(
        [*cli("run_task"), str(path)], capture_output=True, text=True, env=cli_env(), timeout=30
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith(f"run-task: {path}:")
    assert not (task_dir / "logs").exists()  # refused before a log was started


# -- every problem at once, with suggestions ------------------------------------------------
SEVERAL = (
    GOOD.replace("timeout: 5", "timeot: 5")
    .replace("version: 1", "version: 2")
    .replace("final: {done: success, failed: failure}", "final: {done: success, failed: fail}")
    + "logging: {telemetry_hz: -1}\n"
)


def test_every_pydantic_problem_is_reported_on_its_own_line_sorted_by_line(
    task_dir: Path,
) -> None:
    path = _write(task_dir, "several", SEVERAL)
    with pytest.raises(TaskFileError) as info:
        load_task_file(path, check_world=False)
    err = info.value
    where = re.escape(str(path))
    patterns = [
        rf"{where}:1: field version: expected 1, got 2",
        rf"{where}:9: field states\.a\.timeot: unknown key 'timeot' \(allowed: .*\btimeout\b.*\); "
        r"did you mean 'timeout'\?",
        rf"{where}:17: field final\.failed: expected one of 'success', 'failure', got 'fail'; "
        r"did you mean 'failure'\?",
        rf"{where}:21: field logging\.telemetry_hz: Input should be greater than 0, got -1",
    ]
    lines = str(err).splitlines()
    assert len(lines) == len(patterns), str(err)
    for line, pattern in zip(lines, patterns):
        assert re.fullmatch(pattern, line), line
    assert [str(p) for p in err.problems] == lines
    # the first problem is the error's own path, line, field and detail
    assert (err.path, err.line, err.field, err.detail) == (
        str(path),
        1,
        "version",
        "expected 1, got 2",
    )


def test_run_task_prints_every_problem_each_naming_file_line_and_field(
    task_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(task_dir, "several", SEVERAL)
    assert main([str(path), "--no-log"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 4
    assert lines[0].startswith(f"run-task: {path}:1: field version: ")
    assert all(
        re.match(rf"run-task: {re.escape(str(path))}:\d+: field \S+: ", ln) for ln in lines[1:]
    )


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        (
            "timeout: 5",
            "timeout: 5\n    tolerances: {positon_m: 0.02}",
            r":10: field states\.a\.tolerances\.positon_m: unknown key 'positon_m' "
            r"\(allowed: [^)]*\bposition_m\b[^)]*\); did you mean 'position_m'\?$",
        ),
        (
            "timeout: 5",
            "timeout: 5\n    colour: red",
            r"unknown key 'colour' \(allowed: [^)]*\btimeout\b[^)]*\)$",  # nothing close
        ),
        (
            "timeout: 5",
            "timeout: 5\n    checks: [{check: holdin, object: bottle}]",
            r":10: field states\.a\.checks\.0\.check: unknown check 'holdin' "
            r"\(allowed: [^)]*\bholding, [^)]*\bspilled\b[^)]*\); did you mean 'holding'\?$",
        ),
        (
            "timeout: 5",
            "timeout: 5\n    checks: [{object: bottle}]",
            r":10: field states\.a\.checks\.0\.check: required field is missing "
            r"\(allowed: [^)]*\bholding, [^)]*\bspilled\b[^)]*\)$",
        ),
        (
            "timeout: 5",
            "timeout: 5\n    checks: [{check: holding, object: bottle, objects: [glass]}]",
            # the tag picks the allowed keys: those of a holding check (no min_ml)
            r":10: field states\.a\.checks\.0\.objects: unknown key 'objects' "
            r"\(allowed: (?![^)]*min_ml)[^)]*\bobject\b[^)]*\); did you mean 'object'\?$",
        ),
        (
            "timeout: 5",
            "timeout: 5\n    on_enter: [{gripper: opn}]",
            r":10: field states\.a\.on_enter\.0\.gripper: expected one of 'open', 'close', "
            r"got 'opn'; did you mean 'open'\?$",
        ),
        (
            "final: {done: success, failed: failure}",
            "final: {done: succes, failed: failure}",
            r":17: field final\.done: expected one of 'success', 'failure', got 'succes'; "
            r"did you mean 'success'\?$",
        ),
        (
            "s: {type: gmr_dmp, demos: [demo.mcap]}",
            "s: {type: gmr_dmp, demos: [demo.mcap], params: {kp: [1]}}",
            r":4: field skills\.s\.params\.kp: Input should be a valid number, got \[1\]$",
        ),
    ],
    ids=[
        "unknown_key",
        "unknown_key_nothing_close",
        "unknown_check",
        "missing_check",
        "unknown_key_of_a_check",
        "literal",
        "literal_in_a_mapping",
        "union_of_scalars",
    ],
)
def test_a_problem_names_the_allowed_values_and_the_closest_one(
    task_dir: Path, old: str, new: str, pattern: str
) -> None:
    path = _write(task_dir, "hint", GOOD.replace(old, new))
    with pytest.raises(TaskFileError, match=pattern) as info:
        load_task_file(path, check_world=False)
    assert len(info.value.problems) == 1


def test_a_semantic_check_reports_its_problem_through_loaded_task_error(task_dir: Path) -> None:
    text = "version: 1\nname: t\nstates:\n  a:\n    timeout: 5\n    on: {succeeded: done}\n"
    loaded = load_task_file(_write(task_dir, "wait", text + "initial: a\nfinal: {done: success}\n"))
    problem = loaded.problem(("states", "a", "timeout"), "too long")
    assert str(problem) == f"{loaded.path}:5: field states.a.timeout: too long"
    err = loaded.error(("states", "a", "timeout"), "too long")
    assert err.problems == (problem,)
    assert str(err) == str(problem)
