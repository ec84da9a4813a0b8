"""A 7-DoF human arm: shoulder (3), elbow (1), pronation (1), wrist (2), with markers.

Conventions in :mod:`hal.teleop.body_frame`. All arrays are in the body frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HumanArm:
    """One arm of the simulated operator.

    Attributes:
        side: "left" or "right".
        shoulder: (3,) shoulder centre in the body frame, m.
        upper: shoulder-to-elbow length, m.
        forearm: elbow-to-wrist length, m.
        elbow_marker_offset: the elbow object sits this far above the elbow, m.
        misalignment: (3,) rotation vector of ``R_E,MISS`` (rad), the wrist marker's
            mounting error relative to the elbow marker.
    """

    side: str
    shoulder: FloatArray
    upper: float = 0.30
    forearm: float = 0.27
    elbow_marker_offset: float = 0.05
    misalignment: FloatArray = field(default_factory=lambda: np.zeros(3))

    @property
    def length(self) -> float:
        """``H_arm``: shoulder to wrist at full stretch, m."""
        return self.upper + self.forearm

    @property
    def misalignment_rotation(self) -> Rotation:
        return Rotation.from_rotvec(self.misalignment)

    def forward(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Marker poses for joint angles ``q`` (T, 7) rad.

        Returns ``(elbow, wrist)``, each (T, 7) ``[x, y, z, qx, qy, qz, qw]`` in the body
        frame.
        """
        q = np.atleast_2d(q)
        r_upper = Rotation.from_euler("ZXY", q[:, :3])
        r_rel = Rotation.from_euler("XZY", q[:, 3:6]) * Rotation.from_euler("X", q[:, 6:7])
        down = np.array([0.0, 0.0, -1.0])
        elbow = self.shoulder + r_upper.apply(down * self.upper)
        fore = (r_upper * Rotation.from_euler("X", q[:, 3:4])).apply(down * self.forearm)
        return self._markers(
            r_upper, elbow, elbow + fore, r_upper * self.misalignment_rotation * r_rel
        )

    def _markers(
        self, r_upper: Rotation, elbow: FloatArray, wrist: FloatArray, r_wrist: Rotation
    ) -> tuple[FloatArray, FloatArray]:
        u = (elbow - self.shoulder) / self.upper
        e_marker = elbow - u * self.elbow_marker_offset
        return (
            np.hstack([e_marker, r_upper.as_quat()]),
            np.hstack([wrist, r_wrist.as_quat()]),
        )

    def inverse(
        self, wrist: FloatArray, hand: Rotation, swivel: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Marker poses that put the wrist at ``wrist`` (T, 3) with hand orientation
        ``hand`` (T rotations), the elbow turned by ``swivel`` (T,) rad about the
        shoulder-wrist line (0: elbow lowest). Returns ``(elbow, wrist)`` as in
        :meth:`forward`. Targets beyond reach are pulled in to 99.5 % of the arm length.
        """
        lu, lf = self.upper, self.forearm
        v = wrist - self.shoulder
        d = np.linalg.norm(v, axis=1)
        n = v / d[:, None]
        d = np.clip(d, abs(lu - lf) + 1e-3, 0.995 * (lu + lf))
        wrist = self.shoulder + n * d[:, None]
        a = (lu**2 - lf**2 + d**2) / (2.0 * d)
        r = np.sqrt(np.maximum(lu**2 - a**2, 0.0))
        down = np.array([0.0, 0.0, -1.0])
        b1 = down - (n @ down)[:, None] * n
        b1 /= np.linalg.norm(b1, axis=1)[:, None]
        b2 = np.cross(n, b1)
        elbow = (
            self.shoulder
            + a[:, None] * n
            + r[:, None] * (np.cos(swivel)[:, None] * b1 + np.sin(swivel)[:, None] * b2)
        )
        u = (elbow - self.shoulder) / lu
        f = (wrist - elbow) / lf
        y = f - np.sum(f * u, axis=1)[:, None] * u
        y /= np.linalg.norm(y, axis=1)[:, None]
        z = -u
        x = np.cross(y, z)
        r_upper = Rotation.from_matrix(np.stack([x, y, z], axis=2))
        r_rel = r_upper.inv() * hand
        return self._markers(r_upper, elbow, wrist, r_upper * self.misalignment_rotation * r_rel)
