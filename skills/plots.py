"""Figures of the thesis as PNG files (matplotlib, Agg backend: no display needed).

* :func:`plot_gmr` - demonstration points, the Gaussians as 2-sigma ellipses, and the GMR
  mean with its 2-sigma band, one panel per learned output (thesis Fig. 5.3-5.6);
* :func:`plot_reproductions` - the demonstrations and rollouts from several starts and
  goals (thesis Fig. 5.8, 5.9, 6.15, 6.16), first two position dimensions (or position over
  time for 1-D skills).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse

from skills.gmm import GMMParameters
from skills.gmr import GMR
from skills.skill import FloatArray


def _ellipse(mean: FloatArray, cov: FloatArray, **kw: object) -> Ellipse:
    vals, vecs = np.linalg.eigh(cov)
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    w, h = 4.0 * np.sqrt(np.maximum(vals[::-1], 0.0))  # 2 sigma each side
    return Ellipse((float(mean[0]), float(mean[1])), float(w), float(h), angle=angle, **kw)


def plot_gmr(
    data: FloatArray,
    gmm: GMMParameters,
    path: str | Path,
    output_names: Sequence[str] | None = None,
) -> Path:
    """GMR figure from training rows ``[s, outputs...]`` (n, 1 + D) and their GMM.

    Returns the PNG path.
    """
    model = GMR(gmm)
    d = model.n_outputs
    s = np.linspace(0.0, 1.0, 200)
    mean, cov = model.predict_with_covariance(s)
    fig, axes = plt.subplots(d, 1, figsize=(6, 2.2 * d), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(data[:, 0], data[:, 1 + j], ".", ms=1.5, color="0.6", label="demonstrations")
        for k in range(gmm.n_components):
            idx = [0, 1 + j]
            ax.add_patch(
                _ellipse(gmm.means[k, idx], gmm.covariances[k][np.ix_(idx, idx)],
                         fill=False, color="tab:orange", lw=1.0)
            )
        sd = np.sqrt(np.maximum(cov[:, j, j], 0.0))
        ax.fill_between(s, mean[:, j] - 2 * sd, mean[:, j] + 2 * sd, color="tab:blue",
                        alpha=0.25, label="GMR ±2σ")
        ax.plot(s, mean[:, j], color="tab:blue", lw=2, label="GMR mean")
        ax.set_ylabel(output_names[j] if output_names else f"output {j}")
    axes[0, 0].legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("phase s")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_primitive_gmr(prim: object, path: str | Path) -> Path:
    """:func:`plot_gmr` of a GMRDMP just trained (joint GMR mode) on its own training rows."""
    from skills.gmr import GMR as _GMR

    model = prim.model_  # type: ignore[attr-defined]
    data = getattr(prim, "training_data_", None)
    if not isinstance(model, _GMR) or data is None:
        from skills.exceptions import SkillError

        raise SkillError("expected a GMRDMP trained in this process with gmr_mode='joint'")
    return plot_gmr(data, model.gmm, path)


def plot_reproductions(
    prim: object,
    demos: Sequence[FloatArray],
    starts: Sequence[FloatArray],
    goals: Sequence[FloatArray],
    path: str | Path,
) -> Path:
    """Demonstrations (grey) and ``prim``'s open-loop rollouts for each (start, goal) pair.

    Args:
        prim: a trained :class:`skills.gmr_dmp.GMRDMP`.
        demos: (n_i, n_dims) demonstrations, same layout as the skill's data.
    """
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    one_d = demos[0].shape[1] == 1
    for y in demos:
        if one_d:
            ax.plot(np.linspace(0, 1, len(y)), y[:, 0], color="0.7", lw=1)
        else:
            ax.plot(y[:, 0], y[:, 1], color="0.7", lw=1)
    for start, goal in zip(starts, goals):
        prim.configure(start=start, goal=goal)  # type: ignore[attr-defined]
        T, Y = prim.open_loop()  # type: ignore[attr-defined]
        if one_d:
            ax.plot(T / prim.tau_, Y[:, 0], lw=1.5)  # type: ignore[attr-defined]
            ax.plot([T[-1] / prim.tau_], [goal[0]], "k*")  # type: ignore[attr-defined]
        else:
            ax.plot(Y[:, 0], Y[:, 1], lw=1.5)
            ax.plot(start[0], start[1], "ko", ms=4)
            ax.plot(goal[0], goal[1], "k*", ms=8)
    ax.set_xlabel("phase s" if one_d else "x")
    ax.set_ylabel("x" if one_d else "y")
    ax.set_title("reproductions (grey: demonstrations)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
