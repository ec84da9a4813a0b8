"""Small quaternion and pose operations on plain floats, for the control loop's hot path.

Quaternions are scalar-last ``[x, y, z, w]`` sequences; a pose is ``[x, y, z, qx, qy, qz,
qw]`` (metres). Off the hot path, use :class:`scipy.spatial.transform.Rotation`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Quat = Sequence[float]


def qmul(a: Quat, b: Quat) -> list[float]:
    """Hamilton product ``a * b``."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    return [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]


def qconj(q: Quat) -> list[float]:
    """Inverse of a unit quaternion."""
    return [-q[0], -q[1], -q[2], q[3]]


def qrotate(q: Quat, v: Sequence[float]) -> list[float]:
    """``v`` (3,) rotated by unit quaternion ``q``."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    vx, vy, vz = v[0], v[1], v[2]
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return [
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    ]


def relative_pose(base: Sequence[float], other: Sequence[float]) -> list[float]:
    """Pose of ``other`` in the frame of ``base``: ``T_base^-1 * T_other`` (METHOD §1)."""
    qi = qconj(base[3:7])
    p = qrotate(qi, [other[0] - base[0], other[1] - base[1], other[2] - base[2]])
    return p + qmul(qi, other[3:7])


def quat_to_matrix(q: Quat) -> FloatArray:
    """(3, 3) rotation matrix of unit quaternion ``q``."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: FloatArray) -> list[float]:
    """Unit quaternion ``[x, y, z, w]`` of rotation matrix ``R`` (3, 3), ``w >= 0``."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R).as_quat()
    return (q if q[3] >= 0 else -q).tolist()
