"""The place job (tasks/place.yaml): taught skills, a drawn coaster, the bottle set down
upright and let go; its bad inputs refused with exit 2 and the line. Runs on a copy of
the shipped task and demonstrations (its own model cache)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.sim.operator.__main__ import main as operator_main
from orchestrator.cli.run_task import main
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task

from .conftest import assert_set_down, copy_task

SKILLS = ("grasp_bottle", "carry_to_coaster", "retreat")
NOMINAL_COASTER = (0.72, -0.19)


@pytest.fixture(scope="module")
def task(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of tasks/place.yaml, its scene, operator motions and demonstrations."""
    return copy_task(tmp_path_factory.mktemp("place"), "place", SKILLS)


def test_the_task_validates(task: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(task), "--validate"]) == 0
    out = capsys.readouterr().out
    assert "valid (3 states)" in out
    for skill in SKILLS:
        assert f"{skill}: skill {skill} asked" in out


@pytest.mark.parametrize("seed", [None, 11])
def test_the_bottle_is_set_down_upright_on_the_drawn_coaster_and_let_go(
    task: Path, seed: int | None
) -> None:
    result, _ = run_task(load_task_file(task), seed=seed, log_path="")
    assert result.success and result.outcome == "done", result.reason
    assert result.states == list(SKILLS)
    placed = assert_set_down(result)
    assert result.figures["error_m"] == placed["error_m"]


def test_a_seed_draws_the_coaster_within_10_cm(task: Path) -> None:
    from orchestrator.world_setup import draw_scene

    loaded = load_task_file(task, check_world=False)
    drawn = np.array([draw_scene(loaded, s).poses["coaster"][:2, 3] for s in range(20)])
    offset = np.abs(drawn - NOMINAL_COASTER)
    assert offset.max() <= 0.10 and offset.max() > 0.05 and len(np.unique(drawn[:, 0])) == 20


def test_a_coaster_placed_inside_the_bottle_is_refused_with_the_line(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main([str(task), "--validate", "--set", "scene.objects.coaster.xy=[0.75, -0.44]"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    # at the coaster's line in the scene file (the object to move), not at the robot
    scene = task.parent / "scenes" / "place.yaml"
    line = next(i for i, ln in enumerate(scene.read_text().splitlines(), 1) if ln == "  coaster:")
    assert f"{scene}:{line}: field scene.objects.coaster: " in err
    assert "'coaster' is placed inside 'bottle'" in err


def test_a_coaster_out_of_the_arms_reach_is_refused_with_the_goals_line(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main([str(task), "--validate", "--set", "scene.objects.coaster.xy=[1.12, 0.65]"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    lines = task.read_text().splitlines()
    state = lines.index("  carry_to_coaster:", lines.index("states:"))
    line = next(i for i in range(state, len(lines)) if lines[i].strip() == "goal:") + 1
    assert f"{task}:{line}: field states.carry_to_coaster.goal: the right arm cannot reach" in err


def test_an_operator_motion_naming_an_unknown_object_is_refused_with_the_line(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    motion = task.parent / "operator" / "carry_to_coaster.yaml"
    text = motion.read_text()
    bad = motion.with_name("bad") / "carry_to_coaster.yaml"
    bad.parent.mkdir()
    bad.write_text(
        text.replace("scene: ../scenes", "scene: ../../scenes").replace(
            "{frame: coaster, offset: [0.0, 0.0, 0.1945]}",
            "{frame: coastr, offset: [0.0, 0.0, 0.1945]}",
        )
    )
    line = next(i for i, t in enumerate(bad.read_text().splitlines(), 1) if "coastr" in t)
    assert operator_main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert (
        f"{bad}:{line}: field steps.1.move.to.frame: unknown frame 'coastr'; allowed: table, "
        "bottle, coaster, left_gripper, right_gripper, start; did you mean 'coaster'?"
    ) in err


@pytest.mark.parametrize("skill", ["carry_to_coaster", "retreat"])
def test_the_documented_teach_command_regenerates_the_shipped_demonstrations(
    task: Path, skill: str, tmp_path: Path
) -> None:
    from orchestrator.cli.teach import main as teach

    out = tmp_path / skill
    assert teach([str(task), "--skill", skill, "--n", "2", "--out", str(out), "--quiet"]) == 0
    for name in (f"{skill}_00.mcap", f"{skill}_01.mcap"):
        assert (out / name).read_bytes() == (task.parent / "demos" / skill / name).read_bytes()
