"""Fuzzed task files: the loader raises only TaskFileError, ``--validate`` never a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import event, given

from orchestrator.cli.run_task import main
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import LoadedTask, load_task_file

from .strategies import (
    POUR,
    REPO_ENV,
    examples,
    overrides,
    task_bytes,
    task_data_with_bad_numbers,
)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with the pour task's demonstration files (empty: loading only globs them)."""
    root = tmp_path_factory.mktemp("fuzz_tasks")
    for skill in ("grasp_bottle", "reach_glass", "pour"):
        (root / "demos" / skill).mkdir(parents=True)
        (root / "demos" / skill / f"{skill}_00.mcap").write_bytes(b"")
    return root


def test_the_unmutated_file_is_valid(folder: Path) -> None:
    path = folder / "pour.yaml"
    path.write_text(yaml.safe_dump(POUR))
    assert isinstance(load_task_file(path), LoadedTask)


@examples(150)
@given(raw=task_bytes())
def test_the_loader_raises_only_task_file_errors(folder: Path, raw: bytes) -> None:
    path = folder / "task.yaml"
    path.write_bytes(raw)
    try:
        loaded = load_task_file(path)
    except TaskFileError as err:
        message = str(err)
        assert message.startswith(str(path)), message
        for problem in err.problems:  # a file of this folder, and a line inside it (or 0)
            source = Path(problem.path)
            assert source == path or folder in source.parents, problem
            text = source.read_bytes().decode("utf-8", errors="replace")
            assert 0 <= problem.line <= len(text.splitlines()) + 1, problem
        event(f"TaskFileError: {err.detail.split(':')[0].split('(')[0][:40]}")
        return
    event("valid")
    assert loaded.task.initial in loaded.task.states


def _one_line(err: str, path: Path) -> None:
    """One line a problem, each naming the file (the task file or a file it includes)."""
    lines = err.strip().splitlines()
    assert lines, err
    assert lines[0].startswith(f"run-task: {path}") or lines[0].startswith(str(path)), err
    assert all(line.startswith(f"run-task: {path.parent}") for line in lines[1:]), err


def _validate(args: list[str], path: Path, capsys: pytest.CaptureFixture[str]) -> int:
    """``run-task ARGS``: exit 0 (valid) or 2 (one line naming ``path``), no traceback."""
    code = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code in (0, 2), err
    if code == 2:
        _one_line(err, path)
    return code


@examples(60)
@given(raw=task_bytes())
def test_validate_never_prints_a_traceback(
    folder: Path, raw: bytes, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    path = folder / "task.yaml"
    path.write_bytes(raw)
    _validate([str(path), "--validate", "--quiet"], path, capsys)


@examples(60)
@given(data=task_data_with_bad_numbers())
def test_bad_numbers_in_a_well_formed_file_are_invalid_input_or_valid(
    folder: Path, data: dict, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    path = folder / "numbers.yaml"
    path.write_text(yaml.safe_dump(data))
    code = _validate([str(path), "--validate", "--quiet"], path, capsys)
    event("valid" if code == 0 else "invalid")


@examples(60)
@given(sets=overrides())
def test_overrides_are_applied_or_refused_with_the_field(
    folder: Path, sets: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    path = folder / "pour.yaml"
    if not path.exists():
        path.write_text(yaml.safe_dump(POUR))
    args = [str(path), "--validate", "--quiet"]
    for item in sets:
        args += ["--set", item]
    try:
        load_task_file(path, sets)
    except TaskFileError as err:
        assert str(err).startswith(str(path))
    _validate(args, path, capsys)


@examples(3)
@given(raw=task_bytes())
def test_validate_in_a_subprocess_exits_0_or_2_without_a_traceback(
    folder: Path, raw: bytes
) -> None:
    path = folder / "sub.yaml"
    path.write_bytes(raw)
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli.run_task", str(path), "--validate", "--quiet"],
        capture_output=True,
        text=True,
        env=REPO_ENV,
        timeout=60,
    )
    assert "Traceback" not in proc.stderr
    assert proc.returncode in (0, 2), proc.stderr
    if proc.returncode == 2:
        _one_line(proc.stderr, path)
