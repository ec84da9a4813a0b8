"""Log faults: each ends the run in a named outcome, or refuses it in one line, and keeps
what reached the file readable.

| fault | test | outcome |
|---|---|---|
| a full disk (ENOSPC after N bytes), inline writer | ``test_a_full_disk_ends_the_run_with_log_error_keeping_what_was_flushed`` | ``log_error`` -> ``failed``, arms stopped at that tick |
| the same, writer process | ``test_a_full_disk_under_the_writer_process_ends_the_run_with_log_error`` | ``log_error`` |
| ``/dev/full`` as the log's stream | ``test_a_real_full_device_as_the_log_stream_ends_with_log_error`` | ``log_error`` |
| a full disk at the summary (after the job's final) | ``test_a_full_disk_at_the_summary_makes_the_result_log_error`` | result ``log_error`` |
| a full disk from ``run-task`` | ``test_run_task_on_a_full_disk_prints_one_line_and_exits_1`` | exit 1, no traceback |
| the writer process killed | ``test_a_killed_writer_process_ends_the_run_in_one_line`` | ``log_error``, exit 1 |
| two runs on one ``--log`` | ``test_a_second_run_on_a_log_another_run_writes_is_refused`` | exit 2 |
| an earlier log at the path | ``test_an_earlier_log_is_replaced_with_a_warning`` | replaced, warning |
| a run that never ends | ``test_a_run_that_never_ends_is_stopped_by_the_log_size_limit`` | ``log_full`` |
| bad log paths | ``test_a_log_path_no_run_can_write_is_refused_in_one_line`` | exit 2 |
| truncated logs (60 cuts) | ``test_every_truncation_of_a_finished_log_reads_and_recovers`` | all whole chunks kept |
| corrupted logs (20 x 64 bytes) | ``test_corrupted_bytes_lose_only_the_chunks_they_touch`` | all other chunks kept |
| Ctrl-C-like end while teaching | ``test_a_log_failure_while_teaching_ends_the_state_with_its_outcome`` | ``log_error`` |

Faults are injected through :func:`orchestrator.logging.mcap_logger.open_log` (the log's
stream), a writer process that kills itself, and a second process holding the path.
Every wait is bounded; nothing depends on wall-clock durations; offsets are seeded.
"""

# ruff: noqa: E501 (the table above: one fault per line)
from __future__ import annotations

import dataclasses
import errno
import io
import json
import logging
import multiprocessing
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from orchestrator.cli import run_task as run_task_cli
from orchestrator.cli import task_log
from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.logging import mcap_logger
from orchestrator.logging.log_reader import LogError, read_log
from orchestrator.logging.mcap_logger import LogPathError, McapLogger
from orchestrator.logging.recover import recover_log
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.models import LoggingSpec
from orchestrator.session import default_log_path, run_task
from orchestrator.skill_runner import train_runners
from orchestrator.world_setup import build_robot

from .conftest import REPO, cli, cli_env

TASKS = REPO / "tasks"
ENOSPC = f"[Errno {errno.ENOSPC}] {os.strerror(errno.ENOSPC)}"


# -- a disk that fills up -------------------------------------------------------------------
class FullDisk(io.RawIOBase):
    """A log file on a disk with ``budget`` bytes free (None: no limit): a write past them
    writes what fits and raises ENOSPC, as a full disk does; ``summary``: the write of the
    data end record (the summary's start) raises it. Each flush notes the bytes written so
    far in ``<log>.flushed`` (visible from a writer process too)."""

    def __init__(self, path: Path, budget: int | None, summary: bool = False) -> None:
        super().__init__()
        self._file = path.open("wb", buffering=0)
        self._marker = path.with_name(path.name + ".flushed")
        self._left = budget
        self._summary = summary
        self.written = 0
        self.name = str(path)

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        data = bytes(data)
        if self._summary and data[:9] == b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = len(data) if self._left is None else min(len(data), self._left)
        self._file.write(data[:n])
        self.written += n
        if self._left is not None:
            self._left -= n
        if n < len(data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return n

    def flush(self) -> None:
        self._marker.write_text(str(self.written))

    def close(self) -> None:
        self._file.close()
        super().close()


def full_disk(monkeypatch: pytest.MonkeyPatch, budget: int | None, summary: bool = False) -> None:
    """Every log of the test goes to a :class:`FullDisk`."""
    monkeypatch.setattr(mcap_logger, "open_log", lambda path: FullDisk(path, budget, summary))


def inline_writer(monkeypatch: pytest.MonkeyPatch) -> None:
    """``run_task`` writes its log in-process (as in a sweep's worker)."""
    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())


@dataclasses.dataclass
class Ran:
    result: RunResult
    loop: ControlLoop
    ends: list[tuple[float, str, str]]  # (robot time, outcome, reason) of each end_run

    @property
    def outcome(self) -> str:
        """The named outcome: the one the run was ended with, else the result's."""
        return self.ends[0][1] if self.ends else self.result.outcome


def ran(loaded: Any, path: Path | str, **kw: Any) -> Ran:
    """``run_task`` recording the loop and the ``end_run`` call that ended it."""
    loops: list[ControlLoop] = []
    ends: list[tuple[float, str, str]] = []
    real = ControlLoop.end_run

    def spy(loop: ControlLoop, outcome: str, reason: str) -> None:
        if not loop.finished and not ends:  # the call that ends the run
            ends.append((loop.robot.time, outcome, reason))
        real(loop, outcome, reason)

    ControlLoop.end_run = spy  # type: ignore[method-assign]
    try:
        result, _ = run_task(loaded, log_path=path, on_loop=loops.append, **kw)
    finally:
        ControlLoop.end_run = real  # type: ignore[method-assign]
    return Ran(result, loops[0], ends)


def flushed_prefix(path: Path, tmp_path: Path) -> Path | None:
    """The log as it was at its last successful flush (None: never flushed)."""
    marker = path.with_name(path.name + ".flushed")
    if not marker.exists():
        return None
    prefix = tmp_path / "prefix.mcap"
    prefix.write_bytes(path.read_bytes()[: int(marker.read_text())])
    return prefix


def check_log_error(run: Ran, path: Path, tmp_path: Path) -> None:
    """Ended with ``log_error`` through the failure final, one line naming the file and
    the OS error, and every message flushed before the failure is in the file."""
    assert run.outcome == "log_error"
    result = run.result
    assert not result.success and run.loop.finished
    assert "\n" not in result.reason
    assert str(path) in result.reason and ENOSPC in result.reason
    if run.ends:  # during the run: no robot step after the failure
        assert result.outcome == "failed"
        assert result.time == run.ends[0][0]
        assert run.loop.last_ending is not None and run.loop.last_ending.outcome == "log_error"
    log = read_log(path)  # never raises on what the failure left
    assert not log.complete or not run.ends
    prefix = flushed_prefix(path, tmp_path)
    if prefix is not None and prefix.stat().st_size >= 8:
        before = read_log(prefix).counts()
        assert all(log.counts()[topic] >= n for topic, n in before.items())


# -- a full disk ----------------------------------------------------------------------------
@pytest.mark.parametrize("budget", [100, 3_000, 60_000, 150_000, 300_000])
def test_a_full_disk_ends_the_run_with_log_error_keeping_what_was_flushed(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, budget: int
) -> None:
    inline_writer(monkeypatch)
    full_disk(monkeypatch, budget)
    path = tmp_path / "full.mcap"
    run = ran(load_task_file(pour_task), path)
    check_log_error(run, path, tmp_path)
    assert run.ends  # this early, during the run
    if budget >= 150_000:
        assert len(read_log(path).messages) > 0


def test_a_real_full_device_as_the_log_stream_ends_with_log_error(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full here")
    inline_writer(monkeypatch)
    monkeypatch.setattr(mcap_logger, "open_log", lambda path: open("/dev/full", "wb"))
    path = tmp_path / "device.mcap"
    run = ran(load_task_file(pour_task), path)
    assert run.outcome == "log_error" and run.result.outcome == "failed"
    assert str(path) in run.result.reason and ENOSPC in run.result.reason
    assert not (tmp_path / "device.mcap.lock").exists()  # released


def test_a_full_disk_at_the_summary_makes_the_result_log_error(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    inline_writer(monkeypatch)
    full_disk(monkeypatch, None, summary=True)
    path = tmp_path / "summary.mcap"
    run = ran(load_task_file(pour_task), path)
    assert not run.ends and run.result.outcome == "log_error" and not run.result.success
    assert run.result.reason.startswith(f"cannot write the log {path}: {ENOSPC}")
    assert run.result.reason.endswith("(the job had ended: done, goal reached, checks passed)")
    log = read_log(path)  # every chunk is there, the summary is not
    assert not log.complete and [t["dest"] for t in log.transitions][-1] == "done"


_PROCESS_RUNS = """
import json, sys
from pathlib import Path
from orchestrator.logging import mcap_logger
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.models import LoggingSpec
from tests.orchestrator.test_log_faults import FullDisk, ran
task, out = Path(sys.argv[1]), Path(sys.argv[2])
for budget in map(int, sys.argv[3:]):
    mcap_logger.open_log = lambda path: FullDisk(path, budget)
    kinds = []
    real = mcap_logger.McapLogger.__init__
    def init(self, *a, **k):
        real(self, *a, **k)
        kinds.append(self.writer_kind)
    mcap_logger.McapLogger.__init__ = init
    path = out / f"full-{budget}.mcap"
    run = ran(load_task_file(task), path)
    mcap_logger.McapLogger.__init__ = real
    print(json.dumps({"budget": budget, "path": str(path), "kind": kinds[0], "outcome": run.outcome,
                      "result": run.result.outcome, "reason": run.result.reason,
                      "time": run.result.time, "ends": run.ends}))
"""


def test_a_full_disk_under_the_writer_process_ends_the_run_with_log_error(
    pour_task: Path, tmp_path: Path
) -> None:
    # a fresh process: this one may run threads (which keep the log in-process)
    budgets = [100, 60_000, 300_000]
    proc = subprocess.run(
        [sys.executable, "-c", _PROCESS_RUNS, str(pour_task), str(tmp_path), *map(str, budgets)],
        capture_output=True,
        text=True,
        env=cli_env(),
        cwd=REPO,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    runs = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["budget"] for r in runs] == budgets
    for r in runs:
        path = Path(r["path"])
        assert r["kind"] == "process"
        assert r["outcome"] == "log_error" and r["result"] in ("failed", "log_error")
        assert "\n" not in r["reason"] and f"cannot write the log {path}: {ENOSPC}" in r["reason"]
        if r["ends"]:
            assert r["time"] == r["ends"][0][0]  # no robot step after the failure
        log = read_log(path)
        prefix = flushed_prefix(path, tmp_path)
        if prefix is not None and prefix.stat().st_size >= 8:
            assert len(log.messages) >= len(read_log(prefix).messages)


def test_run_task_on_a_full_disk_prints_one_line_and_exits_1(
    pour_task: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    inline_writer(monkeypatch)
    full_disk(monkeypatch, 60_000)
    path = tmp_path / "cli.mcap"
    assert run_task_cli.main([str(pour_task), "--log", str(path)]) == 1
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    line = out.splitlines()[0]
    assert line.startswith("pour: FAILURE: failed after ")
    assert (
        f"cannot write the log {path}: {ENOSPC}; messages up to the last flush are kept"
        f" (`task-log recover {path} -o FIXED.mcap` rebuilds an indexed file)"
    ) in line
    assert task_log.main(["recover", str(path), "-o", str(tmp_path / "fixed.mcap")]) == 3
    with (tmp_path / "fixed.mcap").open("rb") as f:
        assert make_reader(f).get_summary() is not None


# -- a killed writer process ----------------------------------------------------------------
_KILLED_WRITER = """
import os, signal, sys
from orchestrator.cli.run_task import main
from orchestrator.logging import mcap_logger
from orchestrator.logging.writer_process import ProcessWriter

class Doomed(ProcessWriter):
    sends = 0
    def send(self, data):
        Doomed.sends += 1
        if Doomed.sends == 15:  # mid-run (of ~35 batches); SIGKILL, as the OOM killer sends
            os.kill(self.process.pid, signal.SIGKILL)
            self.process.join()
        super().send(data)

mcap_logger.ProcessWriter = Doomed
sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_writer_process_ends_the_run_in_one_line(pour_task: Path, tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.run(
        [sys.executable, "-c", _KILLED_WRITER, str(pour_task), "--log", str(path), "--json"],
        capture_output=True,
        text=True,
        env=cli_env(),
        cwd=REPO,
        timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "after the file" not in proc.stderr
    result = json.loads(proc.stdout.splitlines()[-1])
    assert result["outcome"] == "failed" and result["success"] is False  # the failure final
    assert result["reason"] == (
        f"the log writer process of {path} died (signal 9, SIGKILL) before the file was"
        f" finished; messages up to the last flush are kept (`task-log recover {path} -o"
        " FIXED.mcap` rebuilds an indexed file)"
    )
    log = read_log(path)
    assert not log.complete and "result" not in log.metadata
    assert not path.with_name(path.name + ".lock").exists()
    report = recover_log(path, tmp_path / "fixed.mcap")
    assert not report.complete


# -- two runs, one file ---------------------------------------------------------------------
def test_a_second_run_on_a_log_another_run_writes_is_refused(
    pour_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "shared.mcap"
    lock = path.with_name(path.name + ".lock")
    first = subprocess.Popen(
        [*cli("run_task"), str(pour_task), "--log", str(path), "--realtime", "--quiet"],
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120.0  # a bound, not a measurement
        while first.poll() is None and time.monotonic() < deadline:
            if lock.exists() and lock.read_text().strip() == str(first.pid):
                break
            time.sleep(0.02)
        assert lock.read_text().strip() == str(first.pid), "the first run never held the log"
        assert run_task_cli.main([str(pour_task), "--log", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (
            f"run-task: {pour_task}: {path} is being written by another run (pid {first.pid})"
        )
        while first.poll() is None and time.monotonic() < deadline:  # its loop runs
            if path.exists() and path.stat().st_size > 0:
                break
            time.sleep(0.02)
        first.send_signal(signal.SIGINT)
        _, first_err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate(timeout=30)
    assert first.returncode in (1, 130) and "Traceback" not in first_err
    log = read_log(path)  # the first run's log alone, finished
    assert log.complete and log.result["outcome"] == "failed"
    assert log.transitions[-1]["trigger"] == "interrupted"
    assert not lock.exists()


def test_an_earlier_log_is_replaced_with_a_warning_and_another_file_is_not(
    pour_task: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
    capsys: pytest.CaptureFixture[str],
) -> None:
    inline_writer(monkeypatch)
    earlier = tmp_path / "earlier.mcap"
    earlier.write_bytes(b"\x89MCAP0\r\n" + b"a killed run")
    with caplog.at_level(logging.WARNING):
        assert run_task_cli.main([str(pour_task), "--log", str(earlier), "--quiet"]) == 0
    assert f"replacing the earlier log {earlier}" in caplog.messages
    assert read_log(earlier).complete
    notes = tmp_path / "notes.txt"
    notes.write_text("not a log")
    assert run_task_cli.main([str(pour_task), "--log", str(notes)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"run-task: {pour_task}: {notes}: an existing file that is not an MCAP log;"
        " not replacing it"
    )
    assert notes.read_text() == "not a log"


# -- a log without end ----------------------------------------------------------------------
def test_a_run_that_never_ends_is_stopped_by_the_log_size_limit(
    pour_task: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    inline_writer(monkeypatch)
    limit = 10**6
    # a pour that dwells as long as the schema allows (10 robot minutes, ~13 MB of log)
    overrides = ["states.pour.timeout=3600", "states.pour.dwell=600"]
    if "max_mb" in LoggingSpec.model_fields:
        overrides.append("logging.max_mb=1")
    else:  # the logger's default, until the schema has the field
        monkeypatch.setattr(mcap_logger, "MAX_BYTES", limit)
    loaded = load_task_file(pour_task, overrides)
    path = tmp_path / "endless.mcap"
    run = ran(loaded, path)
    assert run.outcome == "log_full" and run.result.outcome == "failed"
    assert run.result.reason == (
        f"the log {path} reached its size limit of 1 MB ({limit} bytes); the run is stopped"
        " and the log finished"
    )
    log = read_log(path)
    assert log.complete and log.result["outcome"] == "failed"
    assert log.transitions[-1]["trigger"] == "log_full"
    assert path.stat().st_size <= limit + (256 << 10)  # the batch in flight, the summary


def test_the_size_limit_is_a_logger_parameter(pour_task: Path, tmp_path: Path) -> None:
    loaded = load_task_file(pour_task)
    loop = ControlLoop(loaded, build_robot(loaded), train_runners(loaded))
    path = tmp_path / "small.mcap"
    logger = McapLogger(path, loop, {"task": "pour"}, max_bytes=300_000)
    result = loop.run()
    logger.close(result)
    assert loop.last_ending is not None and loop.last_ending.outcome == "log_full"
    assert "(300000 bytes)" in result.reason and read_log(path).complete


# -- paths ----------------------------------------------------------------------------------
def _path_cases(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("x")
    return {
        "log_is_a_folder": (
            ["--log", str(tmp_path)],
            f"{tmp_path}: a folder, not a log file (name the .mcap file in it)",
        ),
        "log_under_a_file": (
            ["--log", str(a_file / "run.mcap")],
            f"{a_file / 'run.mcap'}: {a_file} is a file, not a folder",
        ),
        "dev_full": (
            ["--log", "/dev/full"],
            "/dev/full: not a regular file (a device, a pipe); a log is a file",
        ),
        "logging_dir_is_a_file": (["--set", f"logging.dir={a_file}"], f"{a_file} is a file"),
        "name_escapes_its_folder": (["--set", "name=../../escaped"], "escaped"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "log_is_a_folder",
        "log_under_a_file",
        "dev_full",
        "logging_dir_is_a_file",
        "name_escapes_its_folder",
    ],
)
def test_a_log_path_no_run_can_write_is_refused_in_one_line(
    pour_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    if case == "dev_full" and not Path("/dev/full").exists():
        pytest.skip("no /dev/full here")
    args, expected = _path_cases(tmp_path)[case]
    before = _where_logs_go(tmp_path, pour_task)
    assert run_task_cli.main([str(pour_task), *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.startswith(f"run-task: {pour_task}") and expected in err
    assert _where_logs_go(tmp_path, pour_task) == before  # nothing written


def _where_logs_go(tmp_path: Path, task: Path) -> set[Path]:
    """The files of ``tmp_path``, of the task's ``logging.dir`` (``../logs``) and any
    ``escaped*`` file up to three folders above it."""
    logs = task.parent.parent / "logs"
    found = set(tmp_path.rglob("*")) | (set(logs.rglob("*")) if logs.exists() else set())
    for up in (logs, *logs.parents[:3]):
        found |= set(up.glob("escaped*"))
    return found


def test_the_default_log_is_in_logging_dir_relative_to_the_task_file(pour_task: Path) -> None:
    loaded = load_task_file(pour_task, ["logging.dir=../logs"])
    path = default_log_path(loaded)
    assert ".." not in path.parts
    assert path.parent.resolve() == (pour_task.parent.parent / "logs").resolve()
    assert path.name.startswith("pour-") and path.suffix == ".mcap"
    escaped = dataclasses.replace(
        loaded, task=loaded.task.model_copy(update={"name": "../../escaped"})
    )  # past the schema's own check
    with pytest.raises(
        LogPathError, match=r"the task's name '\.\./\.\./escaped' would put its log"
    ):
        default_log_path(escaped)


# -- damaged files --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished_log(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished pour log in 16 KiB chunks (many chunks to damage)."""
    path = tmp_path_factory.mktemp("damage") / "pour.mcap"
    result, _ = run_task(load_task_file(pour_task, ["logging.chunk_kib=16"]), seed=2, log_path=path)
    assert result.success
    return path


def _chunk_messages(path: Path) -> list[tuple[int, int, int]]:
    """Each chunk of a finished log as ``(start, end, messages)``, by the mcap library."""
    data = path.read_bytes()
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    out = []
    for index in summary.chunk_indexes:
        start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[start + 9 : end])))
        records = breakup_chunk(chunk, validate_crc=True)
        out.append((start, end, sum(isinstance(r, Message) for r in records)))
    return out


def _check_damaged(path: Path, out: Path, at_least: int) -> None:
    """``read_log`` and ``recover_log`` read ``path`` without raising; the recovered file
    is a valid MCAP file whose summary the mcap reader reads; both keep >= ``at_least``."""
    log = read_log(path)
    report = recover_log(path, out)
    with out.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == report.messages
    assert len(log.messages) >= report.messages >= at_least
    assert not out.with_name(out.name + ".part").exists()


def test_every_truncation_of_a_finished_log_reads_and_recovers(
    finished_log: Path, tmp_path: Path
) -> None:
    data = finished_log.read_bytes()
    chunks = _chunk_messages(finished_log)
    rng = random.Random(20240611)
    cut_file = tmp_path / "cut.mcap"
    for cut in sorted(rng.randrange(8, len(data)) for _ in range(60)):
        cut_file.write_bytes(data[:cut])
        whole = sum(n for start, end, n in chunks if end <= cut)
        _check_damaged(cut_file, tmp_path / "fixed.mcap", whole)


def test_corrupted_bytes_lose_only_the_chunks_they_touch(
    finished_log: Path, tmp_path: Path
) -> None:
    data = finished_log.read_bytes()
    chunks = _chunk_messages(finished_log)
    total = sum(n for _, _, n in chunks)
    assert len(chunks) > 20 and len(read_log(finished_log).messages) == total
    rng = random.Random(64)
    bad_file = tmp_path / "bad.mcap"
    for _ in range(20):
        at = rng.randrange(0, len(data) - 64)
        bad = bytearray(data)
        bad[at : at + 64] = rng.randbytes(64)
        bad_file.write_bytes(bytes(bad))
        untouched = sum(n for start, end, n in chunks if end <= at or start >= at + 64)
        _check_damaged(bad_file, tmp_path / "fixed.mcap", untouched)


def test_a_file_with_no_mcap_in_it_is_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, content in (("empty.mcap", b""), ("text.mcap", b"hello\n" * 100)):
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(LogError, match=f"{path}: "):
            read_log(path)
        with pytest.raises(LogError):
            recover_log(path, tmp_path / "out.mcap")
        assert not (tmp_path / "out.mcap").exists()
        assert task_log.main(["summary", str(path)]) == 2
        assert task_log.main(["recover", str(path), "-o", str(tmp_path / "o.mcap")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 2 and all(line.startswith(f"task-log: {path}: ") for line in err)


def test_recover_refuses_to_write_over_its_source(finished_log: Path) -> None:
    with pytest.raises(LogError, match="the log itself"):
        recover_log(finished_log, finished_log)
    assert read_log(finished_log).complete


# -- the control loop -----------------------------------------------------------------------
def test_a_log_failure_while_teaching_ends_the_state_with_its_outcome(tmp_path: Path) -> None:
    from hal.mocap.mcap_io import write_session_mcap
    from hal.mocap.session import read_session

    session = write_session_mcap(
        tmp_path / "session.mcap", read_session(TASKS / "sessions" / "grasp_bottle.mcap")
    )
    overrides = [
        f"robot.mocap.session={session}",
        f"states.teach.teach.record={tmp_path / 'demo.mcap'}",
    ]
    loaded = load_task_file(TASKS / "teach_grasp.yaml", overrides)

    def fail_the_log(loop: ControlLoop) -> None:
        active = loop.active
        if active is not None and loop.robot.time - active.started >= 1.0:
            loop.end_run("log_error", "cannot write the log X: disk full")

    result, _ = run_task(
        loaded, log_path="", on_loop=lambda loop: loop.subscribe_tick(fail_the_log)
    )
    assert result.outcome == "failed" and result.reason.startswith(
        "cannot write the log X: disk full"
    )
    assert not (tmp_path / "demo.mcap").exists()
