"""The habits every command shares: --version, one-line invalid input (exit 2), ``-`` for
stdout, a reader that stops reading, exit statuses of signals, what the result line and
the Python API show (run-task, run-task sweep, task-log)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from mcap.writer import Writer

import orchestrator
from orchestrator.cli import run_task, task_log
from orchestrator.cli.run_task import exit_status, format_figures
from orchestrator.exceptions import TaskFileError
from orchestrator.logging.mcap_logger import LogLock

from .conftest import cli, cli_env

BOX = Path(__file__).parent / "data" / "box_on_coaster.yaml"  # servoed goals, no skills
TIMEOUT_S = 120  # bounds a subprocess that hangs; no test asserts how fast anything is


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def box_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished run log of the box job."""
    path = tmp_path_factory.mktemp("habits") / "box.mcap"
    result, _ = orchestrator.run_task(orchestrator.load_task_file(BOX), log_path=path)
    assert result.success
    return path


def _closed_reader(args: list[str]) -> subprocess.CompletedProcess[str]:
    """Run ``args`` with its stdout a pipe whose reader has already gone (``| head``
    once it has read enough): every write the command makes meets a closed pipe."""
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run(
            args, stdout=write, stderr=subprocess.PIPE, text=True, env=cli_env(), timeout=TIMEOUT_S
        )
    finally:
        os.close(write)
    return proc


# -- --version, and -v that means nothing -----------------------------------------------
@pytest.mark.parametrize(
    ("main", "args", "prog"),
    [
        (run_task.main, ["--version"], "run-task"),
        (run_task.main, ["sweep", "--version"], "run-task sweep"),
        (task_log.main, ["--version"], "task-log"),
    ],
)
def test_version_prints_the_command_and_the_package_version(
    main: Callable[[list[str]], int],
    args: list[str],
    prog: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    try:
        code = main(args)
    except SystemExit as done:  # argparse's version action
        code = int(done.code or 0)
    assert code == 0
    assert capsys.readouterr().out == f"{prog} {orchestrator.__version__}\n"


@pytest.mark.parametrize("main", [run_task.main, task_log.main])
def test_dash_v_is_not_an_option(
    main: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as done:
        main(["-v"])
    assert done.value.code == 2
    assert "-v" in _one_line(capsys.readouterr().err)


def test_both_packages_have_the_distribution_version() -> None:
    from importlib.metadata import version

    import hal

    assert orchestrator.__version__ == hal.__version__ == version("baxter-pbd")


# -- --diagram ------------------------------------------------------------------------------
def test_diagram_writes_the_machine_and_runs_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, log = tmp_path / "box.mmd", tmp_path / "run.mcap"
    assert run_task.main([str(BOX), "--diagram", str(out), "--log", str(log)]) == 0
    assert capsys.readouterr().out == f"diagram: {out}\n"  # no result line: nothing ran
    assert out.read_text().startswith("stateDiagram-v2\n    [*] --> reach\n")
    assert "lower --> retreat: succeeded" in out.read_text()
    assert not log.exists()


def test_diagram_to_stdout_prints_only_the_diagram(capsys: pytest.CaptureFixture[str]) -> None:
    from orchestrator.machine import TaskMachine

    assert run_task.main([str(BOX), "--diagram", "-"]) == 0
    machine = TaskMachine(orchestrator.load_task_file(BOX, check_world=False).task)
    assert capsys.readouterr().out == machine.mermaid().rstrip("\n") + "\n"


def test_diagram_with_validate_does_both(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "box.mmd"
    assert run_task.main([str(BOX), "--diagram", str(out), "--validate"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"{BOX}: valid (5 states)"
    assert out.read_text().startswith("stateDiagram-v2")


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ("missing/box.mmd", "no folder {tmp}/missing"),
        (".", "{tmp} is a folder, expected a file name"),
        ("file.txt/box.mmd", "{tmp}/file.txt is a file, not a folder"),
    ],
)
def test_a_diagram_that_cannot_be_written_is_one_line(
    where: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "file.txt").write_text("x")
    target = tmp_path / where if where != "." else tmp_path
    assert run_task.main([str(BOX), "--diagram", str(target)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("run-task: error: --diagram ")
    assert line.endswith(message.format(tmp=tmp_path))


# -- invalid input: one line, exit 2 --------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seed", "-1"], "argument --seed: expected an integer >= 0, got '-1'"),
        (["--seed", "1.5"], "argument --seed: expected an integer >= 0, got '1.5'"),
        (["--seed", "x"], "argument --seed: expected an integer >= 0, got 'x'"),
        (["--log", "-"], "--log -: the log is an MCAP file, not written to stdout"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_run_task_refuses_bad_arguments_in_one_line(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = run_task.main([str(BOX), *args])
    except SystemExit as done:  # argparse's errors
        code = int(done.code or 0)
    assert code == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("run-task: error: ") and message in line
    assert not Path("-").exists()


def test_run_task_usage_lists_its_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        run_task.main(["--help"])
    usage = capsys.readouterr().out.split("\n\n")[0]
    assert usage.startswith("usage: run-task ")
    assert "\n       run-task sweep TASK " in usage
    assert run_task.main([]) == 2
    assert "subcommand: sweep" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("args", [["sumary", "{log}"], ["{log}", "sumary"]])
def test_a_misspelt_task_log_command_is_an_invalid_choice(
    args: list[str], box_log: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as done:
        task_log.main([a.format(log=box_log) for a in args])
    assert done.value.code == 2
    line = _one_line(capsys.readouterr().err)
    assert "invalid choice: 'sumary' (choose from summary, transitions, export, plot" in line
    assert line.endswith("did you mean 'summary'?")


def test_task_log_still_takes_the_log_first_and_a_missing_log_is_named(
    box_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert task_log.main([str(box_log), "transitions", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["source"] == "reach"
    assert task_log.main([str(tmp_path / "none.mcap")]) == 2
    assert "none.mcap: log file not found" in _one_line(capsys.readouterr().err)


def _write_foreign_mcap(path: Path) -> Path:
    """An MCAP file another tool wrote: its own schema, no ``run`` metadata, and a topic
    named like a run log's."""
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="x-other", library="another tool")
        schema = writer.register_schema("other.Thing", "jsonschema", b"{}")
        for topic in ("/camera/points", "/task/transitions"):
            channel = writer.register_channel(topic, "json", schema)
            writer.add_message(channel, log_time=1, publish_time=1, data=b'{"a": 1}')
        writer.add_metadata("calibration", {"k": "v"})
        writer.finish()
    return path


@pytest.mark.parametrize("command", ["summary", "transitions", "plot"])
def test_another_tools_mcap_is_not_a_run_log(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write_foreign_mcap(tmp_path / "other.mcap")
    extra = ["-o", str(tmp_path / "p.png")] if command == "plot" else []
    assert task_log.main([command, str(path), *extra]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"task-log: {path}: not a run log: no 'run' metadata")
    assert "topics: /camera/points, /task/transitions" in line
    assert not (tmp_path / "p.png").exists()


def test_another_tools_mcap_still_exports_its_topics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write_foreign_mcap(tmp_path / "other.mcap")
    assert task_log.main(["export", str(path), "--topics", "/camera/points", "-o", "-"]) == 0
    assert capsys.readouterr().out.splitlines() == ["t,a", "1e-09,1"]


def test_a_run_log_whose_transition_lacks_a_field_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "partial.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="baxter-pbd")
        writer.add_metadata("run", {"task": '"box"', "time_offset_ns": "0"})
        schema = writer.register_schema("task.Transition", "jsonschema", b"{}")
        channel = writer.register_channel("/task/transitions", "json", schema)
        body = {"time": 1.0, "source": "reach", "dest": "lift", "trigger": "succeeded"}
        writer.add_message(channel, log_time=1, publish_time=1, data=json.dumps(body).encode())
        writer.finish()
    for command in ("summary", "transitions"):
        assert task_log.main([command, str(path)]) == 2
        line = _one_line(capsys.readouterr().err)
        assert line.startswith(f"task-log: {path}: /task/transitions message 0: ")
        assert "field 'time_in_state': expected a number, got None" in line


def test_a_log_being_written_is_summarised_as_far_as_it_goes(
    box_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    live = tmp_path / "live.mcap"
    data = box_log.read_bytes()
    live.write_bytes(data[: len(data) // 2])  # what a writer has flushed so far
    lock = LogLock.take(live)  # as the writer holds it
    assert task_log.main([str(live)]) == 0
    out = capsys.readouterr().out
    marker = f"(TRUNCATED: being written by pid {os.getpid()})"
    assert out.splitlines()[0] == f"file:     {live}  {marker}"
    assert "task:     box_on_coaster" in out
    assert "outcome:  none recorded (the run did not finish)" in out
    assert task_log.main(["summary", str(live), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["complete"] is False and info["being_written"] is True
    assert info["topics"]["/robot/joint_states"] > 0
    lock.release()  # the writer finished: a lock file left behind is not a writer
    (tmp_path / "live.mcap.lock").write_text(f"{os.getpid()}\n")
    assert task_log.main(["summary", str(live), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["being_written"] is False


# -- outputs: -, and paths checked before the work ------------------------------------------
def test_export_to_stdout_writes_csv_or_json_there(
    box_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["export", str(box_log), "--topics", "/task/transitions"]
    assert task_log.main([*args, "-o", "-"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert {"t", "source", "dest", "trigger"} <= set(lines[0].split(",")) and len(lines) == 6
    assert task_log.main([*args, "--format", "json", "-o", "-"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert [r["source"] for r in body["/task/transitions"]][-1] == "retreat"
    assert not (tmp_path / "-").exists() and not Path("-").exists()


def test_export_to_a_file_prints_what_it_wrote(
    box_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    topics = "/task/transitions,/task/status"
    assert task_log.main(["export", str(box_log), "--topics", topics, "-o", str(tmp_path)]) == 0
    written = capsys.readouterr().out.splitlines()
    assert written == [str(tmp_path / "task_transitions.csv"), str(tmp_path / "task_status.csv")]
    assert all(Path(p).is_file() for p in written)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plot"], "-o -: plot writes a PNG file, not stdout; give a file name"),
        (["recover"], "-o -: recover writes an MCAP file, not stdout; give a file name"),
        (["export", "--ros2"], "-o -: a ROS 2 bag is a folder, not stdout; give a folder"),
        (
            ["export", "--topics", "/task/status,/task/transitions"],
            "-o -: the CSV of several topics is a folder of files",
        ),
    ],
)
def test_dash_is_refused_where_the_output_is_not_text(
    args: list[str], message: str, box_log: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert task_log.main([args[0], str(box_log), *args[1:], "-o", "-"]) == 2
    captured = capsys.readouterr()
    assert _one_line(captured.err).startswith(f"task-log: {message}")
    assert captured.out == ""


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plot", "-o", "{tmp}"], "-o {tmp}: {tmp} is a folder, expected a file name"),
        (
            ["recover", "-o", "{tmp}/file.txt/x.mcap"],
            "-o {tmp}/file.txt/x.mcap: {tmp}/file.txt is a file, not a folder",
        ),
        (
            ["export", "--topics", "/task/status", "-o", "{tmp}/file.txt/x.csv"],
            "-o {tmp}/file.txt/x.csv: {tmp}/file.txt is a file, not a folder",
        ),
        (
            ["export", "--topics", "/task/status,/task/transitions", "-o", "{tmp}/file.txt"],
            "-o {tmp}/file.txt: {tmp}/file.txt is a file, expected a folder",
        ),
    ],
)
def test_an_output_that_cannot_be_written_is_one_line(
    args: list[str],
    message: str,
    box_log: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "file.txt").write_text("x")
    argv = [args[0], str(box_log), *(a.format(tmp=tmp_path) for a in args[1:])]
    assert task_log.main(argv) == 2
    assert _one_line(capsys.readouterr().err) == f"task-log: {message.format(tmp=tmp_path)}"


# -- what the result line says -------------------------------------------------------------
def _result_line_and_json(
    args: list[str], capsys: pytest.CaptureFixture[str]
) -> tuple[str, dict[str, Any]]:
    code = run_task.main([*args, "--no-log", "--json"])
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert run_task.main([*args, "--no-log"]) == code
    return capsys.readouterr().out.strip(), result


def test_the_result_line_of_a_job_without_liquid_shows_its_own_figures(
    capsys: pytest.CaptureFixture[str],
) -> None:
    line, result = _result_line_and_json([str(BOX)], capsys)
    figures = {k: result[k] for k in ("holding", "gap_m", "error_m", "tilt_deg", "held_by")}
    assert line.startswith("box_on_coaster: success: done after ")
    assert line.endswith(f": goal reached; figures: {format_figures(figures)}")
    assert "held_by none" in line  # released: no gripper holds it
    assert " ml" not in line and "poured" not in line and "spilled" not in line


def test_the_result_line_of_the_pour_shows_what_was_poured_and_spilled(
    pour_task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line, result = _result_line_and_json([str(pour_task)], capsys)
    assert result["success"] and result["poured_ml"] > 100
    figures = {k: result[k] for k in ("holding", "poured_ml", "spilled_ml", "spilled_fraction")}
    assert line.endswith(f": goal reached, checks passed; figures: {format_figures(figures)}")
    assert f"poured_ml {result['poured_ml']:.4g}" in line


def test_a_job_that_fails_before_its_checks_shows_no_figures(
    capsys: pytest.CaptureFixture[str],
) -> None:
    line, result = _result_line_and_json([str(BOX), "--set", "states.reach.timeout=0.05"], capsys)
    assert result["success"] is False and "holding" not in result
    assert "figures" not in line and line.startswith("box_on_coaster: FAILURE: failed after ")


# -- exit statuses of signals -------------------------------------------------------------
@pytest.mark.parametrize(
    ("success", "stopped_by", "code"),
    [
        (True, None, 0),
        (False, None, 1),  # the job failed (timed out, or interrupted from Python)
        (False, int(signal.SIGINT), 130),
        (False, int(signal.SIGTERM), 143),
    ],
)
def test_exit_status_of_a_run(success: bool, stopped_by: int | None, code: int) -> None:
    assert exit_status(success, stopped_by) == code


def _has_telemetry(log: Path) -> bool:
    from orchestrator.logging.log_reader import LogError, read_log

    try:
        return bool(read_log(log).topic("/robot/joint_states"))
    except LogError:  # not there yet, or no record in it yet
        return False


@pytest.mark.skipif(sys.platform == "win32", reason="signals to one process are POSIX")
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signalled_run_exits_128_plus_the_signal_with_a_finished_log(
    sig: signal.Signals, code: int, pour_task: Path, tmp_path: Path
) -> None:
    from orchestrator.logging.log_reader import read_log

    log = tmp_path / "signalled.mcap"
    proc = subprocess.Popen(
        [*cli("run_task"), str(pour_task), "--realtime", "--log", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=cli_env(),
    )
    try:
        # the loop runs (its stop flag is installed) once telemetry reaches the file
        for _ in range(2400):  # a bound on the polls, not a claim about speed
            if proc.poll() is not None or _has_telemetry(log):
                break
            try:
                proc.wait(0.05)
            except subprocess.TimeoutExpired:
                pass
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert f"interrupted by {sig.name}" in out and "Traceback" not in err
    run = read_log(log)
    assert run.complete and run.result["reason"] == f"interrupted by {sig.name}"


# -- a reader that stops reading -----------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        ["task_log", "{log}"],
        ["task_log", "summary", "{log}", "--json"],
        ["task_log", "transitions", "{log}", "--json"],
        ["task_log", "export", "{log}", "--topics", "/robot/joint_states", "-o", "-"],
        ["run_task", "--schema"],
        ["run_task", "--version"],
        ["run_task", str(BOX), "--diagram", "-"],
    ],
)
def test_a_closed_stdout_ends_the_output_quietly(args: list[str], box_log: Path) -> None:
    proc = _closed_reader([*cli(args[0]), *(a.format(log=box_log) for a in args[1:])])
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # no BrokenPipeError, no "Exception ignored"


@pytest.mark.parametrize(("extra", "code"), [([], 0), (["--set", "states.reach.timeout=0.05"], 1)])
def test_a_closed_stdout_keeps_the_jobs_exit_status(extra: list[str], code: int) -> None:
    proc = _closed_reader([*cli("run_task"), str(BOX), "--no-log", *extra])
    assert proc.returncode == code, proc.stderr
    assert proc.stderr == ""


def test_a_closed_stdout_keeps_recovers_exit_status(box_log: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(box_log.read_bytes()[:20_000])
    proc = _closed_reader([*cli("task_log"), "recover", str(cut), "-o", str(tmp_path / "f.mcap")])
    assert proc.returncode == 3, proc.stderr  # the tail was lost, whoever reads
    assert proc.stderr == ""


# -- the Python API ------------------------------------------------------------------------
def test_the_package_exports_load_run_and_read(tmp_path: Path) -> None:
    from orchestrator import load_task_file, read_log
    from orchestrator import run_task as run

    result, path = run(load_task_file(BOX), log_path=tmp_path / "api.mcap")
    assert result.success and path == tmp_path / "api.mcap"
    assert read_log(path).result["outcome"] == "done"
    assert set(orchestrator.__all__) >= {"load_task_file", "run_task", "read_log", "__version__"}


def test_overrides_as_a_mapping_are_the_same_as_key_value_strings() -> None:
    import numpy as np

    as_list = orchestrator.load_task_file(
        BOX,
        [
            "states.reach.timeout=5",
            "states.lower.tolerances.position_m=1.0e-05",
            "description=yes",
            "scene.objects.box.range.position=[0.01, 0.03]",
        ],
        check_world=False,
    )
    as_dict = orchestrator.load_task_file(
        BOX,
        {
            "states.reach.timeout": 5,
            "states.lower.tolerances.position_m": np.float64(1e-05),
            "description": "yes",  # a string, not YAML 1.1's true
            "scene.objects.box.range.position": np.array([0.01, 0.03]),
        },
        check_world=False,
    )
    assert as_dict.task == as_list.task
    assert as_dict.task.states["reach"].timeout == 5
    assert as_dict.task.description == "yes"


def test_overrides_that_are_neither_are_a_type_error() -> None:
    with pytest.raises(TypeError, match=r"expected a mapping .* or a list of 'KEY=VALUE'"):
        text: Any = "states.reach.timeout=5"  # one string, not a list of them
        orchestrator.load_task_file(BOX, text, check_world=False)
    with pytest.raises(
        TaskFileError, match=r"override states.reach.timeout: object .* is not plain data"
    ):
        orchestrator.load_task_file(BOX, {"states.reach.timeout": object()}, check_world=False)


def test_override_values_are_taken_as_they_are_not_read_as_yaml() -> None:
    """A mapping's values are Python data: a string that YAML would read as a number or a
    boolean stays a string."""
    for text in ("", "on", "0o17", "a: b", "1e-05", "null"):
        loaded = orchestrator.load_task_file(BOX, {"description": text}, check_world=False)
        assert loaded.task.description == text
    timed = orchestrator.load_task_file(BOX, {"states.reach.timeout": 2.5}, check_world=False)
    assert timed.task.states["reach"].timeout == 2.5
    with pytest.raises(TaskFileError, match=r"a value of more than 65536 characters"):
        orchestrator.load_task_file(BOX, {"description": "x" * 70_000}, check_world=False)


@pytest.mark.parametrize(
    ("code", "loaded"),
    [
        ("import orchestrator", False),
        ("import hal", False),
        ("import hal; hal.__version__", False),
        ("from hal import SimBaxter", True),
    ],
)
def test_the_packages_load_pinocchio_only_when_the_robot_is_used(code: str, loaded: bool) -> None:
    check = f"{code}; import sys; print('pinocchio' in sys.modules)"
    proc = subprocess.run(
        [sys.executable, "-c", check],
        capture_output=True,
        text=True,
        env=cli_env(),
        timeout=TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(loaded)


def _catches(pid: int, sig: signal.Signals) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (its /proc status' SigCgt)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(
        (line.split()[1] for line in status.splitlines() if line.startswith("SigCgt")), "0"
    )
    return bool(int(caught, 16) >> (int(sig) - 1) & 1)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_while_the_skills_train_is_one_line_and_its_status(
    pour_task: Path, tmp_path: Path, sig: signal.Signals
) -> None:
    """Outside the control loop (a cold start trains first) SIGTERM and SIGHUP stop the
    command as Ctrl-C does: one line, 128 + the signal, nothing left running."""
    args = [
        *cli("run_task"),
        str(pour_task),
        "--set",
        f"models_dir={tmp_path / 'models'}",  # an empty cache: the skills train first
        "--log",
        str(tmp_path / "run.mcap"),
    ]
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, text=True, env=cli_env())
    try:
        for _ in range(100_000):  # until its handler is installed (bounded)
            if _catches(proc.pid, sig) or proc.poll() is not None:
                break
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        proc.kill()
    assert proc.returncode == 128 + int(sig), err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == f"run-task: interrupted by {sig.name}"
