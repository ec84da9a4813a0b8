"""The link tree of a Pinocchio model: body frames, their parents, fixed and moving links.

What a robot backend on Pinocchio answers for ``/tf`` (:meth:`hal.robot.Robot.link_tree`,
:meth:`~hal.robot.Robot.moving_link_transforms`) and for goals' frames.
"""

from __future__ import annotations

from functools import lru_cache
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from hal.robot import LinkTree


@lru_cache(maxsize=8)
def frame_names(model: pin.Model, grippers: tuple[str, ...]) -> tuple[str, ...]:
    """The frames goals may name: each of the ``grippers`` frames and every link."""
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    return tuple(sorted({*grippers, *links}))


@lru_cache(maxsize=4)
def body_parents(model: pin.Model) -> tuple[tuple[int, int], ...]:
    """(frame id, parent body frame id or -1) of every body frame."""
    out = []
    for fid, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY:
            continue
        parent = frame.parentFrame
        while parent > 0 and model.frames[parent].type != pin.FrameType.BODY:
            parent = model.frames[parent].parentFrame
        out.append((fid, parent if parent > 0 else -1))
    return tuple(out)


@lru_cache(maxsize=4)
def moving_ids(model: pin.Model) -> tuple[list[int], list[int]]:
    """Frame ids of (parent, child) of every link a joint moves in its parent."""
    parents, children = [], []
    for fid, parent in body_parents(model):
        if parent >= 0 and model.frames[fid].parentJoint != model.frames[parent].parentJoint:
            parents.append(parent)
            children.append(fid)
    return parents, children


@lru_cache(maxsize=4)
def link_tree(model: pin.Model) -> LinkTree:
    names, parents, fixed = [], [], {}
    _, moving_children = moving_ids(model)
    moving = set(moving_children)
    for fid, parent in body_parents(model):
        frame = model.frames[fid]
        names.append(frame.name)
        parents.append(model.frames[parent].name if parent >= 0 else "base")
        if fid in moving:
            continue
        placement = frame.placement.homogeneous
        if parent >= 0:
            rel = np.linalg.inv(model.frames[parent].placement.homogeneous) @ placement
        else:
            rel = placement
        rel.flags.writeable = False
        fixed[frame.name] = rel
    return LinkTree(
        tuple(names),
        tuple(parents),
        MappingProxyType(fixed),
        tuple(model.frames[i].name for i in moving_children),
    )
