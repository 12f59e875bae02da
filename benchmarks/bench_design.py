"""Benchmark of the noisy-sensing pipeline (issue 5, item 8), in one process.

Measures, for the reference design (n = 30, coverage 0.5, g = 8, robot turning):
  * sensor-array readings/s of the exact path (200 test geometries x R realizations x two
    windows x 2 axes x n sensors), the baseline being numpy's own bulk normal draws of the
    same count (the random-number floor of any exact-path implementation);
  * Euler-Maruyama against the exact path for the same design and geometry in one run, at a
    20 us window (EM costs t/dt steps per oscillator, so it is measured where it is feasible
    and its rate reported per reading);
  * Monte Carlo estimates/s (readings to the paper's estimates and errors);
  * sweep designs/s on 1 and 2 local workers (process pool, spawned: each worker imports
    noisekit and loads the flow set once) for the same 32 designs.

    python3 benchmarks/bench_design.py [--markdown] [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from _rows import print_rows
from _timing import best_of


def measure(quick=False):
    from noisekit.sensor.design import SensorDesign
    from noisekit.study.flow import load_flow
    from noisekit.study.montecarlo import monte_carlo
    from noisekit.study.sensor_array import SensorArray
    from noisekit.study.sweep import SweepConfig, design_grid, run_sweep

    flow = load_flow()
    test = flow.split("test")
    modes = flow.modes[flow.rows(test.index)]
    psi, omega = test["psi"].to_numpy(), test["omega"].to_numpy()
    design = SensorDesign.reference()
    r = 20 if quick else 50
    arr = SensorArray(design, 5e-3)
    count = 2 * len(psi) * r * 2 * 30
    t_read = best_of(lambda: arr.readings(modes, psi, omega, r, 1))
    rng = np.random.default_rng(0)
    t_draw = best_of(lambda: rng.standard_normal(count))
    rows = [("numpy standard_normal, bulk (floor)", count / t_draw, "normals/s", 1.0),
            ("exact sensor array, turning, t = 5 ms", count / t_read, "readings/s",
             t_draw / t_read)]

    # EM against exact, same design, geometry and (boosted) turn, 20 us windows
    em = SensorArray(design, 2e-5, integrator="em")
    ex = SensorArray(design, 2e-5)
    r_em = 10 if quick else 40
    one = (modes[:1], psi[:1], omega[:1] * 1000)
    n_em = 2 * r_em * 2 * 30
    t_em = best_of(lambda: em.readings(*one, r_em, 2), repeats=1)
    t_ex = best_of(lambda: ex.readings(*one, r_em, 2))
    rows += [("exact sensor array, t = 20 us", n_em / t_ex, "readings/s", 1.0),
             ("Euler-Maruyama sensor array, t = 20 us (1 % bias dt)", n_em / t_em,
              "readings/s", t_ex / t_em)]

    t_mc = best_of(lambda: monte_carlo(flow, arr, realizations=r, seed=1), repeats=1)
    rows.append(("Monte Carlo (readings -> estimates -> errors), 2 variants",
                 2 * len(psi) * r / t_mc, "estimates/s", float("nan")))

    times = (1e-3, 1e-2, 0.1, 1.0) if quick else (1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0)
    pts = design_grid(n=(15, 30), time=times, rotation=(True, False))
    cfg = SweepConfig(realizations=r)
    t1 = best_of(lambda: run_sweep(pts, cfg, workers=1, progress=False), repeats=1)
    t2 = best_of(lambda: run_sweep(pts, cfg, workers=2, progress=False), repeats=1)
    rows += [("sweep, 1 worker (in process)", len(pts) / t1, "designs/s", 1.0),
             ("sweep, 2 worker processes (incl. start-up)", len(pts) / t2, "designs/s",
              t1 / t2)]
    rows += blas_threads_rows(quick)
    return rows, r


_CPU_SCRIPT = """
import time
from noisekit.study.sweep import SweepConfig, design_grid, run_design
pts = design_grid(n=(15, 30), time={times}, rotation=(True, False))
cfg = SweepConfig(realizations={r})
run_design(pts[0], cfg); run_design(pts[-1], cfg)
c0 = time.process_time()
for p in pts:
    run_design(p, cfg)
print(time.process_time() - c0)
"""


def blas_threads_rows(quick):
    """CPU time of the same designs in one process with default vs one BLAS thread."""
    import subprocess
    import sys

    times = (1e-3, 1e-2, 0.1, 1.0)
    code = _CPU_SCRIPT.format(times=times, r=20 if quick else 30)
    out = {}
    for label, env in (("default", {}), ("1", dict.fromkeys(
            ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"), "1"))):
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**os.environ, **env}, check=True)
        out[label] = float(res.stdout.strip().splitlines()[-1])
    n = 2 * len(times) * 2
    return [("16 designs in one process, default BLAS threads", n / out["default"],
             "designs per CPU-s", 1.0),
            ("16 designs in one process, 1 BLAS thread", n / out["1"], "designs per CPU-s",
             out["default"] / out["1"])]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--quick", action="store_true", help="smaller sizes")
    args = ap.parse_args()
    rows, r = measure(args.quick)
    load = os.getloadavg()[0]
    print(f"Machine: {platform.machine()}, {os.cpu_count()} cores, load average {load:.2f}; "
          f"R = {r} realizations x 200 test geometries")
    print_rows(rows, "ratio to the row's baseline", args.markdown)


if __name__ == "__main__":
    main()
