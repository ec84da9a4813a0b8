"""Jobs other than pouring, written as data: their own scene, checks, several arms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli.run_task import main
from orchestrator.control_loop import ControlLoop
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

TASK = Path(__file__).parent / "data" / "box_on_coaster.yaml"


def _run(overrides: list[str] | None = None, seed: int | None = None) -> tuple:
    loaded = load_task_file(TASK, overrides)
    moved: dict[str, list[np.ndarray]] = {"left": [], "right": []}

    def watch(loop: ControlLoop) -> None:
        def tick(loop: ControlLoop) -> None:
            active = loop.active
            if active is not None and active.name == "retreat" and active.phase == "move":
                for arm in moved:
                    moved[arm].append(np.array(loop.snapshot.arms[arm].q))

        loop.subscribe_tick(tick)

    result, _ = run_task(loaded, seed=seed, log_path="", on_loop=watch)
    return result, moved


def test_a_box_is_carried_to_a_coaster_set_down_upright_and_released() -> None:
    result, moved = _run()
    assert result.success and result.outcome == "done", result.reason
    assert result.states == ["reach", "lift", "carry", "lower", "retreat"]
    checks = {(c["state"], c["check"]): c for c in result.checks}
    assert checks[("reach", "holding")]["passed"]
    assert checks[("lower", "placed")]["figures"]["error_m"] < 0.02
    assert abs(checks[("lower", "placed")]["figures"]["gap_m"]) < 0.01
    assert checks[("lower", "upright")]["figures"]["tilt_deg"] < 10
    assert checks[("lower", "released")]["passed"]
    # the last state moved both arms in the same ticks
    for arm in ("left", "right"):
        q = np.array(moved[arm])
        assert len(q) > 5 and np.abs(np.diff(q, axis=0)).max() > 1e-4


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_box_drawn_elsewhere_is_still_placed(seed: int) -> None:
    result, _ = _run(seed=seed)
    assert result.success, result.reason


def test_a_box_let_go_beside_the_coaster_fails_the_placed_check() -> None:
    result, _ = _run(["states.lower.goal.offset=[0.0, 0.05, 0.105]"])
    assert not result.success and result.outcome == "failed"
    placed = next(c for c in result.checks if c["check"] == "placed")
    assert not placed["passed"] and placed["figures"]["error_m"] == pytest.approx(0.05, abs=0.01)
    assert "from the centre of 'coaster'" in result.reason


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "states.lower.checks.0.on=coastr",
            "unknown object 'coastr' (allowed: box, coaster, table); did you mean 'coaster'?",
        ),
        ("states.lower.checks.1.check=uprigth", "unknown check 'uprigth'"),
        ("states.lower.checks.1.max_dg=5", "unknown key 'max_dg'"),
        ("states.retreat.motions.middle={goal: {from: entry}}", "unknown arm 'middle'"),
    ],
)
def test_misspellings_are_refused_with_exit_2_and_the_line(
    override: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(TASK), "--validate", "--set", override]) == 2
    err = capsys.readouterr().err
    assert message in err and f"{TASK}:" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["states.reach.on.retries_exhausted=retry"], "retries_exhausted cannot retry"),
        (
            [
                "states.extra={checks: [{check: holding, object: box}], on: {succeeded: done}}",
                "states.retreat.on.succeeded=extra",
            ],
            "field states.extra.checks.0: name the arm (the state moves none)",
        ),
        (
            ["states.lower.checks.2={check: poured, into: table, min_ml: 1}"],
            "'table' is no container",
        ),
        (["robot.workspace.min=[2, 2, 2]"], "must be below max"),
        (["states.retreat.arm=right"], "give motions, or arm with skill and goal, not both"),
        (
            [
                f"skills.s={{type: gmr_dmp, demos: [{TASK.name}]}}",
                "states.retreat.motions.left.skill=s",
                "states.retreat.motions.right.skill=s",
            ],
            "skill 's' moves two arms in one state",
        ),
    ],
    ids=[
        "retry_forever",
        "arm_needed",
        "not_a_container",
        "workspace",
        "arm_and_motions",
        "one_skill_two_arms",
    ],
)
def test_what_would_fail_at_run_time_is_refused_by_validation(
    overrides: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [str(TASK), "--validate"]
    for item in overrides:
        args += ["--set", item]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_set_value_is_read_as_yaml_1_2(capsys: pytest.CaptureFixture[str]) -> None:
    # 'on' is a key, not the boolean true, as in the file itself
    ok = "states.lower.checks.0={check: placed, object: box, on: coaster, tolerance_m: 0.03}"
    assert main([str(TASK), "--validate", "--set", ok]) == 0, capsys.readouterr().err
