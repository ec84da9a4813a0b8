"""Unit-quaternion helpers, scalar-last ``[x, y, z, w]`` like the tracker and ROS.

Two flavours: vectorised functions over ``(n, 4)`` arrays for training, and ``math``-based
scalar functions (``*_s``, tuples of floats) for the 100 Hz control step, where a numpy call
or a ``scipy`` ``Rotation`` object costs more than the whole quaternion arithmetic.
Rotation vectors are ``angle * axis`` in radians.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


def normalize(q: FloatArray) -> FloatArray:
    """(..., 4) quaternions scaled to unit norm."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product ``a * b`` of (..., 4) arrays (apply ``b`` first, then ``a``)."""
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


def conjugate(q: FloatArray) -> FloatArray:
    """(..., 4) conjugate, the inverse of a unit quaternion."""
    out = np.array(q, dtype=float)
    out[..., :3] *= -1.0
    return out


def to_rotvec(q: FloatArray) -> FloatArray:
    """(..., 4) unit quaternions -> (..., 3) rotation vectors [rad], shortest way round."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * k[..., None]


def from_rotvec(r: FloatArray) -> FloatArray:
    """(..., 3) rotation vectors [rad] -> (..., 4) unit quaternions."""
    r = np.asarray(r, dtype=float)
    angle = np.linalg.norm(r, axis=-1)
    half = 0.5 * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([r * k[..., None], np.cos(half)[..., None]], axis=-1)


def align_hemisphere(q: FloatArray, reference: FloatArray | None = None) -> FloatArray:
    """Flip signs of an (n, 4) sequence so consecutive quaternions have a positive dot.

    ``q`` and ``-q`` are the same rotation; averaging, interpolating or differentiating
    them is not. The first sample is put in the hemisphere of ``reference`` (4,) if given.
    """
    out = np.array(q, dtype=float)
    prev = np.asarray(reference, dtype=float) if reference is not None else out[0]
    for k in range(len(out)):
        if float(np.dot(out[k], prev)) < 0.0:
            out[k] = -out[k]
        prev = out[k]
    return out


def angular_velocity(q: FloatArray, dt: float, scheme: str = "backward") -> FloatArray:
    """(n, 4) orientations sampled every ``dt`` s -> (n, 3) world-frame angular velocity.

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


def multiply_s(a: Quat, b: Quat) -> Quat:
    """Scalar Hamilton product ``a * b`` on tuples (hot path)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def error_rotvec_s(goal: Quat, q: Quat) -> Vec3:
    """Rotation vector [rad] of ``goal * q^-1``: the world-frame rotation from q to goal."""
    gx, gy, gz, gw = goal
    qx, qy, qz, qw = q
    # goal * conj(q)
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


def integrate_s(q: Quat, wx: float, wy: float, wz: float, dt: float) -> Quat:
    """``exp(w dt) * q`` renormalised: q rotated by world angular velocity w [rad/s]."""
    rx, ry, rz = wx * dt, wy * dt, wz * dt
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        d: Quat = (0.5 * rx, 0.5 * ry, 0.5 * rz, 1.0)
    else:
        k = math.sin(0.5 * angle) / angle
        d = (rx * k, ry * k, rz * k, math.cos(0.5 * angle))
    x, y, z, w = multiply_s(d, q)
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    return (x * n, y * n, z * n, w * n)
