"""Goal adaptation of the forcing term: rotations, and no blow-up where Ijspeert's breaks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills import GMRDMP
from skills.goal_scaling import goal_transform, minimal_rotation

unit3 = (
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: v / np.linalg.norm(v))
)


@given(a=unit3, b=unit3)
def test_minimal_rotation_is_a_rotation_taking_a_to_b(a: np.ndarray, b: np.ndarray) -> None:
    R = minimal_rotation(a, b)
    np.testing.assert_allclose(R @ a, b, atol=1e-9)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_opposite_direction_is_handled() -> None:
    a = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(minimal_rotation(a, -a) @ a, -a, atol=1e-12)
    np.testing.assert_allclose(minimal_rotation(a[:1], -a[:1]), [[-1.0]])


def test_zero_displacement_gives_a_zero_transform() -> None:
    m = goal_transform(np.zeros(2), np.array([1.0, 0.0]), 5.0, "similarity")
    np.testing.assert_array_equal(m, np.zeros((2, 2)))


@pytest.mark.parametrize("scaling", ["similarity", "amplitude", "none"])
def test_start_and_goal_coinciding_in_a_dimension_stays_bounded(demos_pose, scaling: str) -> None:
    T, Y = demos_pose
    prim = GMRDMP(formulation="forcing", goal_scaling=scaling).imitate(T, Y[:, :, :3])
    start = np.array([0.6, -0.3, 0.2])
    for goal in (np.array([0.7, -0.3, 0.2]), start):  # same y and z; then the start itself
        prim.configure(start=start, goal=goal)
        _, out = prim.open_loop(dt=0.01)
        assert np.abs(out).max() < 2.0  # metres: no blow-up
        assert np.linalg.norm(out[-1] - goal) < 1e-3


_PRIMS: dict[str, GMRDMP] = {}


@settings(max_examples=25, deadline=None)
@given(
    start=st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2).map(np.array),
    goal=st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2).map(np.array),
)
def test_forcing_primitive_with_similarity_scaling_always_converges(
    demos_pose, start: np.ndarray, goal: np.ndarray
) -> None:
    if "p" not in _PRIMS:
        T, Y = demos_pose
        _PRIMS["p"] = GMRDMP(formulation="forcing").imitate(T, Y[:, :, :2])
    prim = _PRIMS["p"]
    prim.configure(start=start, goal=goal)
    _, out = prim.open_loop(dt=0.02)
    assert np.linalg.norm(out[-1] - goal) < 1e-3
