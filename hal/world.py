"""The world interface: named objects with poses, shapes and properties.

What a world holds is data (:mod:`hal.scene`): a table, a cup, a coaster, whatever a
task's scene declares. Object behaviour beyond rigid motion (what flows between containers, ...)
comes from world plug-ins, which publish per-object ``properties`` and world-wide
``figures``; the interface itself knows no particular object.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hal.scene import ObjectSpec

FloatArray = NDArray[np.float64]


class World(ABC):
    """Objects with poses in the robot base frame.

    Poses are 4x4 homogeneous transforms, metres. An object held by grippers follows
    them rigidly until every one of them has let go.
    """

    @property
    @abstractmethod
    def object_names(self) -> tuple[str, ...]:
        """Names of the objects in the world, in the scene's order."""

    @abstractmethod
    def pose(self, name: str) -> FloatArray:
        """(4, 4) pose of object ``name``.

        Raises:
            UnknownNameError: no such object (the message lists the objects).
        """

    @abstractmethod
    def spec(self, name: str) -> ObjectSpec:
        """The scene's description of object ``name`` (shape, sizes, graspable, ...)."""

    def dimensions(self, name: str) -> dict[str, float]:
        """Sizes of object ``name`` in m (``radius``, ``height``; a box's ``size_x`` ...)."""
        return self.spec(name).dimensions()

    @abstractmethod
    def held_by(self, name: str) -> tuple[str, ...]:
        """The grippers (by arm name) holding object ``name``; empty when it is free."""

    def properties(self, name: str) -> Mapping[str, float]:
        """What world plug-ins say of object ``name`` (e.g. a container's content)."""
        return {}

    def figures(self) -> Mapping[str, float]:
        """World-wide figures of the world plug-ins (e.g. ``spilled_ml``)."""
        return {}

    def mesh_file(self, name: str) -> Path | None:
        """The mesh file of object ``name`` (None: not a mesh, or the world has no file)."""
        return None

    @abstractmethod
    def attach(self, name: str, gripper: str, gripper_pose: FloatArray) -> None:
        """``gripper`` (whose pose is ``gripper_pose`` (4, 4)) takes hold of ``name``."""

    @abstractmethod
    def release(self, name: str, gripper: str) -> None:
        """``gripper`` lets go of object ``name``."""

    def locate(self, name: str) -> FloatArray:
        """(3,) position of object ``name``'s centre, m."""
        return np.array(self.pose(name)[:3, 3])
