"""World plug-ins: behaviour of the simulated world's objects beyond rigid motion.

A scene lists the plug-ins it needs (``plugins: [{plugin: liquid}]``). Each is a
:class:`WorldPlugin` registered in :data:`WORLD_PLUGINS` (``@WORLD_PLUGINS.register(...)``
or an entry point in the group ``baxter_pbd.world_plugins``), with its parameters as a
pydantic model. After the objects have moved in a step, the world calls every plug-in's
:meth:`WorldPlugin.update`; what a plug-in knows of an object (``properties``) and of
the world (``figures``) goes into every snapshot, where checks and the log read it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar

from pydantic import BaseModel, ConfigDict

from hal.registry import Registry

if TYPE_CHECKING:
    from hal.sim.sim_world import SimWorld


class PluginParams(BaseModel):
    """Base of a world plug-in's parameters (the scene's ``{plugin: NAME, ...}`` entry)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class WorldPlugin(ABC):
    """One plug-in instance, acting on one world.

    Args:
        params: its validated parameters.
        world: the world it acts on (read poses, sizes and object specs from it).
    """

    Params: ClassVar[type[PluginParams]] = PluginParams

    def __init__(self, params: PluginParams, world: SimWorld) -> None:
        self.params = params
        self.world = world

    @abstractmethod
    def update(self, dt: float) -> bool:
        """Advance ``dt`` s after the objects moved; True when a property or figure
        changed (the world then takes them again)."""

    def properties(self, name: str) -> Mapping[str, float]:
        """What the plug-in says of object ``name`` (empty: nothing)."""
        return {}

    def figures(self) -> Mapping[str, float]:
        """World-wide figures (e.g. ``spilled_ml``)."""
        return {}


#: world plug-ins by name
WORLD_PLUGINS: Registry[type[WorldPlugin]] = Registry(
    "world plugin", builtins=("hal.sim.liquid_plugin",)
)
