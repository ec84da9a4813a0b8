"""``run-task TASK.yaml``: validate a task file and run it on the simulated Baxter.

Exit status: 0 the task ended in a success outcome, 1 in a failure outcome, 2 invalid
input (one line naming the file and the field, no traceback), 130 interrupted by SIGINT
(Ctrl-C), 143 by SIGTERM (the log is finished either way).

``run-task TASK.yaml --diagram FILE`` writes the state machine (Mermaid) and runs nothing
(``-`` for stdout); ``--validate`` makes every check of a run, the goals and the skills'
contracts too, on the nominal robot, and moves nothing (a run makes them on its own robot
before it moves: :func:`orchestrator.contracts.check_contracts`).

``run-task TASK.yaml --live [PORT]`` also serves the run to Foxglove as it happens (a
Foxglove WebSocket server on 127.0.0.1:PORT, 8765 by default; paced to the wall clock):
docs/logs.md (Live).

``run-task sweep TASK.yaml --seeds 0:1000 --workers 2`` runs many random worlds in
parallel instead (:mod:`orchestrator.sweep.cli`).

One-line argument errors and ``--version`` live here (``task-log`` imports them); ``-``
for stdout, output paths checked before any work and a reader that stops reading
(``run-task ... | head``) are :mod:`hal.cli_output`'s, which every command shares. A closed
stdout is not an error of the command: its output goes to ``os.devnull`` and the exit
status stays what the command did (the job's outcome, ``recover``'s 3), silently; 141
(SIGPIPE, as coreutils) would hide that status and is not in the table above.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn

from hal.cli_output import (
    STDOUT,
    os_problem,
    output_problem,
    reader_may_leave,
    seed_value,
)
from orchestrator.exceptions import Stopped, TaskFileError

EXIT_SUCCESS, EXIT_FAILURE, EXIT_INVALID = 0, 1, 2
PROG = "run-task"
#: the output name that means stdout
#: the subcommands ``main`` dispatches on its first argument, with their usage
SUBCOMMANDS = {
    "sweep": "sweep TASK [--seeds A:B] [--workers N] [--ray ADDRESS] [--out DIR] ...",
    "teach": "teach TASK --skill NAME [--n N] [--out DIR] [--session S --calibration C]",
    "learn": "learn TASK [--skill NAME] [--json]",
    "replay": "replay LOG [--task OTHER.yaml] [--models logged|current] [--log PATH]",
}
#: the port of ``--live`` without one (Foxglove's default for a WebSocket connection)
LIVE_PORT = 8765


# -- what every command of the package does the same way ----------------------------------
class OneLineParser(argparse.ArgumentParser):
    """Argument errors as one line (``PROG: error: ...``), exit status 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INVALID)


def add_overrides(parser: argparse.ArgumentParser, example: str) -> None:
    """``--set KEY=VALUE`` (repeatable): a field of the task file overridden."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a field, e.g. {example} (repeatable)",
    )


def version_text(prog: str) -> str:
    """``PROG VERSION`` (the installed package's version) for ``--version``."""
    from orchestrator import __version__

    return f"{prog} {__version__}"


def add_version(parser: argparse.ArgumentParser) -> None:
    """``--version`` (no short option: ``-v`` means nothing in these commands)."""
    parser.add_argument("--version", action="version", version=version_text(parser.prog))


def print_problem(prog: str, err: Exception) -> int:
    """A task file's problems (one line each, naming file, line and field) or a run's
    error, on stderr after ``prog``; returns the exit status of invalid input (2)."""
    for line in str(err).splitlines() or [type(err).__name__]:
        print(f"{prog}: {line}", file=sys.stderr)
    return EXIT_INVALID


def show_training(quiet: bool) -> None:
    """Print what is trained (a first run trains for seconds) and where the model went, one
    line each on stderr, unless ``quiet``."""
    log = logging.getLogger("orchestrator.training")
    log.propagate = False
    for handler in list(log.handlers):
        log.removeHandler(handler)
    if quiet:
        log.setLevel(logging.WARNING)
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{PROG}: %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)


def format_figures(figures: Mapping[str, Any]) -> str:
    """What the checks measured, ``name value, ...`` (4 significant digits; ``none`` for
    a figure without a value, e.g. ``held_by`` when no gripper holds the object)."""
    return ", ".join(
        f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {'none' if v is None else v}"
        for k, v in figures.items()
    )


# -- run-task ------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description=__doc__.splitlines()[0],
        epilog="run-task sweep TASK.yaml --seeds 0:1000 --workers 2 [--ray local] [--out DIR]: "
        "the task over many random worlds in parallel, with a summary and a failure plot "
        "(run-task sweep --help)",
    )
    add_version(p)
    p.add_argument("task", nargs="?", help="the task file (YAML)")
    p.add_argument("--log", metavar="PATH", help="MCAP log (default: logs/<task>-<time>.mcap)")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--seed", type=seed_value, help="draw the world from the file's ranges")
    add_overrides(p, "states.pour.timeout=5")
    p.add_argument(
        "--validate",
        action="store_true",
        help="check the file, its goals (IK) and the skills' contracts without moving",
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
    p.add_argument(
        "--diagram",
        metavar="FILE",
        help="write the state machine (Mermaid; - for stdout) and run nothing",
    )
    p.add_argument("--schema", action="store_true", help="print the task file JSON Schema")
    # the generated usage, then a line per subcommand (dispatched before the parser runs)
    usage = p.format_usage().removeprefix("usage: ").rstrip()
    p.usage = usage + "".join(
        f"\n       {PROG} {text}  ({PROG} {name} --help)" for name, text in SUBCOMMANDS.items()
    )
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
    raw = list(sys.argv[1:] if argv is None else argv)
    previous = _stop_on_signals()
    with reader_may_leave():
        try:
            return _main(raw)
        except KeyboardInterrupt as stop:  # before or after the loop (the loop's is an outcome)
            # a stop that names its signal (the sweep's SIGTERM) exits with that signal's status
            signum = stop.signum if isinstance(stop, Stopped) else signal.SIGINT
            print(f"{PROG}: interrupted by {signal.Signals(signum).name}", file=sys.stderr)
            return 128 + int(signum)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def _raise_stopped(signum: int, frame: object) -> None:
    raise Stopped(signum)


def _stop_on_signals() -> dict[int, Any]:
    """SIGTERM and SIGHUP outside the control loop (while training, say) raise
    :class:`~orchestrator.exceptions.Stopped`: the command stops as on Ctrl-C, with that
    signal's exit status (143, 129) and one line (the control loop installs its own
    handlers while it runs: there they end the run with an outcome)."""
    previous: dict[int, Any] = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            previous[sig] = signal.signal(sig, _raise_stopped)
        except ValueError:  # not the main thread (a test calling main)
            break
    return previous


def _main(raw: list[str]) -> int:
    if raw and raw[0] == "sweep":
        from orchestrator.sweep.cli import main as sweep_main

        return sweep_main(raw[1:])
    if raw and raw[0] == "learn":
        from orchestrator.cli.learn import main as learn_main

        return learn_main(raw[1:])
    if raw and raw[0] == "replay":
        from orchestrator.cli.replay import main as replay_main

        return replay_main(raw[1:])
    if raw and raw[0] == "teach":
        from orchestrator.cli.teach import main as teach_main

        return teach_main(raw[1:])
    args = build_parser().parse_args(raw)
    if args.schema:
        from orchestrator.schema.models import TaskFile

        # every registered plug-in's parameters, each field with its description
        print(json.dumps(TaskFile.model_json_schema(by_alias=True), indent=2))
        return EXIT_SUCCESS
    problem = _argument_problem(args)
    if problem:
        print(f"{PROG}: error: {problem}", file=sys.stderr)
        return EXIT_INVALID
    logging.basicConfig(
        level=logging.WARNING if args.quiet else logging.INFO if args.json else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    logging.getLogger("transitions").setLevel(logging.WARNING)  # its every callback
    show_training(args.quiet)
    from orchestrator.schema.loader import load_task_file

    try:
        # the names, parameters and files here; the goals and the contracts on one robot:
        # --validate's the nominal one, a run's the one it runs; a diagram needs the machine
        loaded = load_task_file(args.task, args.overrides, check_world=False)
        records = None
        if args.validate:
            from orchestrator.contracts import validate_world

            _, records = validate_world(loaded)  # warnings logged
        if args.diagram:
            code = _write_diagram(args, loaded)
            if code != EXIT_SUCCESS or records is None:
                return code
        if records is not None:
            if not args.quiet:
                print(f"{args.task}: valid ({len(loaded.task.states)} states)")
                for record in records:
                    flag = " WARNING" if record.verdict != "inside" else ""
                    print(
                        f"  {record.state}: skill {record.skill} asked {record.spreads:.1f} "
                        f"demonstration spreads out (start {record.start_spreads:.1f}, goal "
                        f"{record.goal_spreads:.1f}){flag}"
                    )
            return EXIT_SUCCESS
        return _run(args, loaded, raw)
    except TaskFileError as err:
        for line in str(err).splitlines():  # one line a problem, each naming file and line
            print(f"{PROG}: {line}", file=sys.stderr)
        return EXIT_INVALID


def _argument_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the arguments together, before anything is loaded."""
    if not args.task:
        names = ", ".join(SUBCOMMANDS)
        return f"a task file is required (or --schema, or a subcommand: {names})"
    if args.live is not None and args.no_log:
        return "--live serves the log's messages: drop --no-log"
    if args.log == STDOUT:
        return "--log -: the log is an MCAP file, not written to stdout; give a file name"
    if args.diagram and args.diagram != STDOUT:
        folder = Path(args.diagram).parent
        if not folder.exists():  # not created: a diagram goes beside what it is for
            return f"--diagram {args.diagram}: no folder {folder}"
        problem = output_problem(args.diagram)
        if problem:
            return f"--diagram {args.diagram}: {problem}"
    return None


def _write_diagram(args: argparse.Namespace, loaded: Any) -> int:
    from orchestrator.machine import TaskMachine

    text = TaskMachine(loaded.task).mermaid().rstrip("\n") + "\n"
    if args.diagram == STDOUT:
        sys.stdout.write(text)
        return EXIT_SUCCESS
    try:
        Path(args.diagram).write_text(text)
    except OSError as err:
        print(f"{PROG}: error: --diagram: cannot write {os_problem(err)}", file=sys.stderr)
        return EXIT_INVALID
    if not args.quiet:
        print(f"diagram: {args.diagram}")
    return EXIT_SUCCESS


#: the reason ``orchestrator.session`` gives the run a signal stopped (the outcome is the
#: machine's failure final, ``failed``)
def exit_status(success: bool, stopped_by: int | None) -> int:
    """The exit status of a run: 0 success, 128 + N for a run that signal N stopped (130
    SIGINT, 143 SIGTERM), else 1."""
    if success:
        return EXIT_SUCCESS
    return EXIT_FAILURE if stopped_by is None else 128 + stopped_by


def _run(args: argparse.Namespace, loaded: object, raw: list[str]) -> int:
    from hal.scene import SceneObjectError
    from orchestrator.cli.progress import Progress
    from orchestrator.exceptions import TaskRuntimeError
    from orchestrator.logging.live import LiveViewError, check_port
    from orchestrator.schema.loader import LoadedTask
    from orchestrator.session import run_task
    from orchestrator.world_setup import robot_error

    assert isinstance(loaded, LoadedTask)
    progress = Progress() if (sys.stderr.isatty() and not args.quiet) else None
    log_path = "" if args.no_log else args.log
    if args.live is not None:
        try:  # here: the writer process that serves it could only die of it
            check_port(args.live)
        except LiveViewError as err:
            print(f"{PROG}: {err}", file=sys.stderr)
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
            argv=[PROG, *raw],
            live_port=args.live,
        )
    except TaskRuntimeError as err:
        if isinstance(err.__cause__, SceneObjectError):  # at the object's line, as --validate
            return print_problem(PROG, robot_error(loaded, err))
        print(f"{PROG}: {loaded.path}: {err}", file=sys.stderr)
        return EXIT_INVALID
    except LiveViewError as err:  # taken since the check (a log written in-process)
        print(f"{PROG}: {err}", file=sys.stderr)
        return EXIT_INVALID
    finally:
        if progress is not None:
            progress.done()
    if args.json:
        print(json.dumps({**result.to_dict(), "log": str(path) if path else None}))
    elif not args.quiet:
        status = "success" if result.success else "FAILURE"
        figures = format_figures(result.figures)
        print(
            f"{loaded.task.name}: {status}: {result.outcome} after {result.time:.2f} s "
            f"(wall {result.wall_s:.2f} s): {result.reason}"
            + (f"; figures: {figures}" if figures else "")
        )
        if path is not None:
            print(f"log: {path}")
            if loaded.task.logging.format == "ros2":
                from orchestrator.session import ros2_bag_path

                print(f"bag: {ros2_bag_path(path)}")
    return exit_status(result.success, result.signal)


if __name__ == "__main__":
    sys.exit(main())
