"""The teach-learn-run loop and corrections from failures, through the commands a user
types, on copies of the shipped task (never on the shipped demonstrations)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from .conftest import REPO, cli, cli_env

#: the wide-range sweep's ranges (bottle +-30 cm, glass +-10 cm), the skills as learned
#: (without the obstacle avoidance that would slide the bottle along the glass)
WIDE = [
    "--set",
    "scene.objects.bottle.range.position=[0.3, 0.3]",
    "--set",
    "scene.objects.glass.range.position=[0.1, 0.1, 0.0]",
    "--set",
    "robot.avoid_obstacles=false",
]
#: worlds of the wide range whose reach ends in a collision with the shipped skills
FAILING_SEEDS = (8, 12, 7, 19, 13, 15, 28)


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*cli("run_task"), *args], capture_output=True, text=True, env=cli_env(), check=False
    )


@pytest.fixture
def task(tmp_path: Path) -> Path:
    """A copy of tasks/pour.yaml with the shipped demonstrations, its own model cache."""
    root = tmp_path / "tasks"
    root.mkdir()
    shutil.copy(REPO / "tasks" / "pour.yaml", root / "pour.yaml")
    for folder in ("scenes", "demos"):
        shutil.copytree(REPO / "tasks" / folder, root / folder)
    return root / "pour.yaml"


def _demos(task: Path, skill: str) -> list[str]:
    return sorted(p.name for p in (task.parent / "demos" / skill).glob("*.mcap"))


def test_teach_two_learn_run_then_switching_back_does_not_retrain(task: Path) -> None:
    taught = _run("teach", str(task), "--skill", "grasp_bottle", "--n", "2", "--json")
    assert taught.returncode == 0, taught.stderr
    files = [Path(f).name for f in json.loads(taught.stdout)["files"]]
    assert files == ["grasp_bottle_14.mcap", "grasp_bottle_15.mcap"]
    assert len(_demos(task, "grasp_bottle")) == 16
    learned = _run("learn", str(task), "--skill", "grasp_bottle", "--json")
    assert learned.returncode == 0, learned.stderr
    report = json.loads(learned.stdout)
    meta = json.loads(Path(report["model"]).with_suffix(".json").read_text())
    assert len(meta["demonstrations"]) == 16 and report["trained"]
    ran = _run(str(task), "--no-log", "--json")
    assert ran.returncode == 0, ran.stderr
    assert json.loads(ran.stdout)["success"]
    assert "training skill grasp_bottle" not in ran.stderr  # learn trained it
    # back to the shipped 14: their model is still in its slot (the first run trained it)
    shipped = [f"demos/grasp_bottle/grasp_bottle_{i:02d}.mcap" for i in range(14)]
    back = ["--set", f"skills.grasp_bottle.demos={json.dumps(shipped)}"]
    assert _run(str(task), "--no-log", *back).returncode == 0
    again = _run(str(task), "--no-log", *back)
    assert again.returncode == 0 and "training skill" not in again.stderr


def test_teaching_numbers_after_the_highest_and_never_overwrites(task: Path) -> None:
    folder = task.parent / "demos" / "pour"
    shutil.copy(folder / "pour_03.mcap", folder / "pour_20.mcap")
    before = (folder / "pour_20.mcap").read_bytes()
    done = _run("teach", str(task), "--skill", "pour", "--json")
    assert done.returncode == 0, done.stderr
    assert [Path(f).name for f in json.loads(done.stdout)["files"]] == ["pour_21.mcap"]
    assert (folder / "pour_20.mcap").read_bytes() == before
    assert not list(folder.glob(".*"))  # no temporary file left


def test_a_skill_the_operator_has_no_motion_for_is_one_line(task: Path) -> None:
    text = task.read_text().replace("  pour:\n    type: gmr_dmp", "  stir:\n    type: gmr_dmp")
    text = text.replace("skill: pour", "skill: stir")
    task.write_text(text.replace("demos/pour/", "demos/stir/"))
    (task.parent / "demos" / "pour").rename(task.parent / "demos" / "stir")
    done = _run("teach", str(task), "--skill", "stir")
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert "the simulated operator has no motion for 'stir'" in done.stderr


def _failed_world(task: Path, tmp: Path) -> Path:
    """The log of the first world of :data:`FAILING_SEEDS` that fails in its reach."""
    for seed in FAILING_SEEDS:
        log = tmp / f"seed{seed}.mcap"
        done = _run(str(task), "--seed", str(seed), *WIDE, "--log", str(log), "--json")
        result = json.loads(done.stdout)
        if not result["success"] and result["states"][-1] == "reach_glass":
            return log
    pytest.fail(f"none of the seeds {FAILING_SEEDS} fails in reach_glass any more")


def test_a_correction_taught_where_a_run_failed_makes_its_replay_succeed(
    task: Path, tmp_path: Path
) -> None:
    log = _failed_world(task, tmp_path)
    taught = _run("teach", str(task), "--from-log", str(log), "--json")
    assert taught.returncode == 0, taught.stderr
    out = json.loads(taught.stdout)
    assert out["skill"] == "reach_glass" and out["state"] == "reach_glass"
    demo = Path(out["files"][0])
    assert demo.name == "reach_glass_14.mcap"
    from hal.demonstration import read_demonstration

    meta = read_demonstration(demo).metadata
    assert meta["correction"] is True and meta["correction_of"] == str(log)
    replayed = _run("replay", str(log), "--task", str(task), "--models", "current", "--json")
    assert replayed.returncode == 0, replayed.stderr
    both = json.loads(replayed.stdout)
    assert both["logged"]["success"] == "false" and both["replay"]["success"] is True


@pytest.mark.parametrize("kind", ["another task", "a successful run", "a truncated log"])
def test_from_log_refuses_a_log_it_cannot_correct(kind: str, task: Path, tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    args = ["--seed", "3", "--log", str(log)]
    if kind == "another task":
        args += ["--set", "name=stack", *WIDE, "--seed", "8"]
    assert _run(str(task), *args).returncode in (0, 1)
    if kind == "a truncated log":
        log.write_bytes(log.read_bytes()[: log.stat().st_size // 3])
    before = {s: _demos(task, s) for s in ("grasp_bottle", "reach_glass", "pour")}
    done = _run("teach", str(task), "--from-log", str(log))
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert str(log) in done.stderr
    expected = {
        "another task": "a log of task 'stack', not of 'pour'",
        "a successful run": "the run succeeded (done): nothing to correct",
        "a truncated log": "no result metadata: the run did not finish its log",
    }[kind]
    assert expected in done.stderr
    assert {s: _demos(task, s) for s in before} == before
