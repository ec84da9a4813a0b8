"""One GMR query (1 input, 6 outputs, K = 8): skills.gmr.GMR against the ``gmr`` library.

Usage: ``python benchmarks/gmr_predict.py``; prints JSON with ``ours_us_median``,
``gmr_us_median``, ``speedup_vs_gmr`` and ``max_abs_diff`` (both libraries get the same GMM
parameters, fitted once on synthetic phase -> 6-D velocity data).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skills.gmm import fit_gmm
from skills.gmr import GMR


def median_us(fn, repeats: int, inner: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return float(np.median(times) * 1e6)


def main() -> dict[str, float]:
    from gmr import GMM

    rng = np.random.default_rng(0)
    s = np.tile(np.linspace(0.0, 1.0, 200), 14)
    phases = np.arange(6)[None] * 0.7
    Y = np.sin(2 * np.pi * s[:, None] + phases) + 0.05 * rng.standard_normal((len(s), 6))
    params = fit_gmm(np.column_stack([s, Y]), 8, random_state=0)
    ours = GMR(params)
    ref = GMM(8, priors=params.priors, means=params.means, covariances=params.covariances)
    queries = np.linspace(0.0, 1.0, 101)
    diff = max(
        float(np.max(np.abs(ours.predict_one(z) - ref.predict([0], np.array([[z]]))[0])))
        for z in queries
    )
    z = 0.37
    x = np.array([[z]])
    ours_us = median_us(lambda: ours.predict_one(z), repeats=50, inner=2000)
    gmr_us = median_us(lambda: ref.predict([0], x), repeats=30, inner=50)
    result = {
        "ours_us_median": ours_us,
        "gmr_us_median": gmr_us,
        "speedup_vs_gmr": gmr_us / ours_us,
        "max_abs_diff": diff,
    }
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
