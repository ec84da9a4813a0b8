"""The robot's links, each in its parent link, as ``foxglove.FrameTransforms`` messages.

Foxglove animates a URDF from a transform tree: each link relative to its parent link.
The robot says what its tree is (:meth:`hal.robot.Robot.link_tree`: the links, their
parents, the transforms of the links fixed in their parent) and where its moving links are
at a configuration (:meth:`hal.robot.Robot.moving_link_transforms`), so a message needs
only a snapshot's ``configuration``. The links fixed in their parent go once on
``/tf_static`` (:meth:`LinkFrames.static_message`), the moving ones on ``/tf``
(:meth:`LinkFrames.message`); a moving link's text is formatted again only when its
transform changed (bit for bit) since the last message, so an arm holding still costs
nothing.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from hal.pose import to_pose7_s
from hal.robot import LinkTree
from hal.snapshot import FloatArray
from orchestrator.logging.messages import stamp

_ONE = (
    '{"timestamp":\x00,"parent_frame_id":%s,"child_frame_id":%s,'
    '"translation":{"x":%%.6f,"y":%%.6f,"z":%%.6f},'
    '"rotation":{"x":%%.7f,"y":%%.7f,"z":%%.7f,"w":%%.7f}}'
)
#: stands for the timestamp in the texts (the same in every transform of a message)
_STAMP_MARK = "\x00"


def _json_name(name: str) -> str:
    return json.dumps(name).replace("%", "%%")


class LinkFrames:
    """Builds the ``/tf`` messages of a robot.

    Args:
        tree: the robot's links (:meth:`hal.robot.Robot.link_tree`).
        moving_transforms: (m, 4, 4) transform of each of ``tree.moving`` in its parent at
            a configuration (:meth:`hal.robot.Robot.moving_link_transforms`).

    A link that is its own parent is left out; so is one neither fixed nor moving.
    """

    def __init__(
        self, tree: LinkTree, moving_transforms: Callable[[FloatArray], FloatArray]
    ) -> None:
        self._transforms = moving_transforms
        moving_row = {name: i for i, name in enumerate(tree.moving)}
        fixed_names = [n for n, p in zip(tree.names, tree.parents) if p != n and n in tree.fixed]
        parent_of = dict(zip(tree.names, tree.parents))
        baked = {  # a fixed link's text, formatted once
            name: self._template(parent_of[name], name)
            % to_pose7_s(np.asarray(tree.fixed[name], dtype=float))
            for name in fixed_names
        }
        fixed: list[str] = []  # the fixed links' texts
        formats: list[str] = []  # each moving link's template (7 numbers)
        rows: list[int] = []  # each moving link's row in ``moving_transforms``
        for name, parent in zip(tree.names, tree.parents):
            if parent == name:
                continue
            if name in baked:
                fixed.append(baked[name])
            elif name in moving_row:
                formats.append(self._template(parent, name))
                rows.append(moving_row[name])
        self._fixed = fixed
        self._formats = formats
        self._rows = np.array(rows, dtype=int)
        self._texts = [""] * len(formats)
        self._last: NDArray[np.uint64] | None = None  # (m, 16) bits of the last transforms

    @staticmethod
    def _template(parent: str, child: str) -> str:
        return _ONE % (_json_name(parent), _json_name(child))

    @property
    def n_moving(self) -> int:
        """How many links move in their parent (sent in every message)."""
        return len(self._formats)

    @property
    def n_fixed(self) -> int:
        """How many links are fixed in their parent (sent once, on ``/tf_static``)."""
        return len(self._fixed)

    def static_message(self, ns: int) -> bytes:
        """``foxglove.FrameTransforms`` JSON at time ``ns`` of the links fixed in their
        parent."""
        return self._finish(ns, ",".join(self._fixed))

    def message(self, ns: int, configuration: FloatArray) -> bytes:
        """``foxglove.FrameTransforms`` JSON at time ``ns`` of the moving links, the robot
        at ``configuration`` (a :attr:`hal.snapshot.Snapshot.configuration`)."""
        texts = self._texts
        if len(self._rows):
            T = self._transforms(configuration)[self._rows]
            bits = np.ascontiguousarray(T).reshape(len(T), 16).view(np.uint64)
            last = self._last
            changed = (
                np.arange(len(T)) if last is None else np.flatnonzero((bits != last).any(axis=1))
            )
            self._last = bits.copy()
            formats = self._formats
            for n in changed.tolist():
                texts[n] = formats[n] % to_pose7_s(T[n])
        return self._finish(ns, ",".join(texts))

    @staticmethod
    def _finish(ns: int, body: str) -> bytes:
        sec, nsec = stamp(ns)
        text = '{"transforms":[' + body + "]}"
        return text.replace(_STAMP_MARK, f'{{"sec":{sec},"nsec":{nsec}}}').encode()
