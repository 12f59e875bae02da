"""Benchmark: seconds per geometry at production resolution, with achieved accuracy.

Usage:  python3 benchmarks/bench_flow.py [--repeat 3] [--regenerate] [--near-contact]

For each geometry it prints the median solve time at production resolution, the time of a
bare dense LU solve of the same size measured in the same run (baseline, ratio printed), and
the accuracy achieved: relative change of v, omega, max|f| against the 2x resolution.
``--regenerate`` also times a full regeneration of the 1000 + 100 set with 2 workers into a
temporary directory (about 5-10 minutes on the 2-core machine). ``--near-contact`` instead
prints the near-contact convergence table (d = 6, free robot, u = 1000, y_c = 2 - gap: gap,
robot layout, unknowns, seconds per solve (median of --repeat), relative changes vs 2x) and
the lubrication table (prescribed sliding and turning: resistance over the 2D lubrication
law and the local log-log slope); about 4 minutes with --repeat 1.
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
from flowdata.vessels.straight import MIN_SOLVE_GAP, NEAR_CONTACT_GAP

CASES = [(5.0, -1.0, "d=5, gap 0.5"), (6.0, -1.7, "paper example"),
         (10.0, 3.5, "d=10, gap 0.5"), (10.0, 0.0, "d=10, centred")]


NEAR_GAPS = [0.5, 0.1, 0.05, NEAR_CONTACT_GAP, 0.02, MIN_SOLVE_GAP]


def _resistance(gap: float, rotate: bool) -> float:
    vel = (0.0, 0.0, 1.0) if rotate else (1.0, 0.0, 0.0)
    s = solve_vessel(6.0, 2.0 - gap, 0.0, free=False, velocity=vel)
    b, f = s.raw.bodies[0], s.raw.traction[0]
    if rotate:
        rel = b.x - np.array(b.center)
        return float(-np.sum((rel[:, 0] * f[:, 1] - rel[:, 1] * f[:, 0]) * b.weights))
    return float(-np.sum(f[:, 0] * b.weights))


def near_contact(repeat: int) -> None:
    print("| gap (um) | robot nodes | unknowns | s/solve | 2x unknowns | 2x s/solve | "
          "rel. change v, omega, max abs f vs 2x |")
    print("|---|---|---|---|---|---|---|")
    for gap in NEAR_GAPS:
        y = 1.97 if gap == NEAR_CONTACT_GAP else 2.0 - gap  # 3 - 1.97 - 1 >= 0.03 exactly
        times = []
        for _ in range(repeat):
            s = solve_vessel(6.0, y, 1000.0)
            times.append(s.seconds)
        f = solve_vessel(6.0, y, 1000.0, resolution=FINE)
        rel = [abs(s.vx / f.vx - 1), abs(s.omega / f.omega - 1),
               abs(s.max_traction() / f.max_traction() - 1)]
        lay = ("128 uniform" if s.nodes is None
               else f"{s.nodes['n']} clustered, k = {s.nodes['k']:.3f}")
        print(f"| {gap:g} | {lay} | {s.n_unknowns} | {statistics.median(times):.2f} | "
              f"{f.n_unknowns} | {f.seconds:.2f} | " + ", ".join(f"{r:.1e}" for r in rel)
              + " |")
    gaps = [0.5, 0.2, 0.1, 0.05, 0.02, MIN_SOLVE_GAP]
    print()
    print("| gap (um) | drag F / (2 pi mu U sqrt(2a/h)) | slope dlogF/dlogh | "
          "torque T / (2 pi mu Omega a^2 sqrt(2a/h)) | slope dlogT/dlogh |")
    print("|---|---|---|---|---|")
    prev = None
    for gap in gaps:
        F, T = _resistance(gap, False), _resistance(gap, True)
        law = 2 * np.pi * 1e-3 * np.sqrt(2.0 / gap)
        if prev is None:
            sf = st = "–"
        else:
            lg = np.log(gap / prev[0])
            sf, st = f"{np.log(F / prev[1]) / lg:.3f}", f"{np.log(T / prev[2]) / lg:.3f}"
        print(f"| {gap:g} | {F / law:.4f} | {sf} | {T / law:.4f} | {st} |")
        prev = (gap, F, T)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--regenerate", action="store_true")
    ap.add_argument("--near-contact", action="store_true")
    a = ap.parse_args()
    if a.near_contact:
        near_contact(a.repeat)
        return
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
        from flowdata.datasets.generate import generate

        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            meta = generate(1000, 100, workers=2, out=Path(tmp) / "s.parquet", progress=False)
            print(f"regeneration 1000 + 100 with 2 workers: {time.perf_counter() - t0:.0f} s, "
                  f"sha256 {meta['sha256']}")


if __name__ == "__main__":
    main()
