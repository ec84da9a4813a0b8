"""Teaching states: calibrate and teleoperate from a mocap session while recording.

The teaching pipeline (:func:`hal.teleop.teach.teach`) runs its own 50 Hz teleoperation
tick and steps the robot itself; the orchestrator hands it an :class:`ObservedRobot`,
whose ``step`` also calls the control loop's tick observers, so the MCAP log records the
teaching run like any other state.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from hal.arm import Arm
from hal.exceptions import FrameworkError
from hal.gripper import Gripper
from hal.robot import FloatArray, Robot
from hal.world import World
from orchestrator.schema.models import MocapSpec, TeachSpec


class TeachingInterrupted(Exception):
    """Raised by a step observer to abandon a teaching run (Ctrl-C); nothing is recorded."""


class ObservedRobot(Robot):
    """A robot that calls ``on_step()`` after every step of the wrapped one."""

    def __init__(self, inner: Robot, on_step: Callable[[], None]) -> None:
        self.inner = inner
        self.on_step = on_step
        self.events = inner.events

    @property
    def arms(self) -> Mapping[str, Arm]:
        return self.inner.arms

    @property
    def grippers(self) -> Mapping[str, Gripper]:
        return self.inner.grippers

    @property
    def world(self) -> World:
        return self.inner.world

    @property
    def time(self) -> float:
        return self.inner.time

    @property
    def rate_hz(self) -> float:
        return self.inner.rate_hz

    def step(self) -> None:
        self.inner.step()
        self.on_step()

    def link_transforms(self) -> dict[str, FloatArray]:
        return self.inner.link_transforms()


#: what a demonstration keeps of its task session's metadata (who, which seed, the scene)
SESSION_KEYS = ("operator", "seed", "bottle", "glass", "start", "goal", "time_scale")


def run_teaching(
    robot: Robot,
    arm: str,
    teach_spec: TeachSpec,
    mocap: MocapSpec,
    base_dir: Path,
    on_step: Callable[[], None],
    metadata: dict[str, object],
) -> tuple[str, str]:
    """Teach one demonstration; returns ``(outcome, reason)``: ``succeeded``,
    ``check_failed`` with the pipeline's message (e.g. an unusable calibration), or
    ``interrupted`` when ``on_step`` raised :class:`TeachingInterrupted` (no file written)."""
    from hal.mocap.replay import ReplaySource
    from hal.mocap.session import read_session
    from hal.teleop.teach import teach

    out = base_dir / teach_spec.record
    try:
        calibration = read_session(base_dir / mocap.calibration)
        session = read_session(base_dir / mocap.session)
        result = teach(
            ObservedRobot(robot, on_step),
            calibration,
            ReplaySource(session),
            arm=arm,
            mode=teach_spec.mode,
            out_path=out,
            metadata={
                **{k: session.metadata[k] for k in SESSION_KEYS if k in session.metadata},
                **metadata,
                "session": Path(mocap.session).stem,
            },
            align_first=teach_spec.align,
        )
    except FrameworkError as err:
        return "check_failed", f"teaching failed: {err}"
    except TeachingInterrupted as stop:
        return "interrupted", f"{stop}; nothing recorded"
    return "succeeded", f"recorded {len(result.demonstration)} samples to {result.path}"
