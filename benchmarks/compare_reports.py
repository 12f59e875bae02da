"""Compare the tables of a fresh ``noisekit report --out DIR`` with the committed ones.

    python3 benchmarks/compare_reports.py DIR [--reference reports]

Every ``*.parquet`` table of the reference folder (and every CSV table without one) is
compared with DIR's at the stated
tolerance (reprokit.table_differences): a value's scale is the larger of its magnitude and
1e-3 of its column's largest (a noise-free floor's: its column's largest, since its
estimates are fits resolved to about sqrt(eps) of their parameter's range, not to its
error's size), and it may move by 1e-6 of that scale. That is the Monte
Carlo's resolution with a wide margin below it: a design metric averages N = 6000 draws
(200 geometries x 30 realizations), so its standard error is at least 1e-3 of its spread,
and a decision that flipped on one draw would move a mean by 1/N = 1.7e-4 of a draw's
error, a fraction by exactly 1/N. Rounding moves them by 1e-9 to 1e-7 (measured between the
SkylakeX, Haswell and Prescott kernels). Two kinds of number are held to what their
arithmetic allows instead:

* the information bound's rows of the design table invert the Fisher information J, whose
  condition number reaches 4.8e11 at the sweep's longest turning window (50 s, 5x flow;
  1e5 at the reference design), so they agree to eps times that, ``RTOL_BOUND``;
* numbers that are zero in exact arithmetic and measure rounding (the locomotion page's
  superposition errors, 3e-14 relative) agree to 1e-12 absolute (``ATOL``).

Prints one line per table, with the largest scaled difference, and exits 1 if any table
differs beyond its tolerance (or is missing).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from reprokit import table_differences
from reprokit.environment import describe

RTOL = 1e-6
FLOOR = 1e-3
#: eps times the largest condition number of J in the default sweep (see the docstring)
RTOL_BOUND = float(np.finfo(float).eps) * 4.8e11
#: per table, absolute tolerances of the columns that measure rounding
ATOL = {"generalizations_locomotion.parquet": {"rel_error": 1e-12, "max_abs_error_pa": 1e-12}}


def differences(fresh: pd.DataFrame, stored: pd.DataFrame, name: str, rtol: float):
    """``table_differences`` at ``rtol`` (0: bit for bit), the bound's rows of a design table
    at ``RTOL_BOUND``, the rounding columns of ``ATOL`` absolute."""
    atol = ATOL.get(name, 0.0) if rtol else 0.0
    floor = {"*": FLOOR, **{c: 1.0 for c in stored.columns if str(c).endswith("_floor")}}
    if "variant" not in stored.columns or not rtol or len(fresh) != len(stored):
        return table_differences(fresh, stored, rtol=rtol, atol=atol, floor=floor)
    bound = (stored["variant"] == "bound").to_numpy()
    if not bound.any() or not np.array_equal(bound, (fresh["variant"] == "bound").to_numpy()):
        return table_differences(fresh, stored, rtol=rtol, atol=atol, floor=floor)
    # the bound's rows and the others apart, each part with its own column scales
    rows = {}
    for part, tol in ((~bound, rtol), (bound, RTOL_BOUND)):
        masked = stored.copy()
        masked.loc[~part, masked.select_dtypes("number").columns] = np.nan
        new = fresh.copy()
        new.loc[~part, new.select_dtypes("number").columns] = np.nan
        for d in table_differences(new, masked, rtol=tol, atol=atol, floor=floor):
            old = rows.get(d["column"])
            rows[d["column"]] = d if old is None else {
                "column": d["column"], "count": old["count"] + d["count"],
                "max_abs": max(old["max_abs"], d["max_abs"]),
                "max_scaled": max(old["max_scaled"], d["max_scaled"])}
    return list(rows.values())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fresh", type=Path, help="folder of the fresh run (noisekit report --out)")
    ap.add_argument("--reference", type=Path, default=Path("reports"),
                    help="folder of the committed tables (default reports)")
    args = ap.parse_args(argv)
    failed = 0
    # every parquet table, and the CSV tables that have no parquet twin (finite_time.csv)
    tables = sorted(args.reference.glob("*.parquet")) + sorted(
        p for p in args.reference.glob("*.csv") if not p.with_suffix(".parquet").exists())
    for ref in tables:
        new = args.fresh / ref.name
        if not new.exists():
            print(f"{ref.name}: missing in {args.fresh}")
            failed += 1
            continue
        read = pd.read_parquet if ref.suffix == ".parquet" else pd.read_csv
        a, b = read(new), read(ref)
        diffs = differences(a, b, ref.name, RTOL)
        exact = differences(a, b, ref.name, 0.0)
        worst = max((d["max_scaled"] for d in exact), default=0.0)
        status = "FAIL" if diffs else "ok"
        print(f"{status:4} {ref.name:40} {len(exact):3} columns not bit-identical, "
              f"largest scaled difference {worst:.2g}")
        for d in diffs:
            print(f"       {d['column']}: {d['count']} values, up to {d['max_abs']:.3g} "
                  f"({d['max_scaled']:.3g} of the scale)")
        failed += bool(diffs)
    for side, folder in (("reference", args.reference), ("fresh", args.fresh)):
        sidecar = folder / "design_table.json"
        if sidecar.exists():
            env = json.loads(sidecar.read_text()).get("environment")
            print(f"{side} made in {describe(env)}")
    print(f"tolerance: {RTOL} of each value's scale (at least {FLOOR} of its column's), the "
          f"bound's rows {RTOL_BOUND:.2g}; {failed} table(s) beyond it")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
