"""What the framework hands to its check and monitor plug-ins.

Checks (:mod:`orchestrator.check`) and monitors (:mod:`orchestrator.monitor`) are small
objects with parameters (a pydantic model) created when their state is entered, then fed
:class:`~hal.snapshot.Snapshot` objects. :class:`PluginContext` is everything else they
may know: the state, its arms, the scene's static description.
"""

from __future__ import annotations

from abc import ABC
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from hal.mesh import mesh_half_extents
from hal.scene import SceneSpec
from hal.snapshot import Snapshot


class PluginParams(BaseModel):
    """Base of a check's or monitor's parameters: immutable, unknown keys refused."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    def problems(self, scene: SceneSpec) -> list[str]:
        """What is wrong with these parameters in ``scene`` beyond the names the
        references check (e.g. a container that is not one); empty: nothing."""
        return []


@dataclass(frozen=True)
class PluginContext:
    """Attributes:
    state: the state's name; arms: the arms its motions move (the first is its arm);
    scene: the scene (shapes, sizes, containers); entry: the snapshot at the state's
    entry (what a check compares against); scene_dir: the folder the scene's files
    (meshes) are relative to.
    """

    state: str
    arms: tuple[str, ...]
    scene: SceneSpec
    entry: Snapshot | None = None
    scene_dir: Path = Path(".")

    def half_height(self, name: str) -> float:
        """Half of object ``name``'s extent along its z, m (a mesh's from its file)."""
        obj = self.scene.objects[name]
        if obj.shape == "mesh":
            assert obj.mesh is not None
            path = Path(obj.mesh)
            return mesh_half_extents(
                path if path.is_absolute() else self.scene_dir / path, obj.scale
            )[2]
        return obj.half_height()

    @property
    def arm(self) -> str:
        """The state's (first) arm."""
        return self.arms[0]


class Plugin(ABC):  # noqa: B024 (the subclasses' bases declare the abstract methods)
    """What checks and monitors have in common: parameters and outcomes.

    Args:
        params: the task file's parameters (validated).
        context: the state, its arms, the scene.
    """

    Params: ClassVar[type[PluginParams]] = PluginParams
    #: outcomes the plug-in may end a state with (a check fails with ``check_failed``
    #: unless it names another)
    outcomes: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: PluginParams, context: PluginContext) -> None:
        self.params = params
        self.context = context
