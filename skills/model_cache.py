"""Trained models on disk: slots keyed by what trained them, trained when none matches.

A skill's models live in ``models_dir/<name>/``; each slot is a model of
:mod:`skills.model_file` (``<key>.npz`` and ``<key>.json``, written atomically and checked
when read). ``key`` is a hash of the slot's inputs: the skill type, its parameters, the
format version and the demonstrations' content (their sha256 in order; a renamed file is
the same demonstration). So switching between two demonstration sets, or two sets of
parameters, and back loads the earlier model instead of retraining; at most
:data:`MAX_SLOTS` slots a skill are kept, the least recently used removed first.

:func:`fetch_model` loads the slot whose stored inputs match the task's, and trains (and
saves) it otherwise, saying what it trains through ``announce``; a bad entry (see
:mod:`skills.model_file`) is retrained with one warning naming the file and the reason,
and replaced.

Model names are names (:mod:`skills.names`): a name that is a path is refused.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skills.contract import SkillContract
from skills.exceptions import SkillError
from skills.model_file import (
    FORMAT_VERSION,
    ModelNotCached,
    OutdatedModel,
    build_skill,
    locked,
    model_files,
    read_model,
    save_skill,
)
from skills.names import path_in

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]
#: slots kept per skill (each a trained model, ~60 KB); beyond it the least recently used
#: slot is removed when a new one is saved
MAX_SLOTS = 8
#: hex digits of a slot's key (64 bits: two different inputs never meet in practice)
KEY_DIGITS = 16


def model_stem(models_dir: str | Path, name: str) -> Path:
    """``models_dir/<name>``, the folder of the skill's slots.

    Raises:
        SkillError: ``name`` is not a name (:func:`skills.names.path_in`).
    """
    return path_in(models_dir, name)


def slot_key(metadata: Mapping[str, Any]) -> str:
    """The key of the slot for a model's inputs: a hash of its format version, skill type,
    parameters and the demonstrations' sha256 (in order; not their file names)."""
    inputs = {
        "format_version": metadata.get("format_version"),
        "skill_type": metadata.get("skill_type"),
        "params": metadata.get("params"),
        "demonstrations": [d.get("sha256") for d in metadata.get("demonstrations", [])],
    }
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_DIGITS]


def slot_stem(models_dir: str | Path, name: str, metadata: Mapping[str, Any]) -> Path:
    """``models_dir/<name>/<key>``: the stem of the slot's two files."""
    return model_stem(models_dir, name) / slot_key(metadata)


def slots(models_dir: str | Path, name: str) -> list[Path]:
    """The stems of the skill's slots (those with a metadata file), most recently used
    first."""
    folder = model_stem(models_dir, name)
    try:
        found = [p for p in folder.glob("*.json") if not p.name.startswith(".")]
    except OSError:
        return []
    stamped = []
    for js in found:
        try:
            stamped.append((js.stat().st_mtime_ns, js.with_suffix("")))
        except OSError:  # removed meanwhile
            continue
    return [stem for _, stem in sorted(stamped, key=lambda item: (-item[0], item[1].name))]


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes.

    Raises:
        SkillError: the file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as err:
        raise SkillError(f"{path}: demonstration file not found or unreadable ({err})") from err


# -- training ------------------------------------------------------------------------------
def _metadata(skill_type: str, skill: Any, demo_paths: Sequence[str | Path]) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION,
        "skill_type": skill_type,
        "params": skill.get_params(),
        "demonstrations": [{"file": Path(p).name, "sha256": file_sha256(p)} for p in demo_paths],
    }


def train_skill(
    skill_type: str, params: Mapping[str, Any], demo_paths: Sequence[str | Path]
) -> Any:
    """Create and train a skill on demonstration MCAP files (see :mod:`hal.demonstration`).

    Each file is checked as it is read, and the set as a whole
    (:func:`skills.demonstration_set.check_demonstration_set`). Pose skills learn from
    ``Demonstration.pose`` (n, 7), the pose7 layout; a skill created with ``pose=False``
    learns from ``Demonstration.position`` (n, 3).

    Raises:
        SkillError: a file that cannot be used (naming it, the sample and why), files that
            do not belong together, or the skill's own refusal.
    """
    return _train(skill_type, params, demo_paths)[0]


def _read_demonstrations(demo_paths: Sequence[str | Path]) -> list[Any]:
    from hal.demonstration import read_demonstration
    from hal.exceptions import DemonstrationError

    try:
        return [read_demonstration(p) for p in demo_paths]
    except DemonstrationError as err:
        raise SkillError(str(err)) from err


def _train(
    skill_type: str, params: Mapping[str, Any], demo_paths: Sequence[str | Path]
) -> tuple[Any, SkillContract]:
    """The trained skill and the contract of its demonstrations."""
    from skills.demonstration_set import check_demonstration_set
    from skills.registry import create_skill

    skill = create_skill(skill_type, params)
    demos = _read_demonstrations(demo_paths)
    check_demonstration_set(list(zip(demo_paths, demos)))
    use_pose = getattr(skill, "pose", None) is not False
    Y = [d.pose if use_pose else d.position for d in demos]
    skill.imitate([d.t for d in demos], Y)
    return skill, contract_of(demos)


def contract_of(demos: Sequence[Any]) -> SkillContract:
    """The region demonstrations (:class:`hal.demonstration.Demonstration`) covered."""
    return SkillContract.from_demonstrations([d.t for d in demos], [d.position for d in demos])


def demonstration_contract(demo_paths: Sequence[str | Path]) -> SkillContract:
    """The region of demonstration files, without training on them.

    Raises:
        SkillError: a file that cannot be read (naming it).
    """
    return contract_of(_read_demonstrations(demo_paths))


def _stored_contract(meta: Mapping[str, Any], demo_paths: Sequence[str | Path]) -> SkillContract:
    """The contract kept with a model, or (a model saved before contracts were) the one
    of its demonstrations."""
    if isinstance(meta.get("contract"), Mapping):
        try:
            return SkillContract.from_dict(meta["contract"])
        except SkillError as err:
            log.warning("the stored contract is unusable (%s): taken from the demonstrations", err)
    return demonstration_contract(demo_paths)


@dataclass(frozen=True)
class CachedModel:
    """A trained skill and where it is kept.

    Attributes:
        skill: the trained skill.
        stem: its slot's stem (``<stem>.npz``, ``<stem>.json``).
        trained: True when it was trained now, False when loaded from the slot.
        metadata: the slot's inputs (type, parameters, demonstrations, format version).
        contract: the region the demonstrations covered (:mod:`skills.contract`).
        saved: False when it was trained but could not be saved (a read-only folder).
    """

    skill: Any
    stem: Path
    trained: bool
    metadata: dict[str, Any]
    contract: SkillContract
    saved: bool = True


def fetch_model(
    name: str,
    skill_type: str,
    params: Mapping[str, Any],
    demo_paths: Sequence[str | Path],
    models_dir: str | Path,
    announce: Callable[[str], None] | None = None,
) -> CachedModel:
    """The trained skill ``name`` for these inputs: loaded from its slot when there is
    one, else trained and saved in a new slot (the least recently used slot beyond
    :data:`MAX_SLOTS` removed).

    A bad slot (see the module) is retrained with one warning naming the file and the
    reason; a model that cannot be saved is used all the same, with a warning.

    Args:
        name: the skill's name, the folder of its slots in ``models_dir`` (e.g.
            ``"grasp_bottle"``; a name, not a path).
        skill_type: registered type, e.g. ``"gmr_dmp"``.
        params: constructor parameters from the task file.
        demo_paths: demonstration MCAP files; their bytes' sha256 choose the slot.
        models_dir: folder of the skills' slot folders.
        announce: called with one line before training (what is trained, on how many
            demonstrations, why) and one after (where the model went).

    Raises:
        SkillError: an invalid name, bad parameters, or demonstrations that cannot be used.
    """
    from skills.registry import create_skill

    fresh = create_skill(skill_type, params)
    wanted = _metadata(skill_type, fresh, demo_paths)
    stem = slot_stem(models_dir, name, wanted)
    why = "no model for these demonstrations and parameters yet"
    try:
        meta, arrays = read_model(stem)
        if slot_key(meta) == slot_key(wanted):
            skill = build_skill(stem, meta, arrays)
            contract = _stored_contract(meta, demo_paths)
            _touch(stem)
            log.info("loaded skill %s from %s", name, stem)
            return CachedModel(skill, stem, trained=False, metadata=meta, contract=contract)
        why = f"{model_files(stem)[1]} holds another model"
        log.warning("retraining skill %s: %s", name, why)
    except ModelNotCached:
        log.info("training skill %s (no model in %s yet)", name, stem.parent)
    except OutdatedModel as err:
        why = str(err)
        log.info("retraining skill %s: %s", name, err)
    except SkillError as err:
        why = str(err)
        log.warning("retraining skill %s: %s", name, err)
    if announce is not None:
        announce(f"training skill {name} ({skill_type}) on {len(demo_paths)} demonstrations: {why}")
    skill, contract = _train(skill_type, params, demo_paths)
    saved = True
    try:
        save_skill(skill, skill_type, stem, {**wanted, "contract": contract.to_dict()})
        prune_slots(models_dir, name, keep=stem)
    except SkillError as err:
        saved = False
        log.warning("skill %s trained but not cached: %s", name, err)
    if announce is not None:
        where = model_files(stem)[0] if saved else "not saved (see the warning)"
        announce(f"trained skill {name}: {where}")
    return CachedModel(skill, stem, True, wanted, contract, saved)


def get_or_train(
    name: str,
    skill_type: str,
    params: Mapping[str, Any],
    demo_paths: Sequence[str | Path],
    models_dir: str | Path,
) -> Any:
    """The trained skill of :func:`fetch_model` (loaded or trained), without where it is
    kept."""
    return fetch_model(name, skill_type, params, demo_paths, models_dir).skill


def _touch(stem: Path) -> None:
    """Mark the slot used now (its metadata file's time orders the slots for removal)."""
    try:
        os.utime(model_files(stem)[1])
    except OSError:  # a read-only cache: the order of removal is then the writing order
        pass


def prune_slots(
    models_dir: str | Path, name: str, keep: Path, limit: int | None = None
) -> None:
    """Remove the skill's least recently used slots beyond ``limit`` (default
    :data:`MAX_SLOTS`), never ``keep``.

    Each slot goes under its exclusive lock, so a process reading it finishes first.
    """
    bound = MAX_SLOTS if limit is None else limit
    stale = [stem for stem in slots(models_dir, name) if stem != keep][max(bound - 1, 0) :]
    for stem in stale:
        with locked(stem, exclusive=True):
            for path in model_files(stem):
                path.unlink(missing_ok=True)
            stem.with_name(f".{stem.name}.lock").unlink(missing_ok=True)
        log.info("removed the least recently used model of skill %s: %s", name, stem)
