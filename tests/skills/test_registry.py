"""Skill registry: names, parameters, models on disk, training on demand."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hal.demonstration import Demonstration, write_demonstration
from skills import GMRDMP, SkillError, create_skill, get_or_train, register_skill, skill_types
from skills.model_cache import slots
from skills.model_file import model_files
from skills.registry import SKILLS, load_skill, save_skill

PARAMS = {"n_components": 4, "formulation": "forcing", "smoothing_sigma": 1.0, "random_state": 2}


def _write_demos(folder: Path, demos_pose) -> list[Path]:
    T, Y = demos_pose
    paths = []
    for i, y in enumerate(Y[:4]):
        n = len(T)
        demo = Demonstration(
            t=T,
            position=y[:, :3],
            orientation=y[:, 3:],
            linear_velocity=np.zeros((n, 3)),
            angular_velocity=np.zeros((n, 3)),
            joint_names=["j0"],
            q=np.zeros((n, 1)),
            dq=np.zeros((n, 1)),
            metadata={"task": "grasp_bottle"},
        )
        paths.append(write_demonstration(folder / f"demo_{i}.mcap", demo))
    return paths


def test_gmr_dmp_is_registered() -> None:
    assert "gmr_dmp" in skill_types()


def test_duplicate_skill_names_are_refused() -> None:
    with pytest.raises(
        SkillError, match=r"skill type 'gmr_dmp' is registered twice: skills\.gmr_dmp\.GMRDMP and "
    ):

        @register_skill("gmr_dmp")
        class Other:
            pass


def test_a_skill_type_that_is_not_a_skill_is_refused_when_used(monkeypatch) -> None:
    """What an installed package registers under a skill type's name must implement
    skills.Skill; the registry says so by name instead of failing somewhere later."""

    class NotASkill:
        def __init__(self, gain: float = 1.0) -> None:
            self.gain = gain

    monkeypatch.setitem(SKILLS._items, "test_not_a_skill", NotASkill)
    with pytest.raises(
        SkillError,
        match=r"skill type 'test_not_a_skill' is .*NotASkill.*"
        r"not a class deriving from skills\.Skill",
    ):
        create_skill("test_not_a_skill", {"gain": 2.0})


def test_unknown_parameters_list_the_allowed_ones() -> None:
    with pytest.raises(
        SkillError,
        match=r"unknown parameter\(s\) gain for skill type 'gmr_dmp'; "
        r"allowed: n_components, formulation, schedule",
    ):
        create_skill("gmr_dmp", {"gain": 3})


def test_unknown_skill_type_lists_the_valid_ones() -> None:
    with pytest.raises(SkillError, match="unknown skill type 'spline'; valid skill types: gmr_dmp"):
        create_skill("spline")


def test_bad_parameter_values_are_skill_errors() -> None:
    with pytest.raises(SkillError, match="unknown schedule"):
        create_skill("gmr_dmp", {"schedule": "fast"})


def test_models_round_trip_exactly(tmp_path: Path, demos_pose) -> None:
    T, Y = demos_pose
    prim = GMRDMP(**PARAMS).imitate(T, Y)
    save_skill(
        prim, "gmr_dmp", tmp_path / "m", {"skill_type": "gmr_dmp", "params": prim.get_params()}
    )
    loaded, _ = load_skill(tmp_path / "m")
    for k, v in prim.to_arrays().items():
        np.testing.assert_array_equal(loaded.to_arrays()[k], v)
    for p in (prim, loaded):
        p.configure(start=Y[0, 0], goal=Y[0, -1])
    np.testing.assert_array_equal(prim.open_loop(dt=0.01)[1], loaded.open_loop(dt=0.01)[1])
    with np.load(tmp_path / "m.npz", allow_pickle=False) as data:  # no object arrays
        assert all(data[k].dtype == np.float64 for k in data.files)


def test_get_or_train_trains_once_then_loads(tmp_path: Path, demos_pose) -> None:
    paths = _write_demos(tmp_path / "demos", demos_pose)
    models = tmp_path / "models"
    first = get_or_train("grasp_bottle", "gmr_dmp", PARAMS, paths, models)
    (stem,) = slots(models, "grasp_bottle")
    npz, js = model_files(stem)
    meta = json.loads(js.read_text())
    assert meta["params"]["n_components"] == 4
    assert [d["file"] for d in meta["demonstrations"]] == [p.name for p in paths]
    assert all(len(d["sha256"]) == 64 for d in meta["demonstrations"])
    mtime = npz.stat().st_mtime_ns
    second = get_or_train("grasp_bottle", "gmr_dmp", PARAMS, paths, models)
    assert npz.stat().st_mtime_ns == mtime  # loaded, not retrained
    for k, v in first.to_arrays().items():
        np.testing.assert_array_equal(second.to_arrays()[k], v)


def test_get_or_train_retrains_when_params_or_demonstrations_change(
    tmp_path: Path, demos_pose
) -> None:
    paths = _write_demos(tmp_path / "demos", demos_pose)
    models = tmp_path / "models"
    a = get_or_train("s", "gmr_dmp", PARAMS, paths, models)
    b = get_or_train("s", "gmr_dmp", {**PARAMS, "n_components": 3}, paths, models)
    assert b.model_.gmm.n_components == 3 and a.model_.gmm.n_components == 4
    c = get_or_train("s", "gmr_dmp", PARAMS, paths[:3], models)
    meta = json.loads(model_files(slots(models, "s")[0])[1].read_text())  # the newest slot
    assert len(meta["demonstrations"]) == 3
    assert c.model_.gmm.n_components == 4


def test_training_from_files_is_deterministic(tmp_path: Path, demos_pose) -> None:
    paths = _write_demos(tmp_path / "demos", demos_pose)
    a = get_or_train("s", "gmr_dmp", PARAMS, paths, tmp_path / "m1")
    b = get_or_train("s", "gmr_dmp", PARAMS, paths, tmp_path / "m2")
    for k, v in a.to_arrays().items():
        np.testing.assert_array_equal(b.to_arrays()[k], v)


def test_corrupt_model_files_are_retrained(tmp_path: Path, demos_pose) -> None:
    paths = _write_demos(tmp_path / "demos", demos_pose)
    models = tmp_path / "models"
    get_or_train("s", "gmr_dmp", PARAMS, paths, models)
    (stem,) = slots(models, "s")
    model_files(stem)[0].write_bytes(b"not a zip")
    prim = get_or_train("s", "gmr_dmp", PARAMS, paths, models)
    assert prim.model_ is not None
    load_skill(stem)  # rewritten and readable


def test_missing_demonstration_file_is_a_skill_error(tmp_path: Path) -> None:
    with pytest.raises(SkillError, match="demonstration file not found"):
        get_or_train(
            "s", "gmr_dmp", PARAMS, [tmp_path / "a.mcap", tmp_path / "b.mcap"], tmp_path / "m"
        )
