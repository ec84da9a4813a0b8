"""The joint centre a point turns about (hal/mocap/joint_centre.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap.joint_centre import fit_joint_centre

CENTRE = np.array([0.17, -0.05, 0.06])
RADIUS = 0.28


def on_sphere(rotations: Rotation) -> np.ndarray:
    return CENTRE + rotations.apply([0.0, 0.0, -RADIUS])


def test_a_point_turning_about_a_ball_joint_gives_its_centre_and_radius() -> None:
    angles = np.random.default_rng(4).uniform(-60.0, 60.0, (200, 3))
    fit = fit_joint_centre(on_sphere(Rotation.from_euler("xyz", angles, degrees=True)))
    np.testing.assert_allclose(fit.centre, CENTRE, atol=1e-9)
    assert fit.radius == pytest.approx(RADIUS, abs=1e-9)
    assert fit.rms < 1e-9 and not fit.planar


def test_a_swing_about_one_axis_is_fitted_in_its_plane() -> None:
    """Raised forward and lowered (the thesis's motion): the elbow moves in one plane; with
    1 mm of noise the centre is within 2 mm."""
    rng = np.random.default_rng(7)
    swing = Rotation.from_euler("x", np.linspace(0.0, 90.0, 300)[:, None], degrees=True)
    points = on_sphere(swing) + rng.normal(0.0, 0.001, (300, 3))
    fit = fit_joint_centre(points)
    assert fit.planar
    assert np.linalg.norm(fit.centre - CENTRE) < 0.002
    assert fit.arc_deg == pytest.approx(90.0, abs=2.0)


def test_points_on_a_line_have_no_centre() -> None:
    with pytest.raises(MocapError, match="lie on a line or at one point"):
        fit_joint_centre(np.outer(np.linspace(0.0, 1.0, 10), [1.0, 2.0, 3.0]))


def test_a_small_arc_and_a_moving_joint_are_refused_with_the_measured_value() -> None:
    small = on_sphere(
        Rotation.from_euler("xy", np.c_[np.linspace(0, 10, 50), np.zeros(50)], degrees=True)
    )
    small[:, 1] += np.linspace(0.0, 0.002, 50)  # not one plane
    with pytest.raises(MocapError, match=r"turned over 10 deg; .* at least 30 deg"):
        fit_joint_centre(small, min_arc_deg=30.0)
    angles = np.random.default_rng(1).uniform(-60.0, 60.0, (100, 3))
    shrug = on_sphere(Rotation.from_euler("xyz", angles, degrees=True))
    shrug[::2, 2] += 0.04  # the joint jumps 4 cm on every other sample
    with pytest.raises(MocapError, match=r"mm rms off a sphere .* \(max 10 mm\)"):
        fit_joint_centre(shrug, max_rms=0.01)
