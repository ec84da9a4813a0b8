"""A motion sampled in a demonstration's scene: the gripper path the operator makes.

The simulated operator plans in the robot's space (a person watching the robot does the
same) and turns the gripper path into a wrist path by inverting the teleoperation's
scaling. Positions follow :func:`~hal.sim.operator.min_jerk.segments` through the moves'
goals; the orientation is kept, turned about a gripper axis (``turn``) or slerped to an
explicit one (``move.orientation``) with the same minimum-jerk phase. The rests and the
holds are still; the time scale stretches the steps, not the rests.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from hal.sim.operator.min_jerk import min_jerk, segments
from hal.sim.operator.motion import AXES, START, FloatArray, OperatorMotion, Place


@dataclass(frozen=True)
class DemoScene:
    """Where things are for one demonstration (base frame, m).

    Attributes:
        positions: (3,) position of every frame the motion may name: scene objects
            (centres) and grippers (where they are at the start), after the draws.
        start: (3,) the steered gripper's start position.
    """

    positions: dict[str, FloatArray]
    start: FloatArray

    def at(self, place: Place) -> FloatArray:
        """(3,) position of ``place`` (frame position plus offset), m."""
        base = self.start if place.frame == START else self.positions[place.frame]
        return base + np.asarray(place.offset, dtype=float)


@dataclass(frozen=True)
class GripperEvent:
    """The operator opens or closes a gripper at time ``t`` s of the session."""

    t: float
    gripper: str
    action: str


@dataclass(frozen=True)
class GripperPath:
    """A sampled gripper motion: times (T,) s, positions (T, 3) m, rotations (T), the goal
    (3,) m (the last move's target, else the start) and the gripper events."""

    t: FloatArray
    position: FloatArray
    rotation: Rotation
    goal: FloatArray
    events: tuple[GripperEvent, ...] = field(default=())

    @property
    def start_pose(self) -> FloatArray:
        """(4, 4) gripper pose at the first sample."""
        T = np.eye(4)
        T[:3, :3] = self.rotation[0].as_matrix()
        T[:3, 3] = self.position[0]
        return T


@dataclass
class _Segment:
    start: float  # s
    duration: float  # s
    turn: tuple[str, float] | None = None  # (gripper axis, rad)
    target: FloatArray | None = None  # (3, 3) orientation reached at the end


def _timeline(
    motion: OperatorMotion, scene: DemoScene, scale: float
) -> tuple[list[FloatArray], list[float], list[float], list[FloatArray], list[_Segment], float]:
    """Knots, durations, holds, arrival fractions and segments of the steps; the final
    still time. (The sums follow :func:`segments`: the same floats, the same path.)"""
    knots = [scene.start]
    durations: list[float] = []
    holds: list[float] = []
    arrive: list[FloatArray] = []
    segs: list[_Segment] = []
    pending = motion.rest.before
    clock = 0.0
    for step in motion.steps:
        if step.hold is not None:
            pending += step.hold * scale
            continue
        if step.grip is not None:
            continue
        dur = (step.move.duration if step.move else step.turn.duration) * scale  # type: ignore[union-attr]
        holds.append(pending)
        durations.append(dur)
        clock += pending
        seg = _Segment(clock, dur)
        clock += dur
        pending = 0.0
        frac = np.ones(3)
        if step.move is not None:
            knots.append(scene.at(step.move.to))
            for axis, f in step.move.arrive.items():
                frac[AXES.index(axis)] = f
            if step.move.orientation != "keep":
                seg.target = step.move.orientation.matrix()
        else:
            assert step.turn is not None
            knots.append(knots[-1])
            seg.turn = (step.turn.axis, float(np.radians(step.turn.deg)))
        arrive.append(frac)
        segs.append(seg)
    return knots, durations, holds, arrive, segs, pending + motion.rest.after


def _events(motion: OperatorMotion, scale: float) -> tuple[GripperEvent, ...]:
    """The grip steps at their times (the rests and holds before them included)."""
    out: list[GripperEvent] = []
    clock = motion.rest.before
    for step in motion.steps:
        if isinstance(step.grip, str):
            out.append(GripperEvent(clock, motion.gripper, step.grip))
        elif step.grip is not None:
            out.append(GripperEvent(clock, step.grip.gripper, step.grip.action))
        elif step.hold is not None:
            clock += step.hold * scale
        else:
            clock += (step.move.duration if step.move else step.turn.duration) * scale  # type: ignore[union-attr]
    return tuple(out)


def _orientation(t: FloatArray, start: FloatArray, segs: list[_Segment]) -> Rotation:
    """The rotations at ``t``: each orientation change covers the times from the end of
    the previous one (the phase is 0 before it starts) to its own end, the last one to
    the end of the path."""
    changes = [s for s in segs if s.turn is not None or s.target is not None]
    if not changes:
        return Rotation.from_matrix(np.repeat(start[None], len(t), axis=0))
    pieces: list[Rotation] = []
    current = Rotation.from_matrix(start)
    lo = 0
    for k, seg in enumerate(changes):
        hi = len(t) if k == len(changes) - 1 else int(np.searchsorted(t, seg.start + seg.duration))
        s = min_jerk((t[lo:hi] - seg.start) / seg.duration)
        if seg.turn is not None:
            axis, angle = seg.turn
            delta = Rotation.from_euler(axis, (angle * s)[:, None])
            end = Rotation.from_euler(axis, [[angle]])
        else:
            assert seg.target is not None
            rotvec = (current.inv() * Rotation.from_matrix(seg.target)).as_rotvec()
            delta = Rotation.from_rotvec(s[:, None] * rotvec)
            end = Rotation.from_rotvec(rotvec[None])
        if hi > lo:
            pieces.append(current * delta)
        current = (current * end)[0]
        lo = hi
    return Rotation.concatenate(pieces)


def gripper_path(
    motion: OperatorMotion, scene: DemoScene, time_scale: float, rate_hz: float
) -> GripperPath:
    """The gripper path of ``motion`` in ``scene`` sampled at ``rate_hz``; ``time_scale``
    stretches the steps' durations and holds (not the rests)."""
    knots, durations, holds, arrive, segs, final = _timeline(motion, scene, time_scale)
    t = np.arange(round((sum(durations) + sum(holds) + final) * rate_hz)) / rate_hz
    position = segments(t, np.stack(knots), durations, holds, arrive)
    rotation = _orientation(t, motion.start.orientation.matrix(), segs)
    moves = [s.move for s in motion.steps if s.move is not None]
    goal = scene.at(moves[-1].to) if moves else scene.start.copy()
    return GripperPath(t, position, rotation, goal, _events(motion, time_scale))
