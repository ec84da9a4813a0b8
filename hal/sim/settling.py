"""Settling: where an object let go comes to rest in the kinematic world.

A released object that no other gripper holds drops straight down onto the highest
support under its centre of mass (the table, a coaster), upright with its yaw kept; let go
tilted past its tipping angle it tips over; with nothing under it, it falls to the floor
(counted as dropped). :class:`~hal.sim.sim_world.SimWorld` settles every object its last
gripper lets go of and keeps the :class:`Settling` records.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from hal.world import FloatArray

#: how a released object came to rest
SettleOutcome = Literal["settled", "tipped", "fell"]


@dataclass(frozen=True)
class Support:
    """An object something may come to rest on: its shape, (4, 4) pose and half extents
    (m, its own frame)."""

    name: str
    shape: str
    pose: FloatArray
    half: tuple[float, float, float]

    def top_under(self, xy: FloatArray) -> float | None:
        """The height of its top face (m) if ``xy`` (2,) lies over it, else None (a
        sphere holds nothing up)."""
        if self.shape == "sphere":
            return None
        rel = np.array([xy[0] - self.pose[0, 3], xy[1] - self.pose[1, 3], 0.0])
        local = self.pose[:3, :3].T @ rel
        hx, hy, _ = self.half
        if self.shape == "cylinder":
            inside = float(np.hypot(local[0], local[1])) <= hx
        else:
            inside = abs(local[0]) <= hx and abs(local[1]) <= hy
        if not inside:
            return None
        return float(self.pose[2, 3] + np.abs(self.pose[2, :3]) @ np.asarray(self.half))


@dataclass(frozen=True)
class Settling:
    """Where a released object came to rest.

    Attributes:
        name: the object.
        outcome: ``settled`` (standing on ``support``), ``tipped`` (let go tilted past its
            tipping angle: lying on its side on ``support``) or ``fell`` (nothing under
            it: on the floor, counted as dropped).
        support: what it rests on (None: the floor).
        pose: its (4, 4) pose at rest.
        drop_m: how far its centre went down, m (negative: up, out of its support).
        tilt_deg: its tilt from the vertical when let go, deg.
    """

    name: str
    outcome: SettleOutcome
    support: str | None
    pose: FloatArray
    drop_m: float
    tilt_deg: float

    def describe(self) -> str:
        """One line for an event."""
        where = f"on {self.support}" if self.support else "to the floor"
        verb = {"settled": "settled", "tipped": "tipped over", "fell": "fell"}[self.outcome]
        return f"{self.name} {verb} {where} ({self.drop_m * 100:.1f} cm down)"

    def data(self) -> dict[str, object]:
        """JSON-able details for an event."""
        return {
            "settled": self.outcome,
            "support": self.support,
            "drop_m": round(self.drop_m, 6),
            "tilt_deg": round(self.tilt_deg, 3),
        }


def _turn(a: FloatArray, b: FloatArray) -> FloatArray:
    """The (3, 3) rotation of least angle taking unit vector ``a`` to unit vector ``b``."""
    if float(a @ b) < -1.0 + 1e-12:  # opposite: half a turn about any perpendicular
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    rotation, _ = Rotation.align_vectors([b], [a])
    return rotation.as_matrix()


def settle(
    name: str,
    pose: FloatArray,
    half: tuple[float, float, float],
    supports: Sequence[Support],
    slack_m: float = 0.015,
) -> Settling:
    """Where an object let go at ``pose`` (4, 4) comes to rest, at once (a kinematic world).

    It drops straight down: the support is the highest one whose top face lies under its
    centre of mass and no more than ``slack_m`` above its lowest point (a gripper presses
    an object a few mm into what it sets it on). Let go within its tipping angle of the
    vertical (``atan(half width / half height)``: its centre of mass over the edge it
    lands on), it stands on that top, its axis (its frame's z, up or down) vertical, its
    yaw kept (the rotation of least angle); past it, it tips over: its axis horizontal in
    the direction it leaned. With no support under it, it falls to the floor, lying on its
    side at the lowest bottom of ``supports``.

    Args:
        half: its half extents (m, its own frame).
        supports: the free objects it may rest on.
    """
    rot, centre = pose[:3, :3], pose[:3, 3]
    hx, hy, hz = half
    axis = rot[:, 2]
    up = np.array([0.0, 0.0, 1.0]) if axis[2] >= 0.0 else np.array([0.0, 0.0, -1.0])
    tilt = float(np.degrees(np.arccos(np.clip(abs(axis[2]), 0.0, 1.0))))
    lowest = float(centre[2] - np.abs(rot[2, :]) @ np.asarray(half))
    tops = [
        (top, s.name)
        for s in supports
        if (top := s.top_under(centre[:2])) is not None and top <= lowest + slack_m
    ]
    outcome: SettleOutcome
    if tops:
        top, support = max(tops)
        tipping = float(np.degrees(np.arctan2(min(hx, hy), hz)))
        outcome = "settled" if tilt < tipping else "tipped"
    else:
        top = min(
            (float(s.pose[2, 3] - np.abs(s.pose[2, :3]) @ np.asarray(s.half)) for s in supports),
            default=lowest,
        )
        support, outcome = None, "fell"
    if outcome == "settled":
        new = _turn(axis, up) @ rot
    else:  # its axis laid down in the direction it leaned (or its x axis if it did not)
        lean = axis - axis[2] * np.array([0.0, 0.0, 1.0])
        if np.linalg.norm(lean) < 1e-9:
            lean = rot[:, 0] - rot[2, 0] * np.array([0.0, 0.0, 1.0])
        new = _turn(axis, lean / np.linalg.norm(lean)) @ rot
    rest = np.eye(4)
    rest[:3, :3] = new
    rest[:2, 3] = centre[:2]
    rest[2, 3] = top + float(np.abs(new[2, :]) @ np.asarray(half))
    return Settling(name, outcome, support, rest, float(centre[2] - rest[2, 3]), tilt)
