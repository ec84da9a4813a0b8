"""The robot's link transforms, parent-relative, as one ``foxglove.FrameTransforms`` message.

Foxglove animates a URDF from a transform tree: each link relative to its parent link.
Computing 57 relative poses one by one costs about 1.5 ms; this module does it batched in
numpy (one ``einsum`` for the rotations, a vectorised matrix-to-quaternion) and formats the
whole message with one precompiled ``%`` string. With a Pinocchio-backed robot (the
simulator's ``model``/``data``) the link poses are read straight from Pinocchio.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hal.robot import Robot
from orchestrator.logging.messages import FloatArray, stamp

_ONE = (
    '{"timestamp":{"sec":%%d,"nsec":%%d},"parent_frame_id":"%s","child_frame_id":"%s",'
    '"translation":{"x":%%.6f,"y":%%.6f,"z":%%.6f},'
    '"rotation":{"x":%%.7f,"y":%%.7f,"z":%%.7f,"w":%%.7f}}'
)


def quats_from_matrices(R: FloatArray) -> FloatArray:
    """(n, 4) unit quaternions ``[x, y, z, w]`` of (n, 3, 3) rotations."""
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    w = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + m00 + m11 + m22))
    x = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + m00 - m11 - m22))
    y = 0.5 * np.sqrt(np.maximum(0.0, 1.0 - m00 + m11 - m22))
    z = 0.5 * np.sqrt(np.maximum(0.0, 1.0 - m00 - m11 + m22))
    x = np.copysign(x, R[:, 2, 1] - R[:, 1, 2])
    y = np.copysign(y, R[:, 0, 2] - R[:, 2, 0])
    z = np.copysign(z, R[:, 1, 0] - R[:, 0, 1])
    q = np.stack([x, y, z, w], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class LinkFrames:
    """Builds the ``/tf`` message of a robot's links.

    Args:
        robot: the robot; ``link_transforms()`` gives the link poses, ``parent_links()``
            (when present) the tree; links without a known parent hang from ``base``.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        first = robot.link_transforms()
        self.names = list(first)
        parents_of = getattr(robot, "parent_links", None)
        parents: dict[str, str] = dict(parents_of()) if parents_of is not None else {}
        index = {n: i for i, n in enumerate(self.names)}
        self.parent_index = np.array([index.get(parents.get(n, ""), -1) for n in self.names])
        self.parent_names = [
            self.names[i] if i >= 0 else "base" for i in self.parent_index.tolist()
        ]
        items = [_ONE % (p, c) for p, c in zip(self.parent_names, self.names) if p != c]
        self._keep = np.array([p != c for p, c in zip(self.parent_names, self.names)])
        self._fmt = '{"transforms":[' + ",".join(items) + "]}"
        self._pin = self._pinocchio_ids(robot)

    @staticmethod
    def _pinocchio_ids(robot: Robot) -> tuple[Any, Any, list[int]] | None:
        model, data = getattr(robot, "model", None), getattr(robot, "data", None)
        if model is None or data is None:
            return None
        try:
            import pinocchio as pin

            ids = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
        except (ImportError, AttributeError):
            return None
        return (model, data, ids)

    def poses(self) -> FloatArray:
        """(n, 4, 4) link poses in the base frame, in :attr:`names` order."""
        if self._pin is not None:
            import pinocchio as pin

            model, data, ids = self._pin
            pin.updateFramePlacements(model, data)
            oMf = data.oMf
            return np.array([oMf[i].np for i in ids])
        links = self.robot.link_transforms()
        return np.array([links[n] for n in self.names])

    def relative(self) -> tuple[FloatArray, FloatArray]:
        """((n, 3) translations, (n, 4) quaternions) of each link in its parent."""
        T = self.poses()
        P = np.where(self.parent_index[:, None, None] >= 0, T[self.parent_index], np.eye(4))
        Rp, Rc = P[:, :3, :3], T[:, :3, :3]
        R = np.einsum("nji,njk->nik", Rp, Rc)
        p = np.einsum("nji,nj->ni", Rp, T[:, :3, 3] - P[:, :3, 3])
        return p, quats_from_matrices(R)

    def message(self, ns: int) -> bytes:
        """``foxglove.FrameTransforms`` JSON of every link at time ``ns``."""
        p, q = self.relative()
        sec, nsec = stamp(ns)
        n = int(self._keep.sum())
        rows = np.hstack([np.tile([sec, nsec], (n, 1)), p[self._keep], q[self._keep]])
        return (self._fmt % tuple(rows.ravel().tolist())).encode()
