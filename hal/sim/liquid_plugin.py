"""The ``liquid`` world plug-in: liquid in the scene's container objects.

Every object with a ``container`` property (capacity, ``content_ml`` of liquid at the
start) becomes a
vessel of :class:`~hal.sim.liquid.LiquidModel`: tilted past its critical angle it pours,
and what it pours lands in another container or is spilled (the model's equations are in
its module). Each container's snapshot properties are ``liquid_ml`` (what it holds now)
and ``received_ml`` (what came in from other containers); the world's figures are
``spilled_ml`` and ``liquid_ml`` (all liquid at the start).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from hal.exceptions import HalError
from hal.sim.liquid import LiquidModel, Vessel
from hal.sim.world_plugin import WORLD_PLUGINS, PluginParams, WorldPlugin

if TYPE_CHECKING:
    from hal.sim.sim_world import SimWorld


class LiquidPluginParams(PluginParams):
    """The liquid plug-in takes no parameters (the containers say what they hold)."""


@WORLD_PLUGINS.register("liquid")
class LiquidPlugin(WorldPlugin):
    """Liquid flowing between the scene's containers (cylinders)."""

    Params = LiquidPluginParams

    def __init__(self, params: PluginParams, world: SimWorld) -> None:
        super().__init__(params, world)
        vessels = []
        for name in world.object_names:
            spec = world.spec(name)
            if spec.container is None:
                continue
            if spec.shape != "cylinder":
                raise HalError(
                    f"object {name!r}: the liquid plug-in models cylinder containers; "
                    f"got a {spec.shape}"
                )
            assert spec.radius is not None and spec.height is not None
            vessels.append(
                Vessel(
                    name,
                    spec.radius,
                    spec.height,
                    spec.container.capacity_ml,
                    spec.container.content_ml,
                )
            )
        self.names = tuple(v.name for v in vessels)
        self.model = LiquidModel(vessels)

    def update(self, dt: float) -> bool:
        return self.model.update(dt, self.world.poses, trusted=True)  # the world's own arrays

    def properties(self, name: str) -> Mapping[str, float]:
        if name not in self.names:
            return {}
        return {"liquid_ml": self.model.volume(name), "received_ml": self.model.received(name)}

    def figures(self) -> Mapping[str, float]:
        return {"spilled_ml": self.model.spilled_ml, "liquid_ml": self.model.initial_ml}
