"""run-task sweep: many worlds in worker processes (and on Ray), summary, plot, logs."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from orchestrator.cli import run_task as run_task_cli
from orchestrator.logging.log_reader import read_log
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task
from orchestrator.sweep import SweepOptions, SweepResult, parse_seeds, run_sweep
from orchestrator.sweep.errors import SweepError
from orchestrator.sweep.git_state import git_state
from orchestrator.sweep.seed_range import chunk_size, chunks

from .conftest import cli, cli_env

SEEDS = range(6)


def deterministic(summary: dict[str, Any]) -> dict[str, Any]:
    """The summary without its ``run`` key (backend, workers, wall-clock times)."""
    return {k: v for k, v in summary.items() if k != "run"}


def sweep(task: Path, out: Path, seeds: range = SEEDS, **kw: Any) -> SweepResult:
    return run_sweep(SweepOptions(task_path=task, seeds=seeds, out_dir=out, **kw))


@pytest.fixture(scope="module")
def two_workers(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> SweepResult:
    """Seeds 0:6 on two worker processes."""
    return sweep(pour_task, tmp_path_factory.mktemp("sweep2"), workers=2)


# -- seeds --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "expected"), [("0:1000", range(1000)), ("5:7", range(5, 7)), ("12", range(12))]
)
def test_seeds_are_a_half_open_range_or_a_count(text: str, expected: range) -> None:
    assert parse_seeds(text) == expected


@pytest.mark.parametrize("text", ["7:5", "3:3", "-1:4", "a:b", "1:2:3", "", "0"])
def test_bad_seeds_are_refused_with_the_allowed_forms(text: str) -> None:
    with pytest.raises(SweepError, match=r"--seeds: expected"):
        parse_seeds(text)


def test_chunks_cover_every_seed_once_in_order() -> None:
    size = chunk_size(1000, 2)
    parts = chunks(range(3, 1003), size)
    assert [s for part in parts for s in part] == list(range(3, 1003))
    assert 1 <= size <= 8 and all(len(p) == size for p in parts[:-1])


# -- the process pool ---------------------------------------------------------------------
def test_sweep_matches_in_process_runs_seed_by_seed(
    two_workers: SweepResult, pour_task: Path
) -> None:
    loaded = load_task_file(pour_task)
    assert [r.seed for r in two_workers.records] == list(SEEDS)
    for record in two_workers.records:
        result, _ = run_task(loaded, seed=record.seed, log_path="")
        assert record.outcome == result.outcome
        assert record.success == result.success
        assert record.time == pytest.approx(result.time, abs=1e-4)
        assert record.poured_ml == pytest.approx(result.poured_ml, abs=1e-4)
        assert record.spilled_ml == pytest.approx(result.spilled_ml, abs=1e-4)
        assert sum(record.state_time_s.values()) == pytest.approx(result.time, abs=0.02)
    s = two_workers.summary
    assert s["n_worlds"] == len(SEEDS) and s["seeds"] == "0:6" and not s["interrupted"]
    assert s["n_success"] == sum(r.success for r in two_workers.records)
    assert s["success_rate"] == pytest.approx(s["n_success"] / len(SEEDS))
    assert sum(s["outcomes"].values()) == len(SEEDS)
    assert s["run"]["backend"] == "process" and s["run"]["workers"] == 2


def test_summary_has_the_figures_the_report_renders(
    two_workers: SweepResult, pour_task: Path
) -> None:
    s = json.loads(two_workers.summary_path.read_text())
    # the task file's repository (null here unless the temporary folder lies in a work tree)
    assert s["git"] == git_state(pour_task.parent)
    assert s == json.loads(json.dumps(two_workers.summary))
    assert set(s["time_per_state_s"]) >= {
        f"{state}.{stat}"
        for state in ("grasp_bottle", "reach_glass", "pour")
        for stat in ("mean", "p50", "p95", "max")
    }
    assert set(s["spilled_ml"]) >= {"mean", "max", "fraction_over_threshold", "threshold_ml"}
    assert s["spilled_ml"]["threshold_ml"] == pytest.approx(0.05 * 200)
    assert {"mean", "max"} <= set(s["poured_ml"])
    assert s["failures_plot"] == "failures.png"
    assert (two_workers.out_dir / "failures.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (two_workers.out_dir / "worlds.jsonl").read_text().splitlines()
    assert [json.loads(line)["seed"] for line in lines] == list(SEEDS)
    # every mapping is flat: the generic report section draws each as a table
    assert all(
        not isinstance(x, (dict, list)) for v in s.values() if isinstance(v, dict)
        for x in v.values()
    )


def test_summary_is_the_same_with_one_worker_and_logs_are_readable(
    two_workers: SweepResult, pour_task: Path, tmp_path: Path
) -> None:
    one = sweep(pour_task, tmp_path / "one", workers=1, keep_logs=True)
    assert deterministic(one.summary) == deterministic(two_workers.summary)
    for record in one.records:
        assert record.log == f"logs/pour-seed{record.seed}.mcap"
        log = read_log(one.out_dir / record.log)
        assert log.result["outcome"] == record.outcome
        assert log.result["poured_ml"] == pytest.approx(record.poured_ml, abs=1e-3)
        assert log.complete and log.metadata["run"]["seed"] == record.seed
    assert not (two_workers.out_dir / "logs").exists()  # logs only on request


def test_a_world_that_raises_is_an_error_record_and_the_sweep_goes_on(
    pour_task: Path, tmp_path: Path
) -> None:
    # a glass range the left arm cannot reach for most seeds: building those worlds raises
    res = sweep(pour_task, tmp_path / "err", seeds=range(4), workers=2,
                overrides=("robot.world.glass.range=[0.6, 0.6, 0.6]",))
    s = res.summary
    assert s["n_worlds"] == 4 and s["n_errors"] >= 1
    assert s["outcomes"]["error"] == s["n_errors"] == s["causes"]["error"]
    assert all("cannot reach the glass offset" in e["error"] for e in s["errors"])
    errored = [r for r in res.records if r.errored]
    assert all(not r.success and r.glass_xy is None for r in errored)


# -- the commit ---------------------------------------------------------------------------
def _git(cwd: Path, *args: str) -> str:
    """Run git hermetically (no user config needed, no hooks) in ``cwd``."""
    config = ["-c", "user.name=test", "-c", "user.email=test@example.com",
              "-c", "commit.gpgsign=false", "-c", "core.hooksPath=/dev/null"]
    out = subprocess.run(["git", *config, *args], cwd=cwd, check=True, capture_output=True,
                         text=True)
    return out.stdout.strip()


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_git_state_is_the_commit_and_whether_the_tree_has_changes(tmp_path: Path) -> None:
    (tmp_path / "tasks").mkdir()
    task = tmp_path / "tasks" / "pour.yaml"
    task.write_text("version: 1\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-q", "-m", "first")
    head = _git(tmp_path, "rev-parse", "HEAD")
    assert git_state(task.parent) == {"commit": head, "dirty": False}
    task.write_text("version: 2\n")
    assert git_state(task.parent) == {"commit": head, "dirty": True}


def test_git_state_is_null_without_git_or_a_repository(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    null = {"commit": None, "dirty": None}
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))  # no repository above
    plain = tmp_path / "plain"
    plain.mkdir()
    assert git_state(plain) == null
    assert git_state(tmp_path / "missing") == null
    if shutil.which("git") is not None:  # a repository without a commit
        _git(plain, "init", "-q")
        assert git_state(plain) == null
    sleep = shutil.which("sleep")
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    assert git_state(plain) == null  # git not found
    if os.name == "posix" and sleep is not None:  # a git that hangs is given up on
        bin_dir = tmp_path / "bin"
        bin_dir.mkdir()
        (bin_dir / "git").write_text(f"#!/bin/sh\nexec {sleep} 30\n")
        (bin_dir / "git").chmod(0o755)
        monkeypatch.setenv("PATH", str(bin_dir))
        t0 = time.perf_counter()
        assert git_state(plain, timeout_s=0.2) == null
        assert 0.2 <= time.perf_counter() - t0 < 5


# -- the command line ---------------------------------------------------------------------
def test_help_of_run_task_mentions_the_sweep(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        run_task_cli.main(["--help"])
    assert "run-task sweep TASK.yaml" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seeds", "9:3"], "--seeds: expected 0 <= A < B"),
        (["--workers", "0"], "--workers: expected a positive number"),
        (["--workers", "two"], "argument --workers: invalid int value"),
        (["--set", "states.pour.timeout=-1"], "field states.pour.timeout"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_invalid_input_exits_2_with_one_line(
    pour_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    args: list[str], message: str,
) -> None:
    with pytest.raises(SystemExit) as exc:
        code = run_task_cli.main(["sweep", str(pour_task), "--out", str(tmp_path), *args])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("run-task sweep: ") and message in err


def test_missing_task_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = run_task_cli.main(["sweep", str(tmp_path / "nope.yaml"), "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "nope.yaml" in err


def test_every_world_erroring_exits_1(
    pour_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run_task_cli.main(
        ["sweep", str(pour_task), "--seeds", "1:3", "--workers", "1", "--out", str(tmp_path),
         "--quiet", "--set", "robot.world.glass.range=[3.0, 3.0, 3.0]"]
    )
    assert code == 1
    assert json.loads((tmp_path / "summary.json").read_text())["n_errors"] == 2


def test_sweep_from_the_command_line_prints_the_figures(pour_task: Path, tmp_path: Path) -> None:
    proc = subprocess.run(
        [*cli("run_task"), "sweep", str(pour_task), "--seeds", "10:12", "--workers", "2",
         "--out", str(tmp_path / "cli")],
        capture_output=True, text=True, env=cli_env(), timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert "2 worlds (seeds 10:12)" in proc.stdout and "success" in proc.stdout
    assert json.loads((tmp_path / "cli" / "summary.json").read_text())["n_worlds"] == 2


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to one process is POSIX")
def test_ctrl_c_stops_cleanly_with_a_partial_summary(pour_task: Path, tmp_path: Path) -> None:
    out = tmp_path / "int"
    proc = subprocess.Popen(
        [*cli("run_task"), "sweep", str(pour_task), "--seeds", "0:400", "--workers", "2",
         "--out", str(out), "--quiet", "--keep-logs"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=cli_env(),
    )
    # a log is opened when a world starts: with 2 workers, 4 logs mean >= 2 worlds ended
    deadline = time.monotonic() + 120
    while len(list(out.glob("logs/*.mcap"))) < 4 and time.monotonic() < deadline:
        time.sleep(0.1)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 20
    assert proc.returncode == 130, err
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] is True and s["n_requested"] == 400
    assert 0 < s["n_worlds"] < 400
    seeds = [json.loads(line)["seed"] for line in (out / "worlds.jsonl").read_text().splitlines()]
    assert seeds == sorted(seeds) and len(seeds) == s["n_worlds"]
    assert "Traceback" not in err
    for log in out.glob("logs/*.mcap"):  # the abandoned worlds' logs were finished too
        assert read_log(log).complete


# -- Ray ----------------------------------------------------------------------------------
def test_ray_backend_gives_the_same_summary(
    two_workers: SweepResult, pour_task: Path, tmp_path: Path
) -> None:
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install '.[ray]')")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        res = sweep(pour_task, tmp_path / "ray", workers=2, ray="local")
    finally:
        ray.shutdown()
    assert res.summary["run"]["backend"] == "ray (local)"
    assert deterministic(res.summary) == deterministic(two_workers.summary)


@pytest.mark.parametrize(
    ("address", "message"),
    [("nonsense", "expected local, auto, HOST:PORT"), ("127.0.0.1:1", "cannot connect")],
)
def test_a_bad_ray_address_exits_2_before_any_work(
    pour_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    address: str, message: str,
) -> None:
    pytest.importorskip("ray", reason="ray is not installed (pip install '.[ray]')")
    code = run_task_cli.main(
        ["sweep", str(pour_task), "--ray", address, "--out", str(tmp_path / "out")]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "out").exists()


# -- at scale -----------------------------------------------------------------------------
@pytest.mark.slow
def test_a_thousand_worlds_on_two_workers_in_under_ten_minutes(
    pour_task: Path, tmp_path: Path
) -> None:
    t0 = time.perf_counter()
    res = sweep(pour_task, tmp_path / "k", seeds=range(1000), workers=2)
    wall = time.perf_counter() - t0
    s = res.summary
    assert wall < 600, wall
    assert s["n_worlds"] == 1000 and s["n_errors"] == 0
    assert s["success_rate"] >= 0.95, s["causes"]
    assert s["spilled_ml"]["fraction_over_threshold"] <= 0.05
    assert os.path.getsize(res.out_dir / "failures.png") > 10_000
