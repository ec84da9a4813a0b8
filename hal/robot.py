"""The robot interface: named arms and grippers, a world, a clock, an event bus.

A robot backend is a plug-in: a :class:`Robot` subclass registered in :data:`ROBOTS`
under its ``robot.type`` (``@ROBOTS.register("sim_baxter")``, or an installed package's
entry point in the group ``baxter_pbd.robots``). It declares its parameters as a pydantic
model (:attr:`Robot.Params`, a :class:`RobotParams`), can say what it has before it is
built (:meth:`Robot.describe`: arms, grippers, frames) and is built from a scene
(:meth:`Robot.from_scene`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from hal.arm import Arm
from hal.events import EventBus
from hal.exceptions import UnknownNameError
from hal.gripper import Gripper
from hal.registry import Registry
from hal.scene import ResolvedScene
from hal.snapshot import Snapshot
from hal.world import World

FloatArray = NDArray[np.float64]

if TYPE_CHECKING:
    from hal.collision_distance import CollisionDistance


class RobotParams(BaseModel):
    """Parameters every robot backend takes (a backend's :attr:`Robot.Params` extends it).

    Task files refuse a boolean for a number here as everywhere
    (:class:`orchestrator.schema.models.TaskFile`).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    rate_hz: float = Field(
        100.0,
        ge=1.0,
        le=1000.0,
        description="control rate in Hz, 1 to 1000 (a step is 1 / rate_hz s of motion; "
        "the log's rates are at most this)",
    )


@dataclass(frozen=True)
class RobotDescription:
    """What a robot has, known before it is built (task files are validated against it).

    Attributes:
        arms: arm names; grippers: the arms that have a gripper;
        frames: named frames goals may start from (``<arm>_gripper`` at least).
    """

    arms: tuple[str, ...]
    grippers: tuple[str, ...]
    frames: tuple[str, ...]


@dataclass(frozen=True)
class RobotModelFiles:
    """The robot's model for viewers (Foxglove's 3-D panel, RViz).

    Attributes:
        urdf: the URDF text; its link names are those of :meth:`Robot.link_tree`.
        assets: every file the URDF names (meshes), by the URI it names it with (e.g.
            ``package://example-robot-data/robots/.../x.DAE``), to the file on this machine.
        package_paths: folders that resolve the ``package://`` URIs (a viewer's package
            path: ``package://NAME/rest`` is ``FOLDER/NAME/rest``).
    """

    urdf: str
    assets: Mapping[str, Path] = field(default_factory=dict)
    package_paths: tuple[str, ...] = ()


@dataclass(frozen=True)
class LinkTree:
    """The robot's links as a tree (for ``/tf``).

    Attributes:
        names: every link; parents: each link's parent link (``"base"`` at the root);
        fixed: (4, 4) transform in its parent of each link that never moves in it;
        moving: the links a joint moves in their parent, in
            :meth:`Robot.moving_link_transforms` order.
    """

    names: tuple[str, ...]
    parents: tuple[str, ...]
    fixed: Mapping[str, FloatArray]
    moving: tuple[str, ...]


class Robot(ABC):
    """A robot stepped by whoever owns the control loop.

    The owner calls :meth:`step` once per control period (``1 / rate_hz`` s); commands
    sent to arms and grippers between two steps take effect at the next step, and the step
    returns the :class:`~hal.snapshot.Snapshot` of the result.
    """

    #: the backend's parameters (a task file's ``robot:`` block, less the framework's keys)
    Params: ClassVar[type[RobotParams]] = RobotParams
    events: EventBus

    # -- the plug-in side ------------------------------------------------------------
    @classmethod
    @abstractmethod
    def describe(cls, params: RobotParams) -> RobotDescription:
        """Arms, grippers and frames of a robot built with ``params`` (cheap: no build)."""

    @classmethod
    @abstractmethod
    def from_scene(cls, params: RobotParams, scene: ResolvedScene) -> Robot:
        """A robot with ``params`` in the world of ``scene``.

        Raises:
            HalError: the scene cannot be set up (an object out of reach, a collision).
        """

    # -- the device ------------------------------------------------------------------
    @property
    @abstractmethod
    def arms(self) -> Mapping[str, Arm]:
        """Arms by name."""

    @property
    @abstractmethod
    def grippers(self) -> Mapping[str, Gripper]:
        """Grippers by the name of the arm they are on."""

    @property
    @abstractmethod
    def world(self) -> World:
        """The world the robot acts in."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Robot time in s since start."""

    @property
    @abstractmethod
    def rate_hz(self) -> float:
        """Control rate in Hz."""

    @abstractmethod
    def step(self) -> Snapshot:
        """Advance one control period: apply commands, move, check safety, update the
        world; returns the new snapshot."""

    @abstractmethod
    def snapshot(self) -> Snapshot:
        """The snapshot after the last step (or of the start)."""

    @property
    @abstractmethod
    def frames(self) -> tuple[str, ...]:
        """Named frames goals may start from (see :class:`RobotDescription`)."""

    @abstractmethod
    def frame_pose(self, name: str, snapshot: Snapshot | None = None) -> FloatArray:
        """(4, 4) pose of frame ``name`` in the base frame (at ``snapshot``, default now).

        Raises:
            UnknownNameError: no such frame (the message lists them).
        """

    @abstractmethod
    def link_tree(self) -> LinkTree:
        """The link tree for ``/tf``."""

    @abstractmethod
    def moving_link_transforms(self, configuration: FloatArray) -> FloatArray:
        """(m, 4, 4) transform of each of :attr:`LinkTree.moving` in its parent link at
        ``configuration`` (a :attr:`Snapshot.configuration`)."""

    def model_files(self) -> RobotModelFiles | None:
        """The robot's URDF and meshes for viewers (None: the backend has none)."""
        return None

    def collision_distance(self) -> CollisionDistance | None:
        """Distances of the arms to the scene, each other and themselves, and safe steps
        (:mod:`hal.collision_distance`); None: the backend offers none."""
        return None

    # -- helpers shared by every backend ---------------------------------------------
    @property
    def dt(self) -> float:
        """Control period in s."""
        return 1.0 / self.rate_hz

    def arm(self, name: str) -> Arm:
        """The arm called ``name``; the error lists the valid names."""
        try:
            return self.arms[name]
        except KeyError:
            raise UnknownNameError("arm", name, self.arms.keys()) from None

    def gripper(self, name: str) -> Gripper:
        """The gripper on arm ``name``; the error lists the valid names."""
        try:
            return self.grippers[name]
        except KeyError:
            raise UnknownNameError("gripper", name, self.grippers.keys()) from None


#: robot backends by ``robot.type``
ROBOTS: Registry[type[Robot]] = Registry(
    "robot", builtins=("hal.sim.sim_baxter", "hal.sim.sim_panda")
)
