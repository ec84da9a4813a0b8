"""Included files (``scene: scenes/pour.yaml``): their data, lines and files, and the
problems of a task file (several at once, each naming its own file and line)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from pydantic import BaseModel, ConfigDict, NonNegativeFloat, ValidationError

from orchestrator.exceptions import Problem, TaskFileError, did_you_mean
from orchestrator.schema import loader, problems
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.models import TaskFile
from orchestrator.schema.yaml_reader import Located, read_yaml

TASK = """\
version: 1
name: t
logging: parts/logging.yaml
states: parts/states.yaml
initial: a
final: {done: success, failed: failure}
"""
LOGGING = """\
# the log's options, in a file of their own
dir: logs
telemetry_hz: 50
world_hz: 10
"""
STATES = """\
a:
  description: wait
  timeout: 5
  on: {succeeded: done}
"""


def _files(root: Path, task: str = TASK, logging: str = LOGGING, states: str = STATES) -> Path:
    (root / "parts").mkdir(exist_ok=True)
    (root / "parts" / "logging.yaml").write_text(logging)
    (root / "parts" / "states.yaml").write_text(states)
    path = root / "t.yaml"
    path.write_text(task)
    return path


@pytest.fixture
def includes(monkeypatch: pytest.MonkeyPatch) -> None:
    """``logging`` and ``states`` may name files, as ``scene`` does (fields whose models
    stay put while the scene and robot models change, so the mechanism is tested
    whatever those are)."""
    monkeypatch.setattr(loader, "INCLUDABLE", ("logging", "states"))


# -- Located -------------------------------------------------------------------------------
def test_an_included_file_brings_its_data_lines_and_file(tmp_path: Path) -> None:
    (tmp_path / "t.yaml").write_text("a: 1\nscene:\n  old: 2\nb: 3\n")
    (tmp_path / "s.yaml").write_text("# a scene\nobjects:\n  bottle:\n    radius: 0.03\n")
    located = read_yaml(tmp_path / "t.yaml")
    other = read_yaml(tmp_path / "s.yaml", what="scene file")
    located.include(("scene",), other, tmp_path / "s.yaml")
    assert located.data == {"a": 1, "scene": {"objects": {"bottle": {"radius": 0.03}}}, "b": 3}
    assert located.line(("scene", "objects", "bottle", "radius")) == 4
    assert located.line(("scene", "objects", "cup")) == 2  # nearest parent, in the scene
    assert located.line(("scene", "old")) == 2  # the mapping it replaced is gone
    assert located.line(("b",)) == 4
    assert located.source(("scene", "objects", "bottle")) == tmp_path / "s.yaml"
    assert located.source(("scene",)) == tmp_path / "s.yaml"
    assert located.source(("b",)) == located.source(()) == tmp_path / "t.yaml"
    assert other.text.startswith("# a scene")


def test_data_built_in_memory_has_no_file(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("x: 1\n")
    located = Located({"scene": "s.yaml"}, {("scene",): 1})
    located.include(("scene",), read_yaml(tmp_path / "s.yaml"), tmp_path / "s.yaml")
    assert located.source(("name",)) is None
    assert located.source(("scene", "x")) == tmp_path / "s.yaml"


def test_include_needs_a_field_path(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("x: 1\n")
    with pytest.raises(ValueError, match="needs a field path"):
        Located({}).include((), read_yaml(tmp_path / "s.yaml"), tmp_path / "s.yaml")


def test_read_yaml_names_what_the_file_is(tmp_path: Path) -> None:
    with pytest.raises(TaskFileError, match=r"nope\.yaml: scene file not found$"):
        read_yaml(tmp_path / "nope.yaml", what="scene file")


# -- problems ------------------------------------------------------------------------------
def test_an_error_of_several_problems_lists_them_by_file_then_line() -> None:
    b9, a7 = Problem("b.yaml", 9, "x", "late"), Problem("a.yaml", 7, "", "file-wide")
    err = TaskFileError.of([b9, Problem("b.yaml", 2, "y.z", "early"), a7, b9])
    assert str(err) == "a.yaml:7: file-wide\nb.yaml:2: field y.z: early\nb.yaml:9: field x: late"
    assert err.problems[0] == a7 and len(err.problems) == 3  # the duplicate is dropped
    assert (err.path, err.line, err.field, err.detail) == ("a.yaml", 7, "", "file-wide")


def test_the_constructor_makes_an_error_of_one_problem(tmp_path: Path) -> None:
    err = TaskFileError(tmp_path / "t.yaml", 0, "", "task file not found")
    assert err.problems == (Problem(str(tmp_path / "t.yaml"), 0, "", "task file not found"),)
    assert str(err) == f"{tmp_path / 't.yaml'}: task file not found"


def test_an_error_needs_a_problem() -> None:
    with pytest.raises(ValueError, match="at least one problem"):
        TaskFileError.of([])


def test_an_error_survives_being_sent_to_another_process() -> None:
    err = TaskFileError.of([Problem("t.yaml", 3, "a", "x"), Problem("t.yaml", 1, "b", "y")])
    rebuild, args, *state = err.__reduce__()  # what multiprocessing sends of it
    back = rebuild(*args)
    if state and state[0]:
        back.__dict__.update(state[0])
    assert isinstance(back, TaskFileError)
    assert back.problems == err.problems and str(back) == str(err)


@pytest.mark.parametrize(
    ("name", "allowed", "hint"),
    [
        ("timeot", ["timeout", "dwell"], "; did you mean 'timeout'?"),
        ("placd", ["holding", "placed", "poured"], "; did you mean 'placed'?"),
        ("colour", ["timeout", "dwell"], ""),
        ("dwell", ["dwell"], ""),  # never the name itself
    ],
)
def test_did_you_mean_suggests_the_closest_allowed_name(
    name: str, allowed: list[str], hint: str
) -> None:
    assert did_you_mean(name, iter(allowed)) == hint


class _Ranged(BaseModel):
    model_config = ConfigDict(extra="forbid")
    position: (
        tuple[NonNegativeFloat, NonNegativeFloat]
        | tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat]
    )
    n: int | str = 0


@pytest.mark.parametrize(
    ("data", "fields"),
    [
        ({"position": [0.1, -0.2, -0.3]}, [("position", 1), ("position", 2)]),  # not "at most 2"
        ({"position": [-0.1, 0.2]}, [("position", 0)]),  # not "item 2 missing"
        ({"position": [0.1, 0.2], "n": [1]}, [("n",), ("n",)]),  # int and str: both stay
    ],
)
def test_a_union_reports_the_members_the_value_came_closest_to(
    data: dict[str, object], fields: list[tuple[object, ...]]
) -> None:
    with pytest.raises(ValidationError) as info:
        _Ranged.model_validate(data)
    kept = problems._closest_members(info.value.errors(), data)
    assert [problems._data_loc(e["loc"], data, missing=False) for e in kept] == fields


# -- the loader ----------------------------------------------------------------------------
@pytest.mark.usefixtures("includes")
def test_a_problem_under_an_included_field_names_that_file_and_its_line(tmp_path: Path) -> None:
    path = _files(
        tmp_path,
        task=TASK.replace("name: t", "name: t\ncolour: red"),
        logging=LOGGING.replace("telemetry_hz: 50", "telemetry_hz: -50"),
        states=STATES.replace("timeout: 5", "timeout: 5\n  dwel: 1"),
    )
    with pytest.raises(TaskFileError) as info:
        load_task_file(path, check_world=False)
    logging, states = tmp_path / "parts" / "logging.yaml", tmp_path / "parts" / "states.yaml"
    lines = str(info.value).splitlines()
    assert lines[0] == (
        f"{logging}:3: field logging.telemetry_hz: Input should be greater than 0, got -50"
    )
    assert re.fullmatch(
        rf"{re.escape(str(states))}:4: field states\.a\.dwel: unknown key 'dwel' "
        r"\(allowed: .*\bdwell\b.*\); did you mean 'dwell'\?",
        lines[1],
    )
    assert re.fullmatch(
        rf"{re.escape(str(path))}:3: field colour: unknown key 'colour' \(allowed: .*\)",
        lines[2],
    )
    assert len(lines) == 3


@pytest.mark.usefixtures("includes")
def test_overrides_apply_to_the_included_data(tmp_path: Path) -> None:
    path = _files(tmp_path)
    loaded = load_task_file(path, ["logging.telemetry_hz=20"], check_world=False)
    assert loaded.task.logging.telemetry_hz == 20
    assert loaded.text == TASK
    assert loaded.included == {"parts/logging.yaml": LOGGING, "parts/states.yaml": STATES}
    assert loaded.scene_dir is None and loaded.scene_base_dir == tmp_path
    # a bad value set on the included data is reported at the included line
    with pytest.raises(
        TaskFileError,
        match=rf"^{re.escape(str(tmp_path / 'parts' / 'logging.yaml'))}:3: field "
        r"logging\.telemetry_hz: Input should be greater than 0, got -1$",
    ):
        load_task_file(path, ["logging.telemetry_hz=-1"], check_world=False)


@pytest.mark.usefixtures("includes")
def test_a_semantic_check_names_the_included_file(tmp_path: Path) -> None:
    path = _files(tmp_path, states=STATES.replace("succeeded: done", "succeeded: dne"))
    states = tmp_path / "parts" / "states.yaml"
    with pytest.raises(
        TaskFileError,
        match=rf"^{re.escape(str(states))}:4: field states\.a\.on\.succeeded: "
        r"unknown target 'dne'",
    ):
        load_task_file(path, check_world=False)
    loaded = load_task_file(_files(tmp_path), check_world=False)
    assert loaded.problem(("states", "a", "timeout"), "x") == Problem(
        str(states), 3, "states.a.timeout", "x"
    )
    assert str(loaded.error(("initial",), "y")) == f"{path}:5: field initial: y"
    assert loaded.line("logging", "world_hz") == 4


@pytest.mark.usefixtures("includes")
def test_a_missing_included_file_is_reported_at_the_line_that_names_it(tmp_path: Path) -> None:
    path = _files(tmp_path, task=TASK.replace("parts/logging.yaml", "parts/nope.yaml"))
    missing = re.escape(str(tmp_path / "parts" / "nope.yaml"))
    with pytest.raises(
        TaskFileError, match=rf"t\.yaml:3: field logging: logging file not found: {missing}$"
    ):
        load_task_file(path, check_world=False)


@pytest.mark.usefixtures("includes")
@pytest.mark.parametrize(
    ("logging", "pattern"),
    [
        ("- 1\n- 2\n", r"logging\.yaml:1: expected a mapping at the top of the file$"),
        ("dir: logs\nflush_s: [\n", r"logging\.yaml:3: YAML syntax error"),
        ("", r"logging\.yaml:1: the logging file is empty \(expected a mapping\)$"),
        ("dir: !!python/name:os.system x\n", r"logging\.yaml:1: YAML tag .* is not allowed"),
    ],
    ids=["not_a_mapping", "yaml_error", "empty", "tag"],
)
def test_an_unusable_included_file_is_named(tmp_path: Path, logging: str, pattern: str) -> None:
    path = _files(tmp_path, logging=logging)
    with pytest.raises(TaskFileError, match=rf"^{re.escape(str(tmp_path))}/parts/{pattern}"):
        load_task_file(path, check_world=False)


@pytest.mark.usefixtures("includes")
def test_an_included_file_does_not_include_in_turn(tmp_path: Path) -> None:
    path = _files(tmp_path, logging=LOGGING + "logging: nope.yaml\n")  # nope.yaml is not read
    with pytest.raises(
        TaskFileError,
        match=r"parts/logging\.yaml:5: field logging\.logging: unknown key 'logging'",
    ):
        load_task_file(path, check_world=False)


@pytest.mark.usefixtures("includes")
def test_an_empty_file_name_is_refused(tmp_path: Path) -> None:
    path = _files(tmp_path, task=TASK.replace("parts/logging.yaml", "''"))
    with pytest.raises(
        TaskFileError, match=r"t\.yaml:3: field logging: expected a mapping or a YAML file, got ''"
    ):
        load_task_file(path, check_world=False)


def test_a_key_that_is_not_a_field_is_not_included(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(loader, "INCLUDABLE", ("extras", "logging", "states"))
    path = _files(tmp_path, task=TASK.replace("name: t", "name: t\nextras: nope.yaml"))
    with pytest.raises(TaskFileError, match=r"t\.yaml:3: field extras: unknown key 'extras'"):
        load_task_file(path, check_world=False)


# -- scene files (once the task file has a scene) ------------------------------------------
needs_scene = pytest.mark.skipif(
    "scene" not in TaskFile.model_fields,
    reason="TaskFile has no scene field yet (the scene model is being added in parallel)",
)
SCENE_TASK = """\
version: 1
name: t
scene: scenes/pour.yaml
states:
  a: {description: wait, on: {succeeded: done}}
initial: a
final: {done: success, failed: failure}
"""
SCENE = """\
objects:
  table: {shape: box, size: [1.0, 1.2, 0.05], position: [0.8, 0.0, -0.2]}
  bottle:
    shape: cylinder
    radius: 0.03
    height: 0.2
    on: table
    range: {position: [0.1, 0.1]}
"""


def _scene_files(root: Path, scene: str = SCENE) -> Path:
    (root / "tasks" / "scenes").mkdir(parents=True)
    (root / "tasks" / "scenes" / "pour.yaml").write_text(scene)
    path = root / "tasks" / "t.yaml"
    path.write_text(SCENE_TASK)
    return path


@needs_scene
def test_a_scene_file_problem_names_the_scene_file_and_its_line(tmp_path: Path) -> None:
    path = _scene_files(tmp_path, SCENE.replace("radius: 0.03", "radius: -0.03"))
    with pytest.raises(
        TaskFileError,
        match=r"(^|\n)\S*tasks/scenes/pour\.yaml:5: field scene\.objects\.bottle\.radius: ",
    ):
        load_task_file(path, check_world=False)


@needs_scene
def test_a_scene_file_is_loaded_overridden_and_kept_for_the_log(tmp_path: Path) -> None:
    path = _scene_files(tmp_path)
    loaded = load_task_file(
        path, ["scene.objects.bottle.range.position=[0.3,0.3]"], check_world=False
    )
    assert loaded.located.data["scene"]["objects"]["bottle"]["range"]["position"] == [0.3, 0.3]
    assert loaded.scene_dir == tmp_path / "tasks" / "scenes" == loaded.scene_base_dir
    assert loaded.included == {"scenes/pour.yaml": SCENE}
    assert str(loaded.error(("scene", "objects", "bottle"), "x")) == (
        f"{tmp_path / 'tasks' / 'scenes' / 'pour.yaml'}:3: field scene.objects.bottle: x"
    )


@needs_scene
def test_a_missing_scene_file_is_reported_at_the_scene_key(tmp_path: Path) -> None:
    path = _scene_files(tmp_path)
    (tmp_path / "tasks" / "scenes" / "pour.yaml").unlink()
    with pytest.raises(TaskFileError, match=r"t\.yaml:3: field scene: scene file not found: "):
        load_task_file(path, check_world=False)


@needs_scene
def test_an_override_of_a_scene_range_is_checked_at_the_scene_line(tmp_path: Path) -> None:
    path = _scene_files(tmp_path)
    with pytest.raises(TaskFileError) as info:
        load_task_file(path, ["scene.objects.bottle.range.position=[0.1,-0.2,-0.3]"])
    scene = re.escape(str(tmp_path / "tasks" / "scenes" / "pour.yaml"))
    assert re.fullmatch(
        rf"{scene}:8: field scene\.objects\.bottle\.range\.position\.1: Input should be "
        rf"greater than or equal to 0, got -0\.2\n{scene}:8: field "
        r"scene\.objects\.bottle\.range\.position\.2: .*, got -0\.3",
        str(info.value),
    )
