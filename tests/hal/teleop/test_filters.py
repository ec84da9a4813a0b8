"""Fault rejection and the moving average behave as METHOD.md §1 says."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.teleop.filters import FilterBank, PoseFilter, filter_array

IDENTITY = [0.0, 0.0, 0.0, 1.0]


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, q: list[float] = IDENTITY) -> list[float]:
    return [x, y, z, *q]


def test_position_jump_over_10_cm_is_replaced_by_the_previous_sample() -> None:
    f = PoseFilter(window=1)
    f.update(pose(0.0))
    assert not f.accept(pose(0.11))
    assert f.value() == pytest.approx(pose(0.0))
    assert f.accept(pose(0.09))
    assert f.value() == pytest.approx(pose(0.09))


def test_quaternion_element_jump_over_0_1_is_rejected() -> None:
    f = PoseFilter(window=1)
    f.update(pose())
    a = 0.25  # qz jumps by sin(a / 2) = 0.124
    assert not f.accept(pose(q=[0.0, 0.0, math.sin(a / 2), math.cos(a / 2)]))
    a = 0.15  # 0.075: accepted
    assert f.accept(pose(q=[0.0, 0.0, math.sin(a / 2), math.cos(a / 2)]))


@pytest.mark.parametrize("missing", [None, [math.nan] * 7])
def test_dropout_holds_the_last_accepted_sample(missing: list[float] | None) -> None:
    f = PoseFilter(window=1)
    f.update(pose(0.3, 0.2, 0.1))
    assert f.update(missing) == pytest.approx(pose(0.3, 0.2, 0.1))
    assert f.total_rejected == 1


def test_moving_average_is_the_mean_of_the_last_five_samples() -> None:
    f = PoseFilter()
    xs = [0.0, 0.01, 0.02, 0.04, 0.08, 0.09, 0.1]
    for x in xs:
        out = f.update(pose(x))
    assert out is not None
    assert out[0] == pytest.approx(np.mean(xs[-5:]))


def test_rejected_sample_enters_the_average_as_the_held_one() -> None:
    f = PoseFilter()
    for x in (0.0, 0.01, 0.02, 0.03):
        f.update(pose(x))
    out = f.update(pose(0.5))  # rejected: replaced by 0.03
    assert out is not None
    assert out[0] == pytest.approx(np.mean([0.0, 0.01, 0.02, 0.03, 0.03]))


def test_average_of_q_and_minus_q_is_q_after_hemisphere_alignment() -> None:
    q = [0.1, -0.2, 0.3, math.sqrt(1 - 0.14)]
    f = PoseFilter(reacquire_after=None)
    for k in range(5):
        f.update(pose(q=q if k % 2 else [-v for v in q]))
    out = f.value()
    assert out is not None
    assert abs(abs(np.dot(out[3:], q)) - 1.0) < 1e-12


def test_reacquires_after_a_persistent_change() -> None:
    f = PoseFilter(window=1, reacquire_after=3)
    f.update(pose(0.0))
    accepted = [f.accept(pose(0.5)) for _ in range(5)]
    assert accepted == [False, False, False, True, True]


def test_dropouts_do_not_count_toward_reacquiring() -> None:
    f = PoseFilter(window=1, reacquire_after=3)
    f.update(pose(0.0))
    for _ in range(10):
        f.accept(None)
    assert not f.accept(pose(0.5))  # a jump after a long dropout is still a jump


def test_filter_bank_counts_absent_objects_as_dropouts() -> None:
    bank = FilterBank(["body", "wrist_right"])
    bank.update({"body": np.array(pose()), "wrist_right": np.array(pose(0.2))})
    bank.update({"body": np.array(pose())})
    assert bank.value("wrist_right") == pytest.approx(pose(0.2))
    assert bank.filters["wrist_right"].total_rejected == 1


def test_filter_array_leaves_rows_before_the_first_sample_nan() -> None:
    arr = np.array([[math.nan] * 7, pose(0.1), pose(0.1)])
    out = filter_array(arr)
    assert np.isnan(out[0]).all()
    assert out[2] == pytest.approx(pose(0.1))


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-1, 1),
            st.floats(-1, 1),
            st.floats(-1, 1),
            st.floats(-1, 1),
            st.booleans(),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_output_quaternion_stays_unit(
    samples: list[tuple[float, float, float, float, bool]],
) -> None:
    f = PoseFilter()
    for a, b, c, d, seen in samples:
        q = np.array([a, b, c, d])
        n = np.linalg.norm(q)
        out = f.update(pose(a, b, c, q=(q / n).tolist()) if seen and n > 1e-3 else None)
        if out is not None:
            assert abs(np.linalg.norm(out[3:]) - 1.0) < 1e-9
