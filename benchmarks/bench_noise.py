"""Benchmark of the sensor-noise engine against sdeint, in one process (issue 2, item 8).

Measures, on the paper's sensor (n=30, lambda=0.5, r=1 um, g=8, critical damping):
  * sdeint.itoEuler steps/s on one path (the pure-Python reference);
  * numba Euler-Maruyama steps/s on 1 and 2 threads;
  * the rate at which numba draws standard normals from a numpy Generator on one thread
    (one normal per EM step: the random-number bound), and numpy's own bulk rate;
  * exact-path readings/s for constant stress;
and prints every rate with its ratio to sdeint. Run:

    python3 benchmarks/bench_noise.py [--markdown]
"""

from __future__ import annotations

import argparse
import os
import platform

import numba
import numpy as np
from _timing import best_of

from noisekit import SensorDesign, simulate_em, simulate_exact


@numba.njit(nogil=True)
def _draw_normals(rng, n):
    s = 0.0
    for _ in range(n):
        s += rng.standard_normal()
    return s


def measure(quick=False):
    osc = SensorDesign.reference().oscillator()
    rows = []

    import sdeint

    n_sde = 5_000 if quick else 20_000
    dt = 0.01 / (osc.gamma / 2 + osc.omega2 / osc.gamma)
    tspan = np.linspace(0.0, n_sde * dt, n_sde + 1)
    a = osc.alpha(1.0)

    def f(y, t):
        return np.array([a - osc.gamma * y[0] - osc.omega2 * y[1], y[0], y[1]])

    def g(y, t):
        return np.array([[osc.sigma], [0.0], [0.0]])

    rng = np.random.default_rng(0)
    t_sde = best_of(lambda: sdeint.itoEuler(f, g, np.zeros(3), tspan, generator=rng), 2)
    sde_rate = n_sde / t_sde
    rows.append(("sdeint.itoEuler, 1 path", "steps/s", sde_rate))

    batch = 256  # 4 blocks of 64 oscillators: both threads get work
    time_em = (2e5 if quick else 2e6) * dt
    em_rates = {}
    for threads in (1, 2):
        r = simulate_em(osc, np.ones(batch), time_em, dt=dt, seed=1, threads=threads)
        el = best_of(lambda th=threads: simulate_em(osc, np.ones(batch), time_em, dt=dt, seed=1,
                                                    threads=th))
        em_rates[threads] = batch * r.steps / el
        rows.append((f"numba Euler-Maruyama, {threads} thread{'s' * (threads > 1)}", "steps/s",
                     em_rates[threads]))

    n_draw = 20_000_000 if quick else 100_000_000
    gen = np.random.default_rng(2)
    draw_rate = n_draw / best_of(lambda: _draw_normals(gen, n_draw))
    rows.append(("numba Generator.standard_normal, 1 thread", "normals/s", draw_rate))
    bulk = 10_000_000
    bulk_rate = bulk / best_of(lambda: gen.standard_normal(bulk))
    rows.append(("numpy Generator.standard_normal(n), bulk", "normals/s", bulk_rate))

    n_exact = 10_000_000
    stress = np.ones(n_exact)
    exact_rate = n_exact / best_of(lambda: simulate_exact(osc, stress, 5e-3, seed=3))
    rows.append(("exact path, constant stress, t = 5 ms", "readings/s", exact_rate))
    summary = {
        "em1_over_sdeint": em_rates[1] / sde_rate,
        "em2_over_sdeint": em_rates[2] / sde_rate,
        "em1_over_draw_bound": em_rates[1] / draw_rate,
        "em2_over_em1": em_rates[2] / em_rates[1],
        "exact_readings_per_s": exact_rate,
    }
    return rows, sde_rate, summary


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs (smoke test)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    rows, sde_rate, summary = measure(args.quick)
    load = os.getloadavg()[0]
    header = (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
              f"numba {numba.__version__}, numpy {np.__version__}, load average {load:.2f}")
    if args.markdown:
        print(f"Machine: {header}\n")
        print("| what | rate | unit | x sdeint |\n|---|---:|---|---:|")
        for name, unit, rate in rows:
            print(f"| {name} | {rate:.3g} | {unit} | {rate / sde_rate:.3g} |")
        print()
        for key, value in summary.items():
            print(f"- {key}: {value:.3g}")
    else:
        print(header)
        for name, unit, rate in rows:
            print(f"{name:<45} {rate:12.4g} {unit:<11} x{rate / sde_rate:10.4g} sdeint")
        for key, value in summary.items():
            print(f"{key:<24} {value:.4g}")


if __name__ == "__main__":
    main()
