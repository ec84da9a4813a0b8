"""Teaching a task's skill: new demonstrations into the folder its ``demos`` glob reads.

:func:`teach_skill` records ``n`` demonstrations of one skill, each by teleoperation of
the arm the task moves with it: performed by the seeded simulated operator
(:func:`hal.teleop.simulated.record_simulated`), or replayed from a recorded mocap
session and its calibration. Files are numbered after the highest number already in the
folder (``<skill>_<NN>.mcap``) and never overwrite one: each is written to a hidden
temporary file and linked into place under a free name. ``run-task teach`` is its command
(:mod:`orchestrator.cli.teach`); ``run-task learn`` and ``run-task TASK`` then train on
the larger set.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path

from orchestrator.schema.loader import LoadedTask

#: the name of a taught demonstration: ``<skill>_<number>.mcap``
NUMBERED = "{skill}_{index:02d}.mcap"


@dataclass(frozen=True)
class Recording:
    """A mocap recording to teach from: the task session and its calibration (files)."""

    session: Path
    calibration: Path


def skill_arm(loaded: LoadedTask, skill: str) -> str:
    """The arm the task moves with ``skill`` (its first state using it).

    Raises:
        TaskFileError: no state uses the skill.
    """
    for state in loaded.task.states.values():
        for arm, motion in state.motion_list():  # one arm's or several arms' motions
            if motion.skill == skill:
                return arm
    raise loaded.error(("skills", skill), f"no state uses the skill {skill!r}: no arm to teach")


def demo_folder(loaded: LoadedTask, skill: str) -> Path:
    """The folder the skill's first ``demos`` glob reads (``demos/pour/*.mcap`` ->
    ``<task dir>/demos/pour``).

    Raises:
        TaskFileError: the glob's folder part has wildcards (say ``--out``).
    """
    pattern = loaded.task.skills[skill].demos[0]
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if any(c in part for c in "*?["):
            raise loaded.error(
                ("skills", skill, "demos", 0),
                f"the folder of {pattern!r} has wildcards: give the folder with --out",
            )
        fixed.append(part)
    folder = Path(*fixed) if fixed else Path(".")
    return folder if folder.is_absolute() else loaded.base_dir / folder


def task_motions(loaded: LoadedTask) -> AbstractContextManager[Path]:
    """The simulated operator's motions for the task, as a context: the ``operator/``
    folder beside its task file when there is one (a lab's own job keeps its motions with
    it), else the shipped ones (``tasks/operator``)."""
    from hal.sim.operator.motion_file import motions_dir, motions_in

    own = loaded.base_dir / "operator"
    return motions_in(own) if own.is_dir() else nullcontext(motions_dir())


def next_index(folder: Path, skill: str) -> int:
    """One more than the highest ``<skill>_<NN>.mcap`` number in ``folder`` (0 if none)."""
    pattern = re.compile(rf"{re.escape(skill)}_(\d+)\.mcap")
    numbers = [int(m.group(1)) for p in folder.glob("*.mcap") if (m := pattern.fullmatch(p.name))]
    return max(numbers, default=-1) + 1


def place_numbered(temp: Path, folder: Path, skill: str, index: int) -> Path:
    """Link ``temp`` into ``folder`` under the first free number from ``index``."""
    while True:
        final = folder / NUMBERED.format(skill=skill, index=index)
        try:
            os.link(temp, final)  # fails if the name is taken: never overwrites
        except FileExistsError:
            index += 1
            continue
        temp.unlink()
        return final


def teach_skill(
    loaded: LoadedTask,
    skill: str,
    n: int = 1,
    out: Path | None = None,
    seed: int = 0,
    mode: str = "cartesian",
    recording: Recording | None = None,
    announce: Callable[[str], None] | None = None,
) -> list[Path]:
    """Record ``n`` demonstrations of ``skill`` (one with a ``recording``).

    Args:
        out: the folder to write to (default: the skill's demo folder).
        seed: the simulated operator's set seed; demonstration ``i`` is performed by the
            operator seeded ``demo_seed(seed, skill, i)`` (the shipped ones are 0..13 of
            seed 0: the next ones continue that set).
        mode: ``cartesian`` or ``joint_mapping`` teleoperation.
        recording: teach from these files instead of the simulated operator.
        announce: called with one line per demonstration written.

    Returns:
        The files written.

    Raises:
        TaskFileError: the skill has no arm or folder; the simulated operator has no motion
            for it; a demonstration failed (naming the cause; nothing written for it).
    """
    with task_motions(loaded):
        return _teach(loaded, skill, n, out, seed, mode, recording, announce)


def _teach(
    loaded: LoadedTask,
    skill: str,
    n: int,
    out: Path | None,
    seed: int,
    mode: str,
    recording: Recording | None,
    announce: Callable[[str], None] | None,
) -> list[Path]:
    """:func:`teach_skill` with the task's motions chosen."""
    from hal.exceptions import FrameworkError
    from hal.sim.operator.motion_file import motions_dir, task_names

    arm = skill_arm(loaded, skill)
    folder = demo_folder(loaded, skill) if out is None else out
    try:
        tasks = task_names()
    except FrameworkError as err:
        raise loaded.error(("skills", skill), f"the operator's motions: {err}") from err
    if recording is None and skill not in tasks:
        raise loaded.error(
            ("skills", skill),
            f"the simulated operator has no motion for {skill!r} (it performs "
            f"{', '.join(tasks)}; a motion is a file {motions_dir() / '<skill>.yaml'}: "
            "docs/operator.md): teach from a recording (--session, --calibration)",
        )
    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    start = next_index(folder, skill)
    for index in range(start, start + (1 if recording is not None else n)):
        temp = folder / f".{skill}.{os.getpid()}.{index}.tmp.mcap"
        try:
            _record(loaded, skill, arm, index, seed, mode, recording, temp)
            path = place_numbered(temp, folder, skill, index)
        except FrameworkError as err:
            raise loaded.error(("skills", skill), f"teaching failed: {err}") from err
        finally:
            temp.unlink(missing_ok=True)
        written.append(path)
        if announce is not None:
            announce(f"taught {skill}: {path} ({how_it_went(path, arm)})")
    return written


def how_it_went(path: Path, arm: str) -> str:
    """One demonstration's teleoperation in a few words, from its session report: the
    ticks tracking the (saturated) target, the time saturated and why, and (the simulated
    operator's) how far it ended from the motion's goal. A demonstration that was
    saturated, or ended more than 2 cm from its goal, is worth a look before learning."""
    from hal.demonstration import read_demonstration

    meta = read_demonstration(path).metadata
    report = meta.get("teleop_report")
    arms = report.get("arms", []) if isinstance(report, dict) else []
    mine = next((a for a in arms if isinstance(a, dict) and a.get("arm") == arm), None)
    words = []
    if mine is not None:
        words.append(f"tracking {100.0 * float(mine['tracking_fraction']):.0f} % of ticks")
        saturated = float(mine["saturated_s"])
        why = [k for k in ("reach", "collision") if float(mine.get(f"saturated_{k}_s", 0.0)) > 0]
        words.append(f"saturated {saturated:.1f} s" + (f" ({', '.join(why)})" if why else ""))
    final = meta.get("final_position_error_m")
    if isinstance(final, int | float):
        words.append(f"ends {1000.0 * final:.0f} mm from the motion's goal")
    held = meta.get("holding", meta.get("grasped"))
    if isinstance(held, str):
        words.append(f"holding {held}")
    worth_a_look = (mine is not None and float(mine["saturated_s"]) > 0.0) or (
        isinstance(final, int | float) and final > 0.02
    )
    return ", ".join(words) + ("; look at it before learning" if worth_a_look else "")


def _record(
    loaded: LoadedTask,
    skill: str,
    arm: str,
    index: int,
    seed: int,
    mode: str,
    recording: Recording | None,
    path: Path,
) -> None:
    """One demonstration to ``path``."""
    # as ``python -m hal.teleop record`` writes them: the same demonstration, the same bytes
    meta: dict[str, object] = {"index": index, "set_seed": seed}
    if recording is None:
        from hal.teleop.simulated import demo_seed, record_simulated

        record_simulated(skill, demo_seed(seed, skill, index), mode, path, metadata=meta)
        return
    from hal.mocap.session import read_session
    from hal.sim.operator.gripper_buttons import session_source
    from hal.sim.operator.scene import build_robot
    from hal.teleop.simulated import scene_from_metadata
    from hal.teleop.teach import teach

    session = read_session(recording.session)
    calibration = read_session(recording.calibration)
    task, scene, intended = scene_from_metadata(session)
    robot = build_robot(task, scene, intended)
    teach(
        robot,
        calibration,
        session_source(session, robot),
        arm=arm,
        mode=mode,
        out_path=path,
        metadata={**meta, "task": skill, "session": recording.session.stem},
    )
