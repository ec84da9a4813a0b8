"""The geometry of liquid in a tilted open cylinder (the liquid model's tables).

For a cylinder of radius ``r`` and height ``H`` tilted by ``theta`` from upright (``t =
tan(theta)``), the most liquid it holds (the surface through the rim's lowest point) is
``pi r^2 (H - r t)`` while the surface clears the bottom (``t <= H / 2r``), else the
cylindrical wedge ``r^3 t (sin b - sin^3 b / 3 - b cos b)`` with ``cos b = 1 - H / (r t)``,
and nothing from 90 degrees. :func:`critical_tilt` inverts it; :func:`tables` tabulates
the critical tilt and the lever (lip to the surface's centroid) for the model's steps;
:func:`disc_overlap` is the fraction of a stream's disc an opening catches. Volumes in ml,
lengths in m, angles in rad.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

#: points of the critical-tilt table (uniform in (V / Vmax)^(2/3))
TABLE_SIZE = 513
ML = 1e6  # ml per m^3


def critical_volume(radius: float, height: float, tilt: float) -> float:
    """The most liquid, in ml, a cylinder (``radius``, ``height`` in m) holds tilted by
    ``tilt`` rad from upright (the surface then touches the rim's lowest point)."""
    if tilt >= 0.5 * math.pi:
        return 0.0
    t = math.tan(max(tilt, 0.0))
    r, H = radius, height
    if t * 2.0 * r <= H:
        return math.pi * r * r * (H - r * t) * ML
    cb = 1.0 - H / (r * t)
    b = math.acos(cb)
    sb = math.sin(b)
    return r**3 * t * (sb - sb**3 / 3.0 - b * cb) * ML


def critical_tilt(radius: float, height: float, volume_ml: float) -> float:
    """The tilt, rad, at which ``volume_ml`` in a cylinder (m) reaches the rim's lowest
    point: ``atan((H - h) / r)`` while ``h >= H/2``, else the wedge formula solved by
    bisection (to 1e-12 rad)."""
    h = volume_ml / ML / (math.pi * radius * radius)
    if h >= 0.5 * height:
        return math.atan(max(height - h, 0.0) / radius)
    lo, hi = math.atan(0.5 * height / radius), 0.5 * math.pi
    while hi - lo > 1e-12:
        mid = 0.5 * (lo + hi)
        if critical_volume(radius, height, mid) > volume_ml:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def lever(radius: float, height: float, theta_c: float) -> float:
    """Distance, m, from the lip to the centroid of the free surface of a vessel just full
    at tilt ``theta_c`` (the surface through the lip)."""
    t = math.tan(theta_c)
    c = math.cos(theta_c)
    if t * 2.0 * radius <= height:
        return radius / c
    b = math.acos(1.0 - height / (radius * t))
    sb, cb = math.sin(b), math.cos(b)
    centroid = 2.0 * radius * sb**3 / (3.0 * (b - sb * cb))
    return (radius - centroid) / c


def disc_overlap(rho: float, big: float, dist: float) -> float:
    """Fraction of a disc of radius ``rho`` inside a disc of radius ``big``, centres
    ``dist`` apart."""
    if dist >= rho + big:
        return 0.0
    if dist <= abs(big - rho):
        return 1.0 if rho <= big else (big / rho) ** 2
    a1 = rho * rho * math.acos((dist * dist + rho * rho - big * big) / (2.0 * dist * rho))
    a2 = big * big * math.acos((dist * dist + big * big - rho * rho) / (2.0 * dist * big))
    k = (-dist + rho + big) * (dist + rho - big) * (dist - rho + big) * (dist + rho + big)
    return min(1.0, (a1 + a2 - 0.5 * math.sqrt(max(k, 0.0))) / (math.pi * rho * rho))


@lru_cache(maxsize=64)
def tables(radius: float, height: float) -> tuple[list[float], list[float]]:
    """``theta_c`` (rad) and the lever ``l`` (m) at ``V / Vmax = (i / (N-1))^(3/2)``."""
    q = np.linspace(0.0, 1.0, TABLE_SIZE)
    vmax = math.pi * radius**2 * height * ML
    r, H = radius, height
    wanted = q**1.5 * vmax
    lo, hi = np.zeros_like(q), np.full_like(q, 0.5 * math.pi)
    for _ in range(56):  # bisection on Vc(theta), decreasing in theta
        mid = 0.5 * (lo + hi)
        t = np.tan(mid)
        cb = np.clip(1.0 - H / (r * np.maximum(t, 1e-300)), -1.0, 1.0)
        b = np.arccos(cb)
        sb = np.sin(b)
        wedge = r**3 * t * (sb - sb**3 / 3.0 - b * cb)
        vc = np.where(2.0 * r * t <= H, math.pi * r * r * (H - r * t), wedge) * ML
        above = vc > wanted
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    theta = 0.5 * (lo + hi)
    theta[0] = 0.5 * math.pi
    levers = [lever(r, H, float(x)) for x in theta[1:]]
    return theta.tolist(), [0.6 * H, *levers]  # 0.6 H: the limit of l as V -> 0
