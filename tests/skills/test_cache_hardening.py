"""The model cache: a bad entry is retrained with one warning, writes are atomic, names
stay names. (The slots of :mod:`skills.model_cache` hold one model each here: the
damage is done to the one slot of skill ``s``.)"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hal.demonstration import Demonstration, write_demonstration
from skills import SkillError, get_or_train
from skills.model_cache import slots
from skills.model_file import (
    HASH_KEY,
    content_sha256,
    load_skill,
    model_files,
    read_model,
    save_skill,
)

PARAMS = {"n_components": 4, "formulation": "forcing", "smoothing_sigma": 1.0, "random_state": 2}
NAME = "s"


def _write_demos(folder: Path, demos_pose: tuple[np.ndarray, np.ndarray]) -> list[Path]:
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
            metadata={"task": "grasp_bottle", "arm": "right"},
        )
        paths.append(write_demonstration(folder / f"demo_{i}.mcap", demo))
    return paths


@pytest.fixture(scope="module")
def trained(
    tmp_path_factory: pytest.TempPathFactory, demos_pose: tuple[np.ndarray, np.ndarray]
) -> tuple[list[Path], Path]:
    """Demonstration files and a folder holding the model trained on them (pristine)."""
    root = tmp_path_factory.mktemp("cache")
    paths = _write_demos(root / "demos", demos_pose)
    get_or_train(NAME, "gmr_dmp", PARAMS, paths, root / "pristine")
    return paths, root / "pristine"


@pytest.fixture
def models(trained: tuple[list[Path], Path], tmp_path: Path) -> Path:
    """A copy of the pristine model folder, to damage."""
    shutil.copytree(trained[1], tmp_path / "models")
    return tmp_path / "models"


def _stem(models: Path, name: str = NAME) -> Path:
    """The stem of the skill's one slot in ``models``."""
    (stem,) = slots(models, name)
    return stem


def _files(models: Path) -> tuple[Path, Path]:
    """``(npz, json)`` of the skill's one slot."""
    return model_files(_stem(models))


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _rewrite_model(models: Path, arrays: dict[str, np.ndarray], rehash: bool) -> None:
    """Write ``arrays`` as the model's NPZ; with ``rehash`` also a matching content hash."""
    npz, js = _files(models)
    with npz.open("wb") as f:
        np.savez(f, **arrays)  # type: ignore[arg-type]
    if rehash:
        meta = json.loads(js.read_text())
        meta[HASH_KEY] = content_sha256(meta, arrays)
        js.write_text(json.dumps(meta))


def _damage(kind: str, models: Path) -> None:
    npz, js = _files(models)
    if kind == "truncated npz":
        npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    elif kind == "zero-byte npz":
        npz.write_bytes(b"")
    elif kind == "zero-byte json":
        js.write_bytes(b"")
    elif kind == "json list":
        js.write_text("[1, 2, 3]")
    elif kind == "json not json":
        js.write_text('{"skill_type": ')
    elif kind == "json without params":
        meta = json.loads(js.read_text())
        del meta["params"]
        js.write_text(json.dumps(meta))
    elif kind == "missing npz":
        npz.unlink()
    elif kind in ("directory as npz", "directory as json"):
        target = npz if kind.endswith("npz") else js
        target.unlink()
        target.mkdir()
    elif kind in ("fifo as npz", "fifo as json"):
        target = npz if kind.endswith("npz") else js
        target.unlink()
        os.mkfifo(target)
    elif kind == "device as npz":
        npz.unlink()
        npz.symlink_to("/dev/zero")
    elif kind == "edited number in npz":
        arrays = _arrays(npz)
        arrays["goal"] = arrays["goal"] + 0.01
        _rewrite_model(models, arrays, rehash=False)
    elif kind == "edited hash in json":
        meta = json.loads(js.read_text())
        meta[HASH_KEY] = "0" * 64
        js.write_text(json.dumps(meta))
    elif kind == "wrongly shaped npz":
        arrays = _arrays(npz)
        arrays["start"] = arrays["start"][:3]
        _rewrite_model(models, arrays, rehash=False)
    elif kind == "wrongly shaped npz, hash matching":
        arrays = _arrays(npz)
        arrays["start"] = arrays["start"][:3]
        _rewrite_model(models, arrays, rehash=True)
    elif kind == "mixture of the wrong width, hash matching":
        arrays = _arrays(npz)
        arrays["gmm0_means"] = arrays["gmm0_means"][:, :4]
        arrays["gmm0_covariances"] = arrays["gmm0_covariances"][:, :4, :4]
        _rewrite_model(models, arrays, rehash=True)
    elif kind == "integer array, hash matching":
        arrays = _arrays(npz)
        arrays["scalars"] = arrays["scalars"].astype(np.int64)
        _rewrite_model(models, arrays, rehash=True)
    elif kind == "nan in npz, hash matching":
        arrays = _arrays(npz)
        arrays["gmm0_means"][0, 1] = np.nan
        _rewrite_model(models, arrays, rehash=True)
    else:  # pragma: no cover
        raise AssertionError(kind)


CORRUPTIONS = [
    ("truncated npz", r"/[0-9a-f]{16}\.npz: truncated or not an NPZ file \(BadZipFile"),
    ("zero-byte npz", r"/[0-9a-f]{16}\.npz: empty \(0 bytes\)"),
    ("zero-byte json", r"/[0-9a-f]{16}\.json: empty \(0 bytes\)"),
    ("json list", r"/[0-9a-f]{16}\.json: expected a JSON object, got list"),
    ("json not json", r"/[0-9a-f]{16}\.json: not JSON \(Expecting value"),
    ("json without params", r"/[0-9a-f]{16}\.json: expected 'params' as a JSON object, got None"),
    ("missing npz", r"/[0-9a-f]{16}\.npz: missing \(the model's other file is there\)"),
    ("directory as npz", r"/[0-9a-f]{16}\.npz: not a regular file \(a directory\)"),
    ("directory as json", r"/[0-9a-f]{16}\.json: not a regular file \(a directory\)"),
    ("fifo as npz", r"/[0-9a-f]{16}\.npz: not a regular file \(a FIFO\)"),
    ("fifo as json", r"/[0-9a-f]{16}\.json: not a regular file \(a FIFO\)"),
    ("device as npz", r"/[0-9a-f]{16}\.npz: not a regular file \(a character device\)"),
    ("edited number in npz", r"/[0-9a-f]{16}\.npz and .*[0-9a-f]{16}\.json: content hash mismatch"),
    ("edited hash in json", r"/[0-9a-f]{16}\.npz and .*[0-9a-f]{16}\.json: content hash mismatch"),
    ("wrongly shaped npz", r"/[0-9a-f]{16}\.npz and .*[0-9a-f]{16}\.json: content hash mismatch"),
    (
        "wrongly shaped npz, hash matching",
        r"/[0-9a-f]{16}\.npz: does not rebuild a 'gmr_dmp' skill \(expected model array 'start' of "
        r"shape \(7,\), got \(3,\)\)",
    ),
    (
        "mixture of the wrong width, hash matching",
        r"/[0-9a-f]{16}\.npz: does not rebuild a 'gmr_dmp' skill \(expected a mixture with 6 "
        r"outputs for 7-D pose, got 3\)",
    ),
    (
        "integer array, hash matching",
        r"/[0-9a-f]{16}\.npz: array 'scalars' of dtype int64, expected float64",
    ),
    ("nan in npz, hash matching", r"model array 'gmm0_means' holds NaN or inf"),
]


def _warnings(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [
        r.getMessage()
        for r in caplog.records
        if r.name == "skills.model_cache" and r.levelno >= logging.WARNING
    ]


@pytest.mark.parametrize(("kind", "pattern"), CORRUPTIONS, ids=[c[0] for c in CORRUPTIONS])
def test_a_bad_cache_entry_is_retrained_with_one_warning_naming_the_file(
    kind: str,
    pattern: str,
    trained: tuple[list[Path], Path],
    models: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    paths, pristine = trained
    stem = _stem(models)
    _damage(kind, models)
    caplog.set_level(logging.INFO, logger="skills.model_cache")
    skill = get_or_train(NAME, "gmr_dmp", PARAMS, paths, models)
    warnings = _warnings(caplog)
    expected = ["retraining skill s: "]
    if kind.startswith("directory"):  # it cannot be replaced: used, not cached
        expected.append("skill s trained but not cached: cannot write the model files ")
    assert len(warnings) == len(expected), warnings
    for text, start in zip(warnings, expected):
        assert text.startswith(start), text
    assert str(models) in warnings[0]
    assert re.search(pattern, warnings[0]), warnings[0]
    want = _arrays(_files(pristine)[0])
    for k, v in skill.to_arrays().items():  # retrained: the same model as before
        np.testing.assert_array_equal(v, want[k])
    if not kind.startswith("directory"):  # replaced by a good entry: loads quietly
        load_skill(stem)
        caplog.clear()
        get_or_train(NAME, "gmr_dmp", PARAMS, paths, models)
        assert _warnings(caplog) == []
        assert [r.getMessage() for r in caplog.records] == [f"loaded skill s from {stem}"]


def test_an_oversized_file_is_not_read_as_a_model(
    trained: tuple[list[Path], Path],
    models: Path,
    caplog: pytest.LogCaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr("skills.model_file.MAX_MODEL_BYTES", 1000)
    get_or_train(NAME, "gmr_dmp", PARAMS, trained[0], models)
    assert len(_warnings(caplog)) == 1
    assert re.search(
        r"/[0-9a-f]{16}\.json: larger than 1000 bytes: not a model file", _warnings(caplog)[0]
    )


def test_a_model_of_an_older_format_is_retrained_without_a_warning(
    trained: tuple[list[Path], Path], models: Path, caplog: pytest.LogCaptureFixture
) -> None:
    js = _files(models)[1]
    meta = json.loads(js.read_text())
    meta["format_version"] = 1
    del meta[HASH_KEY]
    js.write_text(json.dumps(meta))
    caplog.set_level(logging.INFO, logger="skills.model_cache")
    get_or_train(NAME, "gmr_dmp", PARAMS, trained[0], models)
    assert _warnings(caplog) == []
    assert "format version 1, this version writes 2" in caplog.text
    assert json.loads(js.read_text())["format_version"] == 2


def test_the_hash_covers_the_metadata_and_every_array() -> None:
    arrays = {"a": np.zeros(3), "b": np.ones((2, 2))}
    meta = {"skill_type": "gmr_dmp", "params": {"kp": 100.0}}
    h = content_sha256(meta, arrays)
    assert h == content_sha256({**meta, HASH_KEY: "ignored"}, arrays)
    assert h != content_sha256({**meta, "params": {"kp": 100.5}}, arrays)
    assert h != content_sha256(meta, {**arrays, "a": np.array([0.0, 0.0, 1e-300])})
    assert h != content_sha256(meta, {**arrays, "b": np.ones(4)})  # same bytes, other shape
    assert h != content_sha256(meta, {"a2": arrays["a"], "b": arrays["b"]})


def test_saving_leaves_no_temporary_file(trained: tuple[list[Path], Path], tmp_path: Path) -> None:
    skill, meta = load_skill(_stem(trained[1]))
    for _ in range(3):
        save_skill(skill, "gmr_dmp", tmp_path / NAME, meta)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".s.lock", "s.json", "s.npz"]


# -- names ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../../x", "/abs/x", "a/b", "..", ".hidden", "-x", "a b", ""])
def test_a_skill_name_that_is_a_path_is_refused_before_anything_is_written(
    name: str, trained: tuple[list[Path], Path], tmp_path: Path
) -> None:
    models = tmp_path / "deep" / "models"
    with pytest.raises(SkillError, match=r"is not a name|expected a name, got an empty one"):
        get_or_train(name, "gmr_dmp", PARAMS, trained[0], models)
    assert not (tmp_path / "deep").exists()


def test_names_with_dots_are_two_models_not_one(
    trained: tuple[list[Path], Path], tmp_path: Path
) -> None:
    paths = trained[0]
    get_or_train("reach.left", "gmr_dmp", PARAMS, paths, tmp_path)
    get_or_train("reach.right", "gmr_dmp", {**PARAMS, "n_components": 3}, paths, tmp_path)
    assert sorted(p.name for p in tmp_path.glob("reach*")) == ["reach.left", "reach.right"]
    assert load_skill(_stem(tmp_path, "reach.left"))[0].model_.gmm.n_components == 4
    assert load_skill(_stem(tmp_path, "reach.right"))[0].model_.gmm.n_components == 3


# -- concurrent readers and writers --------------------------------------------------------
class _Model:
    """Stands in for a trained skill in the writer process (``save_skill`` needs
    ``to_arrays`` only)."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.arrays = arrays

    def to_arrays(self) -> dict[str, np.ndarray]:
        return self.arrays


def _resave(
    stem: str,
    versions: list[tuple[dict[str, Any], dict[str, np.ndarray]]],
    started: Any,
    stop: Any,
    cap: int,
    counts: Any,
) -> None:
    """Writer process: save the versions in turn until told to stop (at most ``cap``)."""
    for i in range(cap):
        meta, arrays = versions[i % len(versions)]
        save_skill(_Model(arrays), "gmr_dmp", Path(stem), meta)
        counts.value = i + 1
        started.set()
        if stop.is_set():
            return


def test_a_reader_never_sees_a_partial_or_mixed_model_while_another_process_resaves(
    trained: tuple[list[Path], Path], tmp_path: Path
) -> None:
    paths, pristine = trained
    first = read_model(_stem(pristine))
    other = get_or_train(NAME, "gmr_dmp", {**PARAMS, "n_components": 3}, paths, tmp_path / "b")
    second = read_model(_stem(tmp_path / "b"))
    assert other.model_.gmm.n_components == 3
    stem = tmp_path / "shared" / NAME
    save_skill(_Model(first[1]), "gmr_dmp", stem, first[0])
    ctx = multiprocessing.get_context("spawn")
    started, stop, counts = ctx.Event(), ctx.Event(), ctx.Value("i", 0)
    writer = ctx.Process(
        target=_resave, args=(str(stem), [first, second], started, stop, 100_000, counts)
    )
    writer.start()
    try:
        while not started.wait(0.05):  # polls the writer's life: no time limit
            assert writer.is_alive(), "the writer process died before its first save"
        seen = {3: 0, 4: 0}
        loads = 0
        # bounded: until both versions were read many times over (or the cap)
        while loads < 20_000 and (loads < 300 or min(seen.values()) < 20):
            skill, meta = load_skill(stem)  # raises on a partial or mixed pair
            k = skill.model_.gmm.n_components
            assert meta["params"]["n_components"] == k
            seen[k] += 1
            loads += 1
    finally:
        stop.set()
        writer.join()
    assert writer.exitcode == 0
    assert min(seen.values()) >= 20, (seen, counts.value)
