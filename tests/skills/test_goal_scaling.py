"""Goal adaptation of the forcing term: rotations, and no blow-up where Ijspeert's breaks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills import GMRDMP
from skills.goal_scaling import goal_transform, minimal_rotation, velocity_gain

unit3 = (
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: v / np.linalg.norm(v))
)


@settings(derandomize=True, database=None)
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


@pytest.mark.parametrize("gap", [1.2e-3, 1e-4, 1e-6, 1e-9, 0.0])
def test_nearly_opposite_vectors_are_rotated_onto_each_other(gap: float) -> None:
    a = np.array([1.0, 0.0, 0.0])
    b = np.array([np.cos(np.pi - gap), np.sin(np.pi - gap), 0.0])
    R = minimal_rotation(a, b)
    np.testing.assert_allclose(R @ a, b, atol=1e-12)  # Rodrigues' cut at 1e-6: misses by gap
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], atol=1e-12)  # in-plane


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


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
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


def _gesture_demos(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """2-D loops of radius ~0.1 that end 1 mm from where they start."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, 200)
    s = t / t[-1]
    ang = 2 * np.pi * (10 * s**3 - 15 * s**4 + 6 * s**5)
    Y = []
    for _ in range(5):
        r = 0.1 * rng.uniform(0.9, 1.1)
        Y.append(np.column_stack([r * np.sin(ang), r * (1 - np.cos(ang))]) + np.outer(s, [1e-3, 0]))
    return t, np.array(Y)


@pytest.mark.parametrize("scaling", ["similarity", "amplitude"])
def test_demonstrations_ending_at_their_start_do_not_blow_up_a_far_goal(scaling: str) -> None:
    T, Y = _gesture_demos()
    prim = GMRDMP(formulation="forcing", goal_scaling=scaling).imitate(T, Y)
    excursions = []
    for dist in (0.5, 1.0):
        goal = np.array([dist, 0.0])
        prim.configure(start=np.zeros(2), goal=goal)
        _, out = prim.open_loop(dt=0.01)
        assert np.linalg.norm(out[-1] - goal) < 1e-3
        excursions.append(float(np.linalg.norm(out, axis=1).max()))
    # divided by the 1 mm displacement this was 991; now the loop grows with the goal
    assert excursions[0] < 3 * 0.5
    assert excursions[1] == pytest.approx(2 * excursions[0], rel=0.05)


def test_demonstrations_ending_at_their_start_replay_their_loop_for_start_equal_goal() -> None:
    T, Y = _gesture_demos()
    prim = GMRDMP(formulation="forcing").imitate(T, Y)
    prim.configure(start=Y[0, 0], goal=Y[0, -1])
    _, out = prim.open_loop(dt=0.01)
    assert np.ptp(out[:, 1]) == pytest.approx(np.ptp(Y[:, :, 1], axis=1).mean(), rel=0.1)


@pytest.mark.parametrize("formulation", ["modulated", "forcing"])
def test_start_equal_to_goal_holds_still(demos_1d, demos_pose, formulation: str) -> None:
    T, Y = demos_1d
    prim = GMRDMP(formulation=formulation).imitate(T, Y)
    prim.configure(start=[3.0], goal=[3.0])
    _, out = prim.open_loop(dt=0.01)
    assert np.abs(out - 3.0).max() < 1e-9  # the modulated one wandered 1.62 away
    Tp, Yp = demos_pose
    pose = GMRDMP(formulation=formulation).imitate(Tp, Yp[:, :, :3])
    pose.configure(start=[0.6, -0.3, 0.2], goal=[0.6, -0.3, 0.2])
    _, out = pose.open_loop(dt=0.01)
    assert np.abs(out - [0.6, -0.3, 0.2]).max() < 1e-9


def test_the_learned_velocity_fades_only_near_a_zero_displacement(demos_1d) -> None:
    T, Y = demos_1d  # 0 -> 8: the fade starts below a tenth of that
    prim = GMRDMP().imitate(T, Y)

    def gain(goal: float) -> float:
        return velocity_gain(np.array([goal]), prim.amplitude_, prim.extent_)

    assert gain(8.0) == gain(4.0) == gain(1.0) == gain(-8.0) == 1.0
    assert gain(0.4) == pytest.approx(0.5, rel=0.05)
    assert gain(0.0) == 0.0
