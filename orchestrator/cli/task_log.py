"""``task-log LOG.mcap``: inspect, export, plot and recover run logs.

Subcommands: ``summary`` (default), ``transitions [--json]``, ``export --topics ...
--format csv|json -o OUT``, ``export --ros2 [--topics ...] -o DIR`` (a rosbag2 bag),
``plot -o PNG``, ``recover -o FIXED`` (exit 0 if nothing was lost, 3 if the tail was
lost), as ``task-log COMMAND LOG ...`` or ``task-log LOG COMMAND ...``. LOG is a run log
or a ROS 2 bag of one (its folder or its ``.mcap`` file), finished or not (a log that
is being written, or one cut short, is summarised as far as it goes). ``-o -`` writes
text (CSV of one topic, JSON) to stdout; binary files and folders are refused.

Exit 2 for invalid input, one line: a missing or unreadable file, an MCAP file that is
not a run log (another tool's), a run log whose messages lack what a run writes, an
output that cannot be written. ``task-log ... | head`` ends quietly (exit as if read).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path
from typing import Any, TextIO

from hal.cli_output import STDOUT, os_problem, output_problem, reader_may_leave
from hal.exceptions import did_you_mean
from orchestrator.cli.run_task import OneLineParser, add_version, format_figures

EXIT_OK, EXIT_INVALID, EXIT_TAIL_LOST, EXIT_SIGINT = 0, 2, 3, 130
PROG = "task-log"
COMMANDS = ("summary", "transitions", "export", "plot", "recover")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog=PROG, description=__doc__.splitlines()[0])
    add_version(p)
    sub = p.add_subparsers(dest="command", metavar="{" + ",".join(COMMANDS) + "}")
    s = sub.add_parser("summary", help="task, outcome, time per state, topics")
    s.add_argument("log")
    s.add_argument("--json", action="store_true")
    t = sub.add_parser("transitions", help="the state changes")
    t.add_argument("log")
    t.add_argument("--json", action="store_true")
    e = sub.add_parser(
        "export", help="messages of chosen topics as CSV or JSON, or the log as a ROS 2 bag"
    )
    e.add_argument("log")
    e.add_argument("--topics", help="comma-separated topics (with --ros2: default all)")
    e.add_argument("--format", choices=("csv", "json"), default="csv")
    e.add_argument(
        "--ros2",
        action="store_true",
        help="write a rosbag2 bag (metadata.yaml and an MCAP file, CDR) in the folder -o",
    )
    e.add_argument(
        "-o",
        "--output",
        required=True,
        help="file (one topic, or JSON; - for stdout) or folder (CSV of several topics, "
        "a ROS 2 bag)",
    )
    pl = sub.add_parser("plot", help="3-D path by state and pose over time (PNG)")
    pl.add_argument("log")
    pl.add_argument("-o", "--output", required=True, help="the PNG file")
    pl.add_argument("--arm", help="the arm whose gripper to plot (default: the states' arm)")
    r = sub.add_parser("recover", help="rebuild a valid file from a truncated one")
    r.add_argument("log")
    r.add_argument("-o", "--output", required=True, help="the recovered MCAP file")
    return p


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(data, dict):
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}{k}."))
    elif isinstance(data, list) and all(isinstance(v, str) for v in data):
        out[prefix[:-1]] = ",".join(data)  # names (who holds an object, a state's arms)
    elif isinstance(data, list) and all(not isinstance(v, (dict, list)) for v in data):
        for i, v in enumerate(data):
            out[f"{prefix}{i}"] = v
    else:
        out[prefix[:-1]] = json.dumps(data) if isinstance(data, (dict, list)) else data
    return out


#: the result's own keys; every other one is a check's figure (``poured_ml``, ...)
RESULT_KEYS = ("outcome", "success", "reason", "time", "states", "wall_s", "checks", "error")
#: what every ``/task/transitions`` message of a run has, and its JSON type
TRANSITION_FIELDS = {
    "time": float,
    "source": str,
    "dest": str,
    "trigger": str,
    "time_in_state": float,
}


def _figures(result: dict[str, Any]) -> dict[str, Any]:
    """The checks' figures of a ``result`` metadata (those of the checks that ran)."""
    return {k: v for k, v in result.items() if k not in RESULT_KEYS}


def _of_type(value: Any, kind: type) -> bool:
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, kind)


def run_log_problem(log: Any) -> str | None:
    """Why ``log`` is not a run log the commands can show (None: it is): no ``run``
    metadata (another tool's MCAP), a transition without its fields, a ``result`` whose
    checks are not records. A log cut short (no ``result``, fewer messages) is fine."""
    if not isinstance(log.metadata.get("run"), dict):
        topics = sorted(log.counts())
        shown = ", ".join(topics[:5]) + (", ..." if len(topics) > 5 else "")
        return (
            "not a run log: no 'run' metadata (another tool's MCAP file, or a log cut "
            f"before its first records); topics: {shown or 'none'}"
        )
    for i, tr in enumerate(log.transitions):
        for name, kind in TRANSITION_FIELDS.items():
            if not _of_type(tr.get(name), kind):
                return (
                    f"/task/transitions message {i}: field {name!r}: expected "
                    f"{'a string' if kind is str else 'a number'}, got {tr.get(name)!r} "
                    f"(a transition has {', '.join(TRANSITION_FIELDS)})"
                )
    checks = log.result.get("checks", [])
    if not isinstance(checks, list) or not all(isinstance(c, dict) for c in checks):
        return f"result metadata: field 'checks': expected a list of records, got {checks!r}"
    return None


def _summary(log: Any, as_json: bool) -> dict[str, Any]:
    run = log.metadata.get("run", {})
    per_state: dict[str, float] = {}
    for tr in log.transitions:
        per_state[tr["source"]] = per_state.get(tr["source"], 0.0) + float(tr["time_in_state"])
    writer = None
    if not log.complete:  # a run may be writing it now
        from orchestrator.logging.mcap_logger import LogLock

        writer = LogLock.holder(log.path)
    info = {
        "file": str(log.path),
        "complete": log.complete,
        "being_written": writer is not None,
        "task": run.get("task"),
        "seed": run.get("seed"),
        "version": run.get("version"),
        "result": log.result or None,
        "figures": _figures(log.result),
        "time_per_state": per_state,
        "topics": dict(sorted(log.counts().items())),
        "attachments": sorted(log.attachments),
    }
    if not as_json:
        res = log.result
        state = "" if log.complete else "  (TRUNCATED)"
        if writer is not None:
            state = f"  (TRUNCATED: being written by pid {writer})"
        print(f"file:     {log.path}{state}")
        print(f"task:     {run.get('task')}  seed {run.get('seed')}  version {run.get('version')}")
        if res:
            verdict = "success" if res.get("success") else "failure"
            print(f"outcome:  {res.get('outcome')} ({verdict})  {res.get('time')} s")
            if res.get("reason"):
                print(f"reason:   {res['reason']}")
            if res.get("error"):
                print(f"error:    {res['error']}")
            figures = _figures(res)
            if figures:
                print(f"figures:  {format_figures(figures)}")
            checks = res.get("checks") or []
            if checks:
                print("checks:")
                for c in checks:
                    mark = "passed" if c.get("passed") else "FAILED"
                    print(
                        f"  {c.get('state', ''):<20} {c.get('check', ''):<10} {mark}  "
                        f"{c.get('reason', '')}"
                    )
        else:
            print("outcome:  none recorded (the run did not finish)")
        print("time per state:")
        for name, secs in per_state.items():
            print(f"  {name:<20} {secs:8.2f} s")
        print("topics:")
        for topic, n in sorted(log.counts().items()):
            print(f"  {topic:<28} {n:8d}")
    return info


def _transitions_table(rows: list[dict[str, Any]]) -> None:
    print(f"{'time':>8}  {'source':<16} {'dest':<16} {'trigger':<18} {'in state':>8}  reason")
    for r in rows:
        print(
            f"{r['time']:8.2f}  {r['source']:<16} {r['dest']:<16} {r['trigger']:<18} "
            f"{r['time_in_state']:8.2f}  {r.get('reason', '')}"
        )


def _write_csv(stream: TextIO, rows: list[dict[str, Any]]) -> None:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    w = csv.DictWriter(stream, fieldnames=columns or ["t"])
    w.writeheader()
    w.writerows(rows)


def _export(log: Any, topics: list[str], fmt: str, output: str) -> list[str]:
    """Write the messages of ``topics``; returns what was written (nothing for stdout)."""
    if fmt == "json":
        body = {t: [{"t": m.t, **m.data} for m in log.topic(t)] for t in topics}
        if output == STDOUT:
            sys.stdout.write(json.dumps(body) + "\n")
            return []
        path = Path(output)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(body))
        return [str(path)]
    rows = {t: [{"t": m.t, **_flatten(m.data)} for m in log.topic(t)] for t in topics}
    if output == STDOUT:  # one topic (checked)
        _write_csv(sys.stdout, rows[topics[0]])
        return []
    targets = (
        {topics[0]: Path(output)}
        if len(topics) == 1
        else {t: Path(output) / (t.strip("/").replace("/", "_") + ".csv") for t in topics}
    )
    for topic, path in targets.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as f:
            _write_csv(f, rows[topic])
    return [str(p) for p in targets.values()]


def _output_refusal(args: argparse.Namespace) -> str | None:
    """Why ``-o`` cannot be written (``-`` where the output is not text), None if it can."""
    out = args.output
    several = args.command == "export" and not args.ros2 and args.format == "csv"
    several = several and len([t for t in (args.topics or "").split(",") if t]) > 1
    if out == STDOUT:
        if args.command == "plot":
            return "-o -: plot writes a PNG file, not stdout; give a file name"
        if args.command == "recover":
            return "-o -: recover writes an MCAP file, not stdout; give a file name"
        if args.ros2:
            return "-o -: a ROS 2 bag is a folder, not stdout; give a folder"
        if several:
            return (
                "-o -: the CSV of several topics is a folder of files; give a folder, "
                "one topic, or --format json"
            )
        return None
    problem = output_problem(out, folder=several or (args.command == "export" and args.ros2))
    return f"-o {out}: {problem}" if problem else None


def _arguments(argv: list[str]) -> list[str]:
    """``task-log LOG [COMMAND ...]`` as ``task-log COMMAND LOG ...`` (default summary);
    a first word that is neither a command nor a log file is left to the parser's
    "invalid choice" (``task-log sumary LOG``)."""
    if not argv or argv[0] in COMMANDS or argv[0].startswith("-"):
        return argv
    first = Path(argv[0])
    if not (first.exists() or first.suffix or os.sep in argv[0]):
        return argv  # a misspelt command
    rest = argv[1:]
    if rest and not rest[0].startswith("-") and rest[0] not in COMMANDS:
        return [rest[0], *argv[:1], *rest[1:]]  # the parser names it: "invalid choice"
    command = rest.pop(0) if rest and rest[0] in COMMANDS else "summary"
    return [command, argv[0], *rest]


def main(argv: list[str] | None = None) -> int:
    with reader_may_leave():
        try:
            return _main(list(sys.argv[1:] if argv is None else argv))
        except KeyboardInterrupt:
            print(f"{PROG}: interrupted", file=sys.stderr)
            return EXIT_SIGINT


def _main(argv: list[str]) -> int:
    parser = build_parser()
    argv = _arguments(argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        parser.error(
            f"argument command: invalid choice: {argv[0]!r} (choose from "
            f"{', '.join(COMMANDS)}; LOG may come first){did_you_mean(argv[0], COMMANDS)}"
        )
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_INVALID
    if args.command in ("export", "plot", "recover"):  # the commands with -o
        refusal = _output_refusal(args)
        if refusal:
            print(f"{PROG}: {refusal}", file=sys.stderr)
            return EXIT_INVALID
    from orchestrator.logging.log_reader import LogError, read_log

    try:
        if args.command == "export" and args.ros2:
            from orchestrator.logging.ros2 import export_ros2

            chosen = [t for t in args.topics.split(",") if t] if args.topics else None
            print(export_ros2(args.log, args.output, chosen))
            return EXIT_OK
        if args.command == "export" and not args.topics:
            print(f"{PROG}: export needs --topics (or --ros2)", file=sys.stderr)
            return EXIT_INVALID
        if args.command == "recover":
            from orchestrator.logging.recover import recover_log

            report = recover_log(args.log, args.output)
            print(f"{args.output}: {report.messages} messages; {report.reason}")
            return EXIT_OK if report.complete else EXIT_TAIL_LOST
        log = read_log(args.log)
        if args.command == "export":
            topics = [t for t in args.topics.split(",") if t]
            missing = [t for t in topics if t not in log.counts()]
            if missing:
                print(
                    f"{PROG}: {args.log}: no topic {missing[0]!r} "
                    f"(topics: {', '.join(sorted(log.counts()))})",
                    file=sys.stderr,
                )
                return EXIT_INVALID
            for written in _export(log, topics, args.format, args.output):
                print(written)
            return EXIT_OK
        problem = run_log_problem(log)
        if problem:
            print(f"{PROG}: {args.log}: {problem}", file=sys.stderr)
            return EXIT_INVALID
        if args.command == "summary":
            info = _summary(log, args.json)
            if args.json:
                print(json.dumps(info, indent=2))
        elif args.command == "transitions":
            if args.json:
                print(json.dumps(log.transitions, indent=2))
            else:
                _transitions_table(log.transitions)
        elif args.command == "plot":
            from orchestrator.logging.plots import plot_run

            print(plot_run(log, args.output, args.arm))
    except OSError as err:
        print(f"{PROG}: {os_problem(err)}", file=sys.stderr)
        return EXIT_INVALID
    except (LogError, ValueError) as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return EXIT_INVALID
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
