"""Teaching states: calibrate and teleoperate from a mocap session while recording.

The teaching pipeline (:func:`hal.teleop.teach.teach`) runs its own 50 Hz teleoperation
tick and steps the robot itself; the orchestrator hands it an ``on_step`` callback that
serves the control loop's tick observers after every robot step, so the MCAP log records
the teaching run like any other state.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from hal.exceptions import FrameworkError
from hal.robot import Robot
from orchestrator.schema.models import MocapSpec, TeachSpec


class TeachingInterrupted(Exception):
    """Raised by a step observer to abandon a teaching run (Ctrl-C); nothing is recorded."""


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
    from hal.mocap.mapping import read_mapping
    from hal.mocap.session import read_session
    from hal.sim.operator.gripper_buttons import session_source
    from hal.teleop.teach import teach, tracked_objects

    out = base_dir / teach_spec.record
    try:
        mapping = None
        if mocap.mapping is not None:  # outside recordings (ROS 2 bags)
            mapping = read_mapping(base_dir / mocap.mapping)
            mapping.require(tracked_objects(), "teaching")
        if isinstance(mocap.calibration, str):
            calibration: Any = read_session(base_dir / mocap.calibration, mapping)
        else:  # an explicit calibration (validated with the task file)
            from hal.teleop.calibration import Calibration

            calibration = Calibration.from_dict(mocap.calibration, source="robot.mocap.calibration")
        session = read_session(base_dir / mocap.session, mapping)
        result = teach(
            robot,
            calibration,
            session_source(session, robot),
            arm=arm,
            mode=teach_spec.mode,
            out_path=out,
            metadata={
                **{k: session.metadata[k] for k in SESSION_KEYS if k in session.metadata},
                **metadata,
                "session": Path(mocap.session).stem,
            },
            align_first=teach_spec.align,
            on_step=on_step,
        )
    except FrameworkError as err:
        return "check_failed", f"teaching failed: {err}"
    except TeachingInterrupted as stop:
        return "interrupted", f"{stop}; nothing recorded"
    return "succeeded", f"recorded {len(result.demonstration)} samples to {result.path}"
