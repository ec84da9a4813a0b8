"""What every report section shares: the run context, the section result, small formatters.

A section is a function ``(ctx: Context) -> Section``: it computes its numbers, draws its
figures into ``ctx.fig_dir`` and returns markdown whose every number and claim comes from
that computation (the wording of a claim is chosen from the data by :func:`word`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

#: the repository root (benchmarks/report_sections/common.py -> parents[2])
REPO = Path(__file__).resolve().parents[2]
BENCH_DIR = REPO / "benchmarks"
DPI = 100


@dataclass
class Context:
    """One report run.

    Attributes:
        out: the markdown file; figures go to ``fig_dir`` (``out.parent / "figures"``).
        quick: reduced run (CI, tests).
        seed: master seed of every random draw in the report.
        sweep_summary: optional JSON summary of a sweep run (section 6).
        cache: results shared between sections (e.g. the LASA benchmark's JSON).
    """

    out: Path
    quick: bool = False
    seed: int = 0
    sweep_summary: Path | None = None
    cache: dict[str, Any] = field(default_factory=dict)

    @property
    def fig_dir(self) -> Path:
        return self.out.parent / "figures"

    def save(self, fig: Figure, name: str) -> str:
        """Save ``fig`` as ``fig_dir/name`` (PNG, ~100 dpi); returns the markdown image link."""
        self.fig_dir.mkdir(parents=True, exist_ok=True)
        fig.savefig(self.fig_dir / name, dpi=DPI)
        plt.close(fig)
        return f"![{name}](figures/{name})"


@dataclass
class Section:
    """A section's markdown (without its heading) and what it drew."""

    title: str
    body: str
    figures: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0
    status: str = "ok"


SectionFn = Callable[[Context], Section]


def run_section(fn: SectionFn, ctx: Context, title: str) -> Section:
    """Run one section, timing it; an exception becomes a section that says what failed."""
    t0 = time.perf_counter()
    try:
        sec = fn(ctx)
    except Exception as err:  # a broken dependency must not hide the other sections
        sec = Section(
            title,
            f"**This section failed in this run**: `{type(err).__name__}: {scrub(str(err))}`.",
            status="failed",
        )
    sec.elapsed_s = time.perf_counter() - t0
    return sec


def shrink_pngs(fig_dir: Path) -> int:
    """Re-save every PNG in ``fig_dir`` with a 256-colour palette (about a third of the
    size, no visible change for line plots); returns the total size [bytes]."""
    from PIL import Image

    total = 0
    for path in sorted(fig_dir.glob("*.png")):
        with Image.open(path) as im:
            small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        small.save(path, "PNG", optimize=True)
        total += path.stat().st_size
    return total


def scrub(text: str) -> str:
    """Remove machine-specific absolute paths (the repository root, the temp dir)."""
    import tempfile

    text = text.replace(str(REPO) + "/", "").replace(str(REPO), ".")
    return text.replace(tempfile.gettempdir(), "<tmp>")


def fmt(x: float, digits: int = 3) -> str:
    """A number with ``digits`` significant digits, plain (no exponent) when reasonable."""
    if x != x:  # NaN
        return "n/a"
    if x == 0:
        return "0"
    ax = abs(x)
    if ax >= 1e5 or ax < 1e-3:
        return f"{x:.{max(digits - 1, 0)}e}"
    return f"{x:.{digits}g}" if ax < 10 ** digits else f"{x:.0f}"


def word(cond: bool, yes: str, no: str) -> str:
    """The claim's wording chosen from the data."""
    return yes if cond else no


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A markdown table."""
    def cell(c: object) -> str:
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def run_json(cmd: Sequence[str], timeout: float = 900.0) -> tuple[dict[str, Any], float]:
    """Run ``python <cmd...>`` from the repository root; parse its (last) JSON object.

    The checkout's root goes first on ``PYTHONPATH``, so the benchmark measures this
    checkout's code even when another copy of the packages is installed. Returns the object
    and the wall time [s]. Raises RuntimeError on failure.
    """
    env = dict(os.environ)  # this checkout's packages first, whatever is installed
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, *cmd], cwd=REPO, capture_output=True, text=True, timeout=timeout,
        check=False, env=env,
    )
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"exit {proc.returncode}: {tail[0]}")
    text = proc.stdout.strip()
    start = text.find("{")
    if start < 0:
        raise RuntimeError("printed no JSON object")
    return json.loads(text[start:]), elapsed
