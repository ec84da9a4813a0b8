"""Mesh files of scene objects: loaded with coal, their bounding boxes."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from hal.exceptions import HalError


class MeshError(HalError):
    """A mesh file that is missing or cannot be read."""


def load_mesh(path: Path, scale: tuple[float, float, float]) -> Any:
    """The coal mesh of a mesh file (STL, OBJ, DAE), scaled, with its local bounding box.

    Raises:
        MeshError: the file is missing or unreadable.
    """
    import coal

    if not path.is_file():
        raise MeshError(f"mesh file not found: {path}")
    try:
        mesh = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=float))
    except Exception as err:  # coal raises plain exceptions for unreadable files
        raise MeshError(f"cannot read the mesh {path}: {err}") from err
    mesh.computeLocalAABB()
    return mesh


@lru_cache(maxsize=64)
def mesh_half_extents(path: Path, scale: tuple[float, float, float]) -> tuple[float, float, float]:
    """Half sizes (m) of a mesh's bounding box about its origin's axes: the largest
    distance from the origin along each axis (a mesh need not be centred)."""
    box = load_mesh(path, scale).aabb_local
    lo, hi = np.asarray(box.min_), np.asarray(box.max_)
    half = np.maximum(np.abs(lo), np.abs(hi))
    return (float(half[0]), float(half[1]), float(half[2]))
