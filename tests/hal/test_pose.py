"""hal.pose: the scalar hot-path versions agree with the numpy ones and with scipy."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hal import pose

rotvecs = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)
positions = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3)
#: rotation vectors of angle close to pi, where the rotation's axis is ill-conditioned
near_pi = st.tuples(rotvecs.filter(lambda r: float(np.linalg.norm(r)) > 0.1), st.floats(0, 1e-7))


def _pose7(p: list[float], r: np.ndarray) -> list[float]:
    return [*p, *pose.from_rotvec(r).tolist()]


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    """``a`` and ``b`` (4,) are the same rotation (q and -q are)."""
    return abs(abs(float(np.dot(a, b))) - 1.0) < atol


# -- quaternions ------------------------------------------------------------------------


@settings(derandomize=True)
@given(a=rotvecs, b=rotvecs)
def test_scalar_product_and_error_agree_with_vectorised(a: np.ndarray, b: np.ndarray) -> None:
    qa, qb = pose.from_rotvec(a), pose.from_rotvec(b)
    np.testing.assert_allclose(
        pose.multiply_s(tuple(qa), tuple(qb)), pose.multiply(qa, qb), atol=1e-12
    )
    expected = pose.to_rotvec(pose.multiply(qa, pose.conjugate(qb)))
    np.testing.assert_allclose(pose.error_rotvec_s(tuple(qa), tuple(qb)), expected, atol=1e-9)


@settings(derandomize=True)
@given(a=rotvecs, b=rotvecs)
def test_error_is_the_rotation_vector_of_the_product_with_the_conjugate_bit_for_bit(
    a: np.ndarray, b: np.ndarray
) -> None:
    qa, qb = pose.from_rotvec(a).tolist(), pose.from_rotvec(b).tolist()
    product = pose.multiply_s(qa, pose.conjugate_s(qb))
    assert pose.error_rotvec_s(qa, qb) == pose.error_rotvec_s(product, (0.0, 0.0, 0.0, 1.0))
    assert pose.conjugate_s(qa) == tuple(pose.conjugate(qa).tolist())


@settings(derandomize=True)
@given(r=rotvecs)
def test_rotvec_round_trip(r: np.ndarray) -> None:
    q = pose.from_rotvec(r)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    back = pose.from_rotvec(pose.to_rotvec(q))
    assert abs(abs(float(np.dot(back, q))) - 1.0) < 1e-9


@settings(derandomize=True)
@given(q0=rotvecs, w=rotvecs, dt=st.floats(1e-4, 0.05))
def test_integration_keeps_unit_norm_and_rotates_by_w_dt(
    q0: np.ndarray, w: np.ndarray, dt: float
) -> None:
    q = pose.from_rotvec(q0)
    q1 = pose.integrate_s(tuple(q), *w.tolist(), dt)
    assert abs(np.linalg.norm(q1) - 1.0) < 1e-12
    np.testing.assert_allclose(pose.error_rotvec_s(q1, tuple(q)), w * dt, atol=1e-9)


def test_angular_velocity_of_a_constant_rotation_rate() -> None:
    t = np.arange(50) * 0.02
    q = pose.from_rotvec(np.outer(t, [0.0, 0.0, 1.5]))
    w = pose.angular_velocity(q, 0.02)
    np.testing.assert_allclose(w[1:], [[0.0, 0.0, 1.5]] * 49, atol=1e-9)
    np.testing.assert_allclose(w[0], 0.0)


def test_central_angular_velocity_of_a_constant_rotation_rate() -> None:
    t = np.arange(50) * 0.02
    q = pose.from_rotvec(np.outer(t, [0.3, -0.2, 1.5]))
    w = pose.angular_velocity(q, 0.02, "central")
    np.testing.assert_allclose(w, [[0.3, -0.2, 1.5]] * 50, atol=1e-9)


def test_quaternion_signs_are_made_continuous() -> None:
    q = np.array([[0, 0, 0, 1.0], [0, 0, -0.1, -0.995], [0, 0, 0.2, 0.98]])
    out = pose.normalize(pose.align_hemisphere(q))
    assert (np.sum(out[1:] * out[:-1], axis=1) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0)


def test_alignment_starts_in_the_reference_hemisphere_and_keeps_the_norms() -> None:
    q = np.array([[0, 0, 0, 2.0], [0, 0, -0.1, -0.995]])
    out = pose.align_hemisphere(q, reference=np.array([0, 0, 0, -1.0]))
    np.testing.assert_array_equal(out, [[0, 0, 0, -2.0], [0, 0, -0.1, -0.995]])
    assert pose.align_hemisphere(np.zeros((0, 4))).shape == (0, 4)


def test_average_of_quaternions_of_both_signs_is_their_rotation() -> None:
    q = pose.from_rotvec(np.array([[0.0, 0.0, 0.50], [0.0, 0.0, 0.52], [0.0, 0.0, 0.54]]))
    q[1] = -q[1]
    mean = pose.average_quat(q)
    assert abs(np.linalg.norm(mean) - 1.0) < 1e-12
    np.testing.assert_allclose(pose.to_rotvec(mean), [0.0, 0.0, 0.52], atol=1e-4)


# -- rotations and poses against scipy ----------------------------------------------------


@settings(derandomize=True)
@given(r=rotvecs, v=positions)
def test_rotation_of_a_vector_and_the_matrix_agree_with_scipy(
    r: np.ndarray, v: list[float]
) -> None:
    q = pose.from_rotvec(r).tolist()
    np.testing.assert_allclose(pose.rotate_s(q, v), Rotation.from_rotvec(r).apply(v), atol=1e-12)
    np.testing.assert_allclose(
        pose.quat_to_matrix(q), Rotation.from_rotvec(r).as_matrix(), atol=1e-12
    )


@settings(derandomize=True)
@given(rb=rotvecs, ro=rotvecs, pb=positions, po=positions)
def test_scalar_relative_pose_agrees_with_the_batched_one(
    rb: np.ndarray, ro: np.ndarray, pb: list[float], po: list[float]
) -> None:
    base, other = _pose7(pb, rb), _pose7(po, ro)
    scalar = np.array(pose.relative_pose_s(base, other))
    batched = pose.relative_pose(np.array([base]), np.array([other]))[0]
    np.testing.assert_allclose(scalar[:3], batched[:3], atol=1e-12)
    assert _same_rotation(scalar[3:], batched[3:])
    # T_base^-1 T_other
    T = np.linalg.inv(pose.from_pose7(base)) @ pose.from_pose7(other)
    np.testing.assert_allclose(pose.from_pose7(scalar), T, atol=1e-12)


def _half_turn(a: tuple[np.ndarray, float]) -> np.ndarray:
    return a[0] / np.linalg.norm(a[0]) * (math.pi - a[1])


@settings(derandomize=True)
@given(r=st.one_of(rotvecs, near_pi.map(_half_turn)))
def test_both_matrix_to_quaternion_algorithms_give_the_rotation(r: np.ndarray) -> None:
    R = Rotation.from_rotvec(r).as_matrix()
    expected = Rotation.from_rotvec(r).as_quat()
    shepperd = np.array(pose.matrix_to_quat_s(R))
    assert abs(np.linalg.norm(shepperd) - 1.0) < 1e-12
    assert _same_rotation(shepperd, expected)
    batched = pose.matrix_to_quat(R[None])[0]
    assert batched[3] >= 0.0 and abs(np.linalg.norm(batched) - 1.0) < 1e-12
    if math.pi - float(np.linalg.norm(r)) > 1e-6:  # the batched one's documented limit
        assert _same_rotation(batched, expected)
        np.testing.assert_allclose(pose.quat_to_matrix(batched), R, atol=1e-7)


def test_batched_matrix_to_quaternion_keeps_leading_axes() -> None:
    r = np.arange(24.0).reshape(2, 4, 3) / 20.0
    R = Rotation.from_rotvec(r.reshape(-1, 3)).as_matrix().reshape(2, 4, 3, 3)
    q = pose.matrix_to_quat(R)
    assert q.shape == (2, 4, 4)
    np.testing.assert_allclose(q.reshape(-1, 4), Rotation.from_rotvec(r.reshape(-1, 3)).as_quat())


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: float(np.linalg.norm(q)) > 0.1
    )
)
def test_pose7_round_trip_keeps_the_rotation_and_a_unit_quaternion(q: list[float]) -> None:
    p = np.array([0.1, 0.2, 0.3, *(np.array(q) / np.linalg.norm(q))])
    T = pose.from_pose7(p)
    back = pose.to_pose7(T)
    assert abs(np.linalg.norm(back[3:]) - 1.0) < 1e-9
    assert np.allclose(pose.from_pose7(back), T, atol=1e-9)
    assert np.allclose(np.abs(np.array(pose.matrix_to_quat_s(T[:3, :3])) @ p[3:]), 1.0, atol=1e-9)
    assert pose.to_pose7_s(T) == tuple(back.tolist())


@settings(derandomize=True)
@given(a=rotvecs, b=st.one_of(rotvecs, near_pi))
def test_rotation_error_and_angle_agree_with_scipy(a: np.ndarray, b: object) -> None:
    Ra = Rotation.from_rotvec(a)
    if isinstance(b, tuple):  # a rotation of nearly pi away from Ra
        axis, eps = b
        d = Rotation.from_rotvec(axis / np.linalg.norm(axis) * (math.pi - eps))
    else:
        d = Rotation.from_rotvec(b)
    Rb = d * Ra
    err = pose.rotation_error(Ra.as_matrix(), Rb.as_matrix())
    np.testing.assert_allclose(Rotation.from_rotvec(err).as_matrix(), d.as_matrix(), atol=1e-5)
    assert abs(pose.rotation_angle(Ra.as_matrix(), Rb.as_matrix()) - d.magnitude()) < 1e-6
    Ta, Tb = np.eye(4), np.eye(4)
    Ta[:3, :3], Tb[:3, :3], Tb[:3, 3] = Ra.as_matrix(), Rb.as_matrix(), [0.1, -0.2, 0.3]
    e = pose.pose_error(Ta, Tb)
    np.testing.assert_array_equal(e[:3], [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(e[3:], err)
