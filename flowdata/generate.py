"""Pipeline: generate the stored sample set (parallel, resumable, seed-determined).

Each task (one geometry sample, or one motion pair) writes its own cache file
``<out dir>/.generate-<seed>/task_<k>.npz`` atomically; a rerun skips finished tasks. When all
tasks are done the table is assembled in task order and written by ``store.write_dataset``.
Workers are spawned processes with single-threaded BLAS, so the output is bit-identical for
any worker count.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__
from .sampling import MOTION_DT, N_PHI, compute_motion_pair, compute_sample, sample_streams
from .store import DATA_DIR, write_dataset
from .vessel import PRODUCTION, Resolution

__all__ = ["generate", "DEFAULT_SEED", "task_records"]

DEFAULT_SEED = 20240531
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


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


def _work(args):
    k, seed, n_samples, n_pairs, res, cache = args
    recs = task_records(k, seed, n_samples, n_pairs, res)
    path = Path(cache) / f"task_{k:05d}.pkl"
    tmp = path.with_name(path.name + f".partial{os.getpid()}")
    with open(tmp, "wb") as fh:
        pickle.dump(recs, fh)
    os.replace(tmp, path)
    return k


def generate(n_samples: int = 1000, n_pairs: int = 100, seed: int = DEFAULT_SEED,
             workers: int = 2, out: Path | None = None, resolution: Resolution = PRODUCTION,
             progress: bool = True) -> dict:
    """Generate (or resume) the sample set; returns the metadata written."""
    for name, v, lo in (("n_samples", n_samples, 1), ("n_pairs", n_pairs, 0),
                        ("workers", workers, 1), ("seed", seed, 0)):
        if not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    out = Path(out) if out is not None else DATA_DIR / "samples.parquet"
    cache = out.parent / f".generate-{seed}"
    cache.mkdir(parents=True, exist_ok=True)
    n_tasks = n_samples + n_pairs
    todo = [k for k in range(n_tasks) if not (cache / f"task_{k:05d}.pkl").exists()]
    t0 = time.perf_counter()
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    try:
        for v in _THREAD_VARS:
            os.environ[v] = "1"
        ctx = mp.get_context("spawn")
        args = [(k, seed, n_samples, n_pairs, resolution, str(cache)) for k in todo]
        if todo:
            from tqdm import tqdm

            with ctx.Pool(workers) as pool:
                it = pool.imap_unordered(_work, args, chunksize=1)
                for _ in tqdm(it, total=len(todo), disable=not progress, desc="flowdata",
                              unit="task"):
                    pass
    finally:
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val
    elapsed = time.perf_counter() - t0
    rows = []
    for k in range(n_tasks):
        with open(cache / f"task_{k:05d}.pkl", "rb") as fh:
            rows.extend(pickle.load(fh))
    df = pd.DataFrame(rows)
    df["fn"] = df["fn"].map(lambda a: np.asarray(a, dtype=np.float64))
    df["ft"] = df["ft"].map(lambda a: np.asarray(a, dtype=np.float64))
    from .store import SCALAR_COLUMNS

    mean_solve = float(df["solve_seconds"].mean())
    df = df[SCALAR_COLUMNS + ["fn", "ft"]].sort_values("sample_id").reset_index(drop=True)
    meta = {
        "generator": "flowdata.generate", "package_version": __version__, "seed": seed,
        "n_samples": n_samples, "n_motion_pairs": n_pairs,
        "n_train": int(0.8 * n_samples), "n_test": n_samples - int(0.8 * n_samples),
        "n_phi": N_PHI, "motion_dt_s": MOTION_DT, "resolution": asdict(resolution),
        "model": "infinite straight vessel, disturbance single layer, walls truncated at "
                 f"|x - x_c| = {resolution.length_over_d} d and closed by zero-disturbance "
                 "cross-sections",
        "mu_pa_s": 1e-3, "radius_um": 1.0,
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
    return write_dataset(df, meta, out)
