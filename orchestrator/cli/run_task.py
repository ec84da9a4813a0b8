"""``run-task TASK.yaml``: validate a task file and run it on the simulated Baxter.

Exit status: 0 the task ended in a success outcome, 1 in a failure outcome, 2 invalid
input (one line naming the file and the line, no traceback).

``run-task TASK.yaml --live [PORT]`` also serves the run to Foxglove as it happens (a
Foxglove WebSocket server on 127.0.0.1:PORT, 8765 by default; paced to the wall clock):
docs/logs.md (Live).

``run-task sweep TASK.yaml --seeds 0:1000 --workers 2`` runs many random worlds in
parallel instead (:mod:`orchestrator.sweep.cli`).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from orchestrator.exceptions import TaskFileError

EXIT_SUCCESS, EXIT_FAILURE, EXIT_INVALID = 0, 1, 2
#: the port of ``--live`` without one (Foxglove's default for a WebSocket connection)
LIVE_PORT = 8765


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run-task",
        description=__doc__.splitlines()[0],
        epilog="run-task sweep TASK.yaml --seeds 0:1000 --workers 2 [--ray local] [--out DIR]: "
        "the task over many random worlds in parallel, with a summary and a failure plot "
        "(run-task sweep --help)",
    )
    p.add_argument("task", nargs="?", help="the task file (YAML)")
    p.add_argument("--log", metavar="PATH", help="MCAP log (default: logs/<task>-<time>.mcap)")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--seed", type=int, help="draw the world from the file's ranges")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a field, e.g. states.pour.timeout=5 (repeatable)",
    )
    p.add_argument(
        "--validate", action="store_true", help="check the file and its goals (IK) without moving"
    )
    p.add_argument("--realtime", action="store_true", help="pace to the wall clock")
    p.add_argument(
        "--live",
        nargs="?",
        type=_port,
        const=LIVE_PORT,
        metavar="PORT",
        help=f"serve the run live to Foxglove on ws://127.0.0.1:PORT (default {LIVE_PORT}; "
        "implies --realtime)",
    )
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--diagram", metavar="FILE", help="write the state machine (Mermaid)")
    p.add_argument("--schema", action="store_true", help="print the task file JSON Schema")
    return p


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port in 1..65535, got {text!r}")
    return port


def main(argv: list[str] | None = None) -> int:
    raw = sys.argv[1:] if argv is None else argv
    if raw and raw[0] == "sweep":
        from orchestrator.sweep.cli import main as sweep_main

        return sweep_main(raw[1:])
    args = build_parser().parse_args(argv)
    if args.schema:
        from orchestrator.schema.models import TaskFile

        # every registered plug-in's parameters, each field with its description
        print(json.dumps(TaskFile.model_json_schema(by_alias=True), indent=2))
        return EXIT_SUCCESS
    if not args.task:
        print("run-task: error: a task file is required (or --schema)", file=sys.stderr)
        return EXIT_INVALID
    if args.live is not None and args.no_log:
        print("run-task: error: --live serves the log's messages: drop --no-log", file=sys.stderr)
        return EXIT_INVALID
    logging.basicConfig(
        level=logging.WARNING if args.quiet else logging.INFO if args.json else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    logging.getLogger("transitions").setLevel(logging.WARNING)  # its every callback
    from orchestrator.schema.loader import load_task_file

    try:
        # --validate checks the goals on the nominal robot; a run on the robot it runs
        loaded = load_task_file(args.task, args.overrides, check_world=args.validate)
        if args.diagram:
            from orchestrator.machine import TaskMachine

            Path(args.diagram).write_text(TaskMachine(loaded.task).mermaid())
        if args.validate:
            if not args.quiet:
                print(f"{args.task}: valid ({len(loaded.task.states)} states)")
            return EXIT_SUCCESS
        return _run(args, loaded, argv)
    except TaskFileError as err:
        for line in str(err).splitlines():  # one line a problem, each naming file and line
            print(f"run-task: {line}", file=sys.stderr)
        return EXIT_INVALID


def _run(args: argparse.Namespace, loaded: object, argv: list[str] | None) -> int:
    from orchestrator.cli.progress import Progress
    from orchestrator.exceptions import TaskRuntimeError
    from orchestrator.logging.live import LiveViewError, check_port
    from orchestrator.schema.loader import LoadedTask
    from orchestrator.session import run_task

    assert isinstance(loaded, LoadedTask)
    progress = Progress() if (sys.stderr.isatty() and not args.quiet) else None
    log_path = "" if args.no_log else args.log
    if args.live is not None:
        try:  # here: the writer process that serves it could only die of it
            check_port(args.live)
        except LiveViewError as err:
            print(f"run-task: {err}", file=sys.stderr)
            return EXIT_INVALID
        print(
            f"live view: ws://127.0.0.1:{args.live} "
            "(open it in Foxglove: Open connection -> Foxglove WebSocket)",
            file=sys.stderr,
        )
    try:
        result, path = run_task(
            loaded,
            seed=args.seed,
            log_path=log_path,
            realtime=args.realtime or args.live is not None,
            on_loop=progress.attach if progress else None,
            argv=["run-task", *(argv if argv is not None else sys.argv[1:])],
            live_port=args.live,
        )
    except TaskRuntimeError as err:
        print(f"run-task: {loaded.path}: {err}", file=sys.stderr)
        return EXIT_INVALID
    except LiveViewError as err:  # taken since the check (a log written in-process)
        print(f"run-task: {err}", file=sys.stderr)
        return EXIT_INVALID
    finally:
        if progress is not None:
            progress.done()
    if args.json:
        print(json.dumps({**result.to_dict(), "log": str(path) if path else None}))
    elif not args.quiet:
        status = "success" if result.success else "FAILURE"
        figures = "".join(
            f"; {k} {v:.4g}" if isinstance(v, float) else f"; {k} {v}"
            for k, v in result.figures.items()
        )
        print(
            f"{loaded.task.name}: {status}: {result.outcome} after {result.time:.2f} s "
            f"(wall {result.wall_s:.2f} s){figures}; {result.reason}"
        )
        if path is not None:
            print(f"log: {path}")
            if loaded.task.logging.format == "ros2":
                from orchestrator.session import ros2_bag_path

                print(f"bag: {ros2_bag_path(path)}")
    return EXIT_SUCCESS if result.success else EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
