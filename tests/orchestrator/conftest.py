"""Fixtures of the orchestrator tests: a pour task with synthetic demonstrations."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest

from orchestrator.testing.synthetic_demos import write_pour_demos

REPO = Path(__file__).resolve().parents[2]
POUR_YAML = REPO / "tasks" / "pour.yaml"


@pytest.fixture(scope="session")
def pour_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a copy of tasks/pour.yaml, its scenes and synthetic demos in ``demos/``."""
    root = tmp_path_factory.mktemp("pour")
    shutil.copy(POUR_YAML, root / "pour.yaml")
    shutil.copytree(REPO / "tasks" / "scenes", root / "scenes")
    write_pour_demos(root / "demos", n=14, seed=0)
    return root


@pytest.fixture(scope="session")
def pour_task(pour_dir: Path) -> Path:
    """The pour task file (skills trained once per session, cached under the tmp dir)."""
    from orchestrator.schema.loader import load_task_file
    from orchestrator.skill_runner import train_runners

    path = pour_dir / "pour.yaml"
    train_runners(load_task_file(path, check_world=False))
    return path


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of tasks/pour.yaml with the shipped demonstrations (its own model cache)."""
    root = tmp_path_factory.mktemp("tasks")
    shutil.copy(REPO / "tasks" / "pour.yaml", root / "pour.yaml")
    for folder in ("scenes", "demos"):
        shutil.copytree(REPO / "tasks" / folder, root / folder)
    return root / "pour.yaml"


def assert_set_down(result: Any) -> dict[str, Any]:
    """The place job's checks passed (held through the grasp and the carry; placed within
    2 cm, resting, upright within 10 deg, released at the end); returns the placed figures."""
    checks = {(c["state"], c["check"]): c for c in result.checks}
    assert checks[("grasp_bottle", "holding")]["passed"]
    assert checks[("carry_to_coaster", "holding")]["passed"]
    placed: dict[str, Any] = checks[("retreat", "placed")]["figures"]
    assert placed["error_m"] < 0.02 and abs(placed["gap_m"]) < 0.01
    assert checks[("retreat", "upright")]["figures"]["tilt_deg"] < 10.0
    assert checks[("retreat", "released")]["figures"]["held_by"] is None
    return placed


def copy_task(root: Path, name: str, skills: tuple[str, ...]) -> Path:
    """A copy of ``tasks/<name>.yaml`` in ``root/tasks``, with the scenes, the operator
    motions and the demonstrations of ``skills``; returns the copied task file."""
    folder = root / "tasks"
    folder.mkdir()
    shutil.copy(REPO / "tasks" / f"{name}.yaml", folder / f"{name}.yaml")
    shutil.copytree(REPO / "tasks" / "scenes", folder / "scenes")
    shutil.copytree(REPO / "tasks" / "operator", folder / "operator")
    for skill in skills:
        shutil.copytree(REPO / "tasks" / "demos" / skill, folder / "demos" / skill)
    return folder / f"{name}.yaml"


def lab_site(root: Path, entry_points: str) -> Path:
    """``root`` as a site folder holding the lab's plug-in package (``lab_plugins/``) as if
    installed, with ``entry_points`` (an ``entry_points.txt``): add it to PYTHONPATH."""
    shutil.copy(Path(__file__).parent / "lab_plugins" / "lab_plugins.py", root / "lab_plugins.py")
    info = root / "lab_plugins-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: lab-plugins\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(entry_points)
    (info / "top_level.txt").write_text("lab_plugins\n")
    return root


def cli_env() -> dict[str, str]:
    """Environment for running the CLI in a subprocess from this checkout."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def cli(module: str) -> list[str]:
    """Command line running ``python -m orchestrator.cli.<module>``."""
    return [sys.executable, "-m", f"orchestrator.cli.{module}"]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the orchestrator's ``slow`` tests unless ``-m slow`` or ``RUN_SLOW=1``."""
    if "slow" in (config.getoption("markexpr") or "") or os.environ.get("RUN_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow or RUN_SLOW=1")
    here = Path(__file__).parent
    for item in items:
        if "slow" in item.keywords and here in Path(str(item.fspath)).parents:
            item.add_marker(skip)
