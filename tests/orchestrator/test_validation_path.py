"""One validation path: ``--validate``, a plain run and a sweep make the same checks, each
on one robot, and a file's mistakes of different kinds are reported together."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from hal.sim.sim_robot import SimRobot
from orchestrator.cli.run_task import main
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file
from orchestrator.sweep import SweepOptions, run_sweep

from .test_task_file_errors import GOOD  # the small valid task their mistakes go into

#: the pour skill refused past 0.2 spreads: the nominal pour asks 0.3 of the synthetic
#: demonstrations (1.6 of the shipped ones)
REFUSED = "skills.pour.contract={warn: 0.1, refuse: 0.2}"


@pytest.fixture
def robots(monkeypatch: pytest.MonkeyPatch) -> list[SimRobot]:
    """Every simulated robot constructed while the test runs (the real constructor runs;
    the wrapper only keeps the robot)."""
    built: list[SimRobot] = []
    original = SimRobot.__init__

    def counting(self: SimRobot, *args: Any, **kwargs: Any) -> None:
        built.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(SimRobot, "__init__", counting)
    return built


# -- one robot per command ------------------------------------------------------------------
def test_validate_builds_one_robot_for_the_goals_and_the_contracts(
    pour_task: Path, robots: list[SimRobot], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(pour_task), "--validate"]) == 0
    out = capsys.readouterr().out
    assert "valid (3 states)" in out and "  pour: skill pour asked " in out  # contracts too
    assert len(robots) == 1


def test_a_plain_run_builds_one_robot(pour_task: Path, robots: list[SimRobot]) -> None:
    assert main([str(pour_task), "--no-log", "--quiet"]) == 0
    assert len(robots) == 1
    assert robots[0].time > 0.0  # the one it checked is the one that ran


def test_a_sweep_parent_builds_one_robot_before_its_worlds(
    pour_task: Path, robots: list[SimRobot], tmp_path: Path
) -> None:
    # the glass is drawn in the left gripper: the failure plot needs where it starts
    result = run_sweep(SweepOptions(pour_task, range(1), tmp_path / "sweep", workers=1))
    assert len(result.records) == 1 and result.records[0].success
    assert len(robots) == 1  # this process's (the world ran in a worker process)


# -- a plain run makes --validate's checks ----------------------------------------------------
def test_a_plain_run_refuses_a_request_past_refuse_before_anything_moves(
    pour_task: Path,
    robots: list[SimRobot],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = tmp_path / "logs" / "run.mcap"
    assert main([str(pour_task), "--log", str(log), "--set", REFUSED]) == 2
    run = capsys.readouterr()
    line = load_task_file(pour_task, check_world=False).line("states", "pour", "goal")
    assert re.fullmatch(
        rf"run-task: {re.escape(str(pour_task))}:{line}: field states\.pour\.goal: state pour: "
        r"the right arm's request lies \d+\.\d demonstration spreads from where skill pour was "
        r"demonstrated \(start \d+\.\d, goal \d+\.\d; refused past 0\.2\)\n",
        run.err,
    ), run.err
    assert run.out == ""
    assert len(robots) == 1 and robots[0].time == 0.0  # never stepped
    assert not log.exists() and not log.parent.exists()  # refused before the log began
    # the very line --validate gives
    assert main([str(pour_task), "--validate", "--set", REFUSED]) == 2
    assert capsys.readouterr().err == run.err


def test_a_sweep_world_past_refuse_ends_outside_contract_with_its_spreads(
    pour_task: Path, robots: list[SimRobot]
) -> None:
    """In a sweep the refusal is the world's outcome (what its state would have ended
    in), not an invalid task file, and the summary sees how far it asked."""
    from orchestrator.sweep.world_record import run_world

    loaded = load_task_file(pour_task, [REFUSED], check_world=False)
    record = run_world(loaded, seed=3)
    assert record.outcome == "outside_contract" and not record.success
    assert record.cause == "pour:outside_contract"
    assert "refused past 0.2" in record.reason
    assert record.contract_spreads is not None and record.contract_spreads > 0.2
    assert len(robots) == 1 and robots[0].time == 0.0  # refused before moving


def test_validate_reports_a_refused_contract_and_an_unreachable_goal_together(
    pour_task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            str(pour_task),
            "--validate",
            "--set",
            "scene.objects.bottle.xy=[0.6, -0.6]",  # 15-20 cm beyond the demonstrations
            "--set",
            "skills.grasp_bottle.contract.refuse=4.5",
            "--set",
            "states.reach_glass.goal.offset=[0.38, 0.5, 0.5]",
        ]
    )
    assert code == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2, lines
    assert "field states.grasp_bottle.goal: state grasp_bottle: " in lines[0]
    assert "refused past 4.5" in lines[0]
    assert "field states.reach_glass.goal: the right arm cannot reach" in lines[1]


# -- several kinds of mistakes in one file -----------------------------------------------------

#: two unknown keys (the schema), a skill parameter, an object name, an outcome, an arm
SEVERAL = (
    GOOD.replace("timeout: 5", "timeot: 5")
    .replace("    arm: right\n  b:", "    arm: middle\n    colour: red\n  b:")
    .replace("demos: [demo.mcap]}", "demos: [demo.mcap], params: {n_component: 6}}")
    .replace("{from: bottle,", "{from: botle,")
    .replace("on: {succeeded: done}", "on: {succeeded: done, droped: done}")
)


def _several(tmp_path: Path, text: str = SEVERAL) -> Path:
    (tmp_path / "demo.mcap").write_bytes(b"")
    path = tmp_path / "several.yaml"
    path.write_text(text)
    return path


def test_unknown_keys_are_reported_with_the_names_parameters_and_graph_problems(
    tmp_path: Path,
) -> None:
    path = _several(tmp_path)
    with pytest.raises(TaskFileError) as info:
        load_task_file(path)
    where = re.escape(str(path))
    patterns = [
        # the skill type's parameters: checked by the schema or by the type itself
        rf"{where}:4: field skills\.s\.params(\.n_component)?: unknown "
        r"(key|parameter\(s\)) '?n_component\b.*; did you mean 'n_components'\?",
        rf"{where}:8: field states\.a\.goal\.from: unknown object or frame 'botle' .*; "
        r"did you mean 'bottle'\?",
        rf"{where}:9: field states\.a\.timeot: unknown key 'timeot' .*; did you mean 'timeout'\?",
        rf"{where}:11: field states\.a\.arm: unknown arm 'middle' \(allowed: left, right\)",
        rf"{where}:12: field states\.a\.colour: unknown key 'colour' \(allowed: .*\)",
        rf"{where}:15: field states\.b\.on\.droped: unknown outcome 'droped' .*; "
        r"did you mean 'dropped'\?",
    ]
    lines = str(info.value).splitlines()
    assert len(lines) == len(patterns), lines
    for line, pattern in zip(lines, patterns):
        assert re.fullmatch(pattern, line), line


def test_run_task_prints_every_kind_of_mistake_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _several(tmp_path)
    assert main([str(path), "--validate"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 6 and all(ln.startswith(f"run-task: {path}:") for ln in lines)


def test_a_wrong_value_leaves_the_names_unchecked_until_it_is_fixed(tmp_path: Path) -> None:
    # a value the schema refuses (not just an unknown key): what the file means is not
    # known, so only the schema's problems are reported
    text = SEVERAL.replace("timeot: 5", "timeout: soon").replace(", params: {n_component: 6}", "")
    with pytest.raises(TaskFileError) as info:
        load_task_file(_several(tmp_path, text))
    fields = [p.field for p in info.value.problems]
    assert fields == ["states.a.timeout", "states.a.colour"]  # not goal.from, arm, on.droped
