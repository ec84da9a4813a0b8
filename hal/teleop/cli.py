"""Command line of the teaching pipeline.

``python -m hal.teleop record --task all --out tasks/demos --n 14 --seed 0``
    records the shipped demonstrations (``<out>/<task>/<task>_<i>.mcap``) from the seeded
    simulated operator; the same command regenerates them bit for bit.
``python -m hal.teleop sessions --task pour --n 2 --seed 0 --out DIR [--format csv]``
    writes the operator's mocap sessions (calibration and task) to files.
``python -m hal.teleop sessions --task all --n 1 --start 14 --task-names --out tasks/sessions``
    writes the sessions the teaching task files replay (operator 14 of each task: a
    demonstration that is not among the 14 shipped ones).
``python -m hal.teleop teach --calibration CAL --session TASK --out DEMO.mcap``
    teaches from recorded session files on a fresh simulated Baxter. The calibration may be
    MCAP or Vicon CSV (a CSV has no metadata: give ``--shoulder-window T0 T1`` and
    ``--straight-window T0 T1``); the task session must be MCAP with the scene metadata.
    Either may be a ROS 2 bag with ``--mapping MAP.yaml`` (docs/mocap_import.md; the scene
    metadata then comes from the bag's ``custom_data``).

Exit status 0 on success, 2 on a framework error (e.g. a failed calibration: nothing is
written), with a one-line message on stderr.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from hal.exceptions import FrameworkError
from hal.mocap.mapping import read_mapping
from hal.mocap.mcap_io import write_session_mcap
from hal.mocap.replay import ReplaySource
from hal.mocap.session import MocapSession, read_session
from hal.mocap.vicon_csv import write_vicon_csv
from hal.sim.human_operator import HumanOperator
from hal.sim.operator.scene import build_robot
from hal.sim.operator.task_motions import TASKS
from hal.teleop.calibration import Calibration, calibrate
from hal.teleop.simulated import (
    demo_seed,
    outcome,
    record_simulated,
    robot_reference,
    scene_from_metadata,
)
from hal.teleop.teach import MODES, teach, tracked_objects

logger = logging.getLogger("hal.teleop")


def _tasks(name: str) -> tuple[str, ...]:
    return TASKS if name == "all" else (name,)


def _record(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    summary: list[str] = []
    for task in _tasks(args.task):
        out = Path(args.out) / task if args.task == "all" else Path(args.out)
        for i in range(args.n):
            seed = demo_seed(args.seed, task, i)
            path = out / f"{task}_{i:02d}.mcap"
            res = record_simulated(
                task,
                seed,
                args.mode,
                path,
                sessions_dir=args.sessions_dir,
                metadata={"index": i, "set_seed": args.seed},
            )
            summary.append(str(path))
            logger.info("%s: %d samples", path, len(res.demonstration))
    elapsed = time.perf_counter() - started
    print(json.dumps({"demonstrations": len(summary), "seconds": round(elapsed, 2)}))
    return 0


def _sessions(args: argparse.Namespace) -> int:
    out = Path(args.out)
    for task in _tasks(args.task):
        for i in range(args.start, args.start + args.n):
            op = HumanOperator(robot_reference(), demo_seed(args.seed, task, i))
            for kind, session in (
                ("calibration", op.calibration_session()),
                ("task", op.task_session(task)[0]),
            ):
                name = session.source
                if args.task_names:
                    name = f"{task}-calibration" if kind == "calibration" else task
                if args.format == "csv":
                    write_vicon_csv(out / f"{name}.csv", session)
                else:
                    write_session_mcap(out / f"{name}.mcap", session)
    return 0


def _teach(args: argparse.Namespace) -> int:
    mapping = None
    if args.mapping is not None:  # outside recordings (ROS 2 bags)
        mapping = read_mapping(args.mapping)
        mapping.require(tracked_objects(), "teaching")
    cal_session = read_session(args.calibration, mapping)
    calibration: Calibration | MocapSession = cal_session
    if args.shoulder_window or args.straight_window:
        calibration = calibrate(
            cal_session, shoulder_window=args.shoulder_window, straight_window=args.straight_window
        )
    session = read_session(args.session, mapping)
    if "task" not in session.metadata:
        raise FrameworkError(f"{args.session}: no task metadata (task, bottle, glass, start)")
    task, scene, path = scene_from_metadata(session)
    robot = build_robot(task, scene, path)
    res = teach(
        robot,
        calibration,
        ReplaySource(session),
        mode=args.mode,
        out_path=args.out,
        metadata={"task": task, "session": Path(args.session).stem},
        on_finish=outcome(task, scene, path),  # type: ignore[arg-type]
    )
    print(json.dumps({"file": str(res.path), "samples": len(res.demonstration)}))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m hal.teleop", description=__doc__.split("\n")[0]
    )
    parser.add_argument("-v", "--verbose", action="store_true")
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="record demonstrations from the simulated operator")
    rec.add_argument("--task", choices=(*TASKS, "all"), required=True)
    rec.add_argument("--out", required=True, help="output folder")
    rec.add_argument("--n", type=int, default=14, help="demonstrations per task")
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--mode", choices=MODES, default="cartesian")
    rec.add_argument("--sessions-dir", default=None, help="also write the mocap sessions here")
    rec.set_defaults(func=_record)
    ses = sub.add_parser("sessions", help="write the simulated operator's mocap sessions")
    ses.add_argument("--task", choices=(*TASKS, "all"), required=True)
    ses.add_argument("--out", required=True)
    ses.add_argument("--n", type=int, default=1)
    ses.add_argument("--seed", type=int, default=0)
    ses.add_argument("--start", type=int, default=0, help="index of the first demonstration")
    ses.add_argument(
        "--task-names",
        action="store_true",
        help="name the files TASK-calibration and TASK (one demonstration per task)",
    )
    ses.add_argument("--format", choices=("mcap", "csv"), default="mcap")
    ses.set_defaults(func=_sessions)
    tea = sub.add_parser("teach", help="teach from recorded calibration and task sessions")
    tea.add_argument("--calibration", required=True)
    tea.add_argument("--session", required=True)
    tea.add_argument("--out", required=True)
    tea.add_argument("--mode", choices=MODES, default="cartesian")
    tea.add_argument(
        "--mapping",
        default=None,
        help="mapping file for ROS 2 bags given as --calibration/--session (docs/mocap_import.md)",
    )
    for phase in ("shoulder", "straight"):
        tea.add_argument(
            f"--{phase}-window",
            nargs=2,
            type=float,
            metavar=("T0", "T1"),
            default=None,
            help=f"{phase} calibration phase in s (default: from the recording's metadata)",
        )
    tea.set_defaults(func=_teach)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args))
    except FrameworkError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
