"""Benchmark: the information-limit machinery (issue "Estimation at the information limit").

Measures, in one process (best of ``--repeat``):

* the bound core for the whole default sweep: Fisher information and Cramer-Rao bounds of
  420 designs x 200 geometries x 4 parameters (frozen robot, n = 30, both axes), and the
  full bound columns of the sweep (derivatives, bounds, wrong side, Van Trees, summaries) for
  every default design: one after another (the per-design path), batched by the previous
  arithmetic (``information.bound_rows_reference``: NumPy turning chunks at the sensors,
  bisection medians; the baseline) and batched as the sweep runs it (bound_rows: the
  mode-space kernel), wall and CPU seconds, with the ratio to the baseline and the largest
  relative difference of every column from it, beside the baseline's own change when every
  orientation moves by one ulp (its rounding noise where J is near-singular);
* the estimators' throughput on batched noisy readings (reference design, 5 ms): the
  paper's direction to the wall (the baseline, peak of |f_t|), the efficient direction
  estimator (matched filter), the efficient estimator with posterior rp and d, and the
  sequence estimator per window count; ratios against the baseline.

Run: ``OPENBLAS_NUM_THREADS=1 python3 benchmarks/bench_information.py --markdown`` (about a
minute). The kernel is compiled (or loaded from numba's cache) on a one-design batch first.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _rows import print_rows
from _timing import best_of

from noisekit.estimation.efficient.sequence import sequence_estimate
from noisekit.estimation.fisher import cramer_rao, fisher_information
from noisekit.estimation.fourier import fourier_coefficients
from noisekit.estimation.paper.orientation import direction_to_wall
from noisekit.sensor.design import SensorDesign
from noisekit.study.design_bounds import (
    bound_rows,
    bound_rows_reference,
    bound_summary,
    bounds_per_geometry,
)
from noisekit.study.flow import load_flow
from noisekit.study.montecarlo import efficient_on_array
from noisekit.study.sensor_array import SensorArray
from noisekit.study.sweep import default_grid


def best(f, repeat: int) -> float:
    return timed(f, repeat)[0]


def timed(f, repeat: int) -> tuple[float, float, object]:
    """(wall s, CPU s, result) of ``f``: the best of ``repeat`` calls each, the last result."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = f()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu), out


def bound_core_seconds(designs: int = 420, geometries: int = 200, parameters: int = 4,
                     sensors: int = 30, repeats: int = 3, seed=0) -> dict[str, float]:
    """Seconds (best of ``repeats``) of :func:`fisher_information` and :func:`cramer_rao` for a
    sweep of random frozen-robot derivatives (designs, geometries, P, 2, n) with per-design
    noise sd (designs, 1, 2), beside a naive baseline measured in the same run (dense einsum
    and np.linalg.inv, not robust to singular J; on a tenth of the designs, scaled up).
    ``seconds_shared_derivatives``: the same sweep when the derivatives do not depend on the
    design (geometries, P, 2, n).
    """
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((designs, geometries, parameters, 2, sensors))
    sd = rng.uniform(0.5, 2.0, (designs, 1, 2))

    def best(f):
        return best_of(f, repeats, warmup=False)

    j = fisher_information(d, sd)
    out = {"seconds_fisher": best(lambda: fisher_information(d, sd)),
           "seconds_cramer_rao": best(lambda: cramer_rao(j))}
    out["seconds"] = out["seconds_fisher"] + out["seconds_cramer_rao"]
    out["seconds_shared_derivatives"] = best(lambda: cramer_rao(fisher_information(d[0], sd)))
    part = max(1, designs // 10)

    def naive():
        y = d[:part] / sd[:part, :, None, :, None]
        jn = np.einsum("...psj,...qsj->...pq", y, y)
        return np.sqrt(np.diagonal(np.linalg.inv(jn), axis1=-2, axis2=-1))

    out["seconds_naive_baseline"] = best(naive) * designs / part
    out["ratio_to_baseline"] = out["seconds"] / out["seconds_naive_baseline"]
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="repetitions, best kept (3)")
    parser.add_argument("--readings", type=int, default=100_000,
                        help="batch of noisy readings for the throughput rows (100000)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    flow = load_flow()
    design = SensorDesign.reference()
    array = SensorArray(design, 5e-3, rotation=False)
    est = efficient_on_array(flow, array)
    sd = array.noise_sd()
    rows = []
    notes = []

    core = bound_core_seconds(repeats=args.repeat)
    rows.append(("bound core (J + CRB), 420 designs x 200 geometries", core["seconds"], "s",
                 float("nan")))
    test = flow.split("test")
    grid = default_grid()

    designs = [(SensorArray(p.sensor_design(), p.time, rotation=p.rotation), p.speed_scale)
               for p in grid]

    def columns():  # the per-design path, one design after another
        return [bound_summary(bounds_per_geometry(flow, a, test, s), test) for a, s in designs]

    def previous():  # the baseline: the previous batched arithmetic
        return bound_rows_reference(flow, designs, test)

    def batched():  # what the sweep runs: bound_rows over all designs at once
        return bound_rows(flow, designs, test)

    bound_rows(flow, designs[:1], test)  # compile (or load) the kernel
    *per_design, ref = timed(columns, 1)
    *base, old = timed(previous, args.repeat)
    *fast, new = timed(batched, args.repeat)

    def largest(rows, against):  # per column: the largest relative difference
        out = {}
        for r, q in zip(rows, against, strict=True):
            for k in q:
                if np.isfinite(q[k]) and q[k] != 0:
                    out[k] = max(out.get(k, 0.0), abs(r[k] - q[k]) / abs(q[k]))
        return out

    for label, (wall, cpu) in (("per design", per_design), ("batched, previous arithmetic "
                               "(baseline)", base), ("batched (bound_rows)", fast)):
        rows.append((f"bound columns of the default sweep, {label}, wall", wall, "s",
                     float("nan")))
        rows.append((f"bound columns of the default sweep, {label}, CPU", cpu, "s",
                     float("nan")))
    notes.append(f"bound columns: bound_rows / previous batched = {fast[0] / base[0]:.3g} "
                 f"wall, {fast[1] / base[1]:.3g} CPU (speed-up {base[1] / fast[1]:.3g}x CPU); "
                 f"previous batched / per design = {base[1] / per_design[1]:.3g} CPU")
    notes.append(f"bound columns: largest relative difference of the previous batched rows from "
                 f"the per-design path {max(largest(old, ref).values()):.1e}, of bound_rows "
                 f"{max(largest(new, ref).values()):.1e}")
    diff = largest(new, old)
    # the previous arithmetic's own rounding noise: its rows with every orientation psi moved
    # by one ulp (the bounds do not change physically; the near-singular J amplify rounding)
    nudged = test.assign(psi=np.nextafter(test["psi"].to_numpy(), np.inf))
    noise = largest(bound_rows_reference(flow, designs, nudged), old)
    notes.append("bound_rows against the previous arithmetic, largest relative difference per "
                 "column (in brackets: the previous arithmetic's own change when psi moves by "
                 "one ulp): " + ", ".join(f"{k} {v:.1e} ({noise[k]:.1e})"
                                          for k, v in diff.items()))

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
    print_rows(rows, "ratio to the paper's direction", args.markdown, width=62)
    for note in notes:
        print(f"- {note}")


if __name__ == "__main__":
    main()
