"""``run-task learn TASK.yaml [--skill NAME]``: train a task's skills and say how they fit.

For each skill (or the ones named): the demonstrations used, the mixture's number of
components (the task file's, or the BIC choice where it says ``bic``), the training fit
(each demonstration reproduced from its own start to its own goal, at its own time
stamps: RMS position and orientation error), where the model went and its GMR figure.
A model already in the cache for the same demonstrations and parameters is loaded, not
retrained; ``run-task TASK.yaml`` then uses it.

Exit status 0, 2 on invalid input (one line naming the file, the line and the field), 130
on Ctrl-C.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

from orchestrator.cli.run_task import (
    OneLineParser,
    add_overrides,
    add_version,
    print_problem,
    show_training,
)
from orchestrator.exceptions import TaskFileError
from orchestrator.learning import LearnReport, learn_skill

PROG = "run-task learn"
EXIT_OK, EXIT_INVALID = 0, 2


def build_parser() -> OneLineParser:
    p = OneLineParser(prog=PROG, description=__doc__.splitlines()[0].split(": ", 1)[1])
    add_version(p)
    p.add_argument("task", help="the task file (YAML)")
    p.add_argument(
        "--skill",
        action="append",
        default=[],
        metavar="NAME",
        help="learn this skill only (repeatable; default: every skill of the task)",
    )
    add_overrides(p, "skills.pour.params.n_components=8")
    p.add_argument("--json", action="store_true", help="one JSON line per skill")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    show_training(args.quiet)
    from orchestrator.schema.loader import load_task_file

    try:
        loaded = load_task_file(args.task, args.overrides, check_world=False)
        names = list(loaded.task.skills)
        unknown = [n for n in args.skill if n not in loaded.task.skills]
        if unknown:
            print(
                f"{PROG}: error: --skill {unknown[0]}: no such skill in {args.task} "
                f"(its skills: {', '.join(names) or 'none'})",
                file=sys.stderr,
            )
            return EXIT_INVALID
        for name in args.skill or names:
            report = learn_skill(loaded, name, logging.getLogger("orchestrator.training").info)
            if args.json:
                print(json.dumps(report.to_dict()))
            elif not args.quiet:
                print(describe(report, loaded.base_dir))
    except TaskFileError as err:
        return print_problem(PROG, err)
    return EXIT_OK


def describe(report: LearnReport, base: Path) -> str:
    """The report as a few lines of text (paths relative to the task file's folder where
    they are under it)."""
    d = report.to_dict()
    fit = d["fit"]
    worst = max(report.fits, key=lambda f: f.position_rmse)
    k = ", ".join(str(n) for n in report.n_components) or "n/a"
    lines = [
        f"{report.skill}: {len(report.demos)} demonstrations ({', '.join(report.patterns)}), "
        f"{report.skill_type}, {k} components ({report.components_from})",
        f"  fit: position RMSE {1000 * fit['position_rmse_m_mean']:.1f} mm mean, "
        f"{1000 * worst.position_rmse:.1f} mm worst ({worst.file}); orientation "
        f"{fit['orientation_rmse_deg_mean']:.2f} deg mean",
        f"  model: {_shown(report.model, base)} ({'trained now' if report.trained else 'cached'})",
    ]
    if report.figure is not None:
        lines.append(f"  figure: {_shown(report.figure, base)}")
    return "\n".join(lines)


def _shown(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)
