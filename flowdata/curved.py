"""Scenario (a) of the paper's section "Curved Vessels": a free robot carried through the
curved vessel of ``flowdata.channel``, stored as ``flowdata/data/scenarios/curved.parquet``.

Motion. The robot (circle, r = 1 um) starts at (``X0``, ``Y0``) with its front along +x and is
moved quasi-statically: d(x_c, y_c, angle)/dt = (v_x, v_y, omega)(x_c, y_c), the free robot's
motion from ``channel.solve_curved`` (the circle's solve does not depend on its angle).
Integrated with scipy's adaptive RK45 (``RTOL``, ``ATOL``, at most ``MAX_STEP`` per step) from
t = 0 to ``T_END``. Every right-hand side is a checksummed cache entry keyed on the exact state
(``flowdata.taskcache``), so a killed run resumes: the integrator replays the same states and
reads them from the cache. The states are stored every ``DT_STORE`` from the integrator's
dense output, each with its own solve (motion, f_n and f_t at 720 polar angles by
``scene.pattern``) and its truth columns (``CurvedVessel.truth``); those solves are
independent tasks, run in spawned worker processes (one thread each) beside the integration.
Every solve runs in a worker, so the output does not depend on the worker count.

Cache: ``<out dir>/.curved-<key16>/`` with ``rhs_<hash>.json`` (motion at one state) and
``state_<k>.json`` (a stored state), key = SHA-256 of every setting and of the solver's
sources (``cache_key``; the descriptive texts live in ``curved_choices.py``, outside the key).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__
from .channel import EMPTY_PRODUCTION, PAPER_VESSEL, CurvedVessel, EmptyResolution, solve_curved
from .curved_choices import CHOICES, DESCRIPTION
from .scenario_store import SCENARIO_DIR, write_scenario
from .taskcache import (
    CacheEntryError,
    encode_entry,
    read_entry_payload,
    remove_stale_partials,
    single_threaded_workers,
    write_atomic,
)
from .vessel import MU, PRODUCTION, RADIUS, Resolution

__all__ = ["curved_scenario", "generate_curved", "cache_key", "X0", "Y0", "T_END",
           "DT_STORE", "RTOL", "ATOL", "N_PHI"]

X0, Y0, ANGLE0 = 0.0, -1.5, 0.0  # um, um, rad
T_END = 0.1  # s
DT_STORE = 5e-4  # s
RTOL = 1e-6
ATOL = 1e-6  # um (positions) and rad (angle)
MAX_STEP = 5e-3  # s
N_PHI = 720
CACHE_FORMAT = "flowdata-curved-v1"
COMPUTE_SOURCES = ("channel.py", "curved.py", "scene.py", "solver.py", "geometry.py",
                   "quadrature.py", "stokes.py", "vessel.py", "taskcache.py")
_PACKAGE_DIR = Path(__file__).resolve().parent
_PHI = 2.0 * np.pi * np.arange(N_PHI) / N_PHI


def code_digest() -> str:
    h = hashlib.sha256()
    for name in sorted(COMPUTE_SOURCES):
        h.update(name.encode() + b"\0" + (_PACKAGE_DIR / name).read_bytes() + b"\0")
    return h.hexdigest()


def _settings(vessel, resolution, empty_resolution, t_end, dt_store) -> dict:
    return {"vessel": asdict(vessel), "resolution": asdict(resolution),
            "empty_resolution": asdict(empty_resolution), "x0": X0, "y0": Y0,
            "angle0": ANGLE0, "t_end": float(t_end), "dt_store": float(dt_store),
            "rtol": RTOL, "atol": ATOL, "max_step": MAX_STEP, "method": "RK45",
            "n_phi": N_PHI, "radius": RADIUS, "mu": MU}


def cache_key(vessel=PAPER_VESSEL, resolution=PRODUCTION, empty_resolution=EMPTY_PRODUCTION,
              t_end=T_END, dt_store=DT_STORE) -> str:
    """SHA-256 of every setting that changes the output, the solver's sources and the
    numpy/scipy versions."""
    import scipy

    s = _settings(vessel, resolution, empty_resolution, t_end, dt_store)
    s.update(format=CACHE_FORMAT, package_version=__version__, code_sha256=code_digest(),
             numpy=np.__version__, scipy=scipy.__version__)
    return hashlib.sha256(json.dumps(s, sort_keys=True).encode()).hexdigest()


def _state_id(x: float, y: float) -> int:
    return int(hashlib.sha256(f"{x!r},{y!r}".encode()).hexdigest()[:12], 16)


# -- worker tasks (module-level so that spawned processes can import them) -----------------
def _rhs_task(args):
    x, y, vessel, resolution, empty_resolution, cache, key = args
    s = solve_curved(x, y, vessel, resolution=resolution, empty_resolution=empty_resolution)
    rec = {"x": x, "y": y, "vx": s.vx, "vy": s.vy, "omega": s.omega}
    payload = json.dumps(rec, allow_nan=False, separators=(",", ":")).encode()
    sid = _state_id(x, y)
    write_atomic(Path(cache) / f"rhs_{sid:012x}.json",
                 encode_entry(CACHE_FORMAT, key, ("state", sid), payload))
    return rec


def _state_task(args):
    k, t, x, y, angle, vessel, resolution, empty_resolution, cache, key = args
    s = solve_curved(x, y, vessel, resolution=resolution, empty_resolution=empty_resolution)
    fn, ft = s.pattern(_PHI)
    rec = {"k": k, "t": t, "x": x, "y": y, "angle": angle, "vx": s.vx, "vy": s.vy,
           "omega": s.omega, "force_residual": s.force_residual,
           "torque_residual": s.torque_residual, "spectral_tail": s.spectral_tail,
           "gap": s.gap, "n_unknowns": s.n_unknowns, "fn": fn.tolist(), "ft": ft.tolist()}
    rec.update(vessel.truth((x, y), RADIUS))
    payload = json.dumps(rec, allow_nan=False, separators=(",", ":")).encode()
    write_atomic(Path(cache) / f"state_{k:04d}.json",
                 encode_entry(CACHE_FORMAT, key, ("state", k), payload))
    return rec


def _read(path: Path, key: str, ident: int, x: float, y: float):
    """A verified cache record, or None (missing; damaged ones are reported and ignored)."""
    if not path.is_file():
        return None
    try:
        rec = read_entry_payload(path, CACHE_FORMAT, key, ("state", ident))
        if not isinstance(rec, dict) or rec.get("x") != x or rec.get("y") != y:
            raise CacheEntryError("belongs to another state")
        return rec
    except CacheEntryError as exc:
        warnings.warn(f"cache entry {path} {exc}; recomputing it", stacklevel=3)
        return None


def _integrate(pool, workers, vessel, resolution, empty_resolution, cache, key, t_end,
               dt_store, progress):
    """Run RK45; submit the stored states' solves while integrating. Returns the stored
    records (by index) and the integrator's statistics."""
    from scipy.integrate import RK45
    from tqdm import tqdm

    times = np.round(np.arange(0.0, t_end + 0.5 * dt_store, dt_store), 12)
    n_store = len(times)
    stats = {"nfev": 0, "cached_rhs": 0, "steps": 0}
    records, futures, queue = {}, {}, []
    bar = tqdm(total=n_store, disable=not progress, desc="flowdata scenario curved",
               unit="state")

    def collect(block: bool):
        for k in list(futures):
            if block or futures[k].done():
                rec = futures.pop(k).result()
                records[k] = rec
                bar.update(1)

    def top_up(limit: int):
        while queue and len(futures) < limit:
            k, t, st = queue.pop(0)
            x, y, ang = (float(v) for v in st)
            path = Path(cache) / f"state_{k:04d}.json"
            rec = _read(path, key, k, x, y)
            if rec is not None:
                records[k] = rec
                bar.update(1)
                continue
            futures[k] = pool.submit(_state_task, (k, float(t), x, y, ang, vessel, resolution,
                                                   empty_resolution, str(cache), key))

    def fun(t, state):
        x, y = float(state[0]), float(state[1])
        sid = _state_id(x, y)
        stats["nfev"] += 1
        rec = _read(Path(cache) / f"rhs_{sid:012x}.json", key, sid, x, y)
        if rec is None:
            rec = pool.submit(_rhs_task, (x, y, vessel, resolution, empty_resolution,
                                          str(cache), key)).result()
        else:
            stats["cached_rhs"] += 1
        collect(False)
        top_up(workers - 1)
        return np.array([rec["vx"], rec["vy"], rec["omega"]])

    ode = RK45(fun, 0.0, np.array([X0, Y0, ANGLE0]), t_bound=t_end, rtol=RTOL, atol=ATOL,
               max_step=MAX_STEP)
    queue.append((0, times[0], np.array([X0, Y0, ANGLE0])))
    nxt = 1
    while ode.status == "running":
        ode.step()
        if ode.status == "failed":
            raise RuntimeError(f"RK45 failed at t = {ode.t} s")
        stats["steps"] += 1
        dense = ode.dense_output()
        while nxt < n_store and times[nxt] <= ode.t + 1e-15:
            queue.append((nxt, times[nxt], dense(times[nxt])))
            nxt += 1
        top_up(workers - 1)
    top_up(workers)
    while queue or futures:
        collect(True)
        top_up(workers)
    bar.close()
    stats["t_final"] = float(ode.t)
    return records, stats


def curved_scenario(out_dir: Path | None = None, workers: int = 2, progress: bool = True,
                    vessel: CurvedVessel = PAPER_VESSEL, resolution: Resolution = PRODUCTION,
                    empty_resolution: EmptyResolution = EMPTY_PRODUCTION, t_end: float = T_END,
                    dt_store: float = DT_STORE) -> tuple[pd.DataFrame, dict]:
    """Compute scenario (a) (resumable, cached beside ``out_dir``) and return the table and
    its sidecar metadata (``scenario_store`` schema)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 64:
        raise ValueError(f"workers must be an integer in [1, 64], got {workers!r}")
    out_dir = Path(SCENARIO_DIR if out_dir is None else out_dir)
    key = cache_key(vessel, resolution, empty_resolution, t_end, dt_store)
    cache = out_dir / f".curved-{key[:16]}"
    cache.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(cache, "*.json")
    with single_threaded_workers():
        pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"))
        try:
            records, stats = _integrate(pool, workers, vessel, resolution, empty_resolution,
                                        cache, key, t_end, dt_store, progress)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return _table(records, vessel), _meta(records, stats, vessel, resolution,
                                          empty_resolution, t_end, dt_store)


def _table(records: dict, vessel: CurvedVessel) -> pd.DataFrame:
    rows = []
    for k in sorted(records):
        r = records[k]
        rows.append({"scenario": "curved", "case": "robot", "state": int(k), "time": r["t"],
                     "body": 0, "role": "robot", "shape": "circle", "free": True,
                     "x_c": r["x"], "y_c": r["y"], "angle": r["angle"], "vx": r["vx"],
                     "vy": r["vy"], "omega": r["omega"], "actuation": 0.0,
                     "u": float(vessel.u), "d": float(vessel.d),
                     "wall_direction": r["wall_direction"], "wall_distance": r["wall_distance"],
                     "local_diameter": r["local_diameter"],
                     "contact_radius": r["contact_radius"],
                     "force_residual": r["force_residual"],
                     "torque_residual": r["torque_residual"],
                     "spectral_tail": r["spectral_tail"], "gap": r["gap"],
                     "fn": np.asarray(r["fn"], dtype=float),
                     "ft": np.asarray(r["ft"], dtype=float)})
    return pd.DataFrame(rows)


def _meta(records, stats, vessel, resolution, empty_resolution, t_end, dt_store) -> dict:
    walls = vessel.polylines(1500)
    vx = np.array([records[k]["vx"] for k in sorted(records)])
    vy = np.array([records[k]["vy"] for k in sorted(records)])
    om = np.array([records[k]["omega"] for k in sorted(records)])
    gap = np.array([records[k]["gap"] for k in sorted(records)])
    return {"description": DESCRIPTION,
            "choices": CHOICES,
            "settings": _settings(vessel, resolution, empty_resolution, t_end, dt_store),
            "integrator": {"method": "RK45", "rtol": RTOL, "atol": ATOL,
                           "max_step": MAX_STEP, "steps": stats["steps"],
                           "t_final": stats["t_final"]},
            "walls": {k: np.round(v, 10).tolist() for k, v in walls.items()},
            "caps": {"inlet": [[vessel.x_in, -0.5 * vessel.d], [vessel.x_in, 0.5 * vessel.d]],
                     "outlet": [(vessel.outlet_center - 0.5 * vessel.d
                                 * vessel.outlet_normal).tolist(),
                                (vessel.outlet_center + 0.5 * vessel.d
                                 * vessel.outlet_normal).tolist()]},
            "summary": {"speed_min": float(np.hypot(vx, vy).min()),
                        "speed_max": float(np.hypot(vx, vy).max()),
                        "omega_min": float(om.min()), "omega_max": float(om.max()),
                        "min_gap": float(gap.min())},
            "package_version": __version__}


def generate_curved(out_dir: Path | None = None, workers: int = 2,
                    progress: bool = True) -> dict:
    """Compute scenario (a) and write ``curved.parquet`` + ``curved.json`` into ``out_dir``
    (default ``flowdata/data/scenarios``). Returns the sidecar."""
    t0 = time.perf_counter()
    df, meta = curved_scenario(out_dir, workers=workers, progress=progress)
    out = write_scenario(df, meta, "curved", out_dir)
    out = dict(out)
    out["seconds"] = time.perf_counter() - t0
    return out


if __name__ == "__main__":  # pragma: no cover - python -m flowdata.curved [out_dir] [workers]
    import sys

    args = sys.argv[1:]
    res = generate_curved(Path(args[0]) if args else None,
                          int(args[1]) if len(args) > 1 else 2)
    print(json.dumps({k: res[k] for k in ("file", "sha256", "n_rows", "seconds")}))
