"""The centre of a ball joint from the positions of a point that turns about it.

A point fixed on a segment (the elbow, on the upper arm) stays at one distance from the
joint the segment turns about (the shoulder): its positions, expressed in the frame of the
parent segment (the body), lie on a sphere around the joint centre (the "functional" joint
centre of biomechanics). :func:`fit_joint_centre` fits that sphere by linear least squares
(``|p|^2 = 2 c . p + k``, solved with :func:`numpy.linalg.lstsq`; radius
``sqrt(k + |c|^2)``).

When the point moves in one plane only (the arm raised forward and lowered, never sideways),
the sphere is not determined across the plane: the positions are then fitted with a circle
in their plane (the same equation in the plane's two coordinates), whose centre is the joint
centre if the plane passes through the joint, which it does for a swing about one axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hal.exceptions import MocapError
from hal.mocap.session import FloatArray

#: smallest-to-largest spread of the positions below which they are taken as one plane
PLANAR_RATIO = 0.02
#: the arc is measured on at most this many positions, evenly spread over the window
ARC_SAMPLES = 400


@dataclass(frozen=True)
class JointCentreFit:
    """A fitted joint centre.

    Attributes:
        centre: (3,) joint centre, in the frame of the positions, m.
        radius: distance from the centre to the point, m.
        rms: root-mean-square of (distance to the centre - radius) over the positions, m.
        arc_deg: largest angle between two directions from the centre to the positions, deg
            (small: the centre is poorly determined).
        planar: True if the positions were fitted as a circle in their plane.
    """

    centre: FloatArray
    radius: float
    rms: float
    arc_deg: float
    planar: bool


def fit_joint_centre(
    points: FloatArray, min_arc_deg: float = 0.0, max_rms: float = np.inf
) -> JointCentreFit:
    """Fit the centre the (N, 3) ``points`` (m, N >= 4, not all equal) turn about.

    Args:
        points: (N, 3) positions of the point, in the parent segment's frame, m.
        min_arc_deg: refuse a fit whose ``arc_deg`` is smaller (poorly determined).
        max_rms: refuse a fit whose ``rms`` (m) is larger (the joint moved, or the point
            slips on its segment).

    Raises:
        MocapError: fewer than 4 points, points that do not span a plane (they all lie on
            a line or at one place: no centre can be found), or a fit refused by
            ``min_arc_deg`` or ``max_rms``; the message gives the measured value.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 4:
        raise MocapError(f"a joint centre needs at least 4 positions (N, 3), got {p.shape}")
    mean = p.mean(axis=0)
    _, spread, axes = np.linalg.svd(p - mean, full_matrices=False)
    if spread[1] <= PLANAR_RATIO * spread[0] or spread[0] == 0.0:
        raise MocapError(
            "the positions lie on a line or at one point: the segment did not turn about "
            "its joint, no joint centre can be fitted"
        )
    planar = bool(spread[2] <= PLANAR_RATIO * spread[0])
    basis = axes[:2] if planar else np.eye(3)  # rows: the coordinates fitted
    q = (p - mean) @ basis.T
    a = np.hstack([2.0 * q, np.ones((len(q), 1))])
    sol, *_ = np.linalg.lstsq(a, np.sum(q * q, axis=1), rcond=None)
    c = sol[:-1]
    radius = float(np.sqrt(max(sol[-1] + c @ c, 0.0)))
    centre = mean + c @ basis
    d = p - centre
    dist = np.linalg.norm(d, axis=1)
    rms = float(np.sqrt(np.mean((dist - radius) ** 2)))
    u = d / np.where(dist > 0.0, dist, 1.0)[:, None]
    u = u[np.linspace(0, len(u) - 1, min(len(u), ARC_SAMPLES)).astype(int)]
    cosines = np.clip(u @ u.T, -1.0, 1.0)
    arc = float(np.degrees(np.arccos(cosines.min())))
    if arc < min_arc_deg:
        raise MocapError(
            f"the segment turned over {arc:.0f} deg; a joint-centre fit needs it moved over "
            f"at least {min_arc_deg:g} deg"
        )
    if rms > max_rms:
        raise MocapError(
            f"the point is {1000 * rms:.1f} mm rms off a sphere about the fitted centre "
            f"(max {1000 * max_rms:.0f} mm): the joint moved or the point slips"
        )
    return JointCentreFit(centre, radius, rms, arc, planar)
