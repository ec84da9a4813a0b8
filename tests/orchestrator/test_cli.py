"""run-task and task-log from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestrator.cli import run_task, task_log
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task as run_session


def test_schema_is_printed_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_task.main(["--schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["title"] == "TaskFile"
    assert "states" in schema["properties"]


def test_validate_checks_goals_without_moving(
    pour_task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_task.main([str(pour_task), "--validate"]) == 0
    assert "valid (3 states)" in capsys.readouterr().out


def test_validate_reports_an_unreachable_goal_with_its_line(
    pour_task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run_task.main(
        [str(pour_task), "--validate", "--set", "states.reach_glass.goal.offset=[0.38, 0.5, 0.5]"]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert f"{pour_task}:" in err and "cannot reach" in err


def test_diagram_and_overrides(
    pour_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m.mmd"
    assert run_task.main([str(pour_task), "--diagram", str(out), "--no-log"]) == 0  # runs nothing
    assert "grasp_bottle --> reach_glass: succeeded" in out.read_text()
    assert capsys.readouterr().out == f"diagram: {out}\n"
    code = run_task.main([str(pour_task), "--no-log", "--json", "--set", "states.pour.timeout=0.5"])
    assert code == 1  # the pour cannot finish in 0.5 s: a failure outcome
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["outcome"] == "failed"


def test_a_bad_override_is_invalid_input(
    pour_task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_task.main([str(pour_task), "--set", "states.pour.timeout=-3"]) == 2
    assert "states.pour.timeout: Input should be greater than 0" in capsys.readouterr().err


@pytest.fixture(scope="module")
def run_log(pour_task: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "run.mcap"
    run_session(load_task_file(pour_task), log_path=path)
    return path


def test_task_log_summary_and_transitions(
    run_log: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert task_log.main([str(run_log)]) == 0
    out = capsys.readouterr().out
    assert "outcome:  done (success)" in out and "/task/transitions" in out
    assert task_log.main(["transitions", str(run_log), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["source"] for r in rows] == ["grasp_bottle", "reach_glass", "pour"]


def test_task_log_export_plot_and_recover(run_log: Path, tmp_path: Path) -> None:
    csv_path = tmp_path / "liquid.csv"
    assert (
        task_log.main(["export", str(run_log), "--topics", "/world/liquid", "-o", str(csv_path)])
        == 0
    )
    header = csv_path.read_text().splitlines()[0]
    assert header == "t,liquid_ml.bottle,liquid_ml.glass,figures.spilled_ml,figures.liquid_ml"
    js = tmp_path / "poses.json"
    assert (
        task_log.main(
            [
                "export",
                str(run_log),
                "--topics",
                "/robot/right/ee_pose,/task/status",
                "--format",
                "json",
                "-o",
                str(js),
            ]
        )
        == 0
    )
    assert set(json.loads(js.read_text())) == {"/robot/right/ee_pose", "/task/status"}
    png = tmp_path / "plot.png"
    assert task_log.main(["plot", str(run_log), "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert task_log.main(["recover", str(run_log), "-o", str(tmp_path / "same.mcap")]) == 0
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(run_log.read_bytes()[:50_000])
    assert task_log.main(["recover", str(cut), "-o", str(tmp_path / "fixed.mcap")]) == 3


def test_task_log_on_a_missing_file_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert task_log.main(["summary", str(tmp_path / "none.mcap")]) == 2
    assert "log file not found" in capsys.readouterr().err
