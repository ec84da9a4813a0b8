"""The liquid model's data: its constants, a container (:class:`Vessel`) and the state
the model keeps of each (sizes, content, motion memory, sloshing), in plain floats."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hal.exceptions import HalError
from hal.sim.vessel_geometry import ML, TABLE_SIZE, tables

#: first root of J1' (the first antisymmetric sloshing mode of a cylinder)
SLOSH_ROOT = 1.8412


@dataclass(frozen=True)
class LiquidParams:
    """Constants of the liquid model (SI units, volumes in ml).

    Attributes:
        gravity: m/s^2.
        discharge_coefficient: ``Cd`` of the weir law (0.6: a sharp-crested weir).
        slosh_damping: damping ratio ``zeta`` of the sloshing pendulum.
        max_slosh_deg: the largest tilt, degrees, of the sloshing surface from the
            vertical (beyond it the surface breaks up).
        stream_min_radius: ``rho0`` in m, the radius of the thinnest stream.
        fan: ``c_fan``, the stream's lateral spread speed per exit speed.
        shake: ``c_shake``, the stream's spread speed per speed of the turning lip.
        max_receiver_tilt_deg: a receiver tipped more than this catches nothing.
    """

    gravity: float = 9.81
    discharge_coefficient: float = 0.6
    slosh_damping: float = 0.05
    max_slosh_deg: float = 30.0
    stream_min_radius: float = 0.002
    fan: float = 0.2
    shake: float = 1.5
    max_receiver_tilt_deg: float = 30.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            positive = name in ("gravity", "discharge_coefficient", "max_slosh_deg")
            top = 90.0 if name.endswith("_deg") else math.inf
            if not (
                math.isfinite(value) and value <= top and (value > 0 or not positive) and value >= 0
            ):
                allowed = "positive" if positive else "non-negative"
                allowed += " and at most 90" if top < math.inf else ""
                raise HalError(f"LiquidParams.{name} must be finite, {allowed}; got {value}")


@dataclass
class Vessel:
    """A container: an upright cylinder in its own frame (z = axis, origin = geometric centre).

    Attributes:
        name: its name (unique in a model).
        radius: m, inner radius of the opening.
        height: m.
        capacity_ml: what it holds at most, ml (at most the cylinder's volume).
        volume_ml: its content when the model starts, ml (the model keeps its own).
    """

    name: str
    radius: float
    height: float
    capacity_ml: float
    volume_ml: float

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`HalError` naming the vessel if a size or volume is impossible."""
        who = f"vessel {self.name!r}"
        for field, value in (
            ("radius", self.radius),
            ("height", self.height),
            ("capacity_ml", self.capacity_ml),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise HalError(f"{who}: {field} must be a positive finite number, got {value}")
        cylinder = math.pi * self.radius**2 * self.height * ML
        if self.capacity_ml > cylinder * (1.0 + 1e-9):
            raise HalError(
                f"{who}: capacity_ml {self.capacity_ml} is more than its cylinder holds "
                f"({cylinder:.1f} ml for radius {self.radius} m, height {self.height} m)"
            )
        if not (math.isfinite(self.volume_ml) and 0.0 <= self.volume_ml <= self.capacity_ml):
            raise HalError(
                f"{who}: volume_ml must be between 0 and capacity_ml ({self.capacity_ml}), "
                f"got {self.volume_ml}"
            )


class VesselState:
    """One vessel's content, motion memory and sloshing state (plain floats)."""

    __slots__ = (
        "at_rest",
        "ax",
        "ay",
        "az",
        "cached",
        "cap",
        "cos_c",
        "cx",
        "cy",
        "cz",
        "height",
        "hinge",
        "hvx",
        "hvy",
        "lever",
        "n_seen",
        "name",
        "nx",
        "ny",
        "nz",
        "pend",
        "pose",
        "prev_rot",
        "qdx",
        "qdy",
        "qx",
        "qy",
        "radius",
        "rate",
        "received",
        "rim_dist",
        "rot",
        "table_lever",
        "table_theta",
        "theta_c",
        "vmax",
        "volume",
        "wn",
    )  # fmt: skip

    def __init__(self, vessel: Vessel) -> None:
        self.name = vessel.name
        self.radius, self.height = float(vessel.radius), float(vessel.height)
        self.cap, self.volume = float(vessel.capacity_ml), float(vessel.volume_ml)
        self.vmax = math.pi * self.radius**2 * self.height * ML
        self.rim_dist = math.hypot(self.radius, 0.5 * self.height)
        self.table_theta, self.table_lever = tables(self.radius, self.height)
        self.received = self.rate = 0.0
        self.n_seen = 0
        self.qx = self.qy = self.qdx = self.qdy = 0.0
        self.hvx = self.hvy = 0.0
        self.ax = self.ay = 0.0
        self.az = self.nz = 1.0
        self.nx = self.ny = self.cx = self.cy = self.cz = 0.0
        #: the top three rows of the last pose (rotation, centre in column 3), and of the
        #: one before
        self.rot: list[list[float]] = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]
        self.prev_rot = self.rot
        self.cached = math.nan
        self.cos_c = self.theta_c = self.lever = self.wn = self.pend = self.hinge = 0.0
        #: the last pose array (a read-only one: it is replaced, never changed, on a move)
        self.pose: NDArray[np.float64] | None = None
        #: still and unswung at its last step, its volume unchanged since: the same pose
        #: changes nothing
        self.at_rest = False

    def refresh(self, g: float) -> None:
        """Critical tilt, lever, sloshing frequency and the sloshing pendulum's hinge (the
        free surface's centre, ``hinge`` m above the vessel's centre along its axis) for the
        current volume."""
        self.cached = v = self.volume
        x = (v / self.vmax) ** (2.0 / 3.0) * (TABLE_SIZE - 1)
        i = min(int(x), TABLE_SIZE - 2)
        f = x - i
        th, lv = self.table_theta, self.table_lever
        self.theta_c = th[i] + f * (th[i + 1] - th[i])
        self.lever = lv[i] + f * (lv[i + 1] - lv[i])
        self.cos_c = math.cos(self.theta_c)
        self.hinge = min(v / self.vmax, 1.0) * self.height - 0.5 * self.height
        h = max(v / self.vmax * self.height, 1e-3)
        k = SLOSH_ROOT / self.radius
        self.wn = math.sqrt(g * k * math.tanh(k * h))
        self.pend = g / (self.wn * self.wn)
