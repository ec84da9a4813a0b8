"""Is an imported recording one of a person? Bounds a wrong mapping breaks.

A mapping with the wrong ``units`` (inches for CMU's 1/0.45-inch unit, centimetres for
metres), the wrong ``axes`` (a Y-up file left Y up) or the wrong joints gives arms of
impossible length or a body lying down. :func:`check_human` measures, on the session the
mapping produced, what the mapping's :class:`~hal.mocap.mapping.Checks` bound:

* per side with ``elbow_<side>`` and ``wrist_<side>``: the median elbow-to-wrist distance;
* per side with also ``shoulder_<side>`` (the skeleton's shoulder joint centre, an ordinary
  object of the mapping): the median of shoulder-to-elbow plus elbow-to-wrist, the arm;
* with ``body``: the median angle of the body frame's z axis from the session's vertical
  (METHOD §1: z is up in the body frame).

Medians over the frames where the objects are seen, so that a person bending over for a
moment or a few bad frames do not refuse a recording.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from hal.exceptions import MocapError
from hal.mocap.mapping import MocapMapping
from hal.mocap.session import FloatArray

SIDES = ("left", "right")


def check_human(source: str, poses: Mapping[str, FloatArray], mapping: MocapMapping) -> None:
    """Raise unless ``poses`` (object -> (T, 7), m) look like a person.

    Raises:
        MocapError: naming ``source``, the mapping's file, the object, the measured median
            and the allowed range, and what to look at (units, axes, objects).
    """
    checks = mapping.checks
    where = f"{source}: mapping {mapping.where('units')}"
    for side in SIDES:
        e, w, s = (poses.get(f"{n}_{side}") for n in ("elbow", "wrist", "shoulder"))
        if e is None or w is None:
            continue
        fore = _median_distance(e, w)
        lo, hi = checks.forearm_length_m
        if fore is not None and not lo <= fore <= hi:
            raise MocapError(
                f"{where}: elbow_{side} to wrist_{side} is {fore:.3f} m (median), outside "
                f"[{lo}, {hi}] m for a person: check units (now {mapping.units}, "
                f"{mapping.scale:.6g} m per unit) and the objects' segments or markers"
            )
        if s is None:
            continue
        upper = _median_distance(s, e)
        if upper is None or fore is None:
            continue
        arm = upper + fore
        lo, hi = checks.arm_length_m
        if not lo <= arm <= hi:
            raise MocapError(
                f"{where}: arm shoulder_{side}-elbow_{side}-wrist_{side} is {arm:.3f} m "
                f"(median; upper arm {upper:.3f} m), outside [{lo}, {hi}] m for a person: "
                f"check units (now {mapping.units}, {mapping.scale:.6g} m per unit) and the "
                "objects' segments"
            )
    body = poses.get("body")
    if body is not None:
        seen = ~np.isnan(body[:, 0])
        if seen.any():
            up = Rotation.from_quat(body[seen, 3:]).as_matrix()[:, :, 2]
            tilt = float(np.median(np.degrees(np.arccos(np.clip(up[:, 2], -1.0, 1.0)))))
            if tilt > checks.max_body_tilt_deg:
                raise MocapError(
                    f"{source}: mapping {mapping.where('axes')}: the body's z axis is "
                    f"{tilt:.0f} deg from vertical (median), "
                    f"more than {checks.max_body_tilt_deg:g} deg: the body is not upright; "
                    f"check axes (now {{x: {mapping.axes.x}, y: {mapping.axes.y}, "
                    f"z: {mapping.axes.z}}}; a Y-up file needs z: y) and the body object's "
                    "rotation_deg"
                )


def _median_distance(a: FloatArray, b: FloatArray) -> float | None:
    """Median distance (m) between two (T, 7) pose arrays where both are seen."""
    d = np.linalg.norm(a[:, :3] - b[:, :3], axis=1)
    d = d[~np.isnan(d)]
    return float(np.median(d)) if d.size else None
