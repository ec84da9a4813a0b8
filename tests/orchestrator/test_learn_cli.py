"""``run-task learn``: what it trained, on what, how well, and where it went."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from .conftest import cli, cli_env


@pytest.fixture
def task(pour_dir: Path, tmp_path: Path) -> Path:
    """A copy of the pour task with its synthetic demonstrations and an empty cache."""
    shutil.copytree(pour_dir, tmp_path / "pour", ignore=shutil.ignore_patterns("models"))
    return tmp_path / "pour" / "pour.yaml"


def _learn(task: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*cli("run_task"), "learn", str(task), *args],
        capture_output=True,
        text=True,
        env=cli_env(),
        check=False,
    )


def test_learn_reports_each_skill_and_a_second_time_loads_it(task: Path) -> None:
    first = _learn(task, "--skill", "pour", "--json")
    assert first.returncode == 0, first.stderr
    (line,) = first.stdout.splitlines()  # the one skill asked for
    report = json.loads(line)
    assert report["skill"] == "pour" and report["trained"] is True
    assert len(report["demonstrations"]) == 14
    assert report["n_components"] == [6] and report["components_from"] == "task file"
    fit = report["fit"]
    assert len(fit["per_demonstration"]) == 14
    assert 0 < fit["position_rmse_m_mean"] <= fit["position_rmse_m_max"] < 0.5
    assert Path(report["model"]).is_file() and Path(report["figure"]).is_file()
    assert Path(report["model"]).resolve().parent == task.parent.parent / "models" / "pour"
    assert "run-task: training skill pour (gmr_dmp) on 14 demonstrations" in first.stderr
    again = json.loads(_learn(task, "--skill", "pour", "--json").stdout)
    assert again["trained"] is False and again["model"] == report["model"]
    assert again["fit"] == fit


def test_learn_as_text_names_the_demonstrations_the_model_and_the_figure(task: Path) -> None:
    done = _learn(task, "--skill", "grasp_bottle")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("grasp_bottle: 14 demonstrations (demos/grasp_bottle/*.mcap), ")
    assert lines[0].endswith("gmr_dmp, 6 components (task file)")
    assert lines[1].startswith("  fit: position RMSE ")
    assert lines[2].startswith("  model: ") and lines[2].endswith(".npz (trained now)")
    assert lines[3].startswith("  figure: ") and lines[3].endswith(".gmr.png")


@pytest.mark.parametrize("choice", ["bic", "auto"])
def test_learn_with_bic_reports_the_chosen_number(task: Path, choice: str) -> None:
    done = _learn(
        task, "--skill", "pour", "--json", "--set", f"skills.pour.params.n_components={choice}"
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["components_from"] == "BIC"
    assert len(report["n_components"]) == 1 and 2 <= report["n_components"][0] <= 15


def test_an_unknown_skill_is_one_line_naming_the_skills(task: Path) -> None:
    done = _learn(task, "--skill", "stir")
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"run-task learn: error: --skill stir: no such skill in {task} "
        "(its skills: grasp_bottle, reach_glass, pour)"
    )
