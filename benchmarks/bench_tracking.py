"""Benchmark: the tracking study of the main job (``noisekit report``): the sequence
estimator's compiled kernels against its numpy reference, in one process.

Runs :func:`noisekit.study.tracking.tracking_study` on the reference design
(``SensorDesign.reference()``, as noisekit/report/main_report.py does) twice:
the baseline with the numpy reference of the omega grids and of the joint fit
(``sequence._refine_omega_reference``, ``sequence._joint_fit_reference``, the code before the
kernels) and the current path (``_profile_rows``, ``_normal_equations_rows``). Prints the
CPU seconds (``time.process_time``) of each, their ratio, and the largest relative
differences: of every estimate of ``sequence_estimate`` (recorded per window count), of
the per-geometry frame and of the summary table. The kernels are compiled (or loaded from
numba's cache) on a small call before the clock starts; that first call's time is printed.

Run: ``OPENBLAS_NUM_THREADS=1 python3 benchmarks/bench_tracking.py`` (about 20 s;
``--max-samples 40`` for a sample of the geometries).
"""

from __future__ import annotations

import argparse
import os
import time
from unittest import mock

import numpy as np


def _largest_relative(new, ref) -> float:
    """max |new - ref| / |ref| over the finite entries (0 where both are equal)."""
    new, ref = np.asarray(new, dtype=float), np.asarray(ref, dtype=float)
    if not np.array_equal(np.isnan(new), np.isnan(ref)):
        return float("inf")
    ok = ~np.isnan(ref)
    diff = np.abs(new[ok] - ref[ok])
    return float(np.max(diff / np.maximum(np.abs(ref[ok]), 1e-300), initial=0.0))


def _frame_difference(new, ref) -> tuple[float, str]:
    worst, where = 0.0, ""
    for col in ref.columns:
        if ref[col].dtype.kind in "fiu":
            rel = _largest_relative(new[col], ref[col])
            if rel > worst:
                worst, where = rel, col
    return worst, where


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--realizations", type=int, default=10,
                        help="noise draws per geometry (10, as the main job)")
    parser.add_argument("--max-samples", type=int, default=None,
                        help="the first geometries of the test split only (default: all)")
    args = parser.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from noisekit.estimation.efficient import sequence
    from noisekit.sensor.design import SensorDesign
    from noisekit.study import tracking
    from noisekit.study.flow import load_flow

    flow = load_flow()
    design = SensorDesign.reference()
    t0 = time.process_time()
    tracking.tracking_study(flow, design, windows=(2,), realizations=1, max_samples=2)
    first = time.process_time() - t0

    def run(record):
        estimate = tracking.sequence_estimate

        def recorded(*a, **kw):
            out = estimate(*a, **kw)
            record.append(out)
            return out

        with mock.patch.object(tracking, "sequence_estimate", recorded):
            t = time.process_time()
            out = tracking.tracking_study(flow, design, realizations=args.realizations,
                                          seed=0, max_samples=args.max_samples)
            return out, time.process_time() - t

    ref_e, new_e = [], []
    with mock.patch.object(sequence, "_refine_omega", sequence._refine_omega_reference), \
            mock.patch.object(sequence, "_joint_fit", sequence._joint_fit_reference):
        (ref_summary, ref_frame), ref_s = run(ref_e)
    (new_summary, new_frame), new_s = run(new_e)

    print(f"tracking study, {len(ref_frame) // len(ref_summary)} geometries x "
          f"{args.realizations} realizations, windows {list(ref_summary['windows'])}")
    print(f"  kernels compiled or loaded (first small call): {first:.2f} s CPU")
    print(f"  baseline (numpy reference): {ref_s:6.2f} s CPU")
    print(f"  current (compiled kernels): {new_s:6.2f} s CPU   ratio {ref_s / new_s:.1f}x")
    print("  largest relative difference of the estimates, per window count:")
    for nw, r, n in zip(ref_summary["windows"], ref_e, new_e, strict=True):
        worst = {k: _largest_relative(n[k], r[k]) for k in r}
        key = max(worst, key=worst.get)
        print(f"    W = {nw:2d}: {worst[key]:.1e} ({key})")
    for name, new, ref in (("per-geometry frame", new_frame, ref_frame),
                           ("summary table", new_summary, ref_summary)):
        worst, col = _frame_difference(new, ref)
        print(f"  {name}: largest relative difference {worst:.1e} ({col or '-'})")


if __name__ == "__main__":
    main()
