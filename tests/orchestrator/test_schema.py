"""The task file's JSON Schema: every registered plug-in, every field described."""

from __future__ import annotations

import json

import pytest

from orchestrator.check import CHECKS
from orchestrator.cli.run_task import main
from orchestrator.monitor import MONITORS
from orchestrator.schema.models import TaskFile, known_outcomes


def _schema(capsys: pytest.CaptureFixture[str]) -> dict:
    assert main(["--schema"]) == 0
    return json.loads(capsys.readouterr().out)


def test_every_field_of_every_model_has_a_description(capsys: pytest.CaptureFixture[str]) -> None:
    schema = _schema(capsys)
    models = {"TaskFile": schema, **schema["$defs"]}
    undocumented = [
        f"{name}.{field}"
        for name, model in models.items()
        for field, prop in model.get("properties", {}).items()
        if not prop.get("description")
    ]
    assert undocumented == []
    assert len(models) > 25  # the task file, the scene, the plug-ins
    # the skill types' and world plug-ins' parameters too (test_schema_params.py walks
    # every nested property)
    assert {"GMRDMPParams", "GmrDmpSkill", "LiquidWorldPlugin"} <= set(models)


def test_the_schema_lists_every_registered_check_monitor_and_robot(
    capsys: pytest.CaptureFixture[str],
) -> None:
    defs = _schema(capsys)["$defs"]
    for name in CHECKS.names():
        model = next(
            d
            for d in defs.values()
            if d.get("properties", {}).get("check", {}).get("const") == name
        )
        assert model["properties"]["check"]["description"]
    monitors = defs["Monitors"]["properties"]
    assert set(monitors) == set(MONITORS.names())
    assert "SimBaxterRobot" in defs and "initial" in defs["SimBaxterRobot"]["properties"]


def test_outcomes_are_the_core_ones_and_those_the_plugins_declare() -> None:
    outcomes = known_outcomes()
    assert outcomes[:6] == (
        "succeeded",
        "timeout",
        "check_failed",
        "skill_error",
        "outside_contract",
        "retries_exhausted",
    )
    assert {"collision", "dropped", "tracking_error"} <= set(outcomes)


def test_a_task_file_without_a_robot_block_gets_the_simulated_baxter() -> None:
    task = TaskFile.model_validate(
        {"version": 1, "name": "t", "states": {"a": {}}, "initial": "a", "final": {"a0": "success"}}
    )
    assert task.robot.type == "sim_baxter" and task.robot.rate_hz == 100.0
