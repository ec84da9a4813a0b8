"""Plots are written as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skills import GMRDMP
from skills.gmm import fit_gmm
from skills.plots import plot_gmr, plot_reproductions
from skills.targets import velocity_targets


def test_gmr_figure_and_reproductions_are_png_files(tmp_path: Path, demos_1d) -> None:
    T, Y = demos_1d
    data = velocity_targets(list(Y), None, float(T[-1]))
    gmm = fit_gmm(data, 5)
    a = plot_gmr(data, gmm, tmp_path / "gmr.png", ["v [units/s]"])
    prim = GMRDMP(n_components=5).imitate(T, Y)
    b = plot_reproductions(prim, list(Y), [np.array([0.0]), np.array([3.0])],
                           [np.array([8.0]), np.array([12.0])], tmp_path / "repro.png")
    for p in (a, b):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_two_dimensional_reproductions(tmp_path: Path, demos_pose) -> None:
    T, Y = demos_pose
    prim = GMRDMP(formulation="forcing", n_components=4).imitate(T, Y[:, :, :2])
    p = plot_reproductions(prim, list(Y[:, :, :2]), [Y[0, 0, :2]], [Y[0, -1, :2]],
                           tmp_path / "xy.png")
    assert p.stat().st_size > 1000


def test_gmr_figure_of_a_trained_primitive(tmp_path: Path, demos_pose) -> None:
    from skills.plots import plot_primitive_gmr

    T, Y = demos_pose
    prim = GMRDMP(n_components=4).imitate(T, Y)
    assert plot_primitive_gmr(prim, tmp_path / "g.png").stat().st_size > 1000
