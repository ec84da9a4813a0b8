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

Every command prints what it wrote (one JSON line). Output paths are checked before any
work: a folder where a file is expected (or the reverse), a path under a file, or one that
cannot be written is invalid input; ``-`` (stdout) is refused, the outputs being MCAP
files and folders of them.

Exit status 0 on success, 2 on invalid input or a framework error (e.g. a failed
calibration: nothing is written), with a one-line message on stderr; 130 on Ctrl-C. A
reader that stops reading (``... | head``) ends the output quietly, the status unchanged.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from hal.cli_output import STDOUT, at_least, output_problem, reader_may_leave
from hal.exceptions import FrameworkError
from hal.mocap.mapping import read_mapping
from hal.mocap.mcap_io import write_session_mcap
from hal.mocap.session import MocapSession, read_session
from hal.mocap.vicon_csv import write_vicon_csv
from hal.sim.human_operator import HumanOperator
from hal.sim.operator.gripper_buttons import session_source
from hal.sim.operator.motion_file import operator_motion, task_names
from hal.sim.operator.scene import build_robot
from hal.teleop.calibration import Calibration, calibrate
from hal.teleop.session_report import SessionReport
from hal.teleop.simulated import (
    check_mode_for,
    demo_seed,
    outcome,
    record_simulated,
    robot_reference,
    scene_from_metadata,
)
from hal.teleop.teach import MODES, teach, tracked_objects

logger = logging.getLogger("hal.teleop")

PROG = "python -m hal.teleop"
EXIT_OK, EXIT_INVALID, EXIT_SIGINT = 0, 2, 130
#: the output name that means stdout (refused: every output is an MCAP file or a folder)


# -- the command-line habits of run-task and task-log (orchestrator/cli/run_task.py has
# the same helpers; hal does not import the orchestrator) ---------------------------------
class _Parser(argparse.ArgumentParser):
    """Argument errors as one line (``PROG: error: ...``), exit status 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INVALID)


def _output_problem(path: str | Path, folder: bool = False) -> str | None:
    """Why the file (or folder) ``path`` cannot be written here (every output of this
    command is an MCAP file or a folder: not stdout), None when it can."""
    if str(path) == STDOUT:
        return "- (stdout) is not an output here: it is an MCAP file or a folder of them"
    return output_problem(path, folder)


class _InvalidOutput(FrameworkError):
    """An output path a command cannot write (one line, exit 2)."""


def _check_output(option: str, path: str | Path | None, folder: bool = False) -> None:
    problem = None if path is None else _output_problem(path, folder)
    if problem:
        raise _InvalidOutput(f"{option} {path}: {problem}")


def _tasks(name: str) -> tuple[str, ...]:
    return task_names() if name == "all" else (name,)


def _record(args: argparse.Namespace) -> int:
    _check_output("--out", args.out, folder=True)
    _check_output("--sessions-dir", args.sessions_dir, folder=True)
    started = time.perf_counter()
    summary: list[str] = []
    for task in _tasks(args.task):  # a mode a task's robot does not take: before any work
        check_mode_for(task, args.mode)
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
            _print_report(res.report, path.name)
    elapsed = time.perf_counter() - started
    print(json.dumps({"demonstrations": len(summary), "seconds": round(elapsed, 2)}))
    return 0


def _sessions(args: argparse.Namespace) -> int:
    _check_output("--out", args.out, folder=True)
    out = Path(args.out)
    written: list[str] = []
    for task in _tasks(args.task):
        for i in range(args.start, args.start + args.n):
            op = HumanOperator(robot_reference(task), demo_seed(args.seed, task, i))
            for kind, session in (
                ("calibration", op.calibration_session()),
                ("task", op.task_session(task)[0]),
            ):
                name = session.source
                if args.task_names:
                    name = f"{task}-calibration" if kind == "calibration" else task
                if args.format == "csv":
                    path = write_vicon_csv(out / f"{name}.csv", session)
                else:
                    path = write_session_mcap(out / f"{name}.mcap", session)
                written.append(str(path))
    print(json.dumps({"sessions": len(written), "files": written}))
    return 0


def _teach(args: argparse.Namespace) -> int:
    _check_output("--out", args.out)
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
        session_source(session, robot),
        arm=operator_motion(task).side,
        mode=args.mode,
        out_path=args.out,
        metadata={"task": task, "session": Path(args.session).stem},
        on_finish=outcome(task, scene, path),  # type: ignore[arg-type]
    )
    _print_report(res.report)
    print(json.dumps({"file": str(res.path), "samples": len(res.demonstration)}))
    return 0


def _print_report(report: SessionReport | None, name: str = "") -> None:
    """The session report, one line an arm (stderr: stdout keeps its one JSON line)."""
    if report is None:
        return
    for line in report.lines():
        print(f"{PROG}: {name + ': ' if name else ''}{line}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    import hal

    parser = _Parser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"{PROG} {hal.__version__}")
    parser.add_argument("--verbose", action="store_true", help="log each file written")
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="record demonstrations from the simulated operator")
    rec.add_argument("--task", choices=(*task_names(), "all"), required=True)
    rec.add_argument("--out", required=True, help="output folder")
    rec.add_argument("--n", type=at_least(1), default=14, help="demonstrations per task")
    rec.add_argument("--seed", type=at_least(0), default=0)
    rec.add_argument("--mode", choices=MODES, default="cartesian")
    rec.add_argument("--sessions-dir", default=None, help="also write the mocap sessions here")
    rec.set_defaults(func=_record)
    ses = sub.add_parser("sessions", help="write the simulated operator's mocap sessions")
    ses.add_argument("--task", choices=(*task_names(), "all"), required=True)
    ses.add_argument("--out", required=True)
    ses.add_argument("--n", type=at_least(1), default=1)
    ses.add_argument("--seed", type=at_least(0), default=0)
    ses.add_argument(
        "--start", type=at_least(0), default=0, help="index of the first demonstration"
    )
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
    with reader_may_leave():
        try:  # the --task choices read every motion file: a bad one is one line
            parser = build_parser()
        except FrameworkError as err:
            print(f"{PROG}: {err}", file=sys.stderr)
            return EXIT_INVALID
        args = parser.parse_args(argv)
        logging.basicConfig(
            level=logging.INFO if args.verbose else logging.WARNING,
            format="%(levelname)s %(name)s: %(message)s",
        )
        try:
            return int(args.func(args))
        except FrameworkError as err:
            print(f"{PROG}: {err}", file=sys.stderr)
            return EXIT_INVALID
        except OSError as err:  # a write the checks could not foresee (a full disk)
            what = err.strerror or str(err)
            print(
                f"{PROG}: {err.filename}: {what}" if err.filename else f"{PROG}: {what}",
                file=sys.stderr,
            )
            return EXIT_INVALID
        except KeyboardInterrupt:
            print(f"{PROG}: interrupted", file=sys.stderr)
            return EXIT_SIGINT
