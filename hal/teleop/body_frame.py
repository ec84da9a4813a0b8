"""Conventions shared by calibration, both teleoperation modes and the simulated operator.

*Body frame* (the ``body`` object on the operator's thorax, METHOD §1): x to the
operator's right, y forward, z up (the thesis's layout: with it, the shoulder rule
"mean x, min y, max z" of METHOD §2 holds for both arms).

*Human limb frames*: at zero joint angles each limb segment hangs down along its local -z,
with local axes parallel to the body frame. The upper arm's orientation is
``Rz(t1) Rx(t2) Ry(t3)`` (METHOD §4). Below the elbow, the hand's orientation relative to
the upper arm is ``Rx(t4) Rz(t5) Ry(t6) Rx(t7)`` (elbow flexion, pronation-supination,
wrist flexion, wrist deviation).

*Markers*: ``elbow_<side>`` sits on the upper arm just above the elbow, aligned with the
upper-arm frame; ``wrist_<side>`` sits on the back of the hand at the wrist centre. The
wrist marker is mounted with a misalignment ``R_E,MISS`` relative to the elbow marker:
its orientation relative to the elbow marker is ``R_E,MISS * Rx(t4) Rz(t5) Ry(t6) Rx(t7)``,
so that ``R_E,MISS^-1 * R_W^E`` (METHOD §2) recovers the anatomical rotation exactly.

*Robot side*: body axes map to Baxter's base axes by :data:`BODY_TO_BASE` (forward -> +x,
left -> +y, up -> +z). The hand frame maps to the gripper frame by :data:`HAND_TO_GRIPPER`
(the gripper's z, its approach axis, is the hand's -z: fingers point where the limb does).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

SIDES: tuple[str, ...] = ("left", "right")

#: Rotation taking body-frame vectors to robot-base vectors (3, 3).
BODY_TO_BASE: FloatArray = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
#: Quaternion [x, y, z, w] of :data:`BODY_TO_BASE` (Rz(-90 deg)).
BODY_TO_BASE_QUAT: tuple[float, float, float, float] = (0.0, 0.0, -np.sqrt(0.5), np.sqrt(0.5))
#: Rotation from the hand frame to the gripper frame, Rx(180 deg), as a quaternion.
HAND_TO_GRIPPER_QUAT: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def elbow_object(side: str) -> str:
    return f"elbow_{side}"


def wrist_object(side: str) -> str:
    return f"wrist_{side}"
