"""A described robot's kinematic and collision model, from the URDF of an installed package.

The files are located through the installed distribution's file list (never a fixed
path), so any install works: the PyPI wheel of ``example-robot-data`` puts them under
``cmeel.prefix/share/example-robot-data/robots/<robot>_description``. The description
(:class:`~hal.sim.robot_description.SimRobotDescription`) adds what the URDF does not say:
the base pose, narrower limits, and a frame ``<arm>_gripper`` where its gripper frame has
another name.
"""

from __future__ import annotations

import importlib.metadata
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from hal.exceptions import HalError
from hal.robot import RobotModelFiles
from hal.sim.robot_description import LimitsSpec, ModelSpec, SimRobotDescription


@dataclass(frozen=True)
class ModelFiles:
    """Where a robot's description lives on this machine."""

    urdf: Path
    srdf: Path
    package_dirs: tuple[str, ...]


@lru_cache(maxsize=8)
def locate(spec: ModelSpec) -> ModelFiles:
    """Find the URDF and SRDF of ``spec`` in the installed distribution's file list.

    Raises:
        HalError: the distribution is not installed or does not ship the files.
    """
    try:
        dist = importlib.metadata.distribution(spec.distribution)
    except importlib.metadata.PackageNotFoundError as err:
        raise HalError(
            f"the simulated robot needs the {spec.distribution!r} package; "
            f"install it with: pip install {spec.distribution}"
        ) from err
    urdf = srdf = None
    for entry in dist.files or ():
        text = str(entry).replace("\\", "/")
        if text.endswith(spec.urdf):
            urdf = Path(str(dist.locate_file(entry)))
        elif text.endswith(spec.srdf):
            srdf = Path(str(dist.locate_file(entry)))
    if urdf is None or srdf is None or not urdf.is_file():
        raise HalError(
            f"the installed {spec.distribution!r} does not ship {spec.urdf} and {spec.srdf}"
        )
    # package://example-robot-data/robots/... resolves against the folder holding
    # "example-robot-data" (.../share): <share>/example-robot-data/robots/<x>/urdf/<f>
    share = urdf.parents[3].parent
    return ModelFiles(urdf=urdf, srdf=srdf, package_dirs=(str(share), str(urdf.parents[3])))


_MESH_URI = re.compile(r'filename="(package://[^"]+)"')


@lru_cache(maxsize=8)
def model_files(spec: ModelSpec) -> RobotModelFiles:
    """The URDF for viewers, with the mesh files its ``package://`` URIs name.

    Raises:
        HalError: a mesh the URDF names is not installed.
    """
    files = locate(spec)
    text = files.urdf.read_text()
    share = Path(files.package_dirs[0])
    assets = {}
    for uri in sorted(set(_MESH_URI.findall(text))):
        path = share / uri.removeprefix("package://")
        if not path.is_file():
            raise HalError(f"{files.urdf}: mesh {uri} is not installed (looked for {path})")
        assets[uri] = path
    return RobotModelFiles(text, assets, (str(share),))


def base_placement(description: SimRobotDescription) -> pin.SE3:
    """The root link's pose in the world frame (the description's ``base``)."""
    base = description.base
    rotation = Rotation.from_euler("xyz", base.rpy_deg, degrees=True).as_matrix()
    return pin.SE3(rotation, np.array(base.position, dtype=float))


_MODELS: dict[str, pin.Model] = {}


def load_model(description: SimRobotDescription) -> pin.Model:
    """The robot's kinematic model (one per description and process: do not modify it).

    The URDF's model with the base pose applied, the description's limits and a frame
    ``<arm>_gripper`` at each gripper frame of another name.

    Raises:
        HalError: a joint or frame the description names is not in the URDF, or its
            limits widen the URDF's.
    """
    key = description.key
    model = _MODELS.get(key)
    if model is None:
        model = _MODELS[key] = _build_model(description)
    return model


def _build_model(description: SimRobotDescription) -> pin.Model:
    files = locate(description.model)
    model = pin.buildModelFromUrdf(str(files.urdf))
    base = base_placement(description)
    if not base.isIdentity():
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = base * model.jointPlacements[j]
        for frame in model.frames:
            if frame.parentJoint == 0 and frame.name != "universe":
                frame.placement = base * frame.placement
    where = f"robot {description.name!r}"
    for arm, spec in description.arms.items():
        for joint in spec.joints:
            if not model.existJointName(joint):
                raise HalError(f"{where}: arm {arm}: no joint {joint!r} in {files.urdf.name}")
        _narrow(model, where, arm, [model.getJointId(j) for j in spec.joints], spec.limits)
        if spec.gripper is None:
            continue
        gripper = spec.gripper
        for joint in gripper.finger_joints:
            if not model.existJointName(joint):
                raise HalError(f"{where}: arm {arm}: no finger joint {joint!r}")
        if not model.existFrame(gripper.frame):
            raise HalError(f"{where}: arm {arm}: no gripper frame {gripper.frame!r}")
        name = f"{arm}_gripper"
        if gripper.frame != name:
            if model.existFrame(name):
                raise HalError(f"{where}: arm {arm}: the URDF has a frame {name!r} already")
            parent_id = model.getFrameId(gripper.frame)
            parent = model.frames[parent_id]
            model.addFrame(
                pin.Frame(name, parent.parentJoint, parent_id, parent.placement, pin.OP_FRAME)
            )
    return model


def _narrow(model: pin.Model, where: str, arm: str, joints: list[int], limits: LimitsSpec) -> None:
    """Put the description's narrower ``limits`` of an arm's ``joints`` into ``model``."""
    idx_q = np.array([model.joints[j].idx_q for j in joints])
    idx_v = np.array([model.joints[j].idx_v for j in joints])
    for what, values, attribute, idx, wider in (
        ("lower", limits.lower, "lowerPositionLimit", idx_q, np.less),
        ("upper", limits.upper, "upperPositionLimit", idx_q, np.greater),
        ("velocity", limits.velocity, "velocityLimit", idx_v, np.greater),
    ):
        if values is None:
            continue
        vector = np.array(getattr(model, attribute), dtype=float)
        new = np.array(values, dtype=float)
        if np.any(wider(new, vector[idx])):
            raise HalError(
                f"{where}: arm {arm}: limits.{what} {new.tolist()} widen the URDF's "
                f"{vector[idx].tolist()}"
            )
        vector[idx] = new
        setattr(model, attribute, vector)
    if np.any(model.lowerPositionLimit[idx_q] >= model.upperPositionLimit[idx_q]):
        raise HalError(f"{where}: arm {arm}: a lower joint limit is not below its upper one")


def collision_model(description: SimRobotDescription, model: pin.Model) -> pin.GeometryModel:
    """The robot's collision geometry with every pair but the SRDF's disabled ones
    (adjacent links, pairs that never touch); a fresh object each call (the caller adds
    the world's geometry)."""
    files = locate(description.model)
    geom = pin.buildGeomFromUrdf(
        model, str(files.urdf), pin.GeometryType.COLLISION, package_dirs=list(files.package_dirs)
    )
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, str(files.srdf))
    return geom


def static_joint_ids(description: SimRobotDescription, model: pin.Model) -> frozenset[int]:
    """Joint ids whose geometry never moves: the world (0) and the description's
    ``collision.static_joints``.

    Raises:
        HalError: a static joint is not in the model.
    """
    ids = {0}
    for joint in description.collision.static_joints:
        if not model.existJointName(joint):
            raise HalError(f"robot {description.name!r}: collision.static_joints: no {joint!r}")
        ids.add(model.getJointId(joint))
    return frozenset(ids)
