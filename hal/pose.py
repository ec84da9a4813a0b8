"""Quaternions, rotation matrices and poses: every conversion and operation, once.

Conventions:

* a quaternion is scalar-last ``[x, y, z, w]`` (like the tracker, ROS and scipy), unit
  norm unless said otherwise; ``q`` and ``-q`` are the same rotation;
* the Hamilton product ``a * b`` applies ``b`` first, then ``a``;
* a pose7 is ``[x, y, z, qx, qy, qz, qw]``: position in metres, then the orientation;
* a pose is also a (4, 4) homogeneous transform (metres), a rotation a (3, 3) matrix;
* a rotation vector is ``angle * axis``, in rad (``angle`` in [0, pi]: the short way).

Two flavours of each operation that has a hot path:

* numpy functions on arrays, broadcasting over leading axes (``(..., 4)`` quaternions,
  ``(..., 3)`` rotation vectors, ``(n, 3, 3)`` rotations), for training and batches;
* ``*_s`` functions on plain floats (any sequence in, tuples out), for the control and
  teleoperation ticks, where a numpy call on a (4,) array or a scipy ``Rotation`` costs
  more than the whole quaternion arithmetic (see ``benchmarks/skill_step.py``,
  ``benchmarks/control_tick.py`` and ``benchmarks/teleop.py``).

Their arithmetic is pinned: the shipped task runs, the teleoperation benchmark and the shipped
demonstrations are reproduced bit for bit from it. Matrix to quaternion has two
algorithms, one per flavour: :func:`matrix_to_quat` (batched, ``w >= 0``) and
:func:`matrix_to_quat_s` (Shepperd's method, either sign of ``w``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]
#: a quaternion ``(x, y, z, w)`` on plain floats (what the ``*_s`` functions return)
Quat = tuple[float, float, float, float]
#: a vector ``(x, y, z)`` on plain floats
Vec3 = tuple[float, float, float]
#: a pose7 ``(x, y, z, qx, qy, qz, qw)`` on plain floats (metres)
Pose7 = tuple[float, ...]

# -- quaternions, numpy ---------------------------------------------------------------


def normalize(q: ArrayLike) -> FloatArray:
    """(..., 4) quaternions scaled to unit norm."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of (..., 4) quaternions (apply ``b`` first, then ``a``)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def conjugate(q: ArrayLike) -> FloatArray:
    """(..., 4) conjugates, the inverses of unit quaternions."""
    out = np.array(q, dtype=float)
    out[..., :3] *= -1.0
    return out


def to_rotvec(q: ArrayLike) -> FloatArray:
    """(..., 4) unit quaternions -> (..., 3) rotation vectors in rad, the short way round."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * k[..., None]


def from_rotvec(r: ArrayLike) -> FloatArray:
    """(..., 3) rotation vectors in rad -> (..., 4) unit quaternions."""
    r = np.asarray(r, dtype=float)
    angle = np.linalg.norm(r, axis=-1)
    half = 0.5 * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([r * k[..., None], np.cos(half)[..., None]], axis=-1)


def align_hemisphere(q: ArrayLike, reference: ArrayLike | None = None) -> FloatArray:
    """(n, 4) quaternions sign-flipped so that consecutive ones have a positive dot product.

    ``q`` and ``-q`` are the same rotation; averaging, interpolating or differentiating
    them is not. The first one is put in the hemisphere of ``reference`` (4,) if given.
    Only signs change (the norms are kept).
    """
    out = np.array(q, dtype=float)
    if len(out) == 0:
        return out
    prev = np.asarray(reference, dtype=float) if reference is not None else out[0]
    for k in range(len(out)):
        if float(np.dot(out[k], prev)) < 0.0:
            out[k] = -out[k]
        prev = out[k]
    return out


def average_quat(q: ArrayLike) -> FloatArray:
    """(4,) normalised mean of (n, 4) quaternions, each flipped into the first's hemisphere.

    A good average for quaternions a few degrees apart (a calibration's samples).
    """
    q = np.asarray(q, dtype=float)
    signs = np.where(q @ q[0] < 0.0, -1.0, 1.0)
    m = (q * signs[:, None]).mean(axis=0)
    return m / np.linalg.norm(m)


def angular_velocity(q: ArrayLike, dt: float, scheme: str = "backward") -> FloatArray:
    """(n, 4) orientations sampled every ``dt`` s -> (n, 3) world-frame angular velocity, rad/s.

    ``"backward"``: ``w_k = rotvec(q_k q_{k-1}^-1) / dt`` with ``w_0 = 0`` (METHOD §5);
    ``"central"``: ``rotvec(q_{k+1} q_{k-1}^-1) / (2 dt)``, one-sided at the ends.
    """
    q = np.asarray(q, dtype=float)
    w = np.zeros((len(q), 3))
    if len(q) < 2:
        return w
    if scheme == "backward":
        w[1:] = to_rotvec(multiply(q[1:], conjugate(q[:-1]))) / dt
    else:
        w[1:-1] = to_rotvec(multiply(q[2:], conjugate(q[:-2]))) / (2.0 * dt)
        w[0] = to_rotvec(multiply(q[1], conjugate(q[0]))) / dt
        w[-1] = to_rotvec(multiply(q[-1], conjugate(q[-2]))) / dt
    return w


# -- quaternions, plain floats (hot paths) ----------------------------------------------


def multiply_s(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a * b`` of two quaternions (4 floats each)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def conjugate_s(q: Sequence[float]) -> Quat:
    """Conjugate of the quaternion ``q`` (4 floats), the inverse of a unit quaternion."""
    return (-q[0], -q[1], -q[2], q[3])


def rotate_s(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """The vector ``v`` (3 floats) rotated by the unit quaternion ``q`` (4 floats)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    vx, vy, vz = v[0], v[1], v[2]
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def error_rotvec_s(goal: Sequence[float], q: Sequence[float]) -> Vec3:
    """Rotation vector in rad of ``goal * q^-1`` (two unit quaternions, 4 floats each):
    the world-frame rotation from ``q`` to ``goal``, the short way round."""
    gx, gy, gz, gw = goal
    qx, qy, qz, qw = q
    # goal * conj(q), as multiply_s(goal, conjugate_s(q)) gives it (the same bits)
    x = -gw * qx + gx * qw - gy * qz + gz * qy
    y = -gw * qy + gx * qz + gy * qw - gz * qx
    z = -gw * qz - gx * qy + gy * qx + gz * qw
    w = gw * qw + gx * qx + gy * qy + gz * qz
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (x * k, y * k, z * k)


def integrate_s(q: Sequence[float], wx: float, wy: float, wz: float, dt: float) -> Quat:
    """``exp(w dt) * q`` renormalised: the unit quaternion ``q`` (4 floats) rotated for
    ``dt`` s at the world-frame angular velocity ``w`` in rad/s."""
    rx, ry, rz = wx * dt, wy * dt, wz * dt
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        dx, dy, dz, dw = 0.5 * rx, 0.5 * ry, 0.5 * rz, 1.0
    else:
        k = math.sin(0.5 * angle) / angle
        dx, dy, dz = rx * k, ry * k, rz * k
        dw = math.cos(0.5 * angle)
    qx, qy, qz, qw = q
    # d * q, as multiply_s(d, q) gives it (the same bits), without its call and tuples
    x = dw * qx + dx * qw + dy * qz - dz * qy
    y = dw * qy - dx * qz + dy * qw + dz * qx
    z = dw * qz + dx * qy - dy * qx + dz * qw
    w = dw * qw - dx * qx - dy * qy - dz * qz
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    return (x * n, y * n, z * n, w * n)


# -- relative poses ---------------------------------------------------------------------


def relative_pose(base: ArrayLike, other: ArrayLike) -> FloatArray:
    """(n, 7) pose7 of ``other`` in the frame of ``base`` (both (n, 7) pose7, m):
    ``T_base^-1 T_other``, by scipy's ``Rotation`` (w of either sign)."""
    base, other = np.asarray(base, dtype=float), np.asarray(other, dtype=float)
    rb_inv = Rotation.from_quat(base[:, 3:]).inv()
    p = rb_inv.apply(other[:, :3] - base[:, :3])
    q = (rb_inv * Rotation.from_quat(other[:, 3:])).as_quat()
    return np.hstack([p, q])


def relative_pose_s(base: Sequence[float], other: Sequence[float]) -> Pose7:
    """Pose7 of ``other`` in the frame of ``base`` (both pose7, 7 floats, m):
    ``T_base^-1 T_other`` (METHOD §1)."""
    qi = conjugate_s(base[3:7])
    p = rotate_s(qi, (other[0] - base[0], other[1] - base[1], other[2] - base[2]))
    return p + multiply_s(qi, other[3:7])


# -- rotation matrices and (4, 4) poses -------------------------------------------------


def quat_to_matrix(q: Sequence[float] | FloatArray) -> FloatArray:
    """(3, 3) rotation matrix of the unit quaternion ``q`` (4 floats; not normalised here)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: FloatArray) -> FloatArray:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions with ``w >= 0``.

    Batched (one numpy pass for all, the link frames of the log): each component's
    magnitude from the diagonal, the signs of x, y, z from the antisymmetric part. A
    component near 0 comes from the square root of rounding errors (off by up to ~1e-8), and
    within about 1e-6 rad of a half turn the signs can be wrong: where that matters, use
    :func:`matrix_to_quat_s`.
    """
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    w = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + m00 + m11 + m22))
    x = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + m00 - m11 - m22))
    y = 0.5 * np.sqrt(np.maximum(0.0, 1.0 - m00 + m11 - m22))
    z = 0.5 * np.sqrt(np.maximum(0.0, 1.0 - m00 - m11 + m22))
    x = np.copysign(x, R[..., 2, 1] - R[..., 1, 2])
    y = np.copysign(y, R[..., 0, 2] - R[..., 2, 0])
    z = np.copysign(z, R[..., 1, 0] - R[..., 0, 1])
    q = np.stack([x, y, z, w], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrix_to_quat_s(R: FloatArray) -> Quat:
    """Unit quaternion of the rotation ``R`` (its top-left (3, 3); a (4, 4) pose will do),
    by Shepperd's method: the sign of ``w`` is not normalised (it is that of the largest
    of w, x, y, z chosen positive)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (row[:3] for row in R[:3].tolist())
    return _shepperd(m00, m01, m02, m10, m11, m12, m20, m21, m22)


def _shepperd(
    m00: float,
    m01: float,
    m02: float,
    m10: float,
    m11: float,
    m12: float,
    m20: float,
    m21: float,
    m22: float,
) -> Quat:
    """Shepperd's method on the nine elements of a rotation matrix (row-major)."""
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


def to_pose7_s(T: FloatArray) -> Pose7:
    """Pose7 (7 floats: m, unit quaternion by :func:`matrix_to_quat_s`) of the (4, 4) pose
    ``T``; no array is built (the hot path's form)."""
    (m00, m01, m02, x), (m10, m11, m12, y), (m20, m21, m22, z) = T[:3].tolist()
    return (x, y, z, *_shepperd(m00, m01, m02, m10, m11, m12, m20, m21, m22))


def to_pose7(T: FloatArray) -> FloatArray:
    """(7,) pose7 of the (4, 4) pose ``T``: :func:`to_pose7_s` as an array."""
    return np.array(to_pose7_s(T))


def from_pose7(p: Sequence[float] | FloatArray) -> FloatArray:
    """(4, 4) pose of the pose7 ``p`` (7 numbers, m; a unit quaternion, not normalised here)."""
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(p[3:7])
    T[:3, 3] = p[:3]
    return T


def rotation_angle(Ra: FloatArray, Rb: FloatArray) -> float:
    """Angle in rad, in [0, pi], of the rotation between the (3, 3) rotations ``Ra``, ``Rb``."""
    c = (float(np.sum(Ra * Rb)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


def rotation_error(R_current: FloatArray, R_target: FloatArray) -> FloatArray:
    """(3,) rotation vector in rad of ``R_target R_current^T`` (base-frame axes): the
    rotation from ``R_current`` to ``R_target`` (both (3, 3))."""
    R = R_target @ R_current.T
    cos = max(-1.0, min(1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    angle = math.acos(cos)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        return 0.5 * axis
    if math.pi - angle < 1e-6:  # near pi: axis from the symmetric part
        B = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(B)))
        v = B[:, k] / math.sqrt(max(B[k, k], 1e-12))
        return v * angle
    return axis * (angle / (2.0 * math.sin(angle)))


def pose_error(current: FloatArray, target: FloatArray) -> FloatArray:
    """(6,) ``[position error (m), rotation vector (rad)]`` from the (4, 4) pose ``current``
    to the (4, 4) pose ``target`` (base-frame axes)."""
    out = np.empty(6)
    out[:3] = target[:3, 3] - current[:3, 3]
    out[3:] = rotation_error(current[:3, :3], target[:3, :3])
    return out
