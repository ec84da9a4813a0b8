"""What a skeleton recording says about the operator's arms, without a calibration motion.

A BVH skeleton mapped with ``shoulder_<side>`` objects (the skeleton's shoulder joint
centres; ``hal/mocap/mappings/*.yaml`` map them) gives, per side, what calibration
otherwise measures (METHOD §2): the shoulder in the body frame and the arm length.
:func:`hal.teleop.calibration.skeleton_calibration` makes a calibration of it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hal.exceptions import MocapError
from hal.mocap.session import MocapSession
from hal.pose import relative_pose


def skeleton_arms(
    session: MocapSession,
    sides: Sequence[str] = ("left", "right"),
    window: Sequence[float] | None = None,
) -> dict[str, dict[str, object]]:
    """Per side ``{"shoulder": [x, y, z], "arm_length": L}`` from the skeleton.

    * shoulder: the mean of ``shoulder_<side>`` in the frame of ``body`` over ``window``
      ((t0, t1) s; default the whole session), m;
    * arm length: the median shoulder-to-elbow plus the median elbow-to-wrist distance, the
      arm held straight, m.

    Raises:
        MocapError: a missing object (named), or a window with no frame.
    """
    needed = ["body"] + [f"{n}_{s}" for s in sides for n in ("shoulder", "elbow", "wrist")]
    try:
        session.require(needed)
    except MocapError as err:
        raise MocapError(
            f"{err}; the skeleton's arms need shoulder_<side> objects (the mapping's shoulder "
            "joints, docs/mocap_import.md)"
        ) from err
    t = session.times
    t0, t1 = (float(window[0]), float(window[1])) if window is not None else (-np.inf, np.inf)
    inside = (t >= t0) & (t < t1)
    if not inside.any():
        raise MocapError(f"{session.source}: window [{t0:.2f}, {t1:.2f}] s holds no frame")
    body = session.object("body")[inside]
    out: dict[str, dict[str, object]] = {}
    for side in sides:
        s, e, w = (session.object(f"{n}_{side}")[inside] for n in ("shoulder", "elbow", "wrist"))
        shoulder = np.nanmean(relative_pose(body, s)[:, :3], axis=0)
        upper = np.nanmedian(np.linalg.norm(e[:, :3] - s[:, :3], axis=1))
        fore = np.nanmedian(np.linalg.norm(w[:, :3] - e[:, :3], axis=1))
        out[side] = {"shoulder": [float(v) for v in shoulder], "arm_length": float(upper + fore)}
    return out
