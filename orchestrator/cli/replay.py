"""``run-task replay LOG [--task OTHER.yaml] [--models logged|current]``: run a log again.

Re-runs the logged run's world, seed and overrides (from the log's metadata and
attachments) with its own task file or another one, with the models attached to the log
(``logged``, the default) or the ones the task file trains now (``current``), and prints
both outcomes side by side. The new log goes beside the old one (``LOG.replayN.mcap``)
unless ``--log`` or ``--no-log`` says otherwise.

Exit status 0 the replay succeeded, 1 it failed, 2 invalid input (one line), 130 on
Ctrl-C.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import Any

from hal.cli_output import STDOUT
from orchestrator.cli.run_task import (
    OneLineParser,
    add_version,
    exit_status,
    print_problem,
    show_training,
)
from orchestrator.exceptions import TaskFileError, TaskRuntimeError

PROG = "run-task replay"
EXIT_INVALID = 2
#: result keys shown side by side, in this order (then the figures)
ROWS = ("outcome", "success", "time", "states", "reason")


def build_parser() -> OneLineParser:
    p = OneLineParser(prog=PROG, description=__doc__.splitlines()[0].split(": ", 1)[1])
    add_version(p)
    p.add_argument("log", type=Path, help="the MCAP log of a run")
    p.add_argument(
        "--task",
        type=Path,
        metavar="OTHER.yaml",
        help="run this task file instead of the logged one (the logged world kept)",
    )
    p.add_argument(
        "--models",
        choices=("logged", "current"),
        default="logged",
        help="the log's models (default) or the task file's current ones",
    )
    p.add_argument("--log", dest="out", metavar="PATH", help="the new log (default: beside LOG)")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--json", action="store_true", help="print both results as JSON")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    return p


def free_replay_path(log: Path) -> Path:
    """``LOG.replayN.mcap`` beside ``log``, the first N not taken."""
    n = 1
    while (path := log.with_name(f"{log.stem}.replay{n}.mcap")).exists():
        n += 1
    return path


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    if not args.log.is_file():
        print(f"{PROG}: error: {args.log}: no such log file", file=sys.stderr)
        return EXIT_INVALID
    if args.out == STDOUT:
        print(f"{PROG}: error: --log -: the log is an MCAP file; give a file name", file=sys.stderr)
        return EXIT_INVALID
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    show_training(args.quiet)
    from orchestrator.replay import replay

    out = "" if args.no_log else (args.out or free_replay_path(args.log))
    try:
        done = replay(args.log, args.task, args.models, out, argv=["run-task", "replay", *argv])
    except (TaskFileError, TaskRuntimeError) as err:
        return print_problem(PROG, err)
    new = done.result.to_dict()
    if args.json:
        print(json.dumps({"logged": done.logged.result, "replay": new, "log": str(done.log)}))
    elif not args.quiet:
        print(side_by_side(done.logged.result, new))
        if done.log is not None:
            print(f"log: {done.log}")
    return exit_status(done.result.success, done.result.signal)


def side_by_side(logged: dict[str, str], new: dict[str, Any]) -> str:
    """The two results as a table: a row per key, the logged value and the replayed one."""
    skip = {"checks", "wall_s", "signal", "contracts"}
    keys = [*ROWS, *(k for k in new if k not in ROWS and k not in skip)]
    keys += [k for k in logged if k not in keys and k not in skip]
    rows = [("", "logged", "replay")]
    for key in keys:
        rows.append((key, _text(logged.get(key)), _text(new.get(key))))
    rows.append(
        ("spreads asked", _farthest(logged.get("contracts")), _farthest(new.get("contracts")))
    )
    width = [max(len(r[i]) for r in rows) for i in range(2)]
    lines = [f"{r[0]:<{width[0]}}  {r[1]:<{width[1]}}  {r[2]}".rstrip() for r in rows]
    differ = [r[0] for r in rows[1:] if r[1] != r[2]]
    lines.append("same outcome" if not differ else f"differ: {', '.join(differ)}")
    return "\n".join(lines)


def _farthest(contracts: Any) -> str:
    """The farthest request outside a skill's demonstrations, ``state skill: N``."""
    if isinstance(contracts, str):
        contracts = json.loads(contracts)
    if not contracts:
        return "-"
    worst = max(contracts, key=lambda c: max(c["start_spreads"], c["goal_spreads"]))
    value = max(worst["start_spreads"], worst["goal_spreads"])
    return f"{value:.1f} ({worst['state']})"


def _text(value: Any) -> str:
    """A value as the log's metadata writes it (plain strings; structures as JSON)."""
    if value is None:
        return "-"
    if isinstance(value, str):
        try:
            parsed = json.loads(value)
        except ValueError:
            return value
        return _text(parsed) if not isinstance(parsed, str) else parsed
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return ", ".join(_text(v) for v in value)
    return str(value)
