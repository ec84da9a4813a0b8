"""``run-task teach TASK.yaml --skill NAME [--n N]``: record demonstrations of a skill.

The demonstrations go to the folder the skill's ``demos`` glob reads (or ``--out DIR``),
numbered after the highest number there (``<skill>_<NN>.mcap``), never overwriting one.
Without ``--session`` the seeded simulated operator performs the skill ``N`` times
(demonstration ``i`` by the operator of ``--seed`` and ``i``: the shipped set is 0..13 of
seed 0, the next ones continue it); with ``--session S.mcap --calibration C.mcap`` one
demonstration is taught from the recording. ``run-task learn TASK.yaml`` then trains on
the larger set, and ``run-task TASK.yaml`` uses it.

Exit status 0, 2 on invalid input or a failed demonstration (one line; nothing written
for it), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from hal.cli_output import at_least, output_problem, seed_value
from orchestrator.cli.run_task import (
    OneLineParser,
    add_overrides,
    add_version,
    print_problem,
    show_training,
)
from orchestrator.exceptions import TaskFileError
from orchestrator.schema.loader import LoadedTask

PROG = "run-task teach"
EXIT_OK, EXIT_INVALID = 0, 2
MODES = ("cartesian", "joint_mapping")


def build_parser() -> OneLineParser:
    p = OneLineParser(prog=PROG, description=__doc__.splitlines()[0].split(": ", 1)[1])
    add_version(p)
    p.add_argument("task", help="the task file (YAML)")
    p.add_argument(
        "--skill", metavar="NAME", help="the skill to teach (with --from-log: the failed state's)"
    )
    p.add_argument(
        "--from-log",
        type=Path,
        metavar="LOG",
        help="teach a correction in the world where this logged run failed",
    )
    p.add_argument(
        "--n",
        type=at_least(1),
        default=1,
        metavar="N",
        help="demonstrations to record (simulated operator; default 1)",
    )
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="write here instead of the skill's demo folder"
    )
    p.add_argument(
        "--seed",
        type=seed_value,
        default=0,
        help="the simulated operator's set seed (default 0, the shipped set's)",
    )
    p.add_argument("--mode", choices=MODES, default="cartesian", help="teleoperation mode")
    p.add_argument(
        "--session",
        type=Path,
        metavar="S.mcap",
        help="teach from this recorded task session (needs --calibration)",
    )
    p.add_argument(
        "--calibration", type=Path, metavar="C.mcap", help="the calibration recording of --session"
    )
    add_overrides(p, "scene.objects.bottle.xy=[0.7, -0.4]")
    p.add_argument("--json", action="store_true", help="print the files written as JSON")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    return p


def _problem(args: argparse.Namespace) -> str | None:
    session, calibration, out = args.session, args.calibration, args.out
    if args.from_log is not None:
        if session is not None or args.n != 1:
            return "--from-log teaches one correction, with the simulated operator"
        if not args.from_log.is_file():
            return f"--from-log {args.from_log}: no such log file"
    elif args.skill is None:
        return "the following arguments are required: --skill (or --from-log LOG)"
    if (session is None) != (calibration is None):
        return "--session and --calibration go together (a recording and its calibration)"
    if session is not None and args.n != 1:
        return "--n: a recording teaches one demonstration"
    for option, path in (("--session", session), ("--calibration", calibration)):
        if path is not None and not path.is_file():
            return f"{option} {path}: no such file"
    if out is not None:
        problem = output_problem(out, folder=True)
        if problem:
            return f"--out {out}: {problem}"
    return None


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    problem = _problem(args)
    if problem:
        print(f"{PROG}: error: {problem}", file=sys.stderr)
        return EXIT_INVALID
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    show_training(args.quiet)
    from orchestrator.exceptions import TaskRuntimeError
    from orchestrator.schema.loader import load_task_file
    from orchestrator.teaching import Recording, teach_skill

    try:
        # a skill's first demonstrations: its glob may match nothing yet
        loaded = load_task_file(args.task, args.overrides, check_world=False, check_demos=False)
        if args.from_log is not None:
            return _correct(args, loaded)
        if args.skill not in loaded.task.skills:
            names = ", ".join(loaded.task.skills) or "none"
            print(
                f"{PROG}: error: --skill {args.skill}: no such skill in {args.task} "
                f"(its skills: {names})",
                file=sys.stderr,
            )
            return EXIT_INVALID
        recording = None if args.session is None else Recording(args.session, args.calibration)
        say = None if args.quiet or args.json else _say
        files = teach_skill(
            loaded, args.skill, args.n, args.out, args.seed, args.mode, recording, say
        )
    except (TaskFileError, TaskRuntimeError) as err:
        return print_problem(PROG, err)
    if args.json:
        print(json.dumps({"skill": args.skill, "files": [str(p) for p in files]}))
    return EXIT_OK


def _correct(args: argparse.Namespace, loaded: LoadedTask) -> int:
    """``--from-log``: one correction in the failed world (errors raised to the caller)."""
    from orchestrator.correction import failure_of, teach_correction
    from orchestrator.replay import ReplayError, read_logged_run

    run = read_logged_run(args.from_log)
    failed = failure_of(run, loaded)
    if args.skill is not None and args.skill != failed.skill:
        raise ReplayError(
            f"--skill {args.skill}: the run failed in state {failed.state}, whose skill is "
            f"{failed.skill}"
        )
    say = None if args.quiet or args.json else _say
    path = teach_correction(loaded, args.from_log, args.out, args.seed, args.mode, say)
    if args.json:
        print(json.dumps({"skill": failed.skill, "state": failed.state, "files": [str(path)]}))
    return EXIT_OK


def _say(line: str) -> None:
    print(line)
