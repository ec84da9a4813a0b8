"""``python -m hal.teleop``: output paths checked before the work (one line, exit 2),
``-`` refused, --version, what ``sessions`` wrote, a reader that stops reading."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import hal
from hal.teleop import cli
from hal.teleop.cli import main

REPO = Path(__file__).resolve().parents[3]
TIMEOUT_S = 120  # bounds a subprocess that hangs; nothing here asserts a speed


def _exit(args: list[str]) -> int:
    try:
        return main(args)
    except SystemExit as done:  # argparse's errors and --version
        return int(done.code or 0)


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def test_version_and_no_short_v(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit(["--version"]) == 0
    assert capsys.readouterr().out == f"python -m hal.teleop {hal.__version__}\n"
    assert _exit(["-v", "sessions", "--task", "pour", "--out", "x"]) == 2
    assert "unrecognized arguments: -v" in _one_line(capsys.readouterr().err)


def test_sessions_prints_what_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["sessions", "--task", "reach_glass", "--out", str(tmp_path), "--format", "csv"]
    assert main(args) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["sessions"] == 2
    assert sorted(printed["files"]) == sorted(str(p) for p in tmp_path.iterdir())
    assert all(name.endswith(".csv") for name in printed["files"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["record", "--seed", "-1"], "argument --seed: expected an integer >= 0, got '-1'"),
        (["record", "--seed", "x"], "argument --seed: expected an integer >= 0, got 'x'"),
        (["record", "--n", "0"], "argument --n: expected an integer >= 1, got '0'"),
        (["sessions", "--start", "-2"], "argument --start: expected an integer >= 0, got '-2'"),
    ],
)
def test_bad_numbers_are_one_line(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [*args, "--task", "pour", "--out", str(tmp_path / "out")]
    assert _exit(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"python -m hal.teleop {args[0]}: error: ") and line.endswith(message)
    assert not (tmp_path / "out").exists()


#: each command's output option, and whether it is a folder
OUTPUTS = {
    "record": (["record", "--task", "pour", "--n", "1"], "--out", True),
    "record-sessions": (
        ["record", "--task", "pour", "--n", "1", "--out", "{tmp}/demos"],
        "--sessions-dir",
        True,
    ),
    "sessions": (["sessions", "--task", "pour"], "--out", True),
    "teach": (
        ["teach", "--calibration", "{tmp}/cal.mcap", "--session", "{tmp}/s.mcap"],
        "--out",
        False,
    ),
}


def _case(command: str, where: str, tmp_path: Path) -> tuple[list[str], str, str]:
    """The arguments, the output path and the expected message for an output ``where``."""
    args, option, folder = OUTPUTS[command]
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "a_folder").mkdir(exist_ok=True)
    path = {
        "stdout": "-",
        "under_a_file": f"{tmp_path}/file.txt/out",
        "wrong_kind": f"{tmp_path}/file.txt" if folder else f"{tmp_path}/a_folder",
    }[where]
    message = {
        "stdout": "- (stdout) is not an output here: it is an MCAP file or a folder of them",
        "under_a_file": f"{tmp_path}/file.txt is a file, not a folder",
        "wrong_kind": f"{tmp_path}/file.txt is a file, expected a folder"
        if folder
        else f"{tmp_path}/a_folder is a folder, expected a file name",
    }[where]
    argv = [a.format(tmp=tmp_path) for a in args] + [option, path]
    return argv, path, f"python -m hal.teleop: {option} {path}: {message}"


@pytest.mark.parametrize("where", ["stdout", "under_a_file", "wrong_kind"])
@pytest.mark.parametrize("command", sorted(OUTPUTS))
def test_an_output_that_cannot_be_written_is_one_line_before_any_work(
    command: str, where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv, _, expected = _case(command, where, tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert main(argv) == 2
    assert _one_line(capsys.readouterr().err) == expected
    assert sorted(tmp_path.rglob("*")) == before  # nothing recorded, nothing written
    assert not Path("-").exists()


@pytest.mark.parametrize("command", sorted(OUTPUTS))
def test_an_unwritable_output_folder_is_one_line(
    command: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    real_access = os.access

    def access(path: Any, mode: int) -> bool:  # what a user who is not root is told
        if Path(path) == locked and mode & os.W_OK:
            return False
        return real_access(path, mode)

    monkeypatch.setattr(os, "access", access)
    args, option, _ = OUTPUTS[command]
    target = f"{locked}/out"
    argv = [a.format(tmp=tmp_path) for a in args] + [option, target]
    try:
        assert main(argv) == 2
    finally:
        locked.chmod(0o755)
    assert _one_line(capsys.readouterr().err) == (
        f"python -m hal.teleop: {option} {target}: {locked} is not writable"
    )
    assert not any(locked.iterdir())


def test_a_write_that_fails_during_the_work_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def full_disk(path: Any, session: Any) -> Path:
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(cli, "write_session_mcap", full_disk)
    assert main(["sessions", "--task", "pour", "--out", str(tmp_path)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"python -m hal.teleop: {tmp_path}/operator")
    assert line.endswith(".mcap: No space left on device")


def test_ctrl_c_is_one_line_and_exit_130(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(path: Any, session: Any) -> Path:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "write_session_mcap", interrupted)
    assert main(["sessions", "--task", "pour", "--out", str(tmp_path)]) == 130
    assert _one_line(capsys.readouterr().err) == "python -m hal.teleop: interrupted"


@pytest.mark.parametrize(
    "args", [["--version"], ["sessions", "--task", "reach_glass", "--out", "{tmp}"]]
)
def test_a_closed_stdout_ends_the_output_quietly(args: list[str], tmp_path: Path) -> None:
    read, write = os.pipe()
    os.close(read)  # the reader has gone (``| head`` had enough) before anything is written
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "hal.teleop", *(a.format(tmp=tmp_path) for a in args)],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
            timeout=TIMEOUT_S,
        )
    finally:
        os.close(write)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    if args[0] == "sessions":
        assert len(list(tmp_path.glob("*.mcap"))) == 2  # the work was done all the same
