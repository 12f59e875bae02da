"""Pipeline: generate the stored sample set (parallel, resumable, seed-determined).

One task per geometry sample and per motion pair, run by ``reprokit.tasks.run_tasks``: each
finished task is a checksummed entry ``<out dir>/.generate-<seed>-<key16>/task_<k>.json``
(written atomically by the process that computed it), so a rerun skips finished tasks and
a damaged entry is recomputed with a warning, never trusted. The run's key (``cache_key``)
holds every setting that changes the output (n_samples, n_pairs, seed, resolution), the
numpy/scipy/flowdata versions and the code fingerprint of every module the task function
imports (``COMPUTE_ROOTS``: their syntax trees without docstrings or comments), so a run
with other settings or other code never reads another run's entries. When all tasks are
done the table is assembled in task order and written by ``store.write_dataset``. Every
task computes with one BLAS thread, so the output is bit-identical for any worker count
and after any resume.
"""

from __future__ import annotations

import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from flowdata import __version__
from flowdata.vessels.straight import PRODUCTION, RADIUS, Resolution, validate_resolution
from reprokit.tasks import EntryError, TaskStore, run_tasks, task_key

from .sampling import (
    MOTION_DT,
    N_PHI,
    compute_motion_pair,
    compute_sample,
    sample_streams,
)
from .store import (
    GENERATOR,
    check_parquet_path,
    check_stored_target,
    run_cache,
    stored_path,
    write_dataset,
)

__all__ = ["generate", "DEFAULT_SEED", "task_records", "cache_key", "cache_dir",
           "task_store", "EntryError", "CACHE_FORMAT", "COMPUTE_ROOTS", "MAX_SAMPLES",
           "MAX_PAIRS", "MAX_WORKERS", "validate_options"]

DEFAULT_SEED = 20240531
CACHE_FORMAT = "flowdata-task-v2"
#: The module of the task function: the key holds the code of every module it imports.
COMPUTE_ROOTS = ("flowdata.datasets.generate",)
MAX_SAMPLES = 100_000  # about 14 h of solves on 2 cores
MAX_PAIRS = 100_000
MAX_WORKERS = 64
MAX_SEED = 2**64 - 1


def cache_key(n_samples: int, n_pairs: int, seed: int, resolution: Resolution) -> str:
    """SHA-256 of every setting that changes the generated set (see the module docstring)."""
    settings = {"n_samples": int(n_samples), "n_pairs": int(n_pairs), "seed": int(seed),
                "resolution": asdict(resolution)}
    return task_key(CACHE_FORMAT, settings, COMPUTE_ROOTS, {"flowdata": __version__})


def cache_dir(out: Path, seed: int, key: str) -> Path:
    """Cache directory of a run: beside the output (or in the per-user cache for the
    package's stored set, :func:`~flowdata.datasets.store.run_cache`), named by seed and
    key."""
    return run_cache(Path(out).parent, f".generate-{seed}-{key[:16]}")


def task_store(out: Path, seed: int, key: str) -> TaskStore:
    """The run's entries (``reprokit.tasks.TaskStore``) beside ``out``."""
    return TaskStore(cache_dir(out, seed, key), CACHE_FORMAT, key, "task", "flowdata generate")


def task_records(k: int, seed: int, n_samples: int, n_pairs: int, res: Resolution) -> list:
    """Records of task k (a sample if k < n_samples, else motion pair k - n_samples)."""
    seqs = sample_streams(seed, n_samples + n_pairs)
    if k < n_samples:
        rec = compute_sample(seqs[k], res)
        rec.update(sample_id=k, split="train" if k < int(0.8 * n_samples) else "test",
                   pair_id=-1)
        return [rec]
    j = k - n_samples
    r0, r1 = compute_motion_pair(seqs[k], res)
    r0.update(sample_id=n_samples + 2 * j, split="motion_t0", pair_id=j)
    r1.update(sample_id=n_samples + 2 * j + 1, split="motion_t1", pair_id=j)
    return [r0, r1]


def _is_records(payload) -> bool:
    return isinstance(payload, list) and all(isinstance(r, dict) for r in payload)


def validate_options(n_samples, n_pairs, seed, workers, out, resolution,
                     names: dict | None = None, *, replace_stored: bool = False) -> Path:
    """Check every generate option before anything is written; returns the output path.

    ``names`` renames the options in the messages (the CLI passes its flags). ``out``
    inside the installed package is refused unless ``replace_stored``, and with it ``out``
    must be the stored set ``flowdata/data/samples.parquet``
    (:func:`flowdata.datasets.store.check_stored_target`).
    """
    nm = {"n_samples": "n_samples", "n_pairs": "n_pairs", "workers": "workers",
          "seed": "seed", "out": "out", "replace_stored": "replace_stored", **(names or {})}
    for name, v, lo, hi in (("n_samples", n_samples, 1, MAX_SAMPLES),
                            ("n_pairs", n_pairs, 0, MAX_PAIRS),
                            ("workers", workers, 1, MAX_WORKERS), ("seed", seed, 0, MAX_SEED)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise ValueError(f"{nm[name]} must be an integer in [{lo}, {hi}], got {v!r}")
    if not isinstance(resolution, Resolution):
        raise ValueError(f"resolution must be a flowdata.Resolution, got {resolution!r}")
    validate_resolution(resolution)
    o = nm["out"]
    if out is None or not str(out).strip():
        raise ValueError(f"{o} must be the output .parquet path (nothing is written inside "
                         f"the installed package), got {out!r}")
    out = check_parquet_path(Path(out), o)
    return check_stored_target(out, stored_path("samples.parquet"), replace_stored, option=o,
                               flag=nm["replace_stored"], what="the stored sample set")


def generate(n_samples: int = 1000, n_pairs: int = 100, seed: int = DEFAULT_SEED,
             workers: int = 2, out: Path | None = None, resolution: Resolution = PRODUCTION,
             progress: bool = True, *, replace_stored: bool = False) -> dict:
    """Generate (or resume) the sample set into ``out`` (required; the package's stored set
    only with ``replace_stored=True``); returns the metadata written.

    All options are checked before anything is written (ValueError naming the option).
    Damaged cache entries are recomputed with a warning (module docstring).
    """
    out = validate_options(n_samples, n_pairs, seed, workers, out, resolution,
                           replace_stored=replace_stored)
    n_samples, n_pairs, seed, workers = int(n_samples), int(n_pairs), int(seed), int(workers)
    key = cache_key(n_samples, n_pairs, seed, resolution)
    n_tasks = n_samples + n_pairs
    t0 = time.perf_counter()
    try:
        records = run_tasks(task_records, [(k, (k, seed, n_samples, n_pairs, resolution))
                                           for k in range(n_tasks)],
                            store=task_store(out, seed, key), workers=workers,
                            progress=progress, desc="flowdata", unit="task",
                            check=_is_records)
    except OSError as exc:
        if isinstance(exc, ChildProcessError):
            raise
        raise OSError(f"out: {exc}") from exc
    elapsed = time.perf_counter() - t0
    rows = []
    for k in range(n_tasks):
        rows.extend(records[k])
    df = pd.DataFrame(rows)
    df["fn"] = df["fn"].map(lambda a: np.asarray(a, dtype=np.float64))
    df["ft"] = df["ft"].map(lambda a: np.asarray(a, dtype=np.float64))
    from .store import SCALAR_COLUMNS

    mean_solve = float(df["solve_seconds"].mean())
    df = df[SCALAR_COLUMNS + ["fn", "ft"]].sort_values("sample_id").reset_index(drop=True)
    meta = {
        "generator": GENERATOR,  # the format's name, not a module path
        "package_version": __version__, "seed": seed,
        "n_samples": n_samples, "n_motion_pairs": n_pairs,
        "n_train": int(0.8 * n_samples), "n_test": n_samples - int(0.8 * n_samples),
        "n_phi": N_PHI, "motion_dt_s": MOTION_DT, "resolution": asdict(resolution),
        "model": "infinite straight vessel, disturbance single layer, walls truncated at "
                 f"|x - x_c| = {resolution.length_over_d} d and closed by zero-disturbance "
                 "cross-sections",
        "mu_pa_s": 1e-3, "radius_um": RADIUS, "cache_key": key,
        "y_c_sign": "random: robot equally likely above or below the axis",
        "accuracy": {
            "max_force_residual": float(df["force_residual"].max()),
            "max_torque_residual": float(df["torque_residual"].max()),
            "max_spectral_tail": float(df["spectral_tail"].max()),
            "self_convergence_note": "production vs 2x resolution: relative changes of v, "
                                     "omega, max|f| below 1e-10 (tests/flowdata/test_solver.py)",
        },
        "mean_solve_seconds": mean_solve, "wall_seconds_this_run": elapsed,
        "workers_this_run": workers,
        "python": platform.python_version(),
    }
    return write_dataset(df, meta, out, replace_stored=replace_stored)
