"""Benchmark: the information-limit machinery (issue "Estimation at the information limit").

Measures, in one process (best of ``--repeat``):

* the bound core for the whole default sweep: Fisher information and Cramer-Rao bounds of
  420 designs x 200 geometries x 4 parameters (frozen robot, n = 30, both axes), and the
  full bound columns of the sweep (derivatives, bounds, wrong side, Van Trees, summaries) for
  every default design, one after another (baseline) and batched (bound_rows);
* the estimators' throughput on batched noisy readings (reference design, 5 ms): the
  paper's direction to the wall (the baseline, peak of |f_t|), the efficient direction
  estimator (matched filter), the efficient estimator with posterior rp and d, and the
  sequence estimator per window count; ratios against the baseline.

Run: ``OPENBLAS_NUM_THREADS=1 python3 benchmarks/bench_information.py --markdown`` (about a
minute). The bound columns are timed twice: the per-design path (the baseline) and the
batched ``bound_rows`` that the sweep runs, with their ratio and largest difference.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from noisekit.estimation.bounds import benchmark_bounds
from noisekit.estimation.fourier import fourier_coefficients
from noisekit.estimation.orientation import direction_to_wall
from noisekit.estimation.sequence import sequence_estimate
from noisekit.sensor.design import SensorDesign
from noisekit.study.flow import load_flow
from noisekit.study.information import bound_rows, bound_summary, bounds_per_geometry
from noisekit.study.montecarlo import efficient_on_array
from noisekit.study.sensor_array import SensorArray
from noisekit.study.sweep import default_grid


def best(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="repetitions, best kept (3)")
    parser.add_argument("--readings", type=int, default=100_000,
                        help="batch of noisy readings for the throughput rows (100000)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    flow = load_flow()
    design = SensorDesign.from_coverage(30, 0.5, 1e-6)
    array = SensorArray(design, 5e-3, rotation=False)
    est = efficient_on_array(flow, array)
    sd = array.noise_sd()
    rows = []
    notes = []

    core = benchmark_bounds(repeats=args.repeat)
    rows.append(("bound core (J + CRB), 420 designs x 200 geometries", core["seconds"], "s",
                 float("nan")))
    test = flow.split("test")
    grid = default_grid()

    designs = [(SensorArray(p.sensor_design(), p.time, rotation=p.rotation), p.speed_scale)
               for p in grid]

    def columns():  # the baseline: the per-design path, one design after another
        return [bound_summary(bounds_per_geometry(flow, a, test, s), test) for a, s in designs]

    def batched():  # what the sweep runs: bound_rows over all designs at once
        return bound_rows(flow, designs, test)

    per_design = best(columns, 1)
    fast = best(batched, args.repeat)
    ref, new = columns(), batched()
    worst = max(abs(r[k] - q[k]) / abs(q[k]) for r, q in zip(new, ref, strict=True)
                for k in q if np.isfinite(q[k]) and q[k] != 0)
    rows.append(("bound columns of the default sweep, per design (baseline)", per_design, "s",
                 float("nan")))
    rows.append(("bound columns of the default sweep, batched (bound_rows)", fast, "s",
                 float("nan")))
    notes.append(f"bound columns: batched / per-design time = {fast / per_design:.3g} "
                 f"(speed-up {per_design / fast:.3g}x); largest relative difference of a "
                 f"bound number {worst:.1e}")

    rng = np.random.default_rng(0)
    ids = rng.choice(test.index.to_numpy(), args.readings)
    f = flow.stresses(ids, 30) + sd[:, None] * rng.standard_normal((args.readings, 2, 30))
    base = best(lambda: direction_to_wall(fourier_coefficients(f, 6)), args.repeat)
    rows.append(("paper's direction to the wall (peak of abs f_t)", args.readings / base,
                 "estimates/s", 1.0))
    a = best(lambda: est.direction(f, noise_sd=sd), args.repeat)
    rows.append(("efficient direction (matched filter)", args.readings / a, "estimates/s",
                 base / a))
    small = f[: args.readings // 10]
    b = best(lambda: est.estimate(small, noise_sd=sd), args.repeat)
    rows.append(("efficient, posterior rp and d", len(small) / b, "estimates/s",
                 base / args.readings * len(small) / b))
    for nw in (4, 40):
        batch = max(200, args.readings // (10 * nw))
        seq = flow.stresses(ids[:batch], 30)[:, None] + sd[:, None] * rng.standard_normal(
            (batch, nw, 2, 30))
        s = best(lambda seq=seq, nw=nw: sequence_estimate(est, seq, 5e-3, sd), args.repeat)
        rows.append((f"sequence estimator, {nw} windows", batch / s, "fits/s", float("nan")))

    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f}, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    if args.markdown:
        print("| measurement | value | unit | ratio to the paper's direction |")
        print("|---|---|---|---|")
        for name, value, unit, ratio in rows:
            print(f"| {name} | {value:.3g} | {unit} | {ratio:.3g} |")
    else:
        for name, value, unit, ratio in rows:
            print(f"{name:62s} {value:10.3g} {unit:12s} {ratio:8.3g}")
    for note in notes:
        print(f"- {note}")


if __name__ == "__main__":
    main()
