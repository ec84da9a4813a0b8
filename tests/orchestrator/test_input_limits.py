"""Every input is bounded: files (regular, at most 2 MB), ``--set`` values (the task file's
YAML guards), seed ranges, worker counts and the messages about them."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
import yaml

from hal.scene import SceneError, read_scene
from hal.yaml_loader import MAX_FILE_BYTES, InputFileError, load_yaml, read_limited
from orchestrator.cli.run_task import main
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import MAX_OVERRIDES, MAX_SET_CHARS, load_task_file
from orchestrator.schema.problems import MAX_MESSAGE, MAX_PROBLEMS
from orchestrator.sweep.errors import SweepError
from orchestrator.sweep.seed_range import MAX_SEEDS, chunks, parse_seeds

posix_only = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs are POSIX")

TASK = """\
version: 1
name: t
skills:
  s: {type: gmr_dmp, demos: [demo.mcap]}
states:
  a:
    arm: right
    skill: s
    goal: {from: bottle}
    timeout: 5
    on: {succeeded: done}
initial: a
final: {done: success}
scene: SCENE
"""
SCENE = """\
objects:
  bottle: {shape: cylinder, radius: 0.035, height: 0.22, position: [0.70, -0.45, 0.05]}
"""
ALLOWED = f"(allowed: a regular file of at most {MAX_FILE_BYTES} bytes)"


@pytest.fixture
def task(tmp_path: Path) -> Path:
    (tmp_path / "demo.mcap").write_bytes(b"")
    (tmp_path / "scene.yaml").write_text(SCENE)
    path = tmp_path / "t.yaml"
    path.write_text(TASK.replace("SCENE", "scene.yaml"))
    return path


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def alias_bomb(levels: int, width: int = 9) -> str:
    """A flow list of ``levels`` anchored lists, each of ``width`` aliases of the last."""
    nodes = ["&l0 [" + ", ".join(["x"] * width) + "]"]
    nodes += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "[" + ", ".join(nodes) + "]"


# -- the task file --------------------------------------------------------------------------
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_dev_zero_is_refused_unread_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["/dev/zero", "--validate"]) == 2
    assert (
        _one_line(capsys) == f"run-task: /dev/zero: the task file is a character device {ALLOWED}"
    )


@posix_only
def test_a_fifo_is_refused_without_being_opened(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "task.yaml"
    os.mkfifo(fifo)  # opening it would block: nobody writes
    assert main([str(fifo), "--validate"]) == 2
    assert _one_line(capsys) == f"run-task: {fifo}: the task file is a FIFO (named pipe) {ALLOWED}"


def test_a_folder_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path), "--validate"]) == 2
    assert _one_line(capsys) == f"run-task: {tmp_path}: the task file is a folder {ALLOWED}"


def test_a_file_larger_than_the_limit_is_refused_unread(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:
        f.truncate(8 * 1024**3)  # sparse: 8 GiB claimed, nothing on disk
    assert main([str(big), "--validate"]) == 2
    assert _one_line(capsys) == (
        f"run-task: {big}: the task file is {8 * 1024**3} bytes long {ALLOWED}"
    )


@posix_only
def test_an_included_scene_that_is_a_fifo_is_refused_at_the_line_naming_it(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = task.parent / "fifo.yaml"
    os.mkfifo(fifo)
    task.write_text(TASK.replace("SCENE", "fifo.yaml"))
    with pytest.raises(TaskFileError, match=r"field scene: the scene file is a FIFO") as info:
        load_task_file(task, check_world=False)
    assert (info.value.path, info.value.line) == (str(task), 14)
    assert main([str(task), "--validate"]) == 2
    assert _one_line(capsys) == (
        f"run-task: {task}:14: field scene: the scene file is a FIFO (named pipe) {ALLOWED}: {fifo}"
    )


def test_an_included_scene_larger_than_the_limit_is_refused(task: Path) -> None:
    with (task.parent / "scene.yaml").open("ab") as f:
        f.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(
        TaskFileError,
        match=rf":14: field scene: the scene file is "
        rf"{MAX_FILE_BYTES + 1} bytes long \(allowed",
    ):
        load_task_file(task, check_world=False)


def test_the_valid_task_loads(task: Path) -> None:
    assert load_task_file(task, check_world=False).task.initial == "a"


# -- files read by the HAL ------------------------------------------------------------------
@posix_only
def test_read_scene_refuses_a_fifo_and_a_large_file(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(SceneError, match=r"fifo\.yaml: the scene file is a FIFO"):
        read_scene(fifo)
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(SceneError, match=rf"is {MAX_FILE_BYTES + 1} bytes long \(allowed"):
        read_scene(big)


def test_read_scene_refuses_an_alias_bomb(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(f"objects: {{}}\nbomb: {alias_bomb(9)}\n")
    with pytest.raises(SceneError, match=r"expands to more than 100000 nodes \(alias bomb\?\)"):
        read_scene(path)
    path.write_text(SCENE)
    assert set(read_scene(path).objects) == {"bottle"}


def test_load_yaml_bounds_aliases_nodes_and_depth() -> None:
    with pytest.raises(yaml.MarkedYAMLError, match=r"more than 100 aliases"):
        load_yaml(alias_bomb(13))
    with pytest.raises(yaml.MarkedYAMLError, match=r"more than 100000 nodes"):
        load_yaml(alias_bomb(7))
    with pytest.raises(yaml.MarkedYAMLError, match=r"nested more than 100 levels deep"):
        load_yaml("[" * 150 + "]" * 150)
    assert load_yaml("a: &x [1, 2]\nb: *x\nc: on\n") == {"a": [1, 2], "b": [1, 2], "c": "on"}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux's")
def test_read_limited_stops_at_the_limit_whatever_the_size_claims() -> None:
    status = Path("/proc/self/status")  # a regular file whose size claims 0 bytes
    assert status.stat().st_size == 0
    with pytest.raises(InputFileError, match=r"the status file is longer than 16 bytes"):
        read_limited(status, limit=16, what="status file")
    assert b"Name:" in read_limited(status)


# -- --set values ---------------------------------------------------------------------------
def test_an_alias_bomb_in_a_set_value_is_refused_in_one_short_line(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    value = alias_bomb(9)  # 81 aliases, 9**9 leaves
    assert main([str(task), "--validate", "--set", f"states.a.description={value}"]) == 2
    line = _one_line(capsys)
    assert line == (
        f"run-task: {task}: field states.a.description: --set states.a.description: "
        "document expands to more than 100000 nodes (alias bomb?)"
    )


@pytest.mark.parametrize(
    ("value", "pattern"),
    [
        (alias_bomb(13), r"is not YAML \(more than 100 aliases \(alias bomb\?\)\)"),
        ("[" * 150 + "]" * 150, r"is not YAML \(nested more than 100 levels deep\)"),
        ("!!python/object/apply:os.system [echo]", r"YAML tag .* is not allowed"),
        ("{a: 1, a: 2}", r"duplicate key 'a'"),
        ("{<<: {a: 1}}", r"merge keys \(<<\) are not allowed"),
        ("x" * (MAX_SET_CHARS + 1), rf"a value of {MAX_SET_CHARS + 1} characters \(allowed: at"),
    ],
)
def test_a_set_value_has_the_task_files_yaml_guards(task: Path, value: str, pattern: str) -> None:
    with pytest.raises(TaskFileError, match=rf"--set states\.a\.description: .*{pattern}") as info:
        load_task_file(task, [f"states.a.description={value}"], check_world=False)
    assert len(str(info.value)) < 400


def test_nesting_counts_from_the_keys_depth(task: Path) -> None:
    value = "[" * 99 + "]" * 99  # fine alone, too deep under states.a.description
    with pytest.raises(TaskFileError, match=r"nested more than 100 levels deep \(after aliases\)"):
        load_task_file(task, [f"states.a.description={value}"], check_world=False)


def test_the_node_budget_is_shared_by_all_set_values(task: Path) -> None:
    value = "[" + ",".join(["1"] * 30_000) + "]"  # 30 001 nodes each, 4 of them
    overrides = [f"states.a.goal.offset={value}"] * 4
    with pytest.raises(TaskFileError, match=r"expands to more than 100000 nodes"):
        load_task_file(task, overrides, check_world=False)


def test_too_long_a_key_and_too_many_overrides_are_refused(task: Path) -> None:
    with pytest.raises(
        TaskFileError,
        match=r"a key of 401 characters and 201 parts \(allowed: "
        r"at most 1000 characters and 100 parts\)",
    ):
        load_task_file(task, ["a." * 200 + "b=1"], check_world=False)
    many = ["states.a.timeout=5"] * (MAX_OVERRIDES + 1)
    with pytest.raises(TaskFileError, match=rf"{MAX_OVERRIDES + 1} --set overrides \(allowed: "):
        load_task_file(task, many, check_world=False)


def test_plain_set_values_still_read_as_yaml_1_2(task: Path) -> None:
    loaded = load_task_file(
        task,
        [
            "states.a.timeout=7",
            "states.a.description=on",
            "states.a.goal.offset=[0, 0, 0.1]",
            "final.done=success",
        ],
        check_world=False,
    )
    state = loaded.task.states["a"]
    assert (state.timeout, state.description) == (7.0, "on")
    assert state.goal is not None and state.goal.offset == (0.0, 0.0, 0.1)


# -- messages are bounded -------------------------------------------------------------------
def test_a_huge_value_is_quoted_as_an_excerpt(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    value = "[" + ", ".join(["1"] * 20_000) + "]"
    assert main([str(task), "--validate", "--set", f"states.a.timeout={value}"]) == 2
    line = _one_line(capsys)
    assert line == (
        f"run-task: {task}:10: field states.a.timeout: Input should be a valid number, "
        "got [1, 1, 1, 1, 1, 1, ...]"
    )


def test_a_huge_string_in_the_file_is_quoted_as_an_excerpt(task: Path) -> None:
    task.write_text(
        TASK.replace("SCENE", "scene.yaml").replace("timeout: 5", "timeout: " + "9x" * 500_000)
    )
    with pytest.raises(TaskFileError, match=r"timeout: Input should be a valid number") as info:
        load_task_file(task, check_world=False)
    assert "..." in str(info.value) and len(str(info.value)) < MAX_MESSAGE


def test_at_most_a_hundred_problems_are_listed_the_last_saying_how_many_more(
    task: Path,
) -> None:
    extra = "".join(f"    k{i}: 1\n" for i in range(MAX_PROBLEMS + 50))
    task.write_text(TASK.replace("SCENE", "scene.yaml").replace("    timeout: 5\n", extra))
    with pytest.raises(TaskFileError) as info:
        load_task_file(task, check_world=False)
    lines = str(info.value).splitlines()
    assert len(lines) == MAX_PROBLEMS
    assert lines[0].startswith(f"{task}:10: field states.a.k0: unknown key 'k0'")
    assert lines[-1].endswith("(and 50 more problems)")


# -- sweeps: seeds and workers --------------------------------------------------------------
def test_a_seed_range_beyond_ten_million_is_refused_in_one_line(
    task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["sweep", str(task), "--seeds", "0:99999999999", "--out", str(tmp_path / "o")])
    assert code == 2
    assert _one_line(capsys) == (
        f"run-task sweep: --seeds: expected at most {MAX_SEEDS} seeds in one sweep, got "
        "99999999999 ('0:99999999999'); split it into several sweeps"
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("10000001", r"at most 10000000 seeds in one sweep, got 10000001"),
        ("9223372036854775807:9223372036854775809", r"seeds below 2\*\*63"),
        ("9" * 5000, r"got '9{37}\.\.\.'$"),  # Python refuses the number: the text is cut
    ],
)
def test_seed_ranges_are_bounded(text: str, pattern: str) -> None:
    with pytest.raises(SweepError, match=rf"--seeds: expected .*{pattern}") as info:
        parse_seeds(text)
    assert len(str(info.value)) < 200


def test_the_largest_seed_range_is_never_materialised() -> None:
    seeds = parse_seeds(f"5:{MAX_SEEDS + 5}")
    assert seeds == range(5, MAX_SEEDS + 5)
    parts = chunks(seeds, 1)  # ten million chunks, none made until asked for
    assert len(parts) == MAX_SEEDS
    assert parts[0] == range(5, 6) and parts[-1] == range(MAX_SEEDS + 4, MAX_SEEDS + 5)
    assert parts[3:5] == [range(8, 9), range(9, 10)]
    with pytest.raises(IndexError):
        parts[MAX_SEEDS]
    odd = chunks(range(3, 13), 4)
    assert list(odd) == [range(3, 7), range(7, 11), range(11, 13)]


def test_too_many_workers_are_refused_in_one_line(
    task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    most = 4 * (os.cpu_count() or 1)
    code = main(["sweep", str(task), "--workers", str(most + 1), "--out", str(tmp_path / "o")])
    assert code == 2
    assert _one_line(capsys) == (
        f"run-task sweep: --workers: expected at most {most} (4 per CPU on this machine), "
        f"got {most + 1}"
    )


def test_run_sweep_bounds_the_seeds_it_is_given(task: Path, tmp_path: Path) -> None:
    from orchestrator.sweep import SweepOptions, run_sweep

    options = SweepOptions(task_path=task, seeds=range(10**12), out_dir=tmp_path / "o")
    with pytest.raises(SweepError, match=r"--seeds: expected 1 to 10000000 seeds, got 10{12} "):
        run_sweep(options)
    assert not (tmp_path / "o").exists()
