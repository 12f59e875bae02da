"""Command-line interface ``flowdata`` (presentation layer).

Commands: ``solve``, ``generate``, ``info``, ``plot``; each accepts ``--json``. Bad input
prints a clear error (JSON ``{"error": ...}`` with --json) and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["main"]


def _emit(obj: dict, as_json: bool, text: str) -> None:
    print(json.dumps(obj) if as_json else text)


def _cmd_solve(a) -> int:
    from .fourier import relative_magnitudes
    from .vessel import FINE, PRODUCTION, solve_vessel

    if a.points < 4 or a.points % 1:
        raise ValueError(f"--points must be an integer >= 4, got {a.points}")
    sol = solve_vessel(a.diameter, a.yc, a.u, a.xc, resolution=FINE if a.fine else PRODUCTION)
    phi = 2 * np.pi * np.arange(a.points) / a.points
    fn, ft = sol.traction_at(phi)
    mag = np.hypot(fn, ft)
    out = sol.summary()
    m = relative_magnitudes(fn, ft, min(6, (a.points - 1) // 2)) if a.points >= 13 else None
    out.update(phi=phi.tolist(), fn=fn.tolist(), ft=ft.tolist(), speed=float(np.hypot(sol.vx,
               sol.vy)), min_abs_f=float(mag.min()), max_abs_f=float(mag.max()))
    if m is not None:
        out["relative_magnitudes_normal"] = m[:, 0].tolist()
        out["relative_magnitudes_tangential"] = m[:, 1].tolist()
    text = (f"d={sol.d:g} um  y_c={sol.y_c:g} um  u={sol.u:g} um/s\n"
            f"vx={sol.vx:.6f} um/s  vy={sol.vy:.3e} um/s  omega={sol.omega:.6f} rad/s\n"
            f"|f| on {a.points} angles: {mag.min():.4f} .. {mag.max():.4f} Pa\n"
            f"force residual {sol.force_residual:.1e}, torque residual "
            f"{sol.torque_residual:.1e}, {sol.n_unknowns} unknowns, {sol.seconds:.2f} s")
    _emit(out, a.json, text)
    return 0


def _cmd_generate(a) -> int:
    from .generate import generate

    meta = generate(a.samples, a.motion_pairs, a.seed, a.workers,
                    Path(a.out) if a.out else None, progress=not a.json)
    _emit(meta, a.json, f"wrote {meta['n_rows']} rows, sha256 {meta['sha256']}")
    return 0


def _cmd_info(a) -> int:
    from .dataset import load

    s = load(a.path)
    tab = s.samples
    counts = tab["split"].value_counts().to_dict()
    ranges = {c: [float(tab[c].min()), float(tab[c].max())]
              for c in ("u", "d", "y_c", "relative_position", "vx", "omega", "psi")}
    out = {"path": str(a.path or "default"), "schema_version": s.meta["schema_version"],
           "checksum": "verified", "sha256": s.meta["sha256"], "rows": len(tab),
           "splits": counts, "ranges": ranges, "seed": s.meta["seed"],
           "package_version": s.meta["package_version"], "n_phi": s.meta["n_phi"],
           "accuracy": s.meta["accuracy"], "resolution": s.meta["resolution"]}
    lines = [f"schema v{out['schema_version']}, checksum verified ({out['sha256'][:16]}...)",
             f"rows {len(tab)}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())),
             f"seed {out['seed']}, n_phi {out['n_phi']}"]
    lines += [f"  {k:18s} {v[0]:+.4g} .. {v[1]:+.4g}" for k, v in ranges.items()]
    _emit(out, a.json, "\n".join(lines))
    return 0


def _cmd_plot(a) -> int:
    from .dataset import load
    from .plot import flow_figure
    from .vessel import solve_vessel

    s = load(a.path)
    row = s.samples.loc[s._row(a.sample)["sample_id"]]
    sol = solve_vessel(float(row["d"]), float(row["y_c"]), float(row["u"]), float(row["x_c"]))
    flow_figure(sol, float(row["psi"]), a.out,
                title=f"sample {a.sample} ({row['split']}): d={row['d']:.2f} um, "
                      f"y_c={row['y_c']:.2f} um, u={row['u']:.0f} um/s")
    _emit({"sample": a.sample, "out": str(a.out)}, a.json, f"wrote {a.out}")
    return 0


def _parser() -> argparse.ArgumentParser:
    from .generate import DEFAULT_SEED
    from .vessel import PRODUCTION, RADIUS

    p = argparse.ArgumentParser(
        prog="flowdata",
        description="2D quasi-static Stokes flow around a free circular robot (radius "
                    f"{RADIUS:g} um, force- and torque-free) in a straight vessel with "
                    "Poiseuille flow: single solves, the stored sample set, its check and "
                    "figures. Units: um, um/s, Pa s (stresses in Pa).")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser(
        "solve", help="solve one geometry (free robot, infinite vessel)",
        description="Solve the flow for one robot position and print its velocity, angular "
                    "velocity and the surface tractions f_n, f_t (Pa) on --points angles phi "
                    "(counterclockwise from the vessel axis +x). Viscosity 1e-3 Pa s.")
    s.add_argument("--diameter", type=float, required=True,
                   help=f"vessel diameter d, um; must exceed the robot diameter {2 * RADIUS:g} "
                        "um (required)")
    s.add_argument("--yc", type=float, required=True,
                   help="robot centre from the vessel axis y_c, um; |y_c| < d/2 - r "
                        "(required)")
    s.add_argument("--u", type=float, required=True,
                   help="maximum Poiseuille speed on the axis u, um/s; signed, positive flows "
                        "to +x (required)")
    s.add_argument("--xc", type=float, default=0.0,
                   help="axial position of the robot centre x_c, um (default 0; the infinite "
                        "vessel makes the answer independent of it)")
    s.add_argument("--points", type=int, default=360,
                   help="number of output angles phi_j = 2 pi j / points, an integer >= 4 "
                        "(default 360); >= 13 adds the relative magnitudes of modes 1..6")
    s.add_argument("--fine", action="store_true",
                   help=f"use twice the production resolution (default: production, "
                        f"{PRODUCTION.n_robot} robot nodes)")
    g = sub.add_parser(
        "generate", help="generate or resume the stored sample set",
        description="Solve random geometries (the paper's sampling: d, y_c, u) and write the "
                    "sample set (parquet + JSON sidecar with schema version and SHA-256). "
                    "Finished solves are kept beside --out, so an interrupted run resumes.")
    g.add_argument("--samples", type=int, default=1000,
                   help="number of random geometries, an integer >= 1 (default 1000: 800 "
                        "train, 200 test)")
    g.add_argument("--motion-pairs", type=int, default=100,
                   help="geometries also solved after 5 ms of quasi-static motion, an "
                        "integer >= 0 (default 100)")
    g.add_argument("--seed", type=int, default=None,
                   help=f"random seed, an integer >= 0 (default {DEFAULT_SEED}, the stored "
                        "set's)")
    g.add_argument("--workers", type=int, default=2,
                   help="worker processes, an integer >= 1 (default 2); the output does not "
                        "depend on it")
    g.add_argument("--out", default=None,
                   help="output parquet path (default: the package's stored set, "
                        "flowdata/data/samples.parquet)")
    i = sub.add_parser("info", help="summarise and verify the stored sample set",
                       description="Verify the schema version and SHA-256 of a sample set "
                                   "and print its splits and parameter ranges.")
    i.add_argument("--path", default=None,
                   help="parquet path (default: the package's stored set)")
    pl = sub.add_parser("plot", help="flow figure of one stored sample",
                        description="Re-solve one stored sample and draw its streamlines and "
                                    "surface tractions as a PNG figure.")
    pl.add_argument("sample", type=int, help="sample id of the stored set")
    pl.add_argument("--out", required=True, help="PNG file to write (required)")
    pl.add_argument("--path", default=None,
                    help="parquet path of the sample set (default: the package's stored set)")
    for sp in (s, g, i, pl):
        sp.add_argument("--json", action="store_true",
                        help="print machine-readable JSON (errors as {\"error\": ...})")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "generate" and args.seed is None:
        from .generate import DEFAULT_SEED

        args.seed = DEFAULT_SEED
    cmd = {"solve": _cmd_solve, "generate": _cmd_generate, "info": _cmd_info,
           "plot": _cmd_plot}[args.command]
    try:
        return cmd(args)
    except (ValueError, OSError) as exc:  # includes DatasetError, unwritable --out
        if getattr(args, "json", False):
            print(json.dumps({"error": str(exc)}))
        print(f"flowdata: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
