"""The simulated arm's kinematics queries at a given configuration: the control loop's
case (a finite float64 array of 7) skips the command validation, and answers with the
same bits as the validated path; anything else is validated as before."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.arm import Arm
from hal.exceptions import CommandError
from hal.sim import SimBaxter, SimBaxterConfig


@pytest.fixture(scope="module")
def robot() -> SimBaxter:
    return SimBaxter(SimBaxterConfig(check_collisions=False))


def _queries(arm: Arm, q: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        arm.forward_kinematics(q=q),  # type: ignore[arg-type]
        arm.forward_kinematics(f"{arm.name}_lower_elbow", q=q),  # type: ignore[arg-type]
        arm.jacobian(q=q),  # type: ignore[arg-type]
    )


def _assert_same_bits(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> None:
    for x, y in zip(a, b, strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes()


@settings(max_examples=40, deadline=None)
@given(data=st.data(), side=st.sampled_from(["left", "right"]))
def test_an_array_gives_the_bits_of_the_validated_list(
    robot: SimBaxter, data: st.DataObject, side: str
) -> None:
    arm = robot.arm(side)
    values = [
        data.draw(st.floats(float(lo), float(hi), allow_nan=False))
        for lo, hi in zip(arm.lower, arm.upper)
    ]
    q = np.array(values)
    before = robot.q.copy()
    fast = _queries(arm, q)
    _assert_same_bits(fast, _queries(arm, values))  # a list: the validated path
    _assert_same_bits(fast, _queries(arm, tuple(values)))
    assert robot.q.tobytes() == before.tobytes()  # a question: the robot does not move
    assert q.tolist() == values  # nor does the caller's array change


def test_views_and_other_dtypes_give_the_same_answers(robot: SimBaxter) -> None:
    arm = robot.arm("right")
    rng = np.random.default_rng(3)
    q = rng.uniform(arm.lower, arm.upper)
    reference = _queries(arm, q.tolist())
    strided = np.zeros(14)
    strided[::2] = q
    _assert_same_bits(_queries(arm, strided[::2]), reference)  # a non-contiguous view
    _assert_same_bits(_queries(arm, q.astype(">f8")), reference)  # big-endian: validated
    whole = np.round(q)
    _assert_same_bits(_queries(arm, whole.astype(np.int64)), _queries(arm, whole))


def test_the_robots_own_configuration_is_the_default(robot: SimBaxter) -> None:
    arm = robot.arm("left")
    _assert_same_bits(
        (arm.forward_kinematics(), arm.jacobian()),
        (arm.forward_kinematics(q=arm.state().q), arm.jacobian(q=arm.state().q)),
    )


def test_finite_values_whose_sum_overflows_are_still_accepted(robot: SimBaxter) -> None:
    arm = robot.arm("right")
    q = np.full(7, 1e308)  # each finite: the sum's inf sends it through the full check
    _assert_same_bits(_queries(arm, q), _queries(arm, q.tolist()))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_float64_array_with_nan_or_inf_is_refused_naming_the_joint(
    robot: SimBaxter, bad: float
) -> None:
    arm = robot.arm("right")
    q = np.zeros(7)
    q[3] = bad
    for query in (arm.forward_kinematics, arm.jacobian):
        with pytest.raises(
            CommandError,
            match=r"^right arm: joint positions must be finite numbers; NaN or inf for right_e1$",
        ):
            query(q=q)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros(6), r"right arm: expected joint positions with 7 elements .*got shape \(6,\)"),
        (np.zeros((7, 1)), r"right arm: expected joint positions with 7 .*got shape \(7, 1\)"),
        (np.zeros(7, dtype=complex), r"right arm: joint positions must be real numbers"),
        (np.ma.masked_array(np.zeros(7)), r"right arm: joint positions must not be a masked"),
    ],
)
def test_other_arrays_get_the_validated_errors(
    robot: SimBaxter, bad: np.ndarray, message: str
) -> None:
    arm = robot.arm("right")
    for query in (arm.forward_kinematics, arm.jacobian):
        with pytest.raises(CommandError, match=message):
            query(q=bad)
