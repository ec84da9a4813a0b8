"""The pour job end to end on the simulated Baxter (synthetic demonstrations)."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import pytest

from orchestrator.logging.log_reader import read_log
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

#: seeds of the quick sweep (the full 100 run with ``-m slow`` or POUR_SEEDS=100).
QUICK_SEEDS = int(os.environ.get("POUR_SEEDS", "12"))


def test_pour_succeeds_in_the_nominal_world_and_logs_the_three_states(
    pour_task: Path, tmp_path: Path
) -> None:
    result, log_path = run_task(load_task_file(pour_task), log_path=tmp_path / "run.mcap")
    assert result.success and result.outcome == "done"
    assert result.states == ["grasp_bottle", "reach_glass", "pour"]
    assert result.figures["poured_ml"] >= 100.0
    assert result.figures["spilled_ml"] <= 0.05 * 200.0
    assert log_path is not None
    log = read_log(log_path)
    assert [t["source"] for t in log.transitions] == ["grasp_bottle", "reach_glass", "pour"]
    assert log.transitions[-1]["dest"] == "done"
    assert log.result["outcome"] == "done" and log.result["success"] is True
    assert log.result["poured_ml"] == pytest.approx(result.figures["poured_ml"], abs=1e-3)


def _sweep(task: Path, seeds: range) -> Counter[str]:
    loaded = load_task_file(task)
    outcomes: Counter[str] = Counter()
    for seed in seeds:
        result, _ = run_task(loaded, seed=seed, log_path="")
        ok = result.success and result.figures["spilled_ml"] <= 0.05 * 200.0
        outcomes["success" if ok else f"{result.outcome}: {result.reason}"] += 1
    return outcomes


def test_pour_succeeds_over_random_worlds(pour_task: Path) -> None:
    outcomes = _sweep(pour_task, range(QUICK_SEEDS))
    assert outcomes["success"] >= 0.95 * QUICK_SEEDS, outcomes


@pytest.mark.slow
def test_pour_succeeds_over_100_seeds(pour_task: Path) -> None:
    outcomes = _sweep(pour_task, range(100))
    assert outcomes["success"] >= 95, outcomes
    # every other run ended with a named outcome (a failure final), never a crash
    assert all(k == "success" or ":" in k for k in outcomes)


SHIPPED = Path(__file__).resolve().parents[2] / "tasks"


@pytest.mark.skipif(
    not list(SHIPPED.glob("demos/pour/*.mcap")),
    reason="the shipped demonstrations are not in tasks/demos",
)
def test_shipped_pour_task_succeeds_from_the_command_line(tmp_path: Path) -> None:
    import json
    import subprocess

    from .conftest import cli, cli_env

    log = tmp_path / "run.mcap"
    proc = subprocess.run(
        [
            *cli("run_task"),
            str(SHIPPED / "pour.yaml"),
            "--log",
            str(log),
            "--json",
            "--set",
            f"models_dir={tmp_path / 'models'}",
        ],
        capture_output=True,
        text=True,
        env=cli_env(),
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["outcome"] == "done"
    assert result["states"] == ["grasp_bottle", "reach_glass", "pour"]
    assert result["poured_ml"] > 100 and result["spilled_ml"] <= 10
    assert [t["source"] for t in read_log(log).transitions] == [
        "grasp_bottle",
        "reach_glass",
        "pour",
    ]
