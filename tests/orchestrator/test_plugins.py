"""Plug-ins from installed packages: a check and a robot found through entry points.

The lab's package (``lab_plugins/``) is installed the way an installer does it: its module
and a ``.dist-info`` folder whose ``entry_points.txt`` names the plug-ins, in a folder on
the interpreter's path. A task file then names them like the framework's own; the
framework never imports them by path.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import REPO, cli_env, lab_site

ENTRY_POINTS = """\
[baxter_pbd.checks]
dry = lab_plugins:DryCheck

[baxter_pbd.monitors]
off_line = lab_plugins:OffLineMonitor

[baxter_pbd.robots]
lab_baxter = lab_plugins:LabBaxter
"""

TASK = """\
version: 1
name: lab_job
robot: {type: lab_baxter, lift: 0.2}
scene:
  objects:
    table: {shape: box, size: [0.7, 1.4, 0.05], position: [0.8, 0.0, -0.225]}
    cup:
      shape: cylinder
      radius: 0.04
      height: 0.1
      on: table
      xy: [0.75, 0.3]
      container: {capacity_ml: 200}
  plugins: [{plugin: liquid}]
states:
  lift:
    arm: right
    goal: {from: entry, offset: [0.0, 0.0, 0.05]}
    timeout: 5
    checks: [{check: dry, object: cup}]
    monitors: {off_line: {max_m: 0.02}}
    on: {succeeded: done, off_line: failed}
initial: lift
final: {done: success, failed: failure}
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A site folder holding the installed lab package."""
    return lab_site(tmp_path_factory.mktemp("site"), ENTRY_POINTS)


def _run_task(site: Path, task: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = cli_env()
    env["PYTHONPATH"] = f"{site}:{env['PYTHONPATH']}"
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli.run_task", str(task), *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        cwd=task.parent,
    )


def test_a_check_and_a_robot_from_entry_points_validate_and_run(site: Path, tmp_path: Path) -> None:
    task = tmp_path / "lab.yaml"
    task.write_text(TASK)
    proc = _run_task(site, task, "--no-log", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["success"] and result["outcome"] == "done"
    assert result["checks"] == [
        {
            "state": "lift",
            "check": "dry",
            "passed": True,
            "reason": "cup holds 0.0 ml",
            "figures": {"dry_ml": 0.0},
        }
    ]
    assert result["dry_ml"] == 0.0


def test_the_plugins_parameters_are_validated_and_in_the_schema(site: Path, tmp_path: Path) -> None:
    task = tmp_path / "lab.yaml"
    task.write_text(TASK.replace("lift: 0.2", "lift: 0.2, lfit: 1"))
    proc = _run_task(site, task, "--validate")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "lab.yaml:3: field robot.lfit: unknown key 'lfit'" in proc.stderr
    assert "did you mean 'lift'?" in proc.stderr
    task.write_text(TASK.replace("check: dry, object: cup", "check: dry, object: mug"))
    proc = _run_task(site, task, "--validate")
    assert proc.returncode == 2
    assert "field states.lift.checks.0.object: unknown object 'mug' (allowed: cup, table)" in (
        proc.stderr
    )
    env = cli_env()
    env["PYTHONPATH"] = f"{site}:{env['PYTHONPATH']}"
    schema = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli.run_task", "--schema"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=True,
    )
    defs = json.loads(schema.stdout)["$defs"]
    assert defs["LabBaxterRobot"]["properties"]["lift"]["description"].startswith("start the")
    assert defs["DryCheck"]["properties"]["object"]["description"] == (
        "the container that must stay dry"
    )


def test_without_the_package_its_plugins_are_unknown(tmp_path: Path) -> None:
    task = tmp_path / "lab.yaml"
    task.write_text(TASK)
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli.run_task", str(task), "--validate"],
        capture_output=True,
        text=True,
        env=cli_env(),
        timeout=60,
        cwd=REPO,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert (
        "lab.yaml:3: field robot.type: unknown robot 'lab_baxter' (allowed: sim_baxter, sim_panda)"
        in proc.stderr
    )
    assert "unknown check 'dry' (allowed: holding, placed, poured, released, spilled, " in (
        proc.stderr
    )


def test_a_monitor_from_an_entry_point_ends_a_state_with_its_own_outcome(
    site: Path, tmp_path: Path
) -> None:
    task = tmp_path / "lab.yaml"
    # a goal to the side, reached through a curve: farther than 1 mm off the straight line
    task.write_text(
        TASK.replace("offset: [0.0, 0.0, 0.05]", "offset: [0.0, 0.15, 0.05]").replace(
            "max_m: 0.02", "max_m: 0.001"
        )
    )
    proc = _run_task(site, task, "--no-log", "--json")
    assert proc.returncode == 1, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["outcome"] == "failed" and "off its line" in result["reason"]
    task.write_text(TASK.replace("off_line: failed", "of_line: failed"))
    proc = _run_task(site, task, "--validate")
    assert proc.returncode == 2
    assert "unknown outcome 'of_line'" in proc.stderr and "did you mean 'off_line'?" in proc.stderr
