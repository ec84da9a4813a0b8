"""The results report's sections, in report order: ``(title, section(ctx) -> Section)``."""

from __future__ import annotations

from benchmarks.report_sections import (
    benchmarks_table,
    lasa_table,
    orientation,
    pour,
    sweep,
    thesis_1d,
)
from benchmarks.report_sections.common import SectionFn

SECTIONS: list[tuple[str, SectionFn]] = [
    ("1. The thesis's experiments in 1-D (METHOD §7)", thesis_1d.section),
    ("2. LASA", lasa_table.section),
    ("3. Orientation: geodesic vs the thesis's quaternion components", orientation.section),
    ("4. Benchmarks", benchmarks_table.section),
    ("5. The pour job (METHOD §9)", pour.section),
    ("6. Sweep at scale (run-task sweep)", sweep.section),
]
