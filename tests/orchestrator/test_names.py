"""Names are names: the task's and the skills' names never become paths out of their
folders; and a broken demonstration stops ``run-task`` with one line, never mid-motion."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from hal.demonstration import read_demonstration, write_demonstration
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file
from orchestrator.testing.synthetic_demos import write_pour_demos
from skills import SkillError
from skills.model_cache import slots
from skills.names import name_problem, path_in

from .conftest import POUR_YAML, REPO, cli, cli_env

ALLOWED = r"\(allowed: letters, digits, '_', '-' and '\.', not starting with '\.' or '-'"


def _with_skill_name(pour_dir: Path, name: str) -> Path:
    """A copy of the pour task whose ``pour`` skill is called ``name``."""
    text = (pour_dir / "pour.yaml").read_text()
    quoted = json.dumps(name)  # a YAML double-quoted scalar
    text = text.replace("  pour:\n    type: gmr_dmp", f"  {quoted}:\n    type: gmr_dmp")
    text = text.replace("    skill: pour\n", f"    skill: {quoted}\n")
    path = pour_dir / "renamed.yaml"
    path.write_text(text)
    return path


def _line(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def test_a_task_name_that_is_a_path_is_refused_with_its_line(pour_dir: Path) -> None:
    line = _line(pour_dir / "pour.yaml", "name: pour")
    with pytest.raises(
        TaskFileError,
        match=rf"pour\.yaml:{line}: field name: task name: '\.\./\.\./escaped' is not a name: "
        rf"it holds '/' {ALLOWED}",
    ):
        load_task_file(pour_dir / "pour.yaml", ["name=../../escaped"], check_world=False)


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("../../x", "it holds '/'"),
        ("/abs/x", "it holds '/'"),
        ("a\\b", "it holds '\\\\'"),
        (".hidden", "it starts with '.'"),
        ("-x", "it starts with '-'"),
        ("a b", "it holds ' '"),
    ],
)
def test_a_skill_name_that_is_a_path_is_refused_with_its_line(
    pour_dir: Path, name: str, why: str
) -> None:
    path = _with_skill_name(pour_dir, name)
    line = _line(path, f"{json.dumps(name)}:")
    with pytest.raises(TaskFileError) as err:
        load_task_file(path, check_world=False)
    problems = [p for p in err.value.problems if p.field == f"skills.{name}"]
    assert len(problems) == 1, err.value
    assert problems[0].line == line
    assert problems[0].message.startswith(f"skill name: {name!r} is not a name: ")
    assert why in problems[0].message


def test_a_name_too_long_for_a_file_is_refused() -> None:
    assert name_problem("x" * 100) is None
    assert name_problem("x" * 101) == "name of 101 characters, expected at most 100"


@pytest.mark.parametrize("name", ["pour-v2", "reach.left", "Pour_2", "3rd"])
def test_names_of_letters_digits_dashes_dots_and_underscores_are_fine(
    pour_dir: Path, name: str
) -> None:
    loaded = load_task_file(_with_skill_name(pour_dir, name), check_world=False)
    assert name in loaded.task.skills
    assert path_in(pour_dir, name, ".npz") == pour_dir / f"{name}.npz"


@pytest.mark.parametrize("name", ["../../x", "/etc/passwd", "a/../../b", ".."])
def test_the_path_builder_refuses_to_leave_its_folder(tmp_path: Path, name: str) -> None:
    with pytest.raises(SkillError, match=r"is not a name: .*refusing to build a path from it"):
        path_in(tmp_path / "models", name, ".npz")


# -- a broken demonstration, end to end ----------------------------------------------------
@pytest.fixture
def corrupted_pour(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of tasks/pour.yaml whose ``pour`` demonstrations hold one zero quaternion
    (sample 40 of pour_05.mcap, written with the project's demonstration writer)."""
    shutil.copy(POUR_YAML, tmp_path / "pour.yaml")
    shutil.copytree(REPO / "tasks" / "scenes", tmp_path / "scenes")
    write_pour_demos(tmp_path / "demos", n=14, seed=0)
    bad = tmp_path / "demos" / "pour" / "pour_05.mcap"
    demo = read_demonstration(bad)
    demo.orientation[40] = 0.0
    write_demonstration(bad, demo)
    return tmp_path / "pour.yaml", bad


def test_run_task_refuses_a_broken_demonstration_in_one_line_and_caches_nothing(
    corrupted_pour: tuple[Path, Path], tmp_path: Path
) -> None:
    task, bad = corrupted_pour
    models = tmp_path / "models"
    for _ in range(2):  # and again: nothing was cached in between
        done = subprocess.run(
            [*cli("run_task"), str(task), "--no-log", "--set", f"models_dir={models}"],
            capture_output=True,
            text=True,
            env=cli_env(),
            check=False,
        )
        assert done.returncode == 2, done.stderr
        # what trains is said (the skills before pour train), then the one error line
        lines = [
            line
            for line in done.stderr.strip().splitlines()
            if not line.startswith(("run-task: training skill ", "run-task: trained skill "))
        ]
        assert len(lines) == 1, done.stderr
        assert "Traceback" not in done.stderr
        line = _line(task, "  pour:")
        assert lines[0].startswith(f"run-task: {task}:{line}: field skills.pour: cannot train ")
        assert f"{bad}: orientation: sample 40 (t = " in lines[0]
        assert "has a quaternion of norm 0, expected a unit quaternion" in lines[0]
        assert not slots(models, "pour")
        assert slots(models, "grasp_bottle")
