"""``deviated``: fires on a pushed arm with the distance in sigmas, silent in nominal runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.control_loop import ControlLoop
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task
from orchestrator.skill_runner import train_runners

WATCH = [
    "states.grasp_bottle.monitors={deviated: {k: 4}}",
    "states.reach_glass.monitors={holding: {object: bottle}, deviated: {k: 4}}",
    "states.pour.monitors={holding: {object: bottle}, deviated: {k: 4}}",
]


def _push(at_s: float, displacement: str) -> str:
    return (
        f"robot.disturbances=[{{arm: right, at_s: {at_s}, displacement_m: {displacement}, "
        "duration_s: 0.5}]"
    )


def test_every_skill_knows_its_demonstrated_tube(pour_task: Path) -> None:
    runners = train_runners(load_task_file(pour_task, check_world=False))
    for runner in runners.values():
        assert runner.contract is not None and runner.contract.tube is not None
        tube = runner.contract.tube
        assert tube.shape == (101,) and (tube >= 0).all() and tube.max() < 0.1


def _mid_reach(pour_task: Path) -> float:
    """Robot time 1 s into the nominal run's reach_glass (its skill moving the arm)."""
    entered: dict[str, float] = {}

    def attach(loop: ControlLoop) -> None:
        loop.machine.subscribe(lambda r: entered.setdefault(r.dest, loop.robot.time))

    run_task(load_task_file(pour_task, check_world=False), log_path="", on_loop=attach)
    return round(entered["reach_glass"] + 1.0, 2)


@pytest.mark.parametrize("displacement", ["[0, -0.3, 0]", "[0, 0, 0.3]"])  # away from things
def test_a_pushed_arm_ends_its_state_deviated_with_the_sigmas(
    pour_task: Path, displacement: str
) -> None:
    at = _mid_reach(pour_task)
    loaded = load_task_file(pour_task, [*WATCH, _push(at, displacement)], check_world=False)
    result, _ = run_task(loaded, log_path="")
    assert not result.success and result.states[-1] == "reach_glass"
    assert "left its skill's demonstrated tube" in result.reason
    sigmas = float(result.reason.split("tube: ")[1].split(" sigma")[0])
    assert sigmas > 4.0


def test_a_short_excursion_below_time_s_does_not_fire(pour_task: Path) -> None:
    slow = [w.replace("{k: 4}", "{k: 4, time_s: 5.0}") for w in WATCH]
    push = _push(_mid_reach(pour_task), "[0, 0, 0.3]")
    loaded = load_task_file(pour_task, [*slow, push], check_world=False)
    result, _ = run_task(loaded, log_path="")
    assert "demonstrated tube" not in result.reason


def test_the_monitor_is_silent_in_a_nominal_run(pour_task: Path) -> None:
    for seed in (None, 1, 2):
        result, _ = run_task(
            load_task_file(pour_task, WATCH, check_world=False), seed=seed, log_path=""
        )
        assert result.success, result.reason
