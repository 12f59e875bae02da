"""Design sweeps: Monte Carlo over a grid of sensor designs, in parallel, resumable.

Each grid point (n, coverage or size, shape factor g, averaging time t, flow-speed scale,
rotation) becomes one task: the Monte Carlo of :mod:`noisekit.study.montecarlo` on the test split
and its noise-free floor (the same array with ``noise=False``), summarised to one row per
estimator variant. Tasks run on a local process pool (default) or on a Dask distributed
cluster (``scheduler="tcp://..."``, or a ``distributed.Client``). The noise of a task depends
only on the seed and n, never on the worker, the order or the grid, so every back end gives
identical tables. A ``cache_dir`` keeps each finished task as JSON, keyed by a hash of its
inputs, so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import warnings
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..sensor.design import Fluid, SensorDesign
from ..storage import write_text_atomic
from ..validation import (
    require_bool,
    require_count,
    require_in_range,
    require_physical,
    require_seed,
)

__all__ = ["DesignPoint", "SweepConfig", "design_grid", "default_grid", "run_design", "run_sweep",
           "shortest_times", "limit_blas_threads", "process_pool", "submit_designs",
           "sweep_table", "FLOOR_METRICS", "TARGETS"]

FLOOR_METRICS = ("wall_direction_mean_error_deg", "motion_direction_correct_fraction",
                 "rp_rms", "diameter_rms", "distance_rms", "omega_mean_abs_error",
                 "speed_mean_rel_error")
#: The design answer's targets (metric, value): every family's shortest time to each.
TARGETS = (
    ("wall_direction_median_error_deg", 1.0), ("wall_direction_median_error_deg", 5.0),
    ("wall_direction_median_error_deg", 10.0),
    ("wall_direction_mean_error_deg:rp>=0.2", 1.0),
    ("wall_direction_mean_error_deg:rp>=0.2", 5.0),
    ("wall_direction_mean_error_deg:rp>=0.2", 10.0),
    ("wrong_side_fraction", 0.01),
    ("rp_rms", 0.05), ("rp_rms", 0.1), ("diameter_rms", 0.5),
    ("rp_rms_van_trees", 0.05), ("rp_rms_van_trees", 0.1), ("diameter_rms_van_trees", 0.5),
    ("speed_mean_rel_error", 0.2),
)
ROBOT_RADIUS = 1e-6  # m
#: Columns of a design record that describe the design, not an estimator.
DESIGN_KEYS = ("sensor_size", "realizations", "seed", "snr_analytic", "snr_analytic_db",
               "snr_mc", "snr_mc_low", "snr_mc_high", "distance_travelled_um",
               "angle_turned_deg")


@dataclass(frozen=True)
class DesignPoint:
    """One sensor design and operating point (SI units; ``size`` overrides ``coverage``)."""

    n: int
    time: float
    coverage: float | None = 0.5
    size: float | None = None
    shape: float = 8.0
    speed_scale: float = 1.0
    rotation: bool = True

    def __post_init__(self):
        # Normalised once here (a count stays an int, a flag a bool), so that equal designs
        # have equal cache keys and table columns.
        set_ = functools.partial(object.__setattr__, self)
        set_("n", require_count("n", self.n, 3))
        set_("time", require_physical("time", self.time))
        set_("shape", require_physical("shape", self.shape))
        set_("speed_scale", require_physical("speed_scale", self.speed_scale))
        set_("rotation", require_bool("rotation", self.rotation))
        if self.size is None:
            if self.coverage is None:
                raise ValueError("give coverage in (0, 1] or an explicit size (m)")
            set_("coverage", require_in_range("coverage", self.coverage, 0.0, 1.0))
        else:
            set_("size", require_physical("size", self.size))

    def sensor_design(self, fluid: Fluid | None = None) -> SensorDesign:
        kw = dict(shape_normal=self.shape, shape_tangential=self.shape, fluid=fluid or Fluid())
        if self.size is not None:
            return SensorDesign(size=self.size, count=self.n, **kw)
        return SensorDesign.from_coverage(self.n, self.coverage, ROBOT_RADIUS, **kw)


@dataclass(frozen=True)
class SweepConfig:
    realizations: int = 50
    seed: int = 0
    modes: int = 6
    flow_path: str | None = None
    max_samples: int | None = None
    fluid: Fluid = field(default_factory=Fluid)

    def __post_init__(self):
        set_ = functools.partial(object.__setattr__, self)
        set_("realizations", require_count("realizations", self.realizations, 1))
        set_("seed", require_seed("seed", self.seed))
        set_("modes", require_count("modes", self.modes, 1))
        if self.max_samples is not None:
            set_("max_samples", require_count("max_samples", self.max_samples, 1))
        if self.flow_path is not None and not isinstance(self.flow_path, (str, os.PathLike)):
            raise ValueError(f"flow_path must be a path or None; got {self.flow_path!r}")
        if not isinstance(self.fluid, Fluid):
            raise ValueError(f"fluid must be a Fluid; got {type(self.fluid).__name__}")


DEFAULT_TIMES = (1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0,
                 50.0)
DEFAULT_COUNTS = (15, 20, 30, 45, 60, 90)
REFERENCE = dict(n=30, coverage=0.5, shape=8.0, speed_scale=1.0)  # the paper's SNR design


def default_grid(times=DEFAULT_TIMES) -> list[DesignPoint]:
    """The main job's sweep, every part with and without the turn during the average:
    sensor count n (coverage 0.5, g = 8); coverage and shape factor at n = 30; flow-speed
    scale at the reference design; all over ``times``."""
    rot = (True, False)
    pts = design_grid(n=DEFAULT_COUNTS, time=times, rotation=rot)
    pts += design_grid(n=(30,), coverage=(0.1, 0.25, 1.0), time=times, rotation=rot)
    pts += design_grid(n=(30,), shape=(16.0 / 3.0, 3.0 * math.pi), time=times, rotation=rot)
    pts += design_grid(n=(30,), speed_scale=(0.5, 2.0, 5.0), time=times, rotation=rot)
    return pts


def design_grid(n=(30,), time=(5e-3,), coverage=(0.5,), shape=(8.0,), speed_scale=(1.0,),
                rotation=(True,), size=None) -> list[DesignPoint]:
    """All combinations (``size`` values, if given, replace the coverages)."""
    n, time, shape, speed_scale, rotation = (
        _grid_values(k, v) for k, v in [("n", n), ("time", time), ("shape", shape),
                                         ("speed_scale", speed_scale), ("rotation", rotation)])
    sizes = [None] if size is None else _grid_values("size", size)
    covers = _grid_values("coverage", coverage) if size is None else [None]
    return [DesignPoint(n=nn, time=t, coverage=c, size=s, shape=g, speed_scale=u, rotation=r)
            for nn in n for c in covers for s in sizes for g in shape for t in time
            for u in speed_scale for r in rotation]


def _grid_values(name: str, values) -> list:
    """The values of one grid axis: a non-empty sequence (a bare number or string refused)."""
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__iter__"):
        hint = f", e.g. ({values!r},)" if isinstance(values, (int, float)) else ""
        raise ValueError(f"{name} must be a sequence of values{hint}; got {values!r}")
    values = list(values)
    if not values:
        raise ValueError(f"{name} must hold at least one value")
    return values


_FLOW_CACHE: dict = {}


def _flow(path):
    from .flow import load_flow

    if path not in _FLOW_CACHE:
        _FLOW_CACHE[path] = load_flow(path)
    return _FLOW_CACHE[path]


#: The noisekit sources a design's records can depend on: the layers up to the studies
#: (tests/test_layers.py: they never import the presentation layer or the command line, so
#: an edit to a report page or the CLI keeps the sweep's cache).
DIGEST_SOURCES = ("validation.py", "storage.py", "sensor", "estimation", "study")


@functools.cache
def code_digest() -> str:
    """SHA-256 of the noisekit sources of ``DIGEST_SOURCES``: a cached result is reused only
    by the same code."""
    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(p for name in DIGEST_SOURCES
                       for p in ([package / name] if name.endswith(".py")
                                 else (package / name).rglob("*.py"))):
        h.update(path.relative_to(package).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def task_key(point: DesignPoint, config: SweepConfig) -> str:
    """Cache key of one task: every input (the design, the configuration, the SHA-256 of the
    stored flow set it reads) and the code that computes it."""
    blob = json.dumps({"point": asdict(point), "config": asdict(config),
                       "flow_sha256": _flow(config.flow_path).meta.get("sha256"),
                       "code": code_digest()}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


CACHE_SCHEMA = 1


def _records_digest(records: list[dict]) -> str:
    return hashlib.sha256(json.dumps(records, sort_keys=True).encode()).hexdigest()


def read_cache_entry(path: Path, key: str) -> list[dict] | None:
    """The records of a finished task, or None when the entry is missing or not intact.

    An entry is intact when it parses, has this schema and key, and its records match their
    SHA-256; anything else (truncated, edited, another version) is reported with a warning
    and recomputed, never trusted and never blocking.
    """
    if not path.exists():
        return None
    try:
        entry = json.loads(path.read_text())
        intact = (isinstance(entry, dict) and entry.get("schema") == CACHE_SCHEMA
                  and entry.get("key") == key and isinstance(entry.get("records"), list)
                  and entry.get("sha256") == _records_digest(entry["records"]))
    except (ValueError, TypeError, OSError, UnicodeDecodeError):
        intact = False
    if intact:
        return entry["records"]
    warnings.warn(f"sweep cache entry {path} is damaged or stale; recomputing it",
                  RuntimeWarning, stacklevel=3)
    return None


def bound_records(points, config: SweepConfig) -> list[dict]:
    """The bound family's row of every design of ``points``, batched over the designs
    (:func:`~noisekit.study.information.bound_rows`; a row does not depend on the others)."""
    from .information import bound_rows
    from .sensor_array import SensorArray

    flow = _flow(config.flow_path)
    samples = flow.split("test")
    if config.max_samples is not None:
        samples = samples.iloc[: config.max_samples]
    designs = [(SensorArray(p.sensor_design(config.fluid), p.time, rotation=p.rotation),
                p.speed_scale) for p in points]
    return bound_rows(flow, designs, samples)


def run_design(point: DesignPoint, config: SweepConfig, bound: dict | None = None
               ) -> list[dict]:
    """Monte Carlo and noise-free floor of one design: one record per estimator variant.
    ``bound``: the design's bound row when computed already (:func:`bound_records`)."""
    from ..sensor.snr import to_db
    from .montecarlo import _summary_records, analytic_snr
    from .sensor_array import SensorArray

    flow = _flow(config.flow_path)
    design = point.sensor_design(config.fluid)
    array = SensorArray(design, point.time, rotation=point.rotation)
    kw = dict(seed=config.seed, speed_scale=point.speed_scale, modes=config.modes,
              max_samples=config.max_samples)
    # monte_carlo(...).summary_records() without the estimates frames
    noisy_rows, snr, test = _summary_records(flow, array, realizations=config.realizations,
                                             **kw)
    floor_rows, _, _ = _summary_records(flow, SensorArray(design, point.time,
                                                          rotation=point.rotation,
                                                          noise=False), realizations=1, **kw)
    floor_rows = {r["variant"]: r for r in floor_rows}
    if bound is None:
        bound = bound_records([point], config)[0]
    speed_true, omega_true = pd.Series(test["speed_true"]), pd.Series(test["omega_true"])
    snr_a = analytic_snr(array)
    records = []
    for row in noisy_rows:
        rec = {**asdict(point), "sensor_size": design.size, "variant": row.pop("variant"),
               "realizations": config.realizations, "seed": config.seed,
               "snr_analytic": snr_a, "snr_analytic_db": to_db(snr_a),
               "snr_mc": snr.snr, "snr_mc_low": snr.low, "snr_mc_high": snr.high,
               "distance_travelled_um": float(speed_true.mean() * point.time),
               "angle_turned_deg": float(np.degrees(np.abs(omega_true).mean()
                                                    * point.time)) if point.rotation else 0.0}
        rec.update(row)
        fl = floor_rows[rec["variant"]]
        rec.update({f"{m}_floor": fl[m] for m in FLOOR_METRICS})
        records.append(rec)
    # the bound family: what any estimator could reach from these readings
    common = {k: v for k, v in records[0].items() if k in asdict(point) or k in DESIGN_KEYS}
    records.append({**common, "variant": "bound", **bound})
    return records


def _run_cached(point: DesignPoint, config: SweepConfig, cache_dir: str | None,
                bound: dict | None = None) -> list[dict]:
    if cache_dir is None:
        return run_design(point, config, bound)
    key = task_key(point, config)
    path = Path(cache_dir) / f"{key}.json"
    records = read_cache_entry(path, key)
    if records is not None:
        return records
    # JSON round trip first, so that the digest covers exactly what a later read parses
    records = json.loads(json.dumps(run_design(point, config, bound), default=float))
    write_text_atomic(path, json.dumps({"schema": CACHE_SCHEMA, "key": key,
                                        "point": asdict(point), "records": records,
                                        "sha256": _records_digest(records)}))
    return records


def run_sweep(points, config: SweepConfig = SweepConfig(), *, workers: int | None = None,
              scheduler=None, cache_dir: str | None = None, progress: bool = True
              ) -> pd.DataFrame:
    """Run every design of ``points``; the table has one row per (design, variant), in the
    order of ``points``. ``workers``: local processes (default: CPU count; 1 runs in this
    process); ``scheduler``: a Dask scheduler address or ``distributed.Client``."""
    points = list(points)
    if not points or not all(isinstance(p, DesignPoint) for p in points):
        raise ValueError("points must hold at least one DesignPoint, and only DesignPoints")
    if not isinstance(config, SweepConfig):
        raise ValueError(f"config must be a SweepConfig; got {type(config).__name__}")
    workers = check_parallel(workers, scheduler)
    if scheduler is not None:  # connect first: an unreachable scheduler fails before any work
        results = _run_dask(points, config, scheduler, cache_dir, progress,
                            lambda: _bounds_to_compute(points, config, cache_dir))
    else:
        results = _run_local(points, config, workers, cache_dir, progress,
                             _bounds_to_compute(points, config, cache_dir))
    return sweep_table(results)


def _bounds_to_compute(points, config: SweepConfig, cache_dir: str | None) -> list:
    """The bound rows of the designs without a cache entry, batched here in one go (a design
    whose entry turns out damaged computes its own; the rows do not depend on the batch)."""
    todo = [i for i, p in enumerate(points) if cache_dir is None
            or not (Path(cache_dir) / f"{task_key(p, config)}.json").exists()]
    bounds: list = [None] * len(points)
    if todo:
        for i, row in zip(todo, bound_records([points[i] for i in todo], config), strict=True):
            bounds[i] = row
    return bounds


SCHEDULER_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")
#: Seconds to wait for a Dask scheduler before giving up with a clear error.
CONNECT_TIMEOUT = 10


def check_parallel(workers, scheduler) -> int:
    """The number of local workers (default: CPU count), after checking both options."""
    if scheduler is not None and not hasattr(scheduler, "submit"):
        if not isinstance(scheduler, str) or not scheduler.startswith(SCHEDULER_SCHEMES):
            raise ValueError(f"scheduler must be a Dask address starting with one of "
                             f"{', '.join(SCHEDULER_SCHEMES)} (or a distributed.Client); "
                             f"got {scheduler!r}")
    if workers is None:
        return os.cpu_count() or 1
    workers = require_count("workers", workers)
    if workers > 1024:
        raise ValueError(f"workers must be an integer in [1, 1024]; got {workers}")
    return workers


def _bar(total: int, progress: bool, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not progress, desc=desc, unit="design")


def _run_local(points, config, workers, cache_dir, progress, bounds):
    results = [None] * len(points)
    with _bar(len(points), progress, "design sweep") as bar:
        if workers == 1:
            for i, p in enumerate(points):
                results[i] = _run_cached(p, config, cache_dir, bounds[i])
                bar.update()
            return results
        from concurrent.futures import as_completed

        with process_pool(workers) as pool:
            futures = submit_designs(pool, points, config, cache_dir, bounds)
            index = {fut: i for i, fut in enumerate(futures)}
            for fut in as_completed(futures):
                results[index[fut]] = fut.result()
                bar.update()
    return results


def submit_designs(pool, points, config: SweepConfig, cache_dir: str | None,
                   bounds: list | None = None) -> list:
    """Submit every design of ``points`` to ``pool`` (a :func:`process_pool`, which may run
    other tasks too); returns one future per design, in the order of ``points``, whose result
    is that design's records (:func:`run_design`, through the cache). ``bounds``: the batched
    bound rows (default: computed here, in this process, for the designs without an entry)."""
    if bounds is None:
        bounds = _bounds_to_compute(points, config, cache_dir)
    return [pool.submit(_run_cached, p, config, cache_dir, bounds[i])
            for i, p in enumerate(points)]


def sweep_table(results) -> pd.DataFrame:
    """The sweep table from each design's records, in the order of the designs."""
    return pd.DataFrame([r for res in results for r in res])


@contextmanager
def process_pool(workers: int):
    """A pool of ``workers`` spawned processes with one BLAS thread each.

    One BLAS thread per worker process: the tasks are small matrix products, for which a
    multithreaded BLAS on top of process parallelism only oversubscribes the cores
    (measured: 2.6x the CPU time for the same work, benchmarks/bench_design.py). Spawned,
    not forked, so that a worker starts from a clean interpreter whatever threads this
    process runs.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from flowdata.taskcache import single_threaded_workers

    with single_threaded_workers(), ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        yield pool


#: Thread-count setters of the OpenBLAS builds that numpy and scipy bundle (and a system one).
_OPENBLAS_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads")


def limit_blas_threads(threads: int = 1) -> list[str]:
    """Limit the BLAS of this process (numpy's and scipy's OpenBLAS, already loaded or not)
    to ``threads`` threads, and set the environment variables for processes it starts.

    For a command that runs many small matrix products with process parallelism (the main
    job): a second BLAS thread on a busy 2-core machine only oversubscribes it (measured: a
    small matrix exponential took 8 ms with two threads against 0.4 ms with one). The
    environment variables act only before a library loads, so the loaded OpenBLAS libraries
    are set through their own ``*_set_num_threads`` (threadpoolctl's way, without the
    dependency). Returns the paths of the libraries that were set.
    """
    import ctypes

    threads = require_count("threads", threads)
    from flowdata.taskcache import THREAD_VARS

    os.environ.update(dict.fromkeys(THREAD_VARS, str(threads)))
    import numpy.linalg  # noqa: F401  (load both bundled BLAS libraries, then set them)
    import scipy.linalg  # noqa: F401

    done = []
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh
                     if "openblas" in os.path.basename(line.split()[-1]).lower()}
    except OSError:  # not Linux: the environment variables are all there is
        return done
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _OPENBLAS_SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(threads))
                done.append(path)
                break
    return done


def _run_dask(points, config, scheduler, cache_dir, progress, bounds):
    """``bounds``: a callable giving the batched bound rows, called once connected."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ValueError("scheduler needs the optional dependency dask[distributed] "
                         "(pip install 'noisekit[cluster]')") from exc
    if isinstance(scheduler, Client):
        client = scheduler
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise OSError(f"scheduler {scheduler} is unreachable (no answer within "
                          f"{CONNECT_TIMEOUT} s): {exc}") from None
    try:
        bounds = bounds()
        futures = client.map(_run_cached, points, [config] * len(points),
                             [cache_dir] * len(points), bounds, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results = [None] * len(points)
        with _bar(len(points), progress, "design sweep (dask)") as bar:
            for fut in as_completed(futures):
                results[index[fut.key]] = fut.result()
                bar.update()
        return results
    finally:
        if client is not scheduler:
            client.close()


def shortest_times(table: pd.DataFrame, targets: dict | None = None) -> pd.DataFrame:
    """For each (design except time, variant) and target metric <= value: the shortest
    averaging time reaching it, by log-log interpolation between the bracketing grid times
    (NaN when no grid time reaches it), and the best value on the grid with its time.
    Columns: n, coverage, size, shape, speed_scale, rotation, variant, target, value, time,
    reached, first_reached_at_grid_start, best, best_time, and the paper's horizon: the time
    horizon_kd_s (s) in which the robot moves k = 1, 2 of its diameters at the test set's
    median speed, with within_kd telling whether the target is met within it."""
    targets = TARGETS if targets is None else targets
    pairs = list(targets.items()) if isinstance(targets, dict) else list(targets)
    keys = ["n", "coverage", "size", "shape", "speed_scale", "rotation", "variant"]
    rows = []
    grouped = table.assign(coverage=table["coverage"].fillna(-1), size=table["size"].fillna(-1))
    for key, g in grouped.groupby(keys, sort=False):
        g = g.sort_values("time")
        t = g["time"].to_numpy()
        # the paper's horizon: the time to move one robot diameter at the mean speed, while
        # the vessel geometry the robot sees stays about the same
        speed = (float(np.median(g["distance_travelled_um"] / g["time"]))
                 if "distance_travelled_um" in g else math.nan)
        one = 2.0 * ROBOT_RADIUS * 1e6 / speed if speed > 0 else math.nan
        for metric, value in pairs:
            if metric not in g:
                continue
            y = g[metric].to_numpy(dtype=float)
            if not np.any(np.isfinite(y)):
                continue  # a metric this family does not have
            hit = np.flatnonzero(y <= value)
            time = math.nan
            if hit.size:
                i = int(hit[0])
                if i == 0:
                    time = float(t[0])
                else:  # log-log interpolation between t[i-1] (above) and t[i] (at/below)
                    ly0, ly1 = math.log(y[i - 1]), math.log(max(y[i], 1e-300))
                    frac = (ly0 - math.log(value)) / (ly0 - ly1) if ly0 != ly1 else 1.0
                    time = float(math.exp(math.log(t[i - 1]) + frac * math.log(t[i] / t[i - 1])))
            rec = dict(zip(keys, key, strict=True))
            rec["coverage"] = None if rec["coverage"] == -1 else rec["coverage"]
            rec["size"] = None if rec["size"] == -1 else rec["size"]
            best = int(np.nanargmin(y)) if np.any(np.isfinite(y)) else 0
            rec.update(target=metric, value=value, time=time, reached=bool(hit.size),
                       first_reached_at_grid_start=bool(hit.size and hit[0] == 0),
                       best=float(y[best]), best_time=float(t[best]))
            for k, horizon in zip((1, 2), (one, 2.0 * one), strict=True):
                rec[f"horizon_{k}d_s"] = horizon
                rec[f"within_{k}d"] = bool(time <= horizon)
            rows.append(rec)
    return pd.DataFrame(rows)
