"""Skill registry: skill types by name, creation from task-file parameters, trained models.

* :func:`register_skill` - class decorator, ``@register_skill("gmr_dmp")``; a second class
  under the same name is an error.
* :func:`create_skill` - ``create_skill("gmr_dmp", {"n_components": 8, ...})``: a plain dict
  from a task file; unknown keys raise :class:`SkillError` listing the allowed ones.
* :func:`get_or_train` - the orchestrator's entry point. Returns a trained skill for
  ``name``: loaded from ``models_dir/<name>.npz`` + ``<name>.json`` when the stored metadata
  (skill type, parameters, sha256 of every demonstration file, format version) matches,
  trained from the demonstration files (and saved) otherwise.

A model is two files, never a pickle: ``<name>.npz`` holds the learned arrays (loaded with
``allow_pickle=False``), ``<name>.json`` the metadata (demonstration file names and hashes,
K, smoothing sigma, schedule, gains, seed - all the constructor parameters).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from hal.exceptions import UnknownNameError, did_you_mean
from hal.registry import Registry, RegistryError
from skills.exceptions import SkillError

log = logging.getLogger(__name__)
FORMAT_VERSION = 1
S = TypeVar("S", bound=type)
#: skill types by name: the framework's and those of installed packages' entry points
#: (group ``baxter_pbd.skills``, :mod:`hal.registry`)
SKILLS: Registry[type] = Registry("skill type", builtins=("skills.gmr_dmp",))


def register_skill(name: str) -> Callable[[S], S]:
    """Class decorator registering a skill type under ``name``; duplicates are refused."""

    def decorate(cls: S) -> S:
        try:
            SKILLS.add(name, cls)
        except RegistryError as err:
            raise SkillError(str(err)) from None
        return cls

    return decorate


def skill_types() -> list[str]:
    """Registered skill type names, sorted."""
    return SKILLS.names()


def skill_class(skill_type: str) -> type:
    """The class registered as ``skill_type``."""
    try:
        return SKILLS.get(skill_type)
    except UnknownNameError as err:
        raise SkillError(str(err)) from None


def allowed_params(skill_type: str) -> list[str]:
    """Constructor parameter names of ``skill_type``, in signature order."""
    return list(inspect.signature(skill_class(skill_type)).parameters)


def create_skill(skill_type: str, params: Mapping[str, Any] | None = None) -> Any:
    """An untrained skill of type ``skill_type`` from plain task-file parameters.

    Raises:
        SkillError: unknown type, unknown parameter (the message lists the allowed ones),
            or a bad value (the skill's own check).
    """
    params = dict(params or {})
    allowed = allowed_params(skill_type)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        hint = did_you_mean(unknown[0], allowed) if len(unknown) == 1 else ""
        raise SkillError(
            f"unknown parameter(s) {', '.join(unknown)} for skill type {skill_type!r}; "
            f"allowed: {', '.join(allowed)}{hint}"
        )
    try:
        return skill_class(skill_type)(**params)
    except (TypeError, ValueError) as err:
        if isinstance(err, SkillError):
            raise
        raise SkillError(f"bad parameters for skill type {skill_type!r}: {err}") from err


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes.

    Raises:
        SkillError: the file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as err:
        raise SkillError(f"{path}: demonstration file not found or unreadable ({err})") from err


def _metadata(skill_type: str, skill: Any, demo_paths: Sequence[str | Path]) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION,
        "skill_type": skill_type,
        "params": skill.get_params(),
        "demonstrations": [
            {"file": Path(p).name, "sha256": file_sha256(p)} for p in demo_paths
        ],
    }


def save_skill(skill: Any, skill_type: str, path_stem: Path, metadata: dict[str, Any]) -> None:
    """Write ``<stem>.npz`` (arrays) and ``<stem>.json`` (metadata)."""
    path_stem.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path_stem.with_suffix(".npz"), **skill.to_arrays())
    path_stem.with_suffix(".json").write_text(json.dumps(metadata, indent=2, sort_keys=True))


def load_skill(path_stem: Path) -> tuple[Any, dict[str, Any]]:
    """Read a model written by :func:`save_skill`; returns (skill, metadata)."""
    try:
        meta = json.loads(path_stem.with_suffix(".json").read_text())
        with np.load(path_stem.with_suffix(".npz"), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        cls = skill_class(meta["skill_type"])
        return cls.from_arrays(meta["params"], arrays), meta  # type: ignore[attr-defined]
    except (OSError, ValueError, KeyError) as err:
        if isinstance(err, SkillError):
            raise
        raise SkillError(f"{path_stem}: unreadable model files ({err!r})") from err


def train_skill(
    skill_type: str, params: Mapping[str, Any], demo_paths: Sequence[str | Path]
) -> Any:
    """Create and train a skill on demonstration MCAP files (see :mod:`hal.demonstration`).

    Pose skills learn from ``Demonstration.pose`` (n, 7); a skill created with
    ``pose=False`` learns from ``Demonstration.position`` (n, 3).
    """
    from hal.demonstration import read_demonstration
    from hal.exceptions import DemonstrationError

    skill = create_skill(skill_type, params)
    try:
        demos = [read_demonstration(p) for p in demo_paths]
    except DemonstrationError as err:
        raise SkillError(f"cannot train {skill_type!r}: {err}") from err
    use_pose = getattr(skill, "pose", None) is not False
    Y = [d.pose if use_pose else d.position for d in demos]
    skill.imitate([d.t for d in demos], Y)
    return skill


def get_or_train(
    name: str,
    skill_type: str,
    params: Mapping[str, Any],
    demo_paths: Sequence[str | Path],
    models_dir: str | Path,
) -> Any:
    """A trained skill ``name``: loaded if its stored inputs match, else trained and saved.

    Args:
        name: model name, the file stem in ``models_dir`` (e.g. ``"grasp_bottle"``).
        skill_type: registered type, e.g. ``"gmr_dmp"``.
        params: constructor parameters from the task file.
        demo_paths: demonstration MCAP files; their bytes' sha256 decide staleness.
        models_dir: folder of ``<name>.npz`` / ``<name>.json``.
    """
    stem = Path(models_dir) / name
    fresh = create_skill(skill_type, params)
    wanted = _metadata(skill_type, fresh, demo_paths)
    if stem.with_suffix(".json").is_file() and stem.with_suffix(".npz").is_file():
        try:
            skill, meta = load_skill(stem)
            if meta == wanted:
                log.info("loaded skill %s from %s", name, stem)
                return skill
            log.info("skill %s is stale (inputs or parameters changed): retraining", name)
        except SkillError as err:
            log.warning("retraining skill %s: %s", name, err)
    skill = train_skill(skill_type, params, demo_paths)
    save_skill(skill, skill_type, stem, wanted)
    return skill
