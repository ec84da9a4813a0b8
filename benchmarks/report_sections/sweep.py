"""Section 6: results of a sweep (``run-task sweep``, issue 6 item 4), if a summary is given.

This is a hook: ``--sweep-summary SWEEP.json`` points at the summary the sweep writes; its
format is not fixed yet, so it is rendered generically: top-level numbers and strings as a
table, each mapping of numbers (outcomes, time per state, spill statistics) as its own
table, and a PNG named by any string value ending in ``.png`` (relative to the JSON file)
copied next to the report. Without a summary the section says the sweep was not run.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from benchmarks.report_sections.common import Context, Section, fmt, scrub, table

TITLE = "6. Sweep at scale (run-task sweep)"


def _cell(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return scrub(str(v))
    return fmt(float(v))


def render(summary: dict[str, Any], ctx: Context, base: Path) -> tuple[str, list[str]]:
    """Markdown for a sweep summary, and the figures copied next to the report."""
    scalars = [[k, _cell(v)] for k, v in summary.items() if not isinstance(v, (dict, list))]
    parts = [table(["figure", "value"], scalars)] if scalars else []
    figs: list[str] = []
    for k, v in summary.items():
        if isinstance(v, dict) and v and all(not isinstance(x, (dict, list)) for x in v.values()):
            rows = [[a, _cell(b)] for a, b in v.items()]
            parts.append(f"**{k}**\n\n" + table([k, "value"], rows))
        elif isinstance(v, dict):
            parts.append(f"**{k}**: `{scrub(json.dumps(v)[:400])}`")
        if isinstance(v, str) and v.endswith(".png"):
            src = Path(v) if Path(v).is_absolute() else base / v
            if src.is_file():
                name = f"s6_{src.name}"
                ctx.fig_dir.mkdir(parents=True, exist_ok=True)
                shutil.copy(src, ctx.fig_dir / name)
                figs.append(name)
                parts.append(f"![{name}](figures/{name})")
    return "\n\n".join(parts), figs


def section(ctx: Context) -> Section:
    path = ctx.sweep_summary
    if path is None or not Path(path).is_file():
        why = "no `--sweep-summary` was given" if path is None else "the summary file is missing"
        return Section(TITLE, f"**Not run in this report** ({why}). Run the sweep "
                       "(`run-task sweep tasks/pour.yaml --seeds 0:1000 --workers 2`) and pass "
                       "its summary JSON with `--sweep-summary`.", status="not run")
    summary = json.loads(Path(path).read_text(encoding="utf-8"))
    body, figs = render(summary, ctx, Path(path).parent)
    return Section(TITLE, f"From the sweep summary `{Path(path).name}` (read, not re-run, by "
                   "this report):\n\n" + body, figs)
