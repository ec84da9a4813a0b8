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

from hal.scene import SceneSpec
from orchestrator.cli import run_task as run_task_cli
from orchestrator.logging.log_reader import read_log
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task
from orchestrator.sweep import SweepOptions, SweepResult, parse_seeds, run_sweep
from orchestrator.sweep.errors import SweepError
from orchestrator.sweep.failure_plot import plot_failures
from orchestrator.sweep.footprint import footprint
from orchestrator.sweep.git_state import git_state
from orchestrator.sweep.seed_range import chunk_size, chunks
from orchestrator.sweep.summary import summarise
from orchestrator.sweep.world_record import WorldRecord
from orchestrator.world_setup import draw_scene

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
        assert record.figures == result.figures
        assert record.world == draw_scene(loaded, record.seed).draw_record()
        assert sum(record.state_time_s.values()) == pytest.approx(result.time, abs=0.02)
        assert WorldRecord.from_dict(json.loads(json.dumps(record.to_dict()))) == record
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
    # every numeric figure of the checks, over the successful worlds; none of the text ones
    ok = [r for r in two_workers.records if r.success]
    assert ok
    for name in ("poured_ml", "spilled_ml", "spilled_fraction"):
        values = [r.figures[name] for r in ok]
        assert s["figures"][f"{name}.mean"] == pytest.approx(sum(values) / len(values))
        assert s["figures"][f"{name}.min"] == min(values)
        assert s["figures"][f"{name}.max"] == max(values)
        assert s["figures"][f"{name}.std"] >= 0.0
    assert not any(k.startswith("holding.") for k in s["figures"])
    assert s["ranges"] == {
        "bottle.position.x": 0.1, "bottle.position.y": 0.1, "bottle.yaw_deg": 0.0,
        "glass.position.x": 0.05, "glass.position.y": 0.05, "glass.position.z": 0.0,
        "glass.yaw_deg": 0.0,
    }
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
        assert log.result["poured_ml"] == pytest.approx(record.figures["poured_ml"], abs=1e-3)
        assert log.complete and log.metadata["run"]["seed"] == record.seed
        assert log.metadata["run"]["world"] == record.world
    assert not (two_workers.out_dir / "logs").exists()  # logs only on request


def test_a_world_that_raises_is_an_error_record_and_the_sweep_goes_on(
    pour_task: Path, tmp_path: Path
) -> None:
    # a glass range the left arm cannot reach for most seeds: building those worlds raises
    res = sweep(pour_task, tmp_path / "err", seeds=range(4), workers=2,
                overrides=("scene.objects.glass.range.position=[0.6, 0.6, 0.6]",))
    s = res.summary
    assert s["n_worlds"] == 4 and s["n_errors"] >= 1
    assert s["outcomes"]["error"] == s["n_errors"] == s["causes"]["error"]
    assert all("cannot reach" in e["error"] for e in s["errors"])
    errored = [r for r in res.records if r.errored]
    loaded = load_task_file(pour_task, ["scene.objects.glass.range.position=[0.6, 0.6, 0.6]"],
                            check_world=False)
    for r in errored:  # what the seed drew is kept, although the world never ran
        assert not r.success and r.figures == {} and r.time == 0.0
        assert r.world == draw_scene(loaded, r.seed).draw_record()
        assert r.world["objects"]["glass"]["in"] == "left_gripper"


# -- records, summary and plot of any scene -----------------------------------------------
def test_a_record_of_an_older_format_is_refused_with_the_fields_it_has() -> None:
    old = {"seed": 1, "outcome": "done", "success": True, "cause": "success", "reason": "",
           "bottle_xy": [0.7, -0.4]}
    with pytest.raises(ValueError, match=r"unknown fields \['bottle_xy'\] \(expected seed"):
        WorldRecord.from_dict(old)


def test_the_summary_gives_every_numeric_figure_of_the_successful_worlds() -> None:
    records = [
        WorldRecord(0, "done", True, "success", "", 1.0, figures={"gap_m": 0.1, "who": "a"}),
        WorldRecord(1, "done", True, "success", "", 1.0, figures={"gap_m": 0.3, "ok": True}),
        WorldRecord(2, "failed", False, "place:check_failed", "", 1.0, figures={"gap_m": 9.0}),
        WorldRecord(3, "error", False, "error", "HalError: no"),
    ]
    s = summarise("t", "0:4", 4, records)
    assert s["figures"] == {"gap_m.mean": 0.2, "gap_m.min": 0.1, "gap_m.max": 0.3,
                            "gap_m.std": 0.1}
    assert s["causes"] == {"error": 1, "place:check_failed": 1}
    assert s["n_success"] == 2 and s["n_errors"] == 1 and s["failed_seeds"] == [2, 3]


def _scene() -> SceneSpec:
    """Fixed objects of every shape (one box turned 90 deg), drawn and held ones."""
    return SceneSpec.model_validate({"objects": {
        "bench": {"shape": "box", "size": [0.4, 1.0, 0.1], "position": [0.7, 0.0, -0.3],
                  "rpy_deg": [0, 0, 90]},
        "ball": {"shape": "sphere", "radius": 0.05, "position": [0.5, 0.3, 0.0]},
        "duck": {"shape": "mesh", "mesh": "duck.stl", "position": [0.6, -0.3, 0.0]},
        "mug": {"shape": "cylinder", "radius": 0.04, "height": 0.1, "on": "bench",
                "xy": [0.7, 0.2], "range": {"position": [0.1, 0.05], "yaw_deg": 30}},
        "lid": {"shape": "cylinder", "radius": 0.04, "height": 0.01, "on": "mug"},
        "cup": {"shape": "cylinder", "radius": 0.03, "height": 0.08, "in": "left_gripper",
                "range": {"position": [0.02, 0.04, 0.0]}},
    }})


def test_the_footprint_has_the_fixed_outlines_and_every_object_the_seed_moves() -> None:
    fp = footprint(_scene().draw(None), {"cup": (0.55, 0.25)})
    outlines = {o.name: o for o in fp.outlines}
    assert set(outlines) == {"bench", "ball", "duck"}
    # the turned bench: 1.0 m along x, 0.4 m along y
    xs = [x for x, _ in outlines["bench"].corners]
    ys = [y for _, y in outlines["bench"].corners]
    assert max(xs) - min(xs) == pytest.approx(1.0) and max(ys) - min(ys) == pytest.approx(0.4)
    assert outlines["ball"].radius == 0.05 and outlines["duck"].radius is None
    varied = {v.name: v for v in fp.varied}
    assert list(varied) == ["mug", "lid", "cup"]  # the lid rides on the mug
    assert varied["mug"].range_xy == (0.1, 0.05) and varied["lid"].range_xy == (0.0, 0.0)
    assert varied["cup"].held_in == "left_gripper" and fp.held == (varied["cup"],)
    world = _scene().draw(4).draw_record()
    shift = world["objects"]["cup"]["shift"]
    assert varied["cup"].shift_xy(world) == (shift[0], shift[1])
    assert varied["cup"].drawn_xy(world) == pytest.approx((0.55 + shift[0], 0.25 + shift[1]))
    assert varied["mug"].drawn_xy(world) == tuple(world["objects"]["mug"]["position"][:2])
    assert varied["mug"].drawn_xy({"seed": 4, "objects": {}}) is None


def test_the_failure_plot_draws_any_scene_with_every_cause(tmp_path: Path) -> None:
    spec = _scene()
    records = [
        WorldRecord(seed, "done" if seed % 3 else "failed", bool(seed % 3),
                    "success" if seed % 3 else "reach:collision", "",
                    world=spec.draw(seed).draw_record())
        for seed in range(12)
    ]
    records.append(WorldRecord(12, "error", False, "error", "x", world={"seed": 12,
                                                                        "objects": {}}))
    for fp in (footprint(spec.draw(None), {"cup": (0.55, 0.25)}), footprint(spec.draw(None))):
        path = plot_failures(records, fp, tmp_path / "f" / "failures.png", "test")
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    empty = SceneSpec.model_validate({"objects": {}})
    path = plot_failures(records[:2], footprint(empty.draw(None)), tmp_path / "e.png", "test")
    assert path.stat().st_size > 1000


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
        pid_file = tmp_path / "git.pid"
        (bin_dir / "git").write_text(f"#!/bin/sh\necho $$ > {pid_file}\nexec {sleep} 30\n")
        (bin_dir / "git").chmod(0o755)
        monkeypatch.setenv("PATH", str(bin_dir))
        assert git_state(plain, timeout_s=0.2) == null
        # given up on: the hanging git was killed, not waited for
        pid = int(pid_file.read_text())
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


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
         "--quiet", "--set", "scene.objects.glass.range.position=[3.0, 3.0, 3.0]"]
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
    assert "figures (successful worlds): poured_ml " in proc.stdout
    assert "spilled_ml " in proc.stdout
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
    started = len(list(out.glob("logs/*.mcap")))
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    # stopped, not waited out: no world starts after the signal but the workers' own (a
    # world each, and one each that may start as the signal arrives)
    assert len(list(out.glob("logs/*.mcap"))) <= started + 2 * 2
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
def test_a_thousand_worlds_on_two_workers(pour_task: Path, tmp_path: Path) -> None:
    res = sweep(pour_task, tmp_path / "k", seeds=range(1000), workers=2)
    s = res.summary
    assert s["n_worlds"] == 1000 and s["n_errors"] == 0
    assert s["success_rate"] >= 0.95, s["causes"]
    assert s["figures"]["spilled_fraction.max"] <= 0.05
    assert os.path.getsize(res.out_dir / "failures.png") > 10_000


def test_a_world_whose_goal_is_out_of_reach_is_an_invalid_record(pour_task: Path) -> None:
    from orchestrator.sweep.world_record import INVALID, run_world

    loaded = load_task_file(pour_task, ["scene.objects.bottle.xy=[1.3, 0.0]"], check_world=False)
    record = run_world(loaded, seed=0)
    assert record.outcome == INVALID and not record.success and not record.errored
    assert record.cause == "invalid:states.grasp_bottle.goal"
    assert "outside the workspace" in record.reason
    assert record.world["objects"]["bottle"]["position"][0] == pytest.approx(1.3, abs=0.11)
