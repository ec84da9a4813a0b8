"""Section 6: results of a sweep (``run-task sweep``, issue 6 item 4), read from its summary.

The sweep is not re-run here (1,000 worlds take longer than the whole report): the section
reads the summary the sweep wrote, ``--sweep-summary SWEEP.json`` or, by default,
``docs/sweep/summary.json`` when it exists, and says which file it read, when and on which
commit that sweep ran (from the summary's own fields; else the file's last git commit), and
whether that commit is the one this report runs on, so that its numbers are never taken
for this run's. The format is not fixed yet, so it is rendered generically: a headline of
the success-rate figures and the mean and max of the task's figures (``figures``:
``poured_ml.mean`` ...), top-level numbers and strings as a table, each mapping of numbers
(outcomes, time per state, figure statistics, ranges) as its own table, and a PNG named
by any string value ending in ``.png`` (relative to the JSON file) copied next to the
report. Without a summary the section says the sweep was not run.
"""

from __future__ import annotations

import json
import shutil
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from benchmarks.report_sections.common import REPO, Context, Section, fmt, scrub, table
from orchestrator.sweep.git_state import run_git

TITLE = "6. Sweep at scale (run-task sweep)"
#: where ``run-task sweep`` saves the summary the report reads by default
DEFAULT_SUMMARY = REPO / "docs" / "sweep" / "summary.json"
#: a sweep with wider world ranges than the task file's, where failures happen (optional)
STRESS_SUMMARY = REPO / "docs" / "sweep" / "stress" / "summary.json"
TIME_KEYS = ("finished", "started", "date", "created", "timestamp", "generated", "time_utc",
             "run_at", "when")
COMMIT_KEYS = ("commit", "git_commit", "git_sha", "sha", "revision")
#: the code a sweep's numbers depend on (a change there can make a summary stale)
CODE_DIRS = ("hal", "skills", "orchestrator", "tasks")


def _cell(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return scrub(str(v))
    return fmt(float(v))


def _flat(summary: dict[str, Any]) -> dict[str, Any]:
    """Top-level entries and those one mapping down (``run.started``)."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if isinstance(v, dict):
            out.update({f"{k}.{a}": b for a, b in v.items() if not isinstance(b, (dict, list))})
        elif not isinstance(v, list):
            out[k] = v
    return out


def _find(flat: dict[str, Any], names: tuple[str, ...]) -> tuple[str, Any] | None:
    for name in names:
        for k, v in flat.items():
            if k.rsplit(".", 1)[-1].lower() == name and isinstance(v, str) and v:
                return k, v
    return None


def _git(*args: str) -> str:
    return (run_git(REPO, *args) or "").strip()


def provenance(summary: dict[str, Any], path: Path) -> str:
    """Which file, when and on which commit the sweep ran, against this report's commit."""
    flat = _flat(summary)
    when = _find(flat, TIME_KEYS)
    if when is not None:
        ran = f"the sweep ran {when[1]} (its `{when[0]}` field)"
        try:
            t = datetime.fromisoformat(when[1].replace("Z", "+00:00"))
            if t.tzinfo is None:
                t = t.replace(tzinfo=timezone.utc)
            hours = (datetime.now(timezone.utc) - t).total_seconds() / 3600
            ran += (f", {fmt(hours, 2)} hours before this report" if hours < 48 else
                    f", {fmt(hours / 24, 2)} days before this report")
        except ValueError:
            pass
    else:
        committed = _git("log", "-1", "--format=%cI", "--", str(path))
        ran = ("the summary gives no time; the file was last committed " + committed
               if committed else "the summary gives no time and the file is not committed: "
               "when the sweep ran is unknown")
    head = _git("rev-parse", "HEAD")
    commit = _find(flat, COMMIT_KEYS)
    if commit is None:
        same = "the summary does not name its commit"
        last = _git("log", "-1", "--format=%H", "--", str(path))
        if last:
            changed = _git("diff", "--name-only", last, "--", *CODE_DIRS).splitlines()
            same += (f"; it was committed in `{last[:12]}`, and "
                     + (f"**{len(changed)} code files** ({', '.join(CODE_DIRS)}) differ "
                        "between that commit and this report's checkout, so its numbers may "
                        "describe older code" if changed else
                        "the code it ran on has not changed since"))
        else:
            same += " and is not committed, so which code it describes is unknown"
    else:
        sha = commit[1].split()[0]
        if head and (head.startswith(sha) or sha.startswith(head[:12])):
            same = f"on commit `{sha[:12]}`, the one this report runs on"
        else:
            same = (f"on commit `{sha[:12]}`, **not** this report's `{head[:12] or 'unknown'}`: "
                    "its numbers describe that commit's code")
    return (f"Read from `{scrub(str(path))}`, the sweep's own run (not re-run by this report); "
            f"{ran}; {same}.")


def _headline_key(key: str) -> bool:
    """A success-rate or world-count figure, a spill figure (older summaries), or the mean
    and max of one of the task's figures (the summary's ``figures`` mapping)."""
    k = key.lower()
    if k.startswith("figures."):
        return k.endswith((".mean", ".max"))
    return ("success" in k or "spill" in k or k.endswith("n_runs")
            or k in {"n", "runs", "worlds", "n_worlds", "n_seeds"})


def headline(summary: dict[str, Any]) -> str:
    """The success-rate figures of the summary and the task's figures, quoted by their keys."""
    flat = _flat(summary)
    picks = [(k, v) for k, v in flat.items()
             if isinstance(v, (int, float)) and not isinstance(v, bool) and _headline_key(k)]
    if not picks:
        return "The summary holds no success-rate or spill figure."
    def show(k: str, v: float) -> str:
        pct = f" ({fmt(100 * v)} %)" if k.endswith(("rate", "fraction_over_threshold")) else ""
        return f"`{k}` = **{_cell(v)}**{pct}"

    return "Headline: " + ", ".join(show(k, v) for k, v in picks) + "."


def render(
    summary: dict[str, Any], ctx: Context, base: Path, prefix: str = "s6_"
) -> tuple[str, list[str]]:
    """Markdown for a sweep summary, and the figures copied next to the report."""
    scalars = [[k, _cell(v)] for k, v in summary.items() if not isinstance(v, (dict, list))]
    parts = [table(["figure", "value"], scalars)] if scalars else []
    figs: list[str] = []
    for k, v in summary.items():
        if isinstance(v, dict) and v and all(not isinstance(x, (dict, list)) for x in v.values()):
            rows = [[a, _cell(b)] for a, b in v.items()]
            parts.append(f"**{k}**\n\n" + table([k, "value"], rows))
        elif isinstance(v, dict) and not v:
            parts.append(f"**{k}**: none")
        elif isinstance(v, dict):
            parts.append(f"**{k}**: `{scrub(json.dumps(v)[:400])}`")
        if isinstance(v, str) and v.endswith(".png"):
            src = Path(v) if Path(v).is_absolute() else base / v
            if src.is_file():
                name = f"{prefix}{src.name}"
                ctx.fig_dir.mkdir(parents=True, exist_ok=True)
                shutil.copy(src, ctx.fig_dir / name)
                figs.append(name)
                parts.append(f"![{name}](figures/{name}) (drawn by the sweep, copied here)")
    return "\n\n".join(parts), figs


def section(ctx: Context) -> Section:
    path = ctx.sweep_summary
    if path is None or not Path(path).is_file():
        why = (f"no `--sweep-summary` was given and `{scrub(str(DEFAULT_SUMMARY))}` does not "
               "exist" if path is None else f"`{scrub(str(path))}` does not exist")
        return Section(TITLE, f"**Not run in this report** ({why}). Run the sweep "
                       "(`run-task sweep tasks/pour.yaml --seeds 0:1000 --workers 2 --out DIR`) "
                       f"and put its `summary.json` (and `failures.png`) at "
                       f"`{scrub(str(DEFAULT_SUMMARY))}`, which is read by default, or pass "
                       "`--sweep-summary DIR/summary.json`.", status="not run")
    path = Path(path).resolve()
    summary = json.loads(path.read_text(encoding="utf-8"))
    body, figs = render(summary, ctx, path.parent)
    text = provenance(summary, path) + "\n\n" + headline(summary) + "\n\n" + body
    if ctx.sweep_summary is None or path == DEFAULT_SUMMARY.resolve():
        stress = STRESS_SUMMARY
        if stress.is_file():
            more = json.loads(stress.read_text(encoding="utf-8"))
            sbody, sfigs = render(more, ctx, stress.parent, prefix="s6_stress_")
            over = ", ".join(f"`--set {o}`" for o in more.get("overrides", [])) or "none"
            text += ("\n\n### Wider world ranges: where the job fails\n\n"
                     f"The same task with overrides {over}, so that worlds reach the edge of "
                     "what the arms and the skills can do. " + provenance(more, stress)
                     + "\n\n" + headline(more) + "\n\n" + sbody)
            figs += sfigs
    return Section(TITLE, text, figs, status="read")
