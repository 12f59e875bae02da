"""Benchmark: the CPU cost of one design of the default sweep (issue 11's main-job goal).

Runs ``run_design`` (the Monte Carlo with R = 30 and its noise-free floor, every estimator
variant; the bound rows are computed once beforehand and not timed here, see
``bench_information.py``) on every ``--every``-th design of the default grid, two ways in one
process, each from empty estimator caches:

* baseline: the reference paths kept in the code: the numpy Gauss-Newton
  (``likelihood.gauss_newton_reference``) and the summaries through the estimates frame
  (``monte_carlo(...).summary().to_dict("records")``, as before the frame-free path);
* one lobe: the current path with the efficient posterior reading only the matched filter's
  highest lobe (``likelihood.LOBES = 1``, the estimator before the evidence choice between
  two lobes): the price of that choice is current against one lobe;
* current: what the sweep runs (compiled Gauss-Newton, ``montecarlo.design_records``).

Times are CPU seconds of this process (``time.process_time``: on a shared machine the wall
time is inflated by other jobs, the CPU time much less), with the wall time and the load
average beside them. The records of the two paths are compared (largest relative
difference). The whole sweep's CPU is estimated as the sample's mean per design times the
grid size, and its wall time on an otherwise idle 2-core machine as that over 2 workers.

Run: ``OPENBLAS_NUM_THREADS=1 python3 benchmarks/bench_sweep.py`` (about a minute).
Bitwise-identical speed-ups (one Fourier transform for the efficient posterior and omega,
the derivative basis in one call, frames built once, the turning fits sharing their training
readings, no residual for the floor) are in both paths; compare commits for those.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from contextlib import contextmanager, nullcontext

import noisekit.estimation.efficient.likelihood as likelihood
import noisekit.study.montecarlo as mc
import noisekit.study.sweep as sweep
from noisekit.study.sweep import SweepConfig, bound_records, default_grid, run_design


def _clear_caches() -> None:
    """Empty the fitted estimators and training readings memoised on the sweep's flow set."""
    sweep._flow(None).cache_clear()


def _reference_gauss_newton(c, w, surrogate, theta, rp, d, rp_max):
    gap, radius = rp_max
    return likelihood.gauss_newton_reference(c, w, surrogate, theta, rp, d,
                                             lambda dd: 1.0 - gap / (dd / 2.0 - radius))


def _summary_records_by_frame(flow, array, *, realizations, **kw):
    res = mc.monte_carlo(flow, array, realizations=realizations, **kw)
    first = res.estimates.drop_duplicates("sample_id")
    return (res.summary().to_dict("records"), res.snr,
            {c: first[c].to_numpy() for c in ("speed_true", "omega_true")})


@contextmanager
def one_lobe():
    saved = likelihood.LOBES
    likelihood.LOBES = 1
    try:
        yield
    finally:
        likelihood.LOBES = saved


@contextmanager
def baseline():
    saved = likelihood.gauss_newton, mc.design_records
    likelihood.gauss_newton, mc.design_records = (_reference_gauss_newton,
                                                  _summary_records_by_frame)
    try:
        yield
    finally:
        likelihood.gauss_newton, mc.design_records = saved


def _run(points, bounds, config):
    _clear_caches()
    c0, w0 = time.process_time(), time.perf_counter()
    cpu = {True: 0.0, False: 0.0}
    records = []
    for p, b in zip(points, bounds, strict=True):
        t = time.process_time()
        records.append(run_design(p, config, b))
        cpu[p.rotation] += time.process_time() - t
    return time.process_time() - c0, time.perf_counter() - w0, cpu, records


def _worst(a, b, floor: bool) -> float:
    """Largest relative difference of the noisy columns (``floor=False``) or the largest
    absolute difference of the noise-free floor columns (round-off-level values there)."""
    worst = 0.0
    for ra, rb in zip(a, b, strict=True):
        for x, y in zip(ra, rb, strict=True):
            for k, v in x.items():
                if (k.endswith("_floor") == floor and isinstance(v, float)
                        and math.isfinite(v) and v != y[k]):
                    diff = abs(v - y[k])
                    worst = max(worst, diff if floor else diff / max(abs(v), 1e-300))
    return worst


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--every", type=int, default=17,
                        help="time every k-th design of the default grid (17: 25 designs)")
    parser.add_argument("--realizations", type=int, default=30)
    parser.add_argument("--repeat", type=int, default=1, help="alternating repetitions")
    args = parser.parse_args(argv)
    grid = default_grid()
    points = grid[5 :: args.every]
    config = SweepConfig(realizations=args.realizations)
    bounds = bound_records(points, config)
    # compile the kernels (numba's cache) outside the timing
    run_design(sweep.DesignPoint(n=15, time=1e-3), SweepConfig(realizations=1, max_samples=3))
    load0 = os.getloadavg()[0]
    best = {}
    for _ in range(args.repeat):
        for name, context in (("baseline", baseline), ("one lobe", one_lobe),
                              ("current", nullcontext)):
            with context():
                out = _run(points, bounds, config)
            if name not in best or out[0] < best[name][0]:
                best[name] = out
    load1 = os.getloadavg()[0]
    n_turn = sum(p.rotation for p in points)
    print(f"{len(points)} designs of {len(grid)} ({n_turn} turning), R = {args.realizations}; "
          f"load average {load0:.1f} -> {load1:.1f}; OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    print("| path | CPU s | per design: turning / frozen (CPU s) | wall s | ratio (CPU) |")
    print("|---|---:|---:|---:|---:|")
    base = best["baseline"][0]
    for name, (cpu, wall, kinds, _) in best.items():
        print(f"| {name} | {cpu:.2f} | {kinds[True] / n_turn:.3f} / "
              f"{kinds[False] / (len(points) - n_turn):.3f} | {wall:.2f} | {base / cpu:.2f} |")
    cpu = best["current"][0]
    whole = cpu / len(points) * len(grid)
    print(f"- current: the whole sweep of {len(grid)} designs is about {whole:.0f} s of CPU, "
          f"i.e. about {whole / 2:.0f} s wall on an idle 2-core machine with 2 workers (plus "
          f"the bound rows, the other stages and imports)")
    cur, ref = best["current"][3], best["baseline"][3]
    print(f"- current vs baseline: largest relative difference of a noisy or bound column "
          f"{_worst(cur, ref, False):.1e}; largest absolute difference of a noise-free floor "
          f"column {_worst(cur, ref, True):.1e}")


if __name__ == "__main__":
    main()
