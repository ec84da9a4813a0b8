"""Skill and world plug-in parameters in the task-file schema: each registered plug-in's
parameter model in ``run-task --schema`` with a description per field, and a bad
parameter refused at its own field and line (exit 2), with the allowed keys or type."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hal.scene import PluginSpec
from hal.sim.vessel import LiquidParams
from orchestrator.cli.run_task import main
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.models import SkillSpec, TaskFile

from .conftest import cli_env, lab_site

TASK = """\
version: 1
name: t
skills:
  s:
    type: gmr_dmp
    demos: [demo.mcap]
    params: {n_components: 6, kp: 100, tol_pos: 0.002}
states:
  a:
    skill: s
    goal: {from: bottle, orientation_from: right_gripper}
    timeout: 5
    on: {succeeded: done}
    arm: right
initial: a
final: {done: success}
scene:
  objects:
    bottle:
      shape: cylinder
      radius: 0.035
      height: 0.22
      position: [0.70, -0.45, 0.05]
      container: {capacity_ml: 250}
  plugins: [{plugin: liquid}]
"""


def _line(text: str, start: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.lstrip().startswith(start))


PARAMS_LINE = _line(TASK, "params:")
PLUGINS_LINE = _line(TASK, "plugins:")


def _schema(capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    assert main(["--schema"]) == 0
    return json.loads(capsys.readouterr().out)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "task.yaml"
    path.write_text(text)
    return path


def _refused(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> str:
    """run-task --validate's message for ``text`` (exit 2, no traceback)."""
    path = _write(tmp_path, text)
    assert main([str(path), "--validate"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def _undescribed(node: Any, where: str = "") -> list[str]:
    """Every property anywhere in a JSON Schema (nested objects, unions, list items and
    mapping values included) that has no description."""
    out: list[str] = []
    if isinstance(node, dict):
        for name, prop in node.get("properties", {}).items():
            if not prop.get("description"):
                out.append(f"{where}.{name}")
        for key, value in node.items():
            out += _undescribed(value, f"{where}.{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _undescribed(value, f"{where}[{i}]")
    return out


# -- the schema ---------------------------------------------------------------------------
def test_the_schema_has_the_skill_types_parameters_each_described(
    capsys: pytest.CaptureFixture[str],
) -> None:
    schema = _schema(capsys)
    defs = schema["$defs"]
    skill = defs["GmrDmpSkill"]
    assert schema["properties"]["skills"]["additionalProperties"] == {"$ref": "#/$defs/GmrDmpSkill"}
    assert skill["properties"]["type"]["default"] == "gmr_dmp"  # type may be left out
    assert skill["properties"]["params"]["$ref"] == "#/$defs/GMRDMPParams"
    params = defs["GMRDMPParams"]
    assert params["additionalProperties"] is False
    n_components = params["properties"]["n_components"]
    assert "Bayesian information criterion" in n_components["description"]
    assert n_components["default"] == 8
    assert {"minimum": 1, "type": "integer"} in n_components["anyOf"]
    assert {"enum": ["bic", "auto"], "type": "string"} in n_components["anyOf"]
    assert params["properties"]["kp"]["exclusiveMinimum"] == 0.0
    assert "1/s^2" in params["properties"]["kp"]["description"]
    assert params["properties"]["formulation"]["enum"] == ["forcing", "modulated"]


def test_the_schema_has_the_world_plugins_each_by_name(capsys: pytest.CaptureFixture[str]) -> None:
    defs = _schema(capsys)["$defs"]
    assert defs["TaskScene"]["properties"]["plugins"]["items"] == {
        "$ref": "#/$defs/LiquidWorldPlugin"
    }
    liquid = defs["LiquidWorldPlugin"]
    assert liquid["properties"]["plugin"]["enum"] == ["liquid"]
    assert liquid["properties"]["plugin"]["description"]
    assert liquid["additionalProperties"] is False
    # the liquid model's constants, each with its default and a description
    assert liquid["properties"]["slosh_damping"]["default"] == LiquidParams().slosh_damping
    assert liquid["properties"]["slosh_damping"]["description"]


def test_no_property_anywhere_in_the_schema_lacks_a_description(
    capsys: pytest.CaptureFixture[str],
) -> None:
    schema = _schema(capsys)
    assert _undescribed(schema) == []
    assert len(json.dumps(schema)) > 10_000  # the walk saw the whole schema


def test_the_walk_finds_a_property_without_a_description() -> None:
    node = {"$defs": {"M": {"properties": {"a": {"description": "x"}, "b": {"type": "string"}}}}}
    assert _undescribed({"anyOf": [node]}) == [".anyOf[0].$defs.M.b"]


# -- checking a task file -----------------------------------------------------------------
def test_a_misspelled_skill_parameter_is_refused_at_its_line_with_a_suggestion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _refused(tmp_path, TASK.replace("n_components: 6", "n_component: 6"), capsys)
    assert f"task.yaml:{PARAMS_LINE}: field skills.s.params.n_component: unknown key " in err
    assert "(allowed: alpha_z, formulation, gmr_mode, goal_scaling, kd, kp, n_components," in err
    assert err.rstrip().endswith("did you mean 'n_components'?")


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ("kp: abc", "params.kp: Input should be a valid number, got 'abc'"),
        ("kp: -1", "params.kp: Input should be greater than 0, got -1"),
        ("n_samples: 2", "params.n_samples: Input should be greater than or equal to 3, got 2"),
        ("n_samples: 200.0", "params.n_samples: Input should be a valid integer, got 200.0"),
        ("kd: true", "params.kd: Input should be a valid number, got True"),
        (
            "n_components: many",
            "params.n_components: Input should be a valid integer or 'bic' or 'auto', got 'many'",
        ),
        (
            "formulation: forcin",
            "params.formulation: expected one of 'forcing', 'modulated', got 'forcin'; "
            "did you mean 'forcing'?",
        ),
    ],
    ids=["kp_text", "kp_negative", "n_samples_low", "count_as_float", "bool", "bic", "literal"],
)
def test_a_bad_skill_parameter_names_the_field_and_what_is_allowed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], params: str, message: str
) -> None:
    err = _refused(tmp_path, TASK.replace("n_components: 6, kp: 100", params), capsys)
    assert f"task.yaml:{PARAMS_LINE}: field skills.s.{message}" in err


def test_a_skill_without_a_type_is_checked_as_the_default_type(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = TASK.replace("    type: gmr_dmp\n", "").replace("kp: 100", "kd: abc")
    err = _refused(tmp_path, text, capsys)
    assert f"task.yaml:{PARAMS_LINE - 1}: field skills.s.params.kd: Input should be a valid " in err


def test_a_world_plugin_parameter_it_does_not_take_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _refused(tmp_path, TASK.replace("{plugin: liquid}", "{plugin: liquid, rate: 1}"), capsys)
    assert (
        f"task.yaml:{PLUGINS_LINE}: field scene.plugins.0.rate: unknown key 'rate' "
        "(allowed: discharge_coefficient, fan, gravity, max_receiver_tilt_deg, max_slosh_deg, "
        "plugin, shake, slosh_damping, stream_min_radius)"
    ) in err


def test_the_liquid_plugins_parameters_are_the_models_constants_and_reach_it(
    tmp_path: Path,
) -> None:
    """One source of truth: the plug-in's fields are LiquidParams' (names and defaults),
    and what the scene sets is what the running model uses."""
    import dataclasses

    from hal.sim.liquid_plugin import LiquidPlugin, LiquidPluginParams
    from orchestrator.world_setup import build_robot

    assert LiquidPluginParams().model_dump() == dataclasses.asdict(LiquidParams())
    path = _write(
        tmp_path, TASK.replace("{plugin: liquid}", "{plugin: liquid, slosh_damping: 0.2}")
    )
    (tmp_path / "demo.mcap").touch()  # named by the file (the robot needs no skill)
    robot = build_robot(load_task_file(path, check_world=False))
    [plugin] = robot.world.plugins
    assert isinstance(plugin, LiquidPlugin) and plugin.model.params.slosh_damping == 0.2


def test_valid_parameters_are_kept_as_written(tmp_path: Path) -> None:
    task = load_task_file(_write(tmp_path, TASK), check_world=False, check_demos=False).task
    spec = task.skills["s"]
    assert isinstance(spec, SkillSpec) and spec.type == "gmr_dmp"
    # what create_skill and the model cache's key see, unchanged: kp stays the int 100
    assert spec.params == {"n_components": 6, "kp": 100, "tol_pos": 0.002}
    assert type(spec.params["kp"]) is int
    assert spec.model_fields_set == {"type", "demos", "params"}
    [plugin] = task.scene.plugins
    assert isinstance(plugin, PluginSpec) and plugin.plugin == "liquid"
    assert plugin.model_extra == {}


def test_a_task_file_dumps_and_validates_back_to_itself(tmp_path: Path) -> None:
    task = load_task_file(_write(tmp_path, TASK), check_world=False, check_demos=False).task
    data = task.model_dump(by_alias=True)  # no serializer warning (they are errors here)
    assert data["skills"]["s"]["params"] == {"n_components": 6, "kp": 100, "tol_pos": 0.002}
    assert data["scene"]["plugins"] == [{"plugin": "liquid"}]
    assert TaskFile.model_validate(data) == task
    assert json.loads(task.model_dump_json())["skills"]["s"]["type"] == "gmr_dmp"


# -- plug-ins of an installed package -----------------------------------------------------
ENTRY_POINTS = """\
[baxter_pbd.skills]
lab_dmp = lab_plugins:LabDMP

[baxter_pbd.world_plugins]
evaporation = lab_plugins:Evaporation
"""

PROBE = """\
import json, sys
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import load_task_file
from orchestrator.schema.models import TaskFile
out = {"schema": TaskFile.model_json_schema(by_alias=True), "results": []}
for path in sys.argv[1:]:
    try:
        task = load_task_file(path, check_world=False, check_demos=False).task
        out["results"].append({"params": task.skills["s"].params})
    except TaskFileError as err:
        out["results"].append({"error": str(err)})
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A site folder holding the lab package with a skill type and a world plug-in."""
    return lab_site(tmp_path_factory.mktemp("site"), ENTRY_POINTS)


def test_plugins_from_entry_points_are_a_union_by_name_each_with_its_parameters(
    site: Path, tmp_path: Path
) -> None:
    lab = TASK.replace("type: gmr_dmp", "type: lab_dmp")
    texts = {
        "lab_ok": lab.replace("kp: 100, tol_pos: 0.002", "lab_gain: 2.5"),
        "lab_open": lab.replace("kp: 100, tol_pos: 0.002", "note: [1]"),
        "lab_typo": lab.replace("kp: 100, tol_pos: 0.002", "lab_gian: 2.5"),
        "gmr_typo": TASK.replace("n_components: 6", "n_component: 6"),
        "evaporation": TASK.replace("{plugin: liquid}", "{plugin: evaporation, rate_ml_s: -1}"),
        "liquid_rate": TASK.replace("{plugin: liquid}", "{plugin: liquid, rate_ml_s: 1}"),
    }
    paths = []
    for name, text in texts.items():
        paths.append(tmp_path / f"{name}.yaml")
        paths[-1].write_text(text)
    env = cli_env()
    env["PYTHONPATH"] = f"{site}:{env['PYTHONPATH']}"
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, *map(str, paths)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    defs = out["schema"]["$defs"]
    skills = out["schema"]["properties"]["skills"]["additionalProperties"]
    assert skills["discriminator"] == {
        "propertyName": "type",
        "mapping": {"gmr_dmp": "#/$defs/GmrDmpSkill", "lab_dmp": "#/$defs/LabDmpSkill"},
    }
    # no model of its own: an open mapping of scalars, as every skill's params were
    assert "additionalProperties" in defs["LabDmpSkill"]["properties"]["params"]
    assert defs["LabDmpSkill"]["properties"]["type"]["description"].startswith("The GMR-DMP")
    assert defs["EvaporationWorldPlugin"]["properties"]["rate_ml_s"]["description"] == (
        "evaporation of every container, ml/s"
    )
    assert _undescribed(out["schema"]) == []
    results = dict(zip(texts, out["results"]))
    assert results["lab_ok"] == {"params": {"n_components": 6, "lab_gain": 2.5}}
    assert results["lab_open"]["error"].endswith(
        f"lab_open.yaml:{PARAMS_LINE}: field skills.s.params.note: Input should be a valid "
        "integer, a valid number, a valid string or a valid boolean, got [1]"
    )
    assert "unknown parameter(s) lab_gian for skill type 'lab_dmp'" in results["lab_typo"]["error"]
    assert "did you mean 'lab_gain'?" in results["lab_typo"]["error"]
    assert (
        f"gmr_typo.yaml:{PARAMS_LINE}: field skills.s.params.n_component: unknown key"
        in (results["gmr_typo"]["error"])
    )
    assert "did you mean 'n_components'?" in results["gmr_typo"]["error"]
    assert (
        f"evaporation.yaml:{PLUGINS_LINE}: field scene.plugins.0.rate_ml_s: Input should be "
        "greater than or equal to 0, got -1"
    ) in results["evaporation"]["error"]
    assert (
        "field scene.plugins.0.rate_ml_s: unknown key 'rate_ml_s' (allowed: "
        "discharge_coefficient, fan, gravity, " in (results["liquid_rate"]["error"])
    )
