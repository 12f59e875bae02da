"""Benchmark: the stages of the main job (``noisekit report``) one after another, from an
empty cache, without writing pages: the reproduction, the default sweep (bound rows batched,
then the designs on ``--workers`` processes), the efficiency study and the tracking study.

For each stage: wall seconds, CPU seconds of this process and of its worker processes
(``resource.getrusage``), and the load average before and after (on a shared machine the
wall time is inflated by other jobs; CPU much less). The baseline is the issue's goal of
2 minutes for the whole job on 2 cores: the ratio printed is total / 120 s, and the idle
estimate is each stage's CPU over the cores it can use (the sweep's designs over
``--workers``, everything else over one).

Run: ``python3 benchmarks/bench_main_job.py`` (a few minutes; BLAS limited to one thread as
``noisekit report`` does).
"""

from __future__ import annotations

import argparse
import os
import resource
import time


def _cpu() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--realizations", type=int, default=30)
    args = parser.parse_args(argv)
    t_import = time.perf_counter()
    from noisekit.study.sweep import limit_blas_threads

    limit_blas_threads(1)
    from noisekit.report.main_report import EFFICIENCY_TIMES, TRACKING_REALIZATIONS
    from noisekit.sensor.design import SensorDesign
    from noisekit.study.bound_attainment import efficiency_study
    from noisekit.study.flow import load_flow
    from noisekit.study.reproduce import reproduce
    from noisekit.study.sweep import SweepConfig, bound_records, default_grid, run_sweep
    from noisekit.study.tracking import tracking_study

    rows = [("imports", time.perf_counter() - t_import, *_cpu(), os.getloadavg()[0],
             os.getloadavg()[0])]
    flow = load_flow()
    reference = SensorDesign.reference()
    config = SweepConfig(realizations=args.realizations)
    grid = default_grid()
    stages = [
        ("reproduction", lambda: reproduce(seed=0)),
        ("sweep: bound rows, batched", lambda: bound_records(grid, config)),
        (f"sweep: {len(grid)} designs (R = {args.realizations}, {args.workers} workers; "
         "with the bound rows again)",
         lambda: run_sweep(grid, config, workers=args.workers, progress=False)),
        ("efficiency study", lambda: efficiency_study(flow, reference, EFFICIENCY_TIMES,
                                                      realizations=args.realizations, seed=0)),
        ("tracking study", lambda: tracking_study(flow, reference,
                                                  realizations=TRACKING_REALIZATIONS, seed=0)),
    ]
    for name, run in stages:
        load0, (own0, kids0), w0 = os.getloadavg()[0], _cpu(), time.perf_counter()
        run()
        (own1, kids1), wall = _cpu(), time.perf_counter() - w0
        rows.append((name, wall, own1 - own0, kids1 - kids0, load0, os.getloadavg()[0]))
    print("| stage | wall s | CPU s, this process | CPU s, workers | load before -> after |"
          " idle estimate s |")
    print("|---|---:|---:|---:|---|---:|")
    idle_total = wall_total = 0.0
    for name, wall, own, kids, l0, l1 in rows:
        idle = own + kids / args.workers
        if name.startswith("sweep: bound"):  # timed again inside the next row
            idle_note = f"({idle:.1f}, within the next row)"
        else:
            idle_note = f"{idle:.1f}"
            idle_total += idle
            wall_total += wall
        print(f"| {name} | {wall:.1f} | {own:.1f} | {kids:.1f} | {l0:.1f} -> {l1:.1f} | "
              f"{idle_note} |")
    print(f"| total (imports, reproduction, sweep, efficiency, tracking) | {wall_total:.1f} | | "
          f"| | {idle_total:.1f} |")
    print(f"- ratio to the goal of 120 s: measured wall {wall_total / 120:.2f}, idle estimate "
          f"{idle_total / 120:.2f}")


if __name__ == "__main__":
    main()
