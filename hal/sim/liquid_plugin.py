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

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING

from pydantic import Field

from hal.exceptions import HalError
from hal.sim.liquid import LiquidModel, Vessel
from hal.sim.vessel import LiquidParams
from hal.sim.world_plugin import WORLD_PLUGINS, PluginParams, WorldPlugin

if TYPE_CHECKING:
    from hal.sim.sim_world import SimWorld


#: the liquid model's constants as :class:`~hal.sim.vessel.LiquidParams` defines them
_DEFAULT: dict[str, float] = dataclasses.asdict(LiquidParams())


class LiquidPluginParams(PluginParams):
    """The liquid model's constants (docs/hal.md, the liquid model): the defaults are
    :class:`~hal.sim.vessel.LiquidParams`'s, which checks them again. What each container
    holds is said by the object (``container:``)."""

    gravity: float = Field(_DEFAULT["gravity"], gt=0.0, description="gravity, m/s^2")
    discharge_coefficient: float = Field(
        _DEFAULT["discharge_coefficient"],
        gt=0.0,
        description="Cd of the weir law through the opening (0.6: a sharp-crested weir)",
    )
    slosh_damping: float = Field(
        _DEFAULT["slosh_damping"], ge=0.0, description="damping ratio of the sloshing pendulum"
    )
    max_slosh_deg: float = Field(
        _DEFAULT["max_slosh_deg"],
        gt=0.0,
        le=90.0,
        description="largest tilt of the sloshing surface from the vertical, degrees "
        "(beyond it the surface breaks up)",
    )
    stream_min_radius: float = Field(
        _DEFAULT["stream_min_radius"], ge=0.0, description="radius of the thinnest stream, m"
    )
    fan: float = Field(
        _DEFAULT["fan"], ge=0.0, description="the stream's lateral spread speed per exit speed"
    )
    shake: float = Field(
        _DEFAULT["shake"],
        ge=0.0,
        description="the stream's spread speed per speed of the turning lip",
    )
    max_receiver_tilt_deg: float = Field(
        _DEFAULT["max_receiver_tilt_deg"],
        ge=0.0,
        le=90.0,
        description="a receiver tipped more than this (degrees) catches nothing",
    )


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
        assert isinstance(params, LiquidPluginParams)
        self.model = LiquidModel(vessels, LiquidParams(**params.model_dump()))

    def update(self, dt: float) -> bool:
        return self.model.update(dt, self.world.poses, trusted=True)  # the world's own arrays

    def properties(self, name: str) -> Mapping[str, float]:
        if name not in self.names:
            return {}
        return {"liquid_ml": self.model.volume(name), "received_ml": self.model.received(name)}

    def figures(self) -> Mapping[str, float]:
        return {"spilled_ml": self.model.spilled_ml, "liquid_ml": self.model.initial_ml}
