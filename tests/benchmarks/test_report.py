"""The results report: ``python benchmarks/report.py --quick`` runs every section, and every
figure the markdown links exists (and every figure drawn is linked); the sweep section says
which summary it read and when that sweep ran."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from benchmarks.report_sections import SECTIONS  # noqa: E402
from benchmarks.report_sections import sweep as sweep_section  # noqa: E402
from benchmarks.report_sections.common import Context  # noqa: E402

LINK = re.compile(r"!\[[^\]]*\]\((figures/[^)]+)\)")


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The quick report, with a stand-in sweep summary, written into a temporary folder."""
    tmp = tmp_path_factory.mktemp("report")
    summary = tmp / "sweep" / "summary.json"
    summary.parent.mkdir()
    summary.write_text(json.dumps({
        "n_runs": 10, "success_rate": 0.9, "spilled_ml": {"mean": 1.5, "max": 4.0},
        "finished": "2026-01-02T03:04:05+00:00", "commit": "0123456789ab",
    }))
    out = tmp / "results.md"
    proc = subprocess.run(
        [sys.executable, "benchmarks/report.py", "--quick", "--out", str(out),
         "--sweep-summary", str(summary)],
        cwd=REPO, capture_output=True, text=True, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def test_the_quick_report_runs_every_section(quick_report: Path) -> None:
    text = quick_report.read_text(encoding="utf-8")
    for title, _ in SECTIONS:
        assert f"## {title}" in text
        row = re.search(rf"^\| {re.escape(title)} \| (\S[^|]*) \|", text, re.M)
        assert row is not None, title
        assert row.group(1).strip() in {"ok", "read"}, (title, row.group(1))
    assert "failed" not in text.split("## 1.")[0]


def test_every_linked_figure_exists_and_every_figure_is_linked(quick_report: Path) -> None:
    text = quick_report.read_text(encoding="utf-8")
    linked = set(LINK.findall(text))
    assert len(linked) >= 10
    for rel in linked:
        assert (quick_report.parent / rel).is_file(), rel
    drawn = {f"figures/{p.name}" for p in (quick_report.parent / "figures").glob("*.png")}
    assert drawn == linked


def test_the_report_holds_no_machine_path(quick_report: Path) -> None:
    text = quick_report.read_text(encoding="utf-8")
    assert str(REPO) not in text
    assert "/tmp/" not in text


def test_the_sweep_section_names_its_file_its_time_and_its_commit(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"success_rate": 0.97, "spill_ml_max": 3.0,
                                   "finished": "2026-01-02T03:04:05Z",
                                   "commit": "0123456789ab"}))
    ctx = Context(out=tmp_path / "results.md", sweep_summary=summary)
    sec = sweep_section.section(ctx)
    assert sec.status == "read"
    assert "summary.json" in sec.body and "the sweep's own run" in sec.body
    assert "2026-01-02T03:04:05Z" in sec.body
    assert "**not** this report's" in sec.body
    assert "`success_rate` = **0.97**" in sec.body and "`spill_ml_max` = **3**" in sec.body


def test_without_a_summary_the_sweep_section_says_it_was_not_run(tmp_path: Path) -> None:
    ctx = Context(out=tmp_path / "results.md", sweep_summary=tmp_path / "missing.json")
    sec = sweep_section.section(ctx)
    assert sec.status == "not run"
    assert "does not exist" in sec.body
