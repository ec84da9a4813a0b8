"""``task-log LOG.mcap``: inspect, export, plot and recover run logs.

Subcommands: ``summary`` (default), ``transitions [--json]``, ``export --topics ...
--format csv|json -o OUT``, ``export --ros2 [--topics ...] -o DIR`` (a rosbag2 bag),
``plot -o PNG``, ``recover -o FIXED`` (exit 0 if nothing was lost, 3 if the tail was
lost), as ``task-log COMMAND LOG ...`` or ``task-log LOG COMMAND ...``. LOG is a run log
or a ROS 2 bag of one (its folder or its ``.mcap`` file). Exit 2 for a missing or
unreadable file.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_INVALID, EXIT_TAIL_LOST = 0, 2, 3


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="task-log", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command")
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
        help="file (one topic, or JSON) or folder (CSV of several topics, a ROS 2 bag)",
    )
    pl = sub.add_parser("plot", help="3-D path by state and pose over time (PNG)")
    pl.add_argument("log")
    pl.add_argument("-o", "--output", required=True)
    pl.add_argument("--arm", help="the arm whose gripper to plot (default: the states' arm)")
    r = sub.add_parser("recover", help="rebuild a valid file from a truncated one")
    r.add_argument("log")
    r.add_argument("-o", "--output", required=True)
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


def _figures(result: dict[str, Any]) -> dict[str, Any]:
    """The checks' figures of a ``result`` metadata (those of the checks that ran)."""
    return {k: v for k, v in result.items() if k not in RESULT_KEYS}


def _summary(log: Any, as_json: bool) -> dict[str, Any]:
    run = log.metadata.get("run", {})
    per_state: dict[str, float] = {}
    for tr in log.transitions:
        per_state[tr["source"]] = per_state.get(tr["source"], 0.0) + float(tr["time_in_state"])
    info = {
        "file": str(log.path),
        "complete": log.complete,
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
        print(f"file:     {log.path}{'' if log.complete else '  (TRUNCATED)'}")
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
                print("figures:  " + ", ".join(f"{k} {v}" for k, v in figures.items()))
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


def _export(log: Any, topics: list[str], fmt: str, output: Path) -> None:
    if fmt == "json":
        body = {t: [{"t": m.t, **m.data} for m in log.topic(t)] for t in topics}
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(json.dumps(body))
        return
    targets = (
        {topics[0]: output}
        if len(topics) == 1
        else {t: output / (t.strip("/").replace("/", "_") + ".csv") for t in topics}
    )
    for topic, path in targets.items():
        rows = [{"t": m.t, **_flatten(m.data)} for m in log.topic(topic)]
        path.parent.mkdir(parents=True, exist_ok=True)
        columns = list(dict.fromkeys(k for row in rows for k in row))
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=columns or ["t"])
            w.writeheader()
            w.writerows(rows)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"summary", "transitions", "export", "plot", "recover"}
    if argv and argv[0] not in commands and not argv[0].startswith("-"):
        # ``task-log LOG [COMMAND ...]``: the log first, the command (default summary) after
        rest = argv[1:]
        command = rest.pop(0) if rest and rest[0] in commands else "summary"
        argv = [command, argv[0], *rest]
    args = build_parser().parse_args(argv)
    if args.command is None:
        build_parser().print_help()
        return EXIT_INVALID
    from orchestrator.logging.log_reader import LogError, read_log

    try:
        if args.command == "export" and args.ros2:
            from orchestrator.logging.ros2 import export_ros2

            chosen = [t for t in args.topics.split(",") if t] if args.topics else None
            print(export_ros2(args.log, args.output, chosen))
            return EXIT_OK
        if args.command == "export" and not args.topics:
            print("task-log: export needs --topics (or --ros2)", file=sys.stderr)
            return EXIT_INVALID
        if args.command == "recover":
            from orchestrator.logging.recover import recover_log

            report = recover_log(args.log, args.output)
            print(f"{args.output}: {report.messages} messages; {report.reason}")
            return EXIT_OK if report.complete else EXIT_TAIL_LOST
        log = read_log(args.log)
        if args.command == "summary":
            info = _summary(log, args.json)
            if args.json:
                print(json.dumps(info, indent=2))
        elif args.command == "transitions":
            if args.json:
                print(json.dumps(log.transitions, indent=2))
            else:
                _transitions_table(log.transitions)
        elif args.command == "export":
            topics = [t for t in args.topics.split(",") if t]
            missing = [t for t in topics if t not in log.counts()]
            if missing:
                print(
                    f"task-log: {args.log}: no topic {missing[0]!r} "
                    f"(topics: {', '.join(sorted(log.counts()))})",
                    file=sys.stderr,
                )
                return EXIT_INVALID
            _export(log, topics, args.format, Path(args.output))
        elif args.command == "plot":
            from orchestrator.logging.plots import plot_run

            print(plot_run(log, args.output, args.arm))
    except (LogError, ValueError, OSError) as err:
        print(f"task-log: {err}", file=sys.stderr)
        return EXIT_INVALID
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
