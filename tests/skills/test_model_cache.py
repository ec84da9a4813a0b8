"""The model cache's slots: one per demonstration set and parameters, switching back is
free, the least recently used go first, training says what it trains."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from hal.demonstration import Demonstration, write_demonstration
from skills.model_cache import fetch_model, slot_key, slots
from skills.model_file import model_files

PARAMS = {"n_components": 3, "formulation": "forcing", "smoothing_sigma": 1.0, "random_state": 2}


def _write_demos(folder: Path, demos_pose: tuple[np.ndarray, np.ndarray], n: int = 4) -> list[Path]:
    T, Y = demos_pose
    paths = []
    for i, y in enumerate(Y[:n]):
        k = len(T)
        demo = Demonstration(
            t=T,
            position=y[:, :3],
            orientation=y[:, 3:],
            linear_velocity=np.zeros((k, 3)),
            angular_velocity=np.zeros((k, 3)),
            joint_names=["j0"],
            q=np.zeros((k, 1)),
            dq=np.zeros((k, 1)),
            metadata={"task": "grasp_bottle", "arm": "right"},
        )
        paths.append(write_demonstration(folder / f"demo_{i}.mcap", demo))
    return paths


@pytest.fixture
def demos(tmp_path: Path, demos_pose: tuple[np.ndarray, np.ndarray]) -> list[Path]:
    return _write_demos(tmp_path / "demos", demos_pose)


def test_switching_demonstration_sets_back_and_forth_trains_each_set_once(
    tmp_path: Path, demos: list[Path]
) -> None:
    models = tmp_path / "models"
    sets = [demos, demos[:3], demos]
    got = [fetch_model("s", "gmr_dmp", PARAMS, paths, models) for paths in sets]
    assert [m.trained for m in got] == [True, True, False]  # back to the first: loaded
    assert got[0].stem == got[2].stem != got[1].stem
    assert len(slots(models, "s")) == 2
    for k, v in got[0].skill.to_arrays().items():
        np.testing.assert_array_equal(got[2].skill.to_arrays()[k], v)


def test_parameters_have_their_own_slot(tmp_path: Path, demos: list[Path]) -> None:
    models = tmp_path / "models"
    a = fetch_model("s", "gmr_dmp", PARAMS, demos, models)
    b = fetch_model("s", "gmr_dmp", {**PARAMS, "n_components": 2}, demos, models)
    c = fetch_model("s", "gmr_dmp", PARAMS, demos, models)
    assert (a.trained, b.trained, c.trained) == (True, True, False)
    assert c.skill.model_.gmm.n_components == 3


def test_a_renamed_demonstration_is_the_same_demonstration(
    tmp_path: Path, demos: list[Path]
) -> None:
    models = tmp_path / "models"
    fetch_model("s", "gmr_dmp", PARAMS, demos, models)
    renamed = [p.rename(p.with_name(f"x_{p.name}")) for p in demos]
    assert not fetch_model("s", "gmr_dmp", PARAMS, renamed, models).trained


def test_the_least_recently_used_slot_goes_first_beyond_the_bound(
    tmp_path: Path, demos: list[Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("skills.model_cache.MAX_SLOTS", 2)
    models = tmp_path / "models"
    a = fetch_model("s", "gmr_dmp", PARAMS, demos, models)
    b = fetch_model("s", "gmr_dmp", PARAMS, demos[:3], models)
    # a used after b: b is now the least recently used (times set: no sleeping)
    os.utime(model_files(b.stem)[1], ns=(1, 1))
    assert not fetch_model("s", "gmr_dmp", PARAMS, demos, models).trained
    c = fetch_model("s", "gmr_dmp", PARAMS, demos[:2], models)
    assert set(slots(models, "s")) == {a.stem, c.stem}
    assert not any(p.exists() for p in model_files(b.stem))
    assert not b.stem.with_name(f".{b.stem.name}.lock").exists()
    assert fetch_model("s", "gmr_dmp", PARAMS, demos[:3], models).trained  # gone: retrained


def test_training_announces_what_it_trains_and_where_it_went(
    tmp_path: Path, demos: list[Path]
) -> None:
    lines: list[str] = []
    models = tmp_path / "models"
    got = fetch_model("s", "gmr_dmp", PARAMS, demos, models, lines.append)
    assert lines == [
        "training skill s (gmr_dmp) on 4 demonstrations: "
        "no model for these demonstrations and parameters yet",
        f"trained skill s: {model_files(got.stem)[0]}",
    ]
    lines.clear()
    fetch_model("s", "gmr_dmp", PARAMS, demos, models, lines.append)
    assert lines == []  # loaded: nothing to say


def test_the_key_is_the_inputs_not_the_file_names() -> None:
    meta = {
        "format_version": 2,
        "skill_type": "gmr_dmp",
        "params": {"kp": 100.0},
        "demonstrations": [{"file": "a.mcap", "sha256": "0" * 64}],
    }
    renamed = {**meta, "demonstrations": [{"file": "b.mcap", "sha256": "0" * 64}]}
    assert slot_key(meta) == slot_key(renamed)
    assert slot_key(meta) != slot_key({**meta, "params": {"kp": 100.5}})
    assert slot_key(meta) != slot_key({**meta, "format_version": 3})
    two = {**meta, "demonstrations": [*meta["demonstrations"], {"sha256": "1" * 64}]}
    swapped = {**meta, "demonstrations": list(reversed(two["demonstrations"]))}
    assert slot_key(two) != slot_key(swapped)  # the order trains a different model
