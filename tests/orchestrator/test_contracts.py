"""Skill contracts in a run: recorded per motion, warned past ``warn``, refused past
``refuse`` before the arm moves, reported by ``--validate`` and related in the sweep."""

from __future__ import annotations

import subprocess
from pathlib import Path

from orchestrator.control_loop import ControlLoop
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task
from orchestrator.skill_runner import train_runners
from orchestrator.sweep.summary import by_contract_spreads
from orchestrator.sweep.world_record import WorldRecord
from orchestrator.world_setup import build_robot

from .conftest import cli, cli_env

#: a bottle 15-20 cm beyond any demonstration's (they vary +-10 cm about [0.75, -0.40])
FAR = "scene.objects.bottle.xy=[0.6, -0.6]"


def test_every_skill_motion_is_measured_and_a_nominal_run_is_inside(pour_task: Path) -> None:
    result, _ = run_task(load_task_file(pour_task, check_world=False), log_path="")
    assert result.success
    assert [c["state"] for c in result.contracts] == ["grasp_bottle", "reach_glass", "pour"]
    assert all(c["verdict"] == "inside" for c in result.contracts)
    assert all(c["goal_spreads"] < 4.0 for c in result.contracts)


def test_a_goal_far_outside_the_demonstrations_warns(pour_task: Path, caplog) -> None:
    loaded = load_task_file(pour_task, [FAR], check_world=False)
    result, _ = run_task(loaded, log_path="")
    grasp = result.contracts[0]
    assert grasp["state"] == "grasp_bottle" and grasp["verdict"] == "warn"
    assert grasp["goal_spreads"] > 4.0 > grasp["start_spreads"]
    assert any(
        "demonstration spreads from where skill grasp_bottle" in r.message for r in caplog.records
    )


def test_past_refuse_the_state_ends_before_the_arm_moves(pour_task: Path) -> None:
    # the control loop's own guard (a run refuses the predicted request before it starts:
    # tests/orchestrator/test_validation_path.py); the loop judges the request it meets
    loaded = load_task_file(
        pour_task, [FAR, "skills.grasp_bottle.contract.refuse=4.5"], check_world=False
    )
    result = ControlLoop(loaded, build_robot(loaded), train_runners(loaded)).run()
    assert not result.success and result.states == ["grasp_bottle"]
    assert result.contracts[0]["verdict"] == "refused"
    assert "refused past 4.5" in result.reason
    assert result.time < 1.0  # the gripper opened; nothing moved toward the bottle


def test_validate_reports_each_state_and_refuses_with_the_goals_line(pour_task: Path) -> None:
    ok = subprocess.run(
        [*cli("run_task"), str(pour_task), "--validate"],
        capture_output=True,
        text=True,
        env=cli_env(),
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    lines = ok.stdout.splitlines()
    assert lines[1].startswith("  grasp_bottle: skill grasp_bottle asked ")
    assert len(lines) == 4 and "WARNING" not in ok.stdout
    bad = subprocess.run(
        [
            *cli("run_task"),
            str(pour_task),
            "--validate",
            "--set",
            FAR,
            "--set",
            "skills.grasp_bottle.contract.refuse=4.5",
        ],
        capture_output=True,
        text=True,
        env=cli_env(),
        check=False,
    )
    assert bad.returncode == 2
    errors = [ln for ln in bad.stderr.splitlines() if ln.startswith("run-task:")]
    assert len(errors) == 1 and "Traceback" not in bad.stderr
    assert (
        "field states.grasp_bottle.goal: state grasp_bottle: the right arm's request" in errors[0]
    )


def test_refuse_below_warn_is_a_task_file_error(pour_task: Path) -> None:
    bad = subprocess.run(
        [
            *cli("run_task"),
            str(pour_task),
            "--validate",
            "--set",
            "skills.pour.contract={warn: 5, refuse: 2}",
        ],
        capture_output=True,
        text=True,
        env=cli_env(),
        check=False,
    )
    assert bad.returncode == 2
    assert "field skills.pour.contract: expected refuse >= warn, got refuse 2" in bad.stderr


def test_the_sweep_summary_relates_success_to_the_spreads_asked() -> None:
    def rec(seed: int, spreads: float | None, ok: bool) -> WorldRecord:
        cause = "success" if ok else "reach_glass:collision"
        return WorldRecord(
            seed, "done" if ok else "failed", ok, cause, "", contract_spreads=spreads
        )

    table = by_contract_spreads(
        [
            rec(0, 1.0, True),
            rec(1, 3.0, True),
            rec(2, 5.0, False),
            rec(3, 9.5, False),
            rec(4, 5.5, True),
            rec(5, None, False),
        ]
    )
    assert table == {
        "0-2.worlds": 1,
        "0-2.success_rate": 1.0,
        "2-4.worlds": 1,
        "2-4.success_rate": 1.0,
        "4-6.worlds": 2,
        "4-6.success_rate": 0.5,
        "4-6.cause.reach_glass:collision": 1,
        ">=8.worlds": 1,
        ">=8.success_rate": 0.0,
        ">=8.cause.reach_glass:collision": 1,
    }
