"""Pattern sensitivities: derivatives of the stored stress pattern with respect to rp and d.

For every stored geometry of the splits ``SPLITS`` ("test", "motion_t0") the table holds the
derivatives of the vessel-frame pattern (f_n, f_t in Pa on the stored angles
phi_j = 2 pi j / N_PHI) with respect to the relative position rp at fixed vessel diameter d
(Pa per unit rp) and with respect to d at fixed rp (Pa/um), at the sample's own flow speed u.
The derivatives with respect to u (f / u, Stokes flow is linear) and to a rotation (the
angular derivative of the pattern) need no solves and are not stored.

Neighbouring geometries. With r the robot radius, L(d) = d/2 - r and s = sign(y_c) (s = +1
at y_c = 0), a geometry (rp', d') has y_c = s rp' L(d'); u, x_c and s are the sample's. So
d/drp moves the robot across the vessel at fixed d (dy_c/drp = s L) and d/dd widens the
vessel with the robot at a fixed fraction of the way to the wall (dy_c/dd = s rp / 2). The
robot is free (force- and torque-free) in every solve, as in the stored set, so the
derivative includes the change of the robot's own motion (v_x, v_y, omega, also stored).

Stencils (step h_rp in rp, h_d in um). Central: (f(+h) - f(-h)) / 2h, truncation error
h^2 f''' / 6. For rp < h_rp the neighbour rp - h_rp lies across the axis
(y_c = s (rp - h_rp) L); f is smooth in the signed y_c, so the difference is the derivative
with respect to the signed coordinate s rp, which is d/drp for rp > 0 and, at rp = 0, the
derivative for the robot moving toward s = +1. Near the wall: if the outward neighbour
(rp + h_rp at fixed d, or d - h_d at fixed rp) would leave a robot-wall gap below
``MIN_STENCIL_GAP`` = 0.25 um (about 8x the near-contact threshold 0.03 um, so that every
solve of a stencil uses the uniform production node layout of the stored set), the second-order
one-sided stencil pointing away from the wall is used instead:
(3 f(0) - 4 f(-h) + f(-2h)) / 2h in rp and (-3 f(0) + 4 f(+h) - f(+2h)) / 2h in d
(column ``stencil_rp`` / ``stencil_d``). The stored set never needs it: its gaps are
>= 0.5 um and the outward rp step moves the robot by h_rp L <= h_rp x 4 um toward the wall.
A sample whose own gap is below MIN_STENCIL_GAP is refused.

Symmetry at y_c = 0. The mirror y -> -y maps the vessel and the Poiseuille flow onto
themselves, phi -> -phi, n_out(phi) -> n_out(-phi) and t(phi) -> -t(-phi), so
f_n(phi; -y_c) = f_n(-phi; y_c) and f_t(phi; -y_c) = -f_t(-phi; y_c). At y_c = 0 the pattern
and d f/dd (taken at y_c = 0 for all d) have f_n even and f_t odd in phi; differentiating the
mirror relation in y_c = s rp L gives the opposite parity for d f/drp: d f_n/drp is odd and
d f_t/drp is even in phi (the derivative at rp = 0 does not vanish; it is the pattern change
that tells the two sides apart). Tested in tests/flowdata/test_sensitivities.py.

Pipeline (``compute_sensitivities``) as ``generate``: one task per sample (``sample_task``),
run by ``reprokit.tasks.run_tasks`` with one BLAS thread per process (a killed worker ends
the run with an error instead of a hang; what is finished stays cached), each written
atomically as a checksummed entry ``<out dir>/.sensitivities-<key16>/sample_<id>.json``. The
key (``cache_key``) covers every setting that changes the output: sample ids, steps, stencil
gap, resolution, N_PHI, the stored sample set's SHA-256, the code fingerprint of every module
the task imports (``COMPUTE_ROOTS``), and the flowdata, numpy and scipy versions. A damaged or
foreign entry is recomputed with a warning. The table is assembled in sample-id order, so it
is bit-identical for any worker count and after any resume.

Storage (``SCHEMA_VERSION`` = 1): ``sensitivities.parquet`` (zstd, float64) and the JSON sidecar
``sensitivities.json`` (schema version, SHA-256 and size of the parquet file, the sample
set's SHA-256, steps, stencil rule, resolution, timings, and ``meta_sha256``, the SHA-256 of
all these fields), both written atomically; into the package's ``flowdata/data`` only with
``replace_stored=True`` (``--replace-stored``). ``load_sensitivities`` refuses
(``SensitivityError``, a ``DatasetError``) a missing, truncated, altered or wrong-version
file, a sidecar whose fields were edited or whose steps, splits or stencil counts are not the
table's, and a table whose ids or geometries differ from the stored sample set. Columns:

=========================  ====================================================================
sample_id, split           id and split of the stored sample ("test" | "motion_t0")
u, d, y_c                  the sample's flow speed (um/s), diameter (um), signed centre (um)
relative_position          the sample's rp = |y_c| / (d/2 - r)
h_rp, h_d                  steps: in rp (dimensionless) and in d (um)
stencil_rp, stencil_d      "central" | "backward" (rp) | "forward" (d), see above
d_fn_drp, d_ft_drp         list<float64> of N_PHI: d f_n/drp, d f_t/drp (Pa) at phi_j
d_fn_dd, d_ft_dd           list<float64> of N_PHI: d f_n/dd, d f_t/dd (Pa/um) at phi_j
d_vx_drp, d_vy_drp,        robot motion: d v/drp (um/s), d omega/drp (rad/s)
d_omega_drp
d_vx_dd, d_vy_dd,          d v/dd (um/s per um), d omega/dd (rad/s per um)
d_omega_dd
=========================  ====================================================================
"""

from __future__ import annotations

import math
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from flowdata import __version__
from flowdata.vessels.straight import (
    NEAR_CONTACT_GAP,
    PRODUCTION,
    RADIUS,
    Resolution,
    solve_vessel,
    validate_resolution,
)
from reprokit import tables
from reprokit.files import path_argument
from reprokit.tasks import EntryError, TaskStore, interrupted_run, plain, run_tasks, task_key

from .sampling import N_PHI
from .store import (
    DATA_DIR,
    DatasetError,
    StoredTable,
    check_parquet_path,
    check_stored_target,
    run_cache,
    stored_path,
    write_table,
)

__all__ = ["SCHEMA_VERSION", "SPLITS", "H_RP", "H_D", "MIN_STENCIL_GAP", "DEFAULT_PATH",
           "SensitivityError", "SensitivitySet", "pattern_sensitivities", "stencil_y_c",
           "compute_sensitivities", "load_sensitivities", "write_sensitivities", "cache_key",
           "cache_dir", "task_store", "EntryError", "COMPUTE_ROOTS", "step_study",
           "step_study_table", "STUDY_GEOMETRIES", "ARRAY_COLUMNS", "SCALAR_COLUMNS"]

SCHEMA_VERSION = 1
SPLITS = ("test", "motion_t0")
H_RP = 6.25e-4  # stored step in rp (README "Pattern sensitivities": the step study's finest)
H_D = 0.0125  # um: stored step in d (the step study's finest)
SOLVER_ACCURACY = 1e-10  # relative accuracy of one production solve (README "Validation")
MIN_STENCIL_GAP = 0.25  # um: smallest robot-wall gap of any solve of a central stencil
CACHE_FORMAT = "flowdata-sensitivity-v2"
#: The table format's name in every sidecar (the stored files' identity, not a module path).
GENERATOR = "flowdata.sensitivities"
MAX_WORKERS = 64
DEFAULT_PATH = DATA_DIR / "sensitivities.parquet"
#: The module of the task function: the key holds the code of every module it imports.
COMPUTE_ROOTS = ("flowdata.datasets.sensitivities",)
ARRAY_COLUMNS = ["d_fn_drp", "d_ft_drp", "d_fn_dd", "d_ft_dd"]
MOTION_COLUMNS = ["d_vx_drp", "d_vy_drp", "d_omega_drp", "d_vx_dd", "d_vy_dd", "d_omega_dd"]
SCALAR_COLUMNS = ["sample_id", "split", "u", "d", "y_c", "relative_position", "h_rp", "h_d",
                  "stencil_rp", "stencil_d"] + MOTION_COLUMNS
_PHI = 2.0 * np.pi * np.arange(N_PHI) / N_PHI

# central (offsets -1, +1), rp backward / d forward (offsets 0, -1, -2 / 0, +1, +2)
_STENCILS = {"central": ((-1, -0.5), (1, 0.5)),
             "backward": ((0, 1.5), (-1, -2.0), (-2, 0.5)),
             "forward": ((0, -1.5), (1, 2.0), (2, -0.5))}


class SensitivityError(DatasetError):
    """The stored sensitivity table is missing, damaged, of another version or does not
    match the stored sample set."""


def _gap(d: float, rp: float, radius: float = RADIUS) -> float:
    return (1.0 - abs(rp)) * (d / 2 - radius)


def stencil_y_c(rp: float, d: float, sign: float, radius: float = RADIUS) -> float:
    """Signed centre of the geometry (rp, d) on the sample's side: y_c = s rp (d/2 - r)."""
    return sign * rp * (d / 2 - radius)


def _choose(d: float, rp: float, h_rp: float, h_d: float, radius: float) -> tuple[str, str]:
    st_rp = "central" if _gap(d, rp + h_rp, radius) >= MIN_STENCIL_GAP else "backward"
    st_d = "central" if _gap(d - h_d, rp, radius) >= MIN_STENCIL_GAP else "forward"
    return st_rp, st_d


def _check_steps(h_rp, h_d) -> None:
    for name, v, hi in (("h_rp", h_rp, 0.1), ("h_d", h_d, 0.5)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) \
                or not math.isfinite(v) or not 0 < v <= hi:
            raise ValueError(f"{name} must be a number in (0, {hi:g}], got {v!r}")


def pattern_sensitivities(d: float, y_c: float, u: float, x_c: float = 0.0, *,
                          h_rp: float = H_RP, h_d: float = H_D,
                          resolution: Resolution = PRODUCTION, radius: float = RADIUS,
                          phi: np.ndarray | None = None, which: tuple = ("rp", "d")) -> dict:
    """Derivatives of (f_n, f_t) at ``phi`` (default the N_PHI stored angles) in rp and d.

    Returns {"d_fn_drp", "d_ft_drp", "d_fn_dd", "d_ft_dd" (arrays, Pa and Pa/um),
    "d_vx_drp", ..., "d_omega_dd" (floats), "stencil_rp", "stencil_d", "solves", "seconds"};
    only the derivatives named in ``which`` are computed. Module docstring: definitions,
    stencils, near-wall rule.
    """
    _check_steps(h_rp, h_d)
    validate_resolution(resolution)
    if not set(which) <= {"rp", "d"} or not which:
        raise ValueError(f"which must name 'rp' and/or 'd', got {which!r}")
    L = d / 2 - radius
    if not L > 0:
        raise ValueError(f"d must exceed the robot diameter {2 * radius:g} um, got {d!r}")
    rp = abs(y_c) / L
    gap = _gap(d, rp, radius)
    if gap < MIN_STENCIL_GAP:
        raise ValueError(f"sensitivities need a robot-wall gap >= {MIN_STENCIL_GAP:g} um "
                         f"(uniform production nodes in every solve), got {gap:.3g} um "
                         f"(d = {d}, y_c = {y_c})")
    sign = 1.0 if y_c >= 0 else -1.0
    phi = _PHI if phi is None else np.asarray(phi, dtype=float)
    st_rp, st_d = _choose(d, rp, h_rp, h_d, radius)
    solved: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
    t0 = time.perf_counter()

    def state(rp_, d_):
        if (rp_, d_) not in solved:
            y = y_c if (rp_ == rp and d_ == d) else stencil_y_c(rp_, d_, sign, radius)
            sol = solve_vessel(d_, y, u, x_c, resolution=resolution, radius=radius)
            if sol.nodes is not None:  # pragma: no cover - excluded by MIN_STENCIL_GAP
                raise ValueError("a stencil solve used the near-contact layout")
            fn, ft = sol.traction_at(phi)
            solved[(rp_, d_)] = (np.stack([fn, ft]), np.array([sol.vx, sol.vy, sol.omega]))
        return solved[(rp_, d_)]

    out: dict = {"stencil_rp": st_rp, "stencil_d": st_d}
    for name, stencil, h in (("rp", st_rp, h_rp), ("d", st_d, h_d)):
        if name not in which:
            continue
        df = np.zeros((2, phi.size))
        dm = np.zeros(3)
        for off, w in _STENCILS[stencil]:
            f, m = state(rp + off * h, d) if name == "rp" else state(rp, d + off * h)
            df += w * f
            dm += w * m
        df /= h
        dm /= h
        out[f"d_fn_d{name}"], out[f"d_ft_d{name}"] = df[0], df[1]
        for i, q in enumerate(("vx", "vy", "omega")):
            out[f"d_{q}_d{name}"] = float(dm[i])
    out["solves"] = len(solved)
    out["seconds"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------- step study

# (d um, rp): rp from 0.05 to the largest stored rp (0.5 um gap: rp = 1 - 0.5 / (d/2 - 1)),
# d from 5 to 10 um
STUDY_GEOMETRIES = ((5.0, 0.05), (5.0, 0.4), (5.0, 2.0 / 3.0), (7.5, 0.2), (7.5, 0.6),
                    (7.5, 1.0 - 0.5 / 2.75), (10.0, 0.05), (10.0, 0.875))


def _rel_change(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over angles and both components, relative to max |b|."""
    return float(np.abs(a - b).max() / np.abs(b).max())


def step_study(geometries=STUDY_GEOMETRIES, h_rp: float = 4 * H_RP, h_d: float = 4 * H_D,
               levels: int = 3, u: float = 1000.0, resolution: Resolution = PRODUCTION,
               params: tuple = ("rp", "d")) -> pd.DataFrame:
    """Step-halving study: derivatives at steps h / 2^k, k = 0..levels-1, per geometry.

    One row per geometry and parameter ("rp", "d"): the relative change (max over angles and
    components of |D_k - D_{k+1}|, relative to max |D_{k+1}|) between consecutive steps
    (``change_1``, ``change_2``, ...), the same for Richardson values (4 D_{k+1} - D_k) / 3
    (``richardson_change``, for levels >= 3), the change of the finest central value
    against the finest Richardson value (``finest_vs_richardson``, an estimate of the
    finest step's truncation error) and the round-off floor of the finest step,
    SOLVER_ACCURACY max |f| / (2 h) / max |D| (``roundoff_floor``). y_c > 0 (the sign does
    not matter by mirror symmetry).
    """
    rows = []
    for d, rp in geometries:
        y = rp * (d / 2 - RADIUS)
        f0 = solve_vessel(d, y, u, resolution=resolution)
        max_f = float(np.abs(np.stack(f0.traction_at(_PHI))).max())
        for name, h0 in (("rp", h_rp), ("d", h_d)):
            if name not in params:
                continue
            ds = []
            for k in range(levels):
                s = pattern_sensitivities(d, y, u, h_rp=h0 / 2**k, h_d=h0 / 2**k,
                                          resolution=resolution, which=(name,))
                ds.append(np.stack([s[f"d_fn_d{name}"], s[f"d_ft_d{name}"]]))
            row = {"d": d, "rp": rp, "gap": _gap(d, rp), "param": name, "h": h0,
                   "max_abs_derivative": float(np.abs(ds[-1]).max())}
            for k in range(1, levels):
                row[f"change_{k}"] = _rel_change(ds[k - 1], ds[k])
            rich = [(4 * ds[k] - ds[k - 1]) / 3 for k in range(1, levels)]
            for k in range(1, len(rich)):
                row["richardson_change"] = _rel_change(rich[k - 1], rich[k])
            row["finest_vs_richardson"] = _rel_change(ds[-1], rich[-1])
            row["roundoff_floor"] = (SOLVER_ACCURACY * max_f / (2 * h0 / 2 ** (levels - 1))
                                     / row["max_abs_derivative"])
            rows.append(row)
    return pd.DataFrame(rows)


def step_study_table(df: pd.DataFrame | None = None) -> str:
    """The step study as a Markdown table (README "Pattern sensitivities")."""
    df = step_study() if df is None else df
    ch = sorted(c for c in df.columns if c.startswith("change_"))
    head = ["d (um)", "rp", "gap (um)", "D", "h", "max abs D"]
    head += [f"h/{2 ** (int(c[7:]) - 1)} vs h/{2 ** int(c[7:])}" for c in ch]
    if "richardson_change" in df:
        head.append("Richardson change")
    head += ["finest vs Richardson", "round-off floor"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in df.iterrows():
        unit = " um" if r["param"] == "d" else ""
        cells = [f"{r['d']:g}", f"{r['rp']:.3f}", f"{r['gap']:.3f}", f"df/d{r['param']}",
                 f"{r['h']:g}{unit}", f"{r['max_abs_derivative']:.4g}"]
        cells += [f"{r[c]:.1e}" for c in ch]
        if "richardson_change" in df:
            cells.append(f"{r['richardson_change']:.1e}")
        cells += [f"{r['finest_vs_richardson']:.1e}", f"{r['roundoff_floor']:.0e}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- pipeline

def cache_key(sample_ids, h_rp: float, h_d: float, resolution: Resolution,
              samples_sha256: str) -> str:
    """SHA-256 of every setting that changes the table (module docstring), the versions
    and the code of every module the task imports (``reprokit.tasks.task_key``)."""
    settings = {"sample_ids": [int(i) for i in sample_ids], "h_rp": float(h_rp),
                "h_d": float(h_d), "min_stencil_gap": MIN_STENCIL_GAP,
                "near_contact_gap": NEAR_CONTACT_GAP, "n_phi": N_PHI,
                "resolution": asdict(resolution), "samples_sha256": samples_sha256}
    return task_key(CACHE_FORMAT, settings, COMPUTE_ROOTS, {"flowdata": __version__})


def cache_dir(out: Path, key: str) -> Path:
    """Cache directory of a run: beside the output (or in the per-user cache for the
    package's stored table, :func:`~flowdata.datasets.store.run_cache`), named by the key."""
    return run_cache(Path(out).parent, f".sensitivities-{key[:16]}")


def task_store(out: Path, key: str) -> TaskStore:
    """The run's entries (``reprokit.tasks.TaskStore``), one per geometry, beside ``out``."""
    return TaskStore(cache_dir(out, key), CACHE_FORMAT, key, "sample", "flowdata sensitivities")


def _is_record(rec) -> bool:
    return isinstance(rec, dict) and all(c in rec for c in ARRAY_COLUMNS + MOTION_COLUMNS)


def sample_task(d: float, y_c: float, u: float, x_c: float, h_rp: float, h_d: float,
                resolution: Resolution) -> dict:
    """The JSON-able record of one geometry (``pattern_sensitivities``): the runner's task."""
    rec = pattern_sensitivities(d, y_c, u, x_c, h_rp=h_rp, h_d=h_d, resolution=resolution)
    return {k: plain(v) for k, v in rec.items()}


def _select(samples: pd.DataFrame, sample_ids) -> pd.DataFrame:
    samples = samples.reset_index(drop=True)
    pool = samples[samples["split"].isin(SPLITS)].sort_values("sample_id")
    if sample_ids is None:
        return pool
    ids = list(sample_ids)
    if not ids:
        raise ValueError("sample_ids must name at least one sample")
    for i in ids:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise ValueError(f"sample_ids must be integers, got {i!r}")
    bad = sorted(set(int(i) for i in ids) - set(pool["sample_id"].astype(int)))
    if bad:
        raise ValueError(f"sample_ids must be ids of the splits {', '.join(SPLITS)} of the "
                         f"stored sample set, got {bad[:5]}")
    if len(set(ids)) != len(ids):
        raise ValueError("sample_ids must not repeat an id")
    return pool[pool["sample_id"].isin([int(i) for i in ids])]


def validate_options(workers, out, names: dict | None = None, *,
                     replace_stored: bool = False) -> Path:
    """Check the workers count and the output path before anything is written: ``out``
    inside the installed package is refused unless ``replace_stored``, and with it ``out``
    must be the stored table ``flowdata/data/sensitivities.parquet``."""
    nm = {"workers": "workers", "out": "out", "replace_stored": "replace_stored",
          **(names or {})}
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) \
            or not 1 <= workers <= MAX_WORKERS:
        raise ValueError(f"{nm['workers']} must be an integer in [1, {MAX_WORKERS}], "
                         f"got {workers!r}")
    o = nm["out"]
    if out is None or not str(out).strip():
        raise ValueError(f"{o} must be the output .parquet path (nothing is written inside "
                         f"the installed package), got {out!r}")
    out = check_parquet_path(Path(out), o)
    return check_stored_target(out, stored_path("sensitivities.parquet"), replace_stored,
                               option=o, flag=nm["replace_stored"],
                               what="the stored sensitivity table")


def compute_sensitivities(out: str | Path | None = None, workers: int = 2, *,
                          sample_ids=None, h_rp: float = H_RP, h_d: float = H_D,
                          resolution: Resolution = PRODUCTION,
                          samples_path: str | Path | None = None,
                          progress: bool = True, replace_stored: bool = False) -> dict:
    """Compute (or resume) the sensitivity table of the stored sample set into ``out``
    (required; the package's stored table only with ``replace_stored=True``); returns its
    metadata. ``sample_ids``: a subset of the SPLITS' ids (default: all of them).

    All options are checked before anything is written (ValueError naming the option).
    """
    from .samples import load

    out = validate_options(workers, out, replace_stored=replace_stored)
    _check_steps(h_rp, h_d)
    if not isinstance(resolution, Resolution):
        raise ValueError(f"resolution must be a flowdata.Resolution, got {resolution!r}")
    validate_resolution(resolution)
    s = load(samples_path)
    sel = _select(s.samples, sample_ids)
    ids = [int(i) for i in sel["sample_id"]]
    key = cache_key(ids, h_rp, h_d, resolution, s.meta["sha256"])
    rows = sel.set_index("sample_id")
    tasks = [(sid, (float(rows.at[sid, "d"]), float(rows.at[sid, "y_c"]),
                    float(rows.at[sid, "u"]), float(rows.at[sid, "x_c"]), float(h_rp),
                    float(h_d), resolution)) for sid in ids]
    store = task_store(out, key)
    t0 = time.perf_counter()
    try:
        store.open()
    except OSError as exc:
        raise OSError(f"out: {exc}") from exc
    records, todo = store.load(ids, _is_record)
    try:
        records.update(run_tasks(sample_task, [t for t in tasks if t[0] in set(todo)],
                                 store=store, workers=workers, progress=progress,
                                 desc="flowdata sensitivities", unit="geometry",
                                 resume=False))
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: count the geometries loaded here
        raise interrupted_run(exc, store, ids, unit="geometry") from None
    elapsed = time.perf_counter() - t0
    table = []
    for sid in ids:
        r, rec = rows.loc[sid], records[sid]
        row = {"sample_id": sid, "split": str(r["split"]), "u": float(r["u"]),
               "d": float(r["d"]), "y_c": float(r["y_c"]),
               "relative_position": float(r["relative_position"]), "h_rp": float(h_rp),
               "h_d": float(h_d), "stencil_rp": rec["stencil_rp"], "stencil_d": rec["stencil_d"]}
        row.update({c: float(rec[c]) for c in MOTION_COLUMNS})
        row.update({c: np.asarray(rec[c], dtype=np.float64) for c in ARRAY_COLUMNS})
        table.append(row)
    df = pd.DataFrame(table, columns=SCALAR_COLUMNS + ARRAY_COLUMNS)
    df["sample_id"] = df["sample_id"].astype(np.int64)
    secs = [float(records[i]["seconds"]) for i in ids]
    meta = {
        "generator": GENERATOR, "package_version": __version__,
        "n_phi": N_PHI, "splits": list(SPLITS), "complete": sample_ids is None,
        "samples_sha256": s.meta["sha256"], "h_rp": float(h_rp), "h_d_um": float(h_d),
        "min_stencil_gap_um": MIN_STENCIL_GAP,
        "stencils": {"central": "(f(+h) - f(-h)) / 2h",
                     "backward (rp)": "(3 f(0) - 4 f(-h) + f(-2h)) / 2h, when rp + h_rp would "
                                      "leave a gap < min_stencil_gap_um",
                     "forward (d)": "(-3 f(0) + 4 f(+h) - f(+2h)) / 2h, when d - h_d would "
                                    "leave a gap < min_stencil_gap_um"},
        "n_stencil": {f"{c}={v}": int(n) for c in ("stencil_rp", "stencil_d")
                      for v, n in df[c].value_counts().items()},
        "definitions": "rp at fixed d; d at fixed rp (y_c = sign(y_c) rp (d/2 - r) moves "
                       "with d); the sample's u and x_c; free robot in every solve; units "
                       "Pa (per unit rp) and Pa/um",
        "resolution": asdict(resolution), "cache_key": key,
        "mean_seconds_per_geometry": float(np.mean(secs)),
        "total_solve_seconds": float(np.sum(secs)),
        "wall_seconds_this_run": elapsed, "computed_this_run": len(todo),
        "workers_this_run": int(workers), "python": platform.python_version(),
    }
    return write_sensitivities(df, meta, out, replace_stored=replace_stored)


def write_sensitivities(df: pd.DataFrame, meta: dict, path: Path, *,
                        replace_stored: bool = False) -> dict:
    """Write the table and its sidecar atomically (strict JSON); returns the metadata
    written. A path inside the installed package only with ``replace_stored``."""
    return write_table(df, meta, path, SCHEMA_VERSION, allow_nan=False,
                       replace_stored=replace_stored)


# --------------------------------------------------------------------------- loader

class SensitivitySet(StoredTable):
    """The stored sensitivity table (schema: module docstring) and its metadata."""

    @property
    def phi(self) -> np.ndarray:
        n = int(self.meta["n_phi"])
        return 2.0 * np.pi * np.arange(n) / n

    def derivatives(self, sample_id: int) -> dict[str, np.ndarray]:
        """{"d_fn_drp", "d_ft_drp" (Pa), "d_fn_dd", "d_ft_dd" (Pa/um)} of one sample at
        ``phi`` (vessel frame)."""
        hits = self.table.index[self.table["sample_id"] == sample_id]
        if len(hits) != 1:
            raise ValueError(f"sample_id must be an id of the table (splits "
                             f"{', '.join(SPLITS)}), got {sample_id!r}")
        r = self.table.loc[hits[0]]
        return {c: np.asarray(r[c], dtype=float) for c in ARRAY_COLUMNS}


def _check_settings(side: Path, df: pd.DataFrame, meta: dict) -> None:
    """The sidecar's steps, splits and stencil counts against the table's columns."""
    for key, col in (("h_rp", "h_rp"), ("h_d_um", "h_d")):
        steps = sorted(set(df[col].astype(float)))
        if key not in meta or (steps and steps != [meta[key]]):
            raise SensitivityError(f"{side}: {key} = {meta.get(key)!r}, the table's {col} "
                                   f"column holds {steps[:3]} (the sidecar does not describe "
                                   "this table)")
    if meta.get("splits") != list(SPLITS):
        raise SensitivityError(f"{side}: splits {meta.get('splits')!r}, expected "
                               f"{list(SPLITS)}")
    counts = {f"{c}={v}": int(n) for c in ("stencil_rp", "stencil_d")
              for v, n in df[c].value_counts().items()}
    if "n_stencil" in meta and meta["n_stencil"] != counts:
        raise SensitivityError(f"{side}: n_stencil {meta['n_stencil']!r}, the table holds "
                               f"{counts}")


def load_sensitivities(path: str | Path | None = None,
                       samples_path: str | Path | None = None) -> SensitivitySet:
    """Load and verify the sensitivity table (default ``flowdata/data/sensitivities.parquet``).

    Raises ``SensitivityError`` (a ``DatasetError``, a ValueError) if either file is missing,
    the sidecar is not a JSON object of schema version SCHEMA_VERSION, the parquet file fails
    its SHA-256 (truncated or altered) or the sidecar's fields their ``meta_sha256``, columns,
    row count or array lengths are wrong, the sidecar's steps (``h_rp``, ``h_d_um``), splits
    or stencil counts are not the table's, or the table does not belong to the stored
    sample set (``samples_path``, default the package's):
    its SHA-256, and every row's sample id, split, u, d, y_c and rp must match, and a complete
    table must hold exactly the ids of the splits SPLITS.
    """
    from .samples import load

    path = path_argument(path, "path", DEFAULT_PATH)
    if samples_path is not None:
        path_argument(samples_path, "samples_path")
    side = path.with_suffix(".json")
    stored = tables.load_table(path, tables.DATASET, SCHEMA_VERSION, SensitivityError,
                               columns=SCALAR_COLUMNS + ARRAY_COLUMNS,
                               require={"generator": GENERATOR}, what="sensitivity table",
                               hint="; run `flowdata sensitivities`")
    df, meta = stored.table, stored.meta
    n_phi = meta.get("n_phi")
    if n_phi != N_PHI:
        raise SensitivityError(f"{side}: n_phi {n_phi!r}, expected {N_PHI}")
    _check_settings(side, df, meta)
    for c in ARRAY_COLUMNS:
        try:
            ok = all(len(a) == N_PHI and np.isfinite(np.asarray(a, dtype=float)).all()
                     for a in df[c])
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise SensitivityError(f"{path}: column {c} must hold finite arrays of {N_PHI}")
    try:
        s = load(samples_path)
    except DatasetError as exc:
        raise SensitivityError(f"cannot check {path} against the sample set: {exc}") from exc
    if meta.get("samples_sha256") != s.meta["sha256"]:
        raise SensitivityError(f"{path} was computed from the sample set with SHA-256 "
                               f"{meta.get('samples_sha256')}, not the stored one "
                               f"({s.meta['sha256']})")
    ids = df["sample_id"].astype(int).tolist()
    if len(set(ids)) != len(ids):
        raise SensitivityError(f"{path}: repeated sample ids")
    ref = s.samples
    want = ref[ref["split"].isin(SPLITS)]
    if meta.get("complete") and sorted(ids) != sorted(want["sample_id"].astype(int)):
        raise SensitivityError(f"{path}: a complete table must hold exactly the "
                               f"{len(want)} ids of the splits {', '.join(SPLITS)}")
    unknown = sorted(set(ids) - set(want["sample_id"].astype(int)))
    if unknown:
        raise SensitivityError(f"{path}: sample ids {unknown[:5]} are not in the splits "
                               f"{', '.join(SPLITS)} of the stored sample set")
    r = ref.loc[ids]
    if not (r["split"].to_numpy() == df["split"].to_numpy()).all():
        raise SensitivityError(f"{path}: splits differ from the stored sample set")
    for c in ("u", "d", "y_c", "relative_position"):
        if not np.array_equal(r[c].to_numpy(dtype=float), df[c].to_numpy(dtype=float)):
            bad = int(np.flatnonzero(r[c].to_numpy(dtype=float)
                                     != df[c].to_numpy(dtype=float))[0])
            raise SensitivityError(f"{path}: {c} of sample {ids[bad]} differs from the stored "
                                   "sample set")
    return SensitivitySet(table=df, meta=meta)
