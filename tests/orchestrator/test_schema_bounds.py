"""Bounds of the task file's numbers: durations, rates and counts have a ceiling, a number
never takes a boolean, and the log's rates stay at or below the control rate."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from orchestrator.cli.run_task import main
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.models import (
    MAX_DWELL_S,
    MAX_RETRIES,
    MAX_TIMEOUT_S,
    LoggingSpec,
    StateSpec,
    TaskFile,
)

TASK = """\
version: 1
name: t
robot: {type: sim_baxter, rate_hz: 100, velocity_timeout: 0.2}
skills:
  s: {type: gmr_dmp, demos: [demo.mcap], params: {n_components: 3}}
states:
  a:
    arm: right
    skill: s
    goal: {from: bottle, offset: [0, 0, 0.05], rotate: {axis: x, deg: 90}}
    tolerances: {position_m: 0.01}
    timeout: 5
    dwell: 1
    retries: 1
    monitors: {tracking_error: {max_m: 0.2}}
    checks: [{check: poured, into: glass, min_ml: 10}]
    on: {succeeded: done, retries_exhausted: failed}
initial: a
final: {done: success, failed: failure}
scene:
  objects:
    bottle: {shape: cylinder, radius: 0.035, height: 0.22, position: [0.70, -0.45, 0.05],
             container: {capacity_ml: 250, content_ml: 200}}
    glass: {shape: cylinder, radius: 0.045, height: 0.1, position: [0.70, 0.2, 0.05],
            container: {capacity_ml: 300}}
  plugins: [{plugin: liquid}]
logging: {telemetry_hz: 100, world_hz: 20, links_hz: 10}
"""


@pytest.fixture
def task(tmp_path: Path) -> Path:
    (tmp_path / "demo.mcap").write_bytes(b"")
    path = tmp_path / "t.yaml"
    path.write_text(TASK)
    return path


def _refused(task: Path, overrides: list[str], pattern: str) -> TaskFileError:
    with pytest.raises(TaskFileError, match=pattern) as info:
        load_task_file(task, overrides, check_world=False)
    return info.value


def test_the_task_is_valid_as_written(task: Path) -> None:
    loaded = load_task_file(task, check_world=False)
    assert loaded.task.states["a"].timeout == 5.0
    assert loaded.task.logging.max_mb == 2048.0


# -- durations, counts ----------------------------------------------------------------------
def test_a_timeout_and_dwell_of_1e11_are_refused_each_with_its_line_and_bound(task: Path) -> None:
    err = _refused(
        task,
        ["states.a.timeout=1e11", "states.a.dwell=1e11"],
        r"field states\.a\.timeout: Input should be less than or equal to 3600",
    )
    lines = str(err).splitlines()
    assert lines == [
        f"{task}:12: field states.a.timeout: Input should be less than or equal to 3600, "
        "got '1e11'",  # YAML reads 1e11 (no dot) as a string, pydantic as a number
        f"{task}:13: field states.a.dwell: Input should be less than or equal to 600, got '1e11'",
    ]


@pytest.mark.parametrize(
    ("override", "pattern"),
    [
        ("states.a.timeout=3600.001", r"states\.a\.timeout: Input should be less than or equal"),
        ("states.a.timeout=0", r"states\.a\.timeout: Input should be greater than 0"),
        ("states.a.dwell=-1", r"states\.a\.dwell: Input should be greater than or equal to 0"),
        ("states.a.retries=101", r"states\.a\.retries: Input should be less than or equal to 100"),
        ("states.a.tolerances.orientation_deg=181", r"orientation_deg: Input should be less"),
        ("robot.rate_hz=0.5", r"robot\.rate_hz: Input should be greater than or equal to 1"),
        ("robot.rate_hz=1001", r"robot\.rate_hz: Input should be less than or equal to 1000"),
        ("logging.max_mb=0", r"logging\.max_mb: Input should be greater than 0, got 0"),
        ("logging.max_mb=2e6", r"logging\.max_mb: Input should be less than or equal to 1000000"),
        ("logging.flush_s=2", r"logging\.flush_s: Input should be less than or equal to 1"),
        ("logging.chunk_kib=1", r"logging\.chunk_kib: Input should be greater than or equal to 16"),
        ("skills.s.demos=[" + ", ".join(["d"] * 101) + "]", r"skills\.s\.demos: .*at most 100"),
    ],
)
def test_every_duration_rate_and_count_has_a_bound(task: Path, override: str, pattern: str) -> None:
    _refused(task, [override], pattern)


def test_the_bounds_are_the_documented_ones_and_the_limits_are_accepted(task: Path) -> None:
    loaded = load_task_file(
        task,
        [
            f"states.a.timeout={MAX_TIMEOUT_S}",
            f"states.a.dwell={MAX_DWELL_S}",
            f"states.a.retries={MAX_RETRIES}",
            "logging.max_mb=1000000",
        ],
        check_world=False,
    )
    state = loaded.task.states["a"]
    assert (state.timeout, state.dwell, state.retries) == (3600.0, 600.0, 100)
    fields = StateSpec.model_fields
    assert "timeout <= 3600" in str(fields["timeout"].description)
    assert "dwell <= 600" in str(fields["dwell"].description)
    assert "0 to 100" in str(fields["retries"].description)
    logging = LoggingSpec.model_fields
    assert "max_mb <= 1e+06" in str(logging["max_mb"].description)
    assert logging["max_mb"].default == 2048.0
    assert "robot.rate_hz" in str(logging["telemetry_hz"].description)


def test_the_cli_refuses_a_timeout_of_1e11_in_one_line_exit_2(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(task), "--validate", "--set", "states.a.timeout=1.0e+11"]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [
        f"run-task: {task}:12: field states.a.timeout: Input should be less than or equal to "
        "3600, got 100000000000.0"
    ]
    assert "Traceback" not in err


# -- booleans are not numbers ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("override", "field", "line"),
    [
        ("robot.rate_hz=true", "robot.rate_hz", 3),
        ("robot.velocity_timeout=true", "robot.velocity_timeout", 3),
        ("states.a.timeout=true", "states.a.timeout", 12),
        ("states.a.dwell=false", "states.a.dwell", 13),
        ("states.a.retries=true", "states.a.retries", 14),
        ("states.a.tolerances.position_m=true", "states.a.tolerances.position_m", 11),
        ("states.a.goal.offset=[0, true, 0]", "states.a.goal.offset.1", 10),
        ("states.a.goal.rotate.deg=true", "states.a.goal.rotate.0.deg", 10),
        (
            "states.a.monitors.tracking_error.max_m=true",
            "states.a.monitors.tracking_error.max_m",
            15,
        ),
        ("states.a.checks.0.min_ml=true", "states.a.checks.0.min_ml", 16),
        ("scene.objects.bottle.radius=true", "scene.objects.bottle.radius", 22),
        (
            "scene.objects.bottle.container.content_ml=true",
            "scene.objects.bottle.container.content_ml",
            23,
        ),
        ("logging.telemetry_hz=true", "logging.telemetry_hz", 27),
        ("logging.max_mb=true", "logging.max_mb", 27),
    ],
)
def test_a_boolean_is_refused_for_every_number_field(
    task: Path, override: str, field: str, line: int
) -> None:
    err = _refused(task, [override], "not a boolean")
    assert len(err.problems) == 1, str(err)
    value = "False" if override.endswith("false") else "True"
    assert str(err) == (
        f"{task}:{line}: field {field}: Input should be a number, not a boolean, got {value}"
    )


def test_a_boolean_written_in_the_file_is_refused_at_its_line(task: Path) -> None:
    task.write_text(TASK.replace("rate_hz: 100,", "rate_hz: true,"))
    _refused(task, [], rf"^{re.escape(str(task))}:3: field robot\.rate_hz: .*not a boolean")


def test_booleans_stay_booleans_where_the_schema_takes_them(task: Path) -> None:
    loaded = load_task_file(
        task,
        [
            "robot.check_collisions=false",
            "states.a.goal.follow=false",
            "states.a.on_enter=[{gripper: open, wait: false}]",
        ],
        check_world=False,
    )
    assert loaded.task.robot.check_collisions is False
    assert loaded.task.states["a"].on_enter[0].wait is False
    assert loaded.task.states["a"].goal is not None
    assert loaded.task.states["a"].goal.follow is False


def test_the_model_refuses_booleans_without_the_loader() -> None:
    data = {
        "version": 1,
        "name": "t",
        "states": {"a": {"timeout": True}},
        "initial": "a",
        "final": {"done": "success"},
    }
    with pytest.raises(ValueError, match=r"states\.a\.timeout\n.*not a boolean"):
        TaskFile.model_validate(data)


# -- the log's rates and the control rate ---------------------------------------------------
@pytest.mark.parametrize(
    ("override", "field", "allowed"),
    [
        ("logging.telemetry_hz=200", "telemetry_hz", "0 < telemetry_hz <= 100"),
        ("logging.world_hz=100.5", "world_hz", "0 < world_hz <= 100"),
        ("logging.links_hz=150", "links_hz", "0 <= links_hz <= 100"),
    ],
)
def test_a_log_rate_above_the_control_rate_is_refused_with_the_allowed_range(
    task: Path, override: str, field: str, allowed: str
) -> None:
    err = _refused(task, [override], "at most the control rate")
    value = override.partition("=")[2]
    assert str(err) == (
        f"{task}:27: field logging.{field}: Input should be at most the control rate "
        f"robot.rate_hz (allowed: {allowed}), got {float(value)}"
    )


def test_a_lower_control_rate_refuses_the_rates_it_no_longer_allows(task: Path) -> None:
    err = _refused(task, ["robot.rate_hz=50"], "at most the control rate")
    assert [p.field for p in err.problems] == ["logging.telemetry_hz"]
    assert "(allowed: 0 < telemetry_hz <= 50), got 100.0" in err.detail
    loaded = load_task_file(
        task, ["robot.rate_hz=50", "logging.telemetry_hz=50"], check_world=False
    )
    assert loaded.task.logging.telemetry_hz == loaded.task.robot.rate_hz == 50.0


def test_the_cli_refuses_a_rate_above_the_control_rate_in_one_line(
    task: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(task), "--validate", "--set", "logging.telemetry_hz=1000"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0]
    assert lines[0].startswith(f"run-task: {task}:27: field logging.telemetry_hz: ")
    assert "(allowed: 0 < telemetry_hz <= 100), got 1000.0" in lines[0]
