"""``run-task sweep TASK.yaml --seeds 0:1000 --workers 2``: one task over many worlds.

Exit status: 0 the sweep ran (whatever the worlds' outcomes), 1 every world errored,
2 invalid input (one line, no traceback), 128 + the signal when a stop signal ended it:
130 Ctrl-C (SIGINT), 143 SIGTERM, 129 SIGHUP (a partial summary marked ``interrupted``,
with ``stopped_by``, is written; the workers end with the sweep:
:mod:`orchestrator.sweep.stop_signals`).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, NoReturn, TextIO

from orchestrator.exceptions import TaskFileError
from orchestrator.sweep.errors import SweepError
from orchestrator.sweep.stop_signals import StopSignals, signal_name, stop_signal

#: a stop signal exits with 128 + its number (StopSignals.exit_status: 130 for Ctrl-C)
EXIT_RAN, EXIT_ALL_ERRORED, EXIT_INVALID = 0, 1, 2
PROG = "run-task sweep"


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line (``run-task sweep: error: ...``), exit status 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INVALID)


def _version() -> str:
    from orchestrator import __version__

    return f"{PROG} {__version__}"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Run one task over many randomised worlds in parallel (processes or "
        "Ray); write DIR/summary.json, DIR/worlds.jsonl and DIR/failures.png.",
        epilog="exit status: 0 the sweep ran, 1 every world raised, 2 invalid input, "
        "130 Ctrl-C, 143 SIGTERM, 129 SIGHUP (partial summary written)",
    )
    p.add_argument("--version", action="version", version=_version())
    p.add_argument("task", help="the task file (YAML)")
    p.add_argument("--seeds", default="100", metavar="A:B",
                   help="seeds A..B-1, or N for 0:N (default: 100)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="parallel workers (default: the CPU count, here %(default)s)")
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run on Ray: local (start one here), auto (the running cluster) "
                   "or a cluster address")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output folder (default: logs/<task>-sweep-<time>)")
    p.add_argument("--keep-logs", action="store_true",
                   help="keep every world's MCAP log in DIR/logs/")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a task-file field (repeatable)")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


class SweepProgress:
    """One status line on a terminal: worlds done, success so far, rate, time left."""

    def __init__(self, task: str, stream: TextIO = sys.stderr) -> None:
        self.task = task
        self.stream = stream
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, n_success: int) -> None:
        elapsed = time.perf_counter() - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        left = (total - done) / rate if rate > 0 else 0.0
        text = (f"sweep {self.task}: {done}/{total} worlds  success "
                f"{100.0 * n_success / max(done, 1):5.1f} %  {rate:5.2f} worlds/s  "
                f"ETA {int(left) // 60}:{int(left) % 60:02d}")
        self.stream.write("\r" + text.ljust(78)[:78])
        self.stream.flush()

    def done(self) -> None:
        self.stream.write("\r" + " " * 78 + "\r")
        self.stream.flush()


def default_out(task: str) -> Path:
    """``logs/<task file stem>-sweep-<UTC time>`` (relative to the working folder)."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return Path("logs") / f"{Path(task).stem}-sweep-{stamp}"


def report_lines(s: dict[str, Any]) -> list[str]:
    """The summary in a few lines: worlds and success, the failure causes, every figure's
    mean and range over the successful worlds, the run's speed."""
    run = s["run"]
    stopped = s.get("stopped_by")
    lines = [
        f"{s['task']}: {s['n_worlds']} worlds (seeds {s['seeds']}"
        f"{', interrupted' if s['interrupted'] else ''}"
        f"{f' by {stopped}' if s['interrupted'] and stopped else ''}): success "
        f"{100 * s['success_rate']:.1f} % ({s['n_success']}), errors {s['n_errors']}; "
        f"{run['wall_s']:.1f} s wall, {run['worlds_per_s']:.2f} worlds/s, "
        f"{run['workers']} {run['backend']} workers"
    ]
    if s["causes"]:
        lines.append("causes: " + ", ".join(f"{c} {n}" for c, n in s["causes"].items()))
    figures = s["figures"]
    names = [k.removesuffix(".mean") for k in figures if k.endswith(".mean")]
    if names:
        lines.append("figures (successful worlds): " + ", ".join(
            f"{n} {figures[n + '.mean']:g} [{figures[n + '.min']:g}, {figures[n + '.max']:g}]"
            for n in names
        ))
    bins = s.get("by_contract_spreads") or {}
    names = [k.removesuffix(".worlds") for k in bins if k.endswith(".worlds")]
    if len(names) > 1 or any(bins[f"{n}.success_rate"] < 1 for n in names):
        lines.append("success by demonstration spreads asked: " + ", ".join(
            f"{n} {100 * bins[n + '.success_rate']:.0f} % of {bins[n + '.worlds']}"
            for n in names
        ))
    return lines


def main(argv: list[str] | None = None) -> int:
    """``run-task sweep ...`` (``argv`` without the leading ``sweep``); SIGTERM and SIGHUP
    stop it as Ctrl-C does (:class:`~orchestrator.sweep.stop_signals.StopSignals`)."""
    with StopSignals() as stop:
        try:
            code = _main(argv, stop)
        except KeyboardInterrupt as err:  # between two steps: nothing written, said
            code = 128 + stop_signal(err)
        stop.hold()
        return code if stop.exit_status is None else stop.exit_status


def _main(argv: list[str] | None, stop: StopSignals) -> int:
    args = build_parser().parse_args(argv)
    if str(args.out) == "-":
        print(
            f"{PROG}: error: --out -: a sweep writes a folder, not stdout; give a folder",
            file=sys.stderr,
        )
        return EXIT_INVALID
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from orchestrator.cli.run_task import show_training

    show_training(args.quiet)
    from orchestrator.sweep.runner import SweepOptions, run_sweep
    from orchestrator.sweep.seed_range import parse_seeds

    progress = None
    if sys.stderr.isatty() and not args.quiet and not args.json:
        progress = SweepProgress(Path(args.task).stem)
    try:
        options = SweepOptions(
            task_path=Path(args.task),
            seeds=parse_seeds(args.seeds),
            out_dir=args.out or default_out(args.task),
            workers=args.workers,
            ray=args.ray,
            keep_logs=args.keep_logs,
            overrides=tuple(args.overrides),
            argv=("run-task", "sweep", *(argv if argv is not None else sys.argv[1:])),
        )
        result = run_sweep(options, progress)
    except (TaskFileError, SweepError) as err:
        for line in str(err).splitlines():  # one line a problem, each naming file and line
            print(f"{PROG}: {line}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt as err:
        stop.hold()
        signum = stop_signal(err)
        print(f"{PROG}: stopped by {signal_name(signum)} before the worlds ran; no summary",
              file=sys.stderr)
        return 128 + signum
    finally:
        if progress is not None:
            progress.done()
    stop.hold()  # the sweep is over: report it whatever signal comes now
    s = result.summary
    try:
        if args.json:
            print(json.dumps(s))
        elif not args.quiet:
            for line in report_lines(s):
                print(line)
            print(f"summary: {result.summary_path}")
    except OSError as err:  # the terminal went away (SIGHUP): the summary is written
        logging.getLogger(__name__).debug("cannot print the report: %s", err)
    if result.stop_signal is not None:
        return 128 + result.stop_signal
    if s["n_worlds"] and s["n_errors"] == s["n_worlds"]:
        return EXIT_ALL_ERRORED
    return EXIT_RAN


if __name__ == "__main__":
    sys.exit(main())
