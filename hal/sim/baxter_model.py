"""Baxter's kinematic and collision model, from the URDF in ``example-robot-data``.

The files are located through the installed distribution's file list (never a fixed
path), so any install of ``example-robot-data`` works: the PyPI wheel puts them under
``cmeel.prefix/share/example-robot-data/robots/baxter_description``.
"""

from __future__ import annotations

import importlib.metadata
import logging
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import pinocchio as pin

from hal.exceptions import HalError
from hal.robot import RobotModelFiles

logger = logging.getLogger(__name__)

_URDF_SUFFIX = "baxter_description/urdf/baxter.urdf"
_SRDF_SUFFIX = "baxter_description/srdf/baxter_manipulation.srdf"


@dataclass(frozen=True)
class BaxterFiles:
    """Where the Baxter description lives on this machine."""

    urdf: Path
    srdf: Path
    package_dirs: tuple[str, ...]


@lru_cache(maxsize=1)
def locate_baxter() -> BaxterFiles:
    """Find Baxter's URDF and SRDF in the installed ``example-robot-data`` distribution.

    Raises:
        HalError: the package is not installed or does not ship the Baxter description.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as err:
        raise HalError(
            "the simulated Baxter needs the 'example-robot-data' package; "
            "install it with: pip install example-robot-data"
        ) from err
    urdf = srdf = None
    for entry in dist.files or ():
        text = str(entry).replace("\\", "/")
        if text.endswith(_URDF_SUFFIX):
            urdf = Path(str(dist.locate_file(entry)))
        elif text.endswith(_SRDF_SUFFIX):
            srdf = Path(str(dist.locate_file(entry)))
    if urdf is None or srdf is None or not urdf.is_file():
        raise HalError("the installed 'example-robot-data' does not ship baxter_description")
    # package://example-robot-data/robots/... resolves against the folder holding
    # "example-robot-data" (.../share).
    share = urdf.parents[3].parent
    return BaxterFiles(urdf=urdf, srdf=srdf, package_dirs=(str(share), str(urdf.parents[3])))


_MESH_URI = re.compile(r'filename="(package://[^"]+)"')


@lru_cache(maxsize=1)
def model_files() -> RobotModelFiles:
    """Baxter's URDF for viewers, with the mesh files its ``package://`` URIs name.

    Raises:
        HalError: a mesh the URDF names is not installed.
    """
    files = locate_baxter()
    text = files.urdf.read_text()
    share = Path(files.package_dirs[0])
    assets = {}
    for uri in sorted(set(_MESH_URI.findall(text))):
        path = share / uri.removeprefix("package://")
        if not path.is_file():
            raise HalError(f"{files.urdf}: mesh {uri} is not installed (looked for {path})")
        assets[uri] = path
    return RobotModelFiles(text, assets, (str(share),))


@lru_cache(maxsize=1)
def load_model() -> pin.Model:
    """Baxter's kinematic model (all 19 joints: head pan, two arms, four fingers)."""
    files = locate_baxter()
    return pin.buildModelFromUrdf(str(files.urdf))


def load_collision_model(model: pin.Model) -> pin.GeometryModel:
    """Baxter's collision geometry with every pair but the SRDF's disabled ones.

    A fresh object each call: the caller adds world geometry (the table) and filters pairs.
    """
    files = locate_baxter()
    geom = pin.buildGeomFromUrdf(
        model, str(files.urdf), pin.GeometryType.COLLISION, package_dirs=list(files.package_dirs)
    )
    return geom


def remove_disabled_pairs(model: pin.Model, geom: pin.GeometryModel) -> None:
    """Drop the pairs the SRDF disables (adjacent links, pairs that never touch)."""
    pin.removeCollisionPairs(model, geom, str(locate_baxter().srdf))
