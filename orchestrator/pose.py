"""Fast conversions between (4, 4) poses and pose7 ``[x, y, z, qx, qy, qz, qw]``.

Plain ``math`` on scalars: the control loop calls these every tick, where building
``scipy`` ``Rotation`` objects would cost more than the whole IK step.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def matrix_to_quat(R: FloatArray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of the (3, 3) rotation ``R`` (Shepperd's method)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (row[:3] for row in R[:3].tolist())
    return _quat(m00, m01, m02, m10, m11, m12, m20, m21, m22)


def _quat(
    m00: float,
    m01: float,
    m02: float,
    m10: float,
    m11: float,
    m12: float,
    m20: float,
    m21: float,
    m22: float,
) -> tuple[float, float, float, float]:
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


def quat_to_matrix(x: float, y: float, z: float, w: float) -> FloatArray:
    """(3, 3) rotation of the quaternion ``(x, y, z, w)`` (normalised first)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def to_pose7(T: FloatArray) -> FloatArray:
    """(7,) pose7 of the (4, 4) pose ``T`` (metres, unit quaternion xyzw)."""
    return np.array(pose7_tuple(T))


def pose7_tuple(T: FloatArray) -> tuple[float, ...]:
    """:func:`to_pose7` as a tuple of 7 floats (the hot path's form: no array)."""
    (m00, m01, m02, x), (m10, m11, m12, y), (m20, m21, m22, z) = T[:3].tolist()
    return (x, y, z, *_quat(m00, m01, m02, m10, m11, m12, m20, m21, m22))


def from_pose7(p: FloatArray) -> FloatArray:
    """(4, 4) pose of the (7,) pose7 ``p``."""
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(float(p[3]), float(p[4]), float(p[5]), float(p[6]))
    T[:3, 3] = p[:3]
    return T


def rotation_angle(Ra: FloatArray, Rb: FloatArray) -> float:
    """Angle in rad of the rotation between the (3, 3) rotations ``Ra`` and ``Rb``."""
    c = (float(np.sum(Ra * Rb)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))
