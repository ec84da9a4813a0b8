"""Learning a task's skills on their demonstrations, and how well each fits them.

:func:`learn_skill` gets the skill from the model cache (trained when its slot is missing:
:func:`skills.model_cache.fetch_model`) and measures its training fit: each demonstration
reproduced from its own start to its own goal over its own duration, at its own time
stamps, compared sample by sample. ``run-task learn`` prints it
(:mod:`orchestrator.cli.learn`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orchestrator.schema.loader import LoadedTask

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Fit:
    """How a skill reproduces one demonstration (position in m, orientation in rad)."""

    file: str
    position_rmse: float
    orientation_rmse: float


@dataclass(frozen=True)
class LearnReport:
    """What ``run-task learn`` says about one skill.

    Attributes:
        skill: the skill's name in the task file; skill_type: its registered type.
        demos: the demonstration files used, in training order.
        patterns: the task file's ``demos`` globs (relative to it).
        n_components: components of the learned mixture(s), one per GMM.
        components_from: ``task file`` or ``BIC`` (the task file asked for the choice).
        fits: the training fit on each demonstration.
        model: the model's NPZ file; trained: trained now (False: loaded from the cache).
        figure: the GMR figure written (None: the skill type has none).
    """

    skill: str
    skill_type: str
    demos: tuple[Path, ...]
    patterns: tuple[str, ...]
    n_components: tuple[int, ...]
    components_from: str
    fits: tuple[Fit, ...]
    model: Path
    trained: bool
    figure: Path | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "skill": self.skill,
            "type": self.skill_type,
            "demonstrations": [str(p) for p in self.demos],
            "n_components": list(self.n_components),
            "components_from": self.components_from,
            "fit": {
                "position_rmse_m_mean": _mean(f.position_rmse for f in self.fits),
                "position_rmse_m_max": max(f.position_rmse for f in self.fits),
                "orientation_rmse_deg_mean": float(
                    np.degrees(_mean(f.orientation_rmse for f in self.fits))
                ),
                "per_demonstration": [
                    {
                        "file": f.file,
                        "position_rmse_m": f.position_rmse,
                        "orientation_rmse_deg": float(np.degrees(f.orientation_rmse)),
                    }
                    for f in self.fits
                ],
            },
            "model": str(self.model),
            "trained": self.trained,
            "figure": str(self.figure) if self.figure else None,
        }


def _mean(values: Any) -> float:
    return float(np.mean(list(values)))


def figure_path(model_stem: Path) -> Path:
    """Where the GMR figure of a model goes: beside its files, ``<key>.gmr.png``."""
    return model_stem.with_name(f"{model_stem.name}.gmr.png")


def learn_skill(
    loaded: LoadedTask, name: str, announce: Callable[[str], None] | None = None
) -> LearnReport:
    """Train (or load) skill ``name`` of the task, measure its fit, write its figure.

    Raises:
        TaskFileError: the demonstrations cannot be found or used (naming the skill).
    """
    from hal.demonstration import read_demonstration
    from orchestrator.schema.validation import demo_files
    from orchestrator.skill_runner import models_dir
    from skills import SkillError
    from skills.model_cache import fetch_model, train_skill
    from skills.model_file import model_files
    from skills.rollout import RolloutMixin

    spec = loaded.task.skills[name]
    files = demo_files(loaded, name)
    try:
        cached = fetch_model(
            name, spec.type, dict(spec.params), files, models_dir(loaded), announce
        )
        demos = [read_demonstration(p) for p in files]
    except SkillError as err:
        raise loaded.error(("skills", name), f"cannot train the skill: {err}") from err
    skill = cached.skill
    default_time = skill.execution_time_ if isinstance(skill, RolloutMixin) else None
    figure = figure_path(cached.stem)
    if _has_gmr_figure(skill) and (cached.trained or not figure.is_file()):
        if not cached.trained:  # loaded: the figure needs the training rows, retrained here
            skill = train_skill(spec.type, dict(spec.params), files)
        _write_figure(skill, figure if cached.saved else None)
    fits = tuple(_fit(skill, p.name, d.t, d.pose) for p, d in zip(files, demos))
    if default_time is not None:  # the skill as the cache gave it, for a caller using it
        skill.configure(execution_time=default_time)
    wanted = spec.params.get("n_components")
    return LearnReport(
        skill=name,
        skill_type=spec.type,
        demos=tuple(files),
        patterns=tuple(spec.demos),
        n_components=n_components(skill),
        components_from="BIC" if wanted in ("bic", "auto") else "task file",
        fits=fits,
        model=model_files(cached.stem)[0],
        trained=cached.trained,
        figure=figure if figure.is_file() else None,
    )


def n_components(skill: Any) -> tuple[int, ...]:
    """The components of each mixture a trained GMR skill holds (``()`` for another kind
    of skill): one for the joint GMR, one a dimension for the per-dimension one."""
    from skills.gmr import GMR, PerComponentGMR
    from skills.rollout import RolloutMixin

    model = skill.model_ if isinstance(skill, RolloutMixin) else None
    if isinstance(model, PerComponentGMR):
        return tuple(int(m.gmm.n_components) for m in model.models)
    return (int(model.gmm.n_components),) if isinstance(model, GMR) else ()


def _has_gmr_figure(skill: Any) -> bool:
    from skills.gmr import GMR
    from skills.rollout import RolloutMixin

    return isinstance(skill, RolloutMixin) and isinstance(skill.model_, GMR)


def _write_figure(skill: Any, path: Path | None) -> None:
    """The GMR figure of a skill trained in this process (``path`` None: not saved)."""
    if path is None:
        return
    import matplotlib

    matplotlib.use("Agg")
    from skills.plots import plot_primitive_gmr

    plot_primitive_gmr(skill, path)


def _fit(skill: Any, file: str, t: FloatArray, pose: FloatArray) -> Fit:
    """The skill's rollout from the demonstration's start to its goal over its duration,
    at the demonstration's own time stamps: RMS position (m) and orientation (rad) error.

    Args:
        t: (n,) time stamps in s; pose: (n, 7) pose7 (m, quaternion xyzw).
    """
    from scipy.spatial.transform import Rotation, Slerp

    duration = float(t[-1] - t[0])
    try:  # over the demonstration's own duration, where the skill can be told it
        skill.configure(start=pose[0], goal=pose[-1], execution_time=duration)
    except TypeError:
        skill.configure(start=pose[0], goal=pose[-1])
    dt = float(np.median(np.diff(t)))
    T, Y = skill.open_loop(dt=dt, run_t=duration)
    rel = t - t[0]
    position = np.column_stack([np.interp(rel, T, Y[:, j]) for j in range(3)])
    position_rmse = float(np.sqrt(np.mean(np.sum((position - pose[:, :3]) ** 2, axis=1))))
    if pose.shape[1] < 7 or Y.shape[1] < 7:
        return Fit(file, position_rmse, 0.0)
    slerp = Slerp(T, Rotation.from_quat(Y[:, 3:7]))
    rotations = slerp(np.clip(rel, T[0], T[-1]))
    angles = (rotations.inv() * Rotation.from_quat(pose[:, 3:7])).magnitude()
    return Fit(file, position_rmse, float(np.sqrt(np.mean(angles**2))))
