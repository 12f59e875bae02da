"""Benchmark: seconds per geometry at production resolution, with achieved accuracy.

Usage:  python3 benchmarks/bench_flow.py [--repeat 3] [--regenerate]

For each geometry it prints the median solve time at production resolution, the time of a
bare dense LU solve of the same size measured in the same run (baseline, ratio printed), and
the accuracy achieved: relative change of v, omega, max|f| against the 2x resolution.
``--regenerate`` also times a full regeneration of the 1000 + 100 set with 2 workers into a
temporary directory (about 5-10 minutes on the 2-core machine).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg

from flowdata import FINE, PRODUCTION, solve_vessel

CASES = [(5.0, -1.0, "d=5, gap 0.5"), (6.0, -1.7, "paper example"),
         (10.0, 3.5, "d=10, gap 0.5"), (10.0, 0.0, "d=10, centred")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--regenerate", action="store_true")
    a = ap.parse_args()
    print("| geometry | unknowns | s/geometry | dense LU s | ratio | rel. change v, omega, "
          "max abs f vs 2x (omega: / max(|omega|, 1e-3 u/r)) |")
    print("|---|---|---|---|---|---|")
    for d, y, label in CASES:
        times = []
        for _ in range(a.repeat):
            s = solve_vessel(d, y, 1000.0)
            times.append(s.seconds)
        n = s.n_unknowns
        A = np.random.default_rng(0).standard_normal((n, n)) + n * np.eye(n)
        b = np.ones(n)
        lu = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            scipy.linalg.solve(A, b)
            lu.append(time.perf_counter() - t0)
        f = solve_vessel(d, y, 1000.0, resolution=FINE)
        om_scale = max(abs(f.omega), 1e-3 * 1000.0)  # centred robot: omega ~ 0, use 1e-3 u/r
        rel = [abs(s.vx / f.vx - 1), abs(s.omega - f.omega) / om_scale,
               abs(s.max_traction() / f.max_traction() - 1)]
        tm, lm = statistics.median(times), statistics.median(lu)
        print(f"| {label} | {n} | {tm:.3f} | {lm:.3f} | {tm / lm:.1f} | "
              + ", ".join(f"{r:.1e}" for r in rel) + " |")
    print(f"production resolution: {PRODUCTION}")
    if a.regenerate:
        from flowdata.generate import generate

        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            meta = generate(1000, 100, workers=2, out=Path(tmp) / "s.parquet", progress=False)
            print(f"regeneration 1000 + 100 with 2 workers: {time.perf_counter() - t0:.0f} s, "
                  f"sha256 {meta['sha256']}")


if __name__ == "__main__":
    main()
