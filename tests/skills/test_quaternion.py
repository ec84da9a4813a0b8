"""Quaternion helpers: the scalar hot-path versions agree with the vectorised ones."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from skills import quaternion as quat

rotvecs = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


@given(a=rotvecs, b=rotvecs)
def test_scalar_product_and_error_agree_with_vectorised(a: np.ndarray, b: np.ndarray) -> None:
    qa, qb = quat.from_rotvec(a), quat.from_rotvec(b)
    np.testing.assert_allclose(quat.multiply_s(tuple(qa), tuple(qb)), quat.multiply(qa, qb),
                               atol=1e-12)
    expected = quat.to_rotvec(quat.multiply(qa, quat.conjugate(qb)))
    np.testing.assert_allclose(quat.error_rotvec_s(tuple(qa), tuple(qb)), expected, atol=1e-9)


@given(r=rotvecs)
def test_rotvec_round_trip(r: np.ndarray) -> None:
    q = quat.from_rotvec(r)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    back = quat.from_rotvec(quat.to_rotvec(q))
    assert abs(abs(float(np.dot(back, q))) - 1.0) < 1e-9


@given(q0=rotvecs, w=rotvecs, dt=st.floats(1e-4, 0.05))
def test_integration_keeps_unit_norm_and_rotates_by_w_dt(
    q0: np.ndarray, w: np.ndarray, dt: float
) -> None:
    q = quat.from_rotvec(q0)
    q1 = quat.integrate_s(tuple(q), *w.tolist(), dt)
    assert abs(np.linalg.norm(q1) - 1.0) < 1e-12
    np.testing.assert_allclose(quat.error_rotvec_s(q1, tuple(q)), w * dt, atol=1e-9)


def test_angular_velocity_of_a_constant_rotation_rate() -> None:
    t = np.arange(50) * 0.02
    q = quat.from_rotvec(np.outer(t, [0.0, 0.0, 1.5]))
    w = quat.angular_velocity(q, 0.02)
    np.testing.assert_allclose(w[1:], [[0.0, 0.0, 1.5]] * 49, atol=1e-9)
    np.testing.assert_allclose(w[0], 0.0)
