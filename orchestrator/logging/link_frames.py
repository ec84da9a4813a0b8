"""The robot's link transforms, parent-relative, as one ``foxglove.FrameTransforms`` message.

Links fixed to their parent need not be sent at every update: :meth:`LinkFrames.message`
sends all of them or only the moving ones (the logger sends all once a second).

Foxglove animates a URDF from a transform tree: each link relative to its parent link.
Computing 57 relative poses one by one costs about 1.5 ms; this module does it batched in
numpy (one ``einsum`` for the rotations, a vectorised matrix-to-quaternion) and formats the
whole message with one precompiled ``%`` string. With a Pinocchio-backed robot (the
simulator's ``model``/``data``) the link poses come from Pinocchio: when the robot exposes
its configuration ``q``, a sample is a copy of it and the formatter runs the forward
kinematics on its own data (in the log's writer process, off the control thread), so
``/tf`` is that of ``robot.q``; otherwise the joint placements are read from the robot's
data.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hal.robot import Robot
from orchestrator.logging.messages import FloatArray, stamp

_ONE = (
    '{"timestamp":{"sec":%%d,"nsec":%%d},"parent_frame_id":"%s","child_frame_id":"%s",'
    '"translation":{"x":%%.6f,"y":%%.6f,"z":%%.6f},'
    '"rotation":{"x":%%.7f,"y":%%.7f,"z":%%.7f,"w":%%.7f}}'
)

#: stands for the timestamp in the templates (the same in every transform of a message)
_STAMP_MARK = "\x00"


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
        self._pin = self._pinocchio_ids(robot)
        pairs = list(zip(self.parent_names, self.names))
        self._all = np.array([p != c for p, c in pairs])
        self._moving = self._all & self._moving_links()
        self._fmt_all = self._format(pairs, self._all)
        self._fmt_moving = self._format(pairs, self._moving)
        self._fmt_data: Any = None  # the formatter's own Pinocchio data (see _joint_plan)
        self._fast = self._joint_plan(pairs)

    @staticmethod
    def _format(pairs: list[tuple[str, str]], mask: np.ndarray) -> str:
        items = [_ONE % pc for pc, keep in zip(pairs, mask.tolist()) if keep]
        return '{"transforms":[' + ",".join(items) + "]}"

    def _joint_plan(self, pairs: list[tuple[str, str]]) -> tuple[Any, ...] | None:
        """What :meth:`message` needs to build ``/tf`` from Pinocchio's joint placements.

        A link on the same joint as its parent link is fixed to it: its transform is a
        constant, formatted once into the message templates. A moving link sits one joint
        below its parent link, so its transform is ``F_p^-1 liMi[j] F_c`` (``F``: the links'
        constant placements on their joints, ``liMi[j]``: the joint's placement in its
        parent joint, from the forward kinematics of the sampled ``q``, or the robot's own
        data when it has no ``q``). None (use
        the link poses) without Pinocchio or when a moving link is not one joint below its
        parent.
        """
        if self._pin is None:
            return None
        model, data, ids = self._pin
        frames = [model.frames[i] for i in ids]
        F = np.array([f.placement.homogeneous for f in frames])
        joint = [f.parentJoint for f in frames]
        moving = np.flatnonzero(self._moving).tolist()
        parent = self.parent_index.tolist()
        if any(parent[c] < 0 or model.parents[joint[c]] != joint[parent[c]] for c in moving):
            return None
        fixed = np.flatnonzero(self._all & ~self._moving)
        rel = np.linalg.inv(F[self.parent_index[fixed]]) @ F[fixed]
        fixed_rows = np.hstack([rel[:, :3, 3], quats_from_matrices(rel[:, :3, :3])]).tolist()
        baked = dict(zip(fixed.tolist(), fixed_rows))
        items_all: list[str | int] = []  # a fixed link's text, or a moving link's number
        item_fmts: list[str] = []  # a moving link's format (7 numbers)
        for i, ((p, c), keep) in enumerate(zip(pairs, self._all.tolist())):
            if not keep:
                continue
            one = _ONE % (p.replace("%", "%%"), c.replace("%", "%%"))
            one = one.replace('{"sec":%d,"nsec":%d}', _STAMP_MARK)
            if i in baked:
                items_all.append(one % tuple(baked[i]))
            else:
                items_all.append(len(item_fmts))
                item_fmts.append(one)
        self._texts = [""] * len(item_fmts)
        self._last_q: list[float] | None = None
        q = getattr(self.robot, "q", None)
        # the joints' values, when the robot exposes the configuration its data was computed
        # for: a link whose joint has not moved keeps its text
        idx_q = (
            np.array([model.joints[joint[c]].idx_q for c in moving])
            if isinstance(q, np.ndarray)
            and q.shape == (model.nq,)
            and all(model.joints[joint[c]].nq == 1 for c in moving)
            else None
        )
        parents_inv = np.linalg.inv(F[[parent[c] for c in moving]])
        joints = [joint[c] for c in moving]
        # with the configuration at hand, a sample is just that vector: whoever formats
        # the message (the log's writer process) runs the forward kinematics on its own data
        self._fmt_data = model.createData() if idx_q is not None else None
        import pinocchio as pin  # importable: _pinocchio_ids found it

        self._forward_kinematics = pin.forwardKinematics
        return (data, joints, parents_inv, F[moving], items_all, item_fmts, idx_q)

    def _moving_links(self) -> np.ndarray:
        """Links whose transform in their parent can change (a joint between them).

        Without Pinocchio every link counts as moving.
        """
        if self._pin is None:
            return np.ones(len(self.names), dtype=bool)
        model, _, ids = self._pin
        joint = [model.frames[i].parentJoint for i in ids]
        return np.array(
            [p < 0 or joint[p] != joint[i] for i, p in enumerate(self.parent_index.tolist())]
        )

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

    def poses(self, which: np.ndarray | None = None) -> FloatArray:
        """(n, 4, 4) link poses in the base frame, for the link indices ``which``
        (default: all, in :attr:`names` order)."""
        idx = np.arange(len(self.names)) if which is None else which
        if self._pin is not None:
            import pinocchio as pin

            model, data, ids = self._pin
            pin.updateFramePlacements(model, data)
            oMf = data.oMf
            return np.array([oMf[ids[i]].np for i in idx.tolist()])
        links = self.robot.link_transforms()
        return np.array([links[self.names[i]] for i in idx.tolist()])

    def relative(self, mask: np.ndarray | None = None) -> tuple[FloatArray, FloatArray]:
        """((m, 3) translations, (m, 4) quaternions) of the links selected by ``mask``
        (default: all) in their parents."""
        child = np.flatnonzero(self._all if mask is None else mask)
        parent = self.parent_index[child]
        has_parent = parent >= 0
        need = np.unique(np.concatenate([child, parent[has_parent]]))
        T_need = self.poses(need)
        pos = {int(k): n for n, k in enumerate(need.tolist())}
        T = T_need[[pos[int(c)] for c in child.tolist()]]
        P = np.tile(np.eye(4), (len(child), 1, 1))
        if has_parent.any():
            P[has_parent] = T_need[[pos[int(k)] for k in parent[has_parent].tolist()]]
        Rp, Rc = P[:, :3, :3], T[:, :3, :3]
        R = np.einsum("nji,njk->nik", Rp, Rc)
        p = np.einsum("nji,nj->ni", Rp, T[:, :3, 3] - P[:, :3, 3])
        return p, quats_from_matrices(R)

    def _joint_sample(self) -> tuple[Any, Any]:
        """``("q", the configuration)`` when the robot exposes it (the formatter computes
        the placements), else :meth:`_placements` from the robot's own data."""
        if self._fmt_data is not None:
            return ("q", np.array(self.robot.q))  # type: ignore[attr-defined]
        return self._placements(None, self._fast[0])  # type: ignore[index]

    def _placements(self, q: FloatArray | None, data: Any) -> tuple[list[int], FloatArray | None]:
        """The moving links whose joint value changed since the last sample, and their
        joints' placements ``liMi`` ((k, 4, 4), None when none changed), from ``data``
        (after the forward kinematics of ``q``, when given)."""
        _, joints, _, _, _, _, idx_q = self._fast  # type: ignore[misc]
        values = None if q is None or idx_q is None else q[idx_q].tolist()
        last = self._last_q
        if values is None or last is None:
            changed = list(range(len(joints)))
        else:  # 0.0 == -0.0, but their sines print differently: the sign decides then
            changed = [
                n
                for n, (a, b) in enumerate(zip(values, last))
                if a != b or (a == 0.0 and math.copysign(1.0, a) != math.copysign(1.0, b))
            ]
        self._last_q = values
        if not changed:
            return changed, None
        if q is not None:
            self._forward_kinematics(self._pin[0], data, q)  # type: ignore[index]
        liMi = data.liMi
        return changed, np.array([liMi[joints[n]].homogeneous for n in changed])

    def _joint_format(
        self, ns: int, everything: bool, changed: list[int], L: FloatArray | None
    ) -> bytes:
        """:meth:`format` from the joint placements (see :meth:`_joint_plan`); only the
        links whose joint value changed since the last message are computed again."""
        _, _, parents_inv, placements, items_all, item_fmts, _ = self._fast  # type: ignore[misc]
        if changed and L is not None:
            rel = parents_inv[changed] @ L @ placements[changed]
            rows = np.hstack([rel[:, :3, 3], quats_from_matrices(rel[:, :3, :3])]).tolist()
            texts = self._texts
            for n, row in zip(changed, rows):
                texts[n] = item_fmts[n] % tuple(row)
        if everything:
            texts = self._texts
            body = ",".join([t if isinstance(t, str) else texts[t] for t in items_all])
        else:
            body = ",".join(self._texts)
        sec, nsec = stamp(ns)
        text = '{"transforms":[' + body + "]}"
        return text.replace(_STAMP_MARK, f'{{"sec":{sec},"nsec":{nsec}}}').encode()

    @property
    def n_moving(self) -> int:
        """How many links move relative to their parent."""
        return int(self._moving.sum())

    def sample(self, everything: bool = True) -> tuple[Any, Any]:
        """The numbers :meth:`format` needs (read from the robot now): with Pinocchio the
        configuration (or, without one, the changed joints and their placements),
        otherwise the links' relative poses. A process writing the log elsewhere formats
        them with its copy of this object."""
        if self._fast is not None:
            return self._joint_sample()
        return self.relative(self._all if everything else self._moving)

    def format(self, ns: int, everything: bool, sample: tuple[Any, Any]) -> bytes:
        """The message of a :meth:`sample` taken with the same ``everything``."""
        if self._fast is not None:
            if isinstance(sample[0], str):  # ("q", configuration)
                sample = self._placements(np.asarray(sample[1], dtype=float), self._fmt_data)
            return self._joint_format(ns, everything, *sample)
        p, q = sample
        sec, nsec = stamp(ns)
        rows = np.hstack([np.tile([sec, nsec], (len(p), 1)), p, q])
        fmt = self._fmt_all if everything else self._fmt_moving
        return (fmt % tuple(rows.ravel().tolist())).encode()

    def message(self, ns: int, everything: bool = True) -> bytes:
        """``foxglove.FrameTransforms`` JSON at time ``ns``: every link, or (``everything``
        False) only the links that can move relative to their parent."""
        return self.format(ns, everything, self.sample(everything))
