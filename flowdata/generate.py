"""Pipeline: generate the stored sample set (parallel, resumable, seed-determined).

Each task (one geometry sample, or one motion pair) writes its own cache entry
``<out dir>/.generate-<seed>-<key16>/task_<k>.json`` atomically (temporary file, then
os.replace); a rerun skips finished tasks. The cache directory is keyed (``cache_key``) on
every setting that changes the output: n_samples, n_pairs, seed, resolution, the package
version, the SHA-256 of flowdata's own .py sources and the numpy/scipy versions, so a run
with other settings or other code never reads another run's entries.

Entry format (``CACHE_FORMAT``): a one-line JSON header {"format", "key", "task", "bytes",
"sha256"} followed by the JSON payload (the task's records; floats in shortest round-trip
form, so a cached record is bit-identical to a fresh one). An entry is used only if its
header parses, its format, key and task index match and the payload has the recorded length
and SHA-256; anything else (truncated, flipped byte, edited value, missing checksum, foreign
file) is recomputed with a ``warnings.warn``, never trusted and never blocking a later run.
When all tasks are done the table is assembled in task order and written by
``store.write_dataset``. Workers are spawned processes with single-threaded BLAS, so the
output is bit-identical for any worker count and after any resume.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import scipy

from . import __version__
from .sampling import MOTION_DT, N_PHI, compute_motion_pair, compute_sample, sample_streams
from .store import DATA_DIR, check_parquet_path, write_dataset
from .taskcache import (
    CacheEntryError,
    encode_entry,
    load_entries,
    read_entry_payload,
    remove_stale_partials,
    single_threaded_workers,
    write_atomic,
)
from .vessel import PRODUCTION, Resolution, validate_resolution

__all__ = ["generate", "DEFAULT_SEED", "task_records", "cache_key", "cache_dir", "code_digest",
           "read_task", "CacheEntryError", "CACHE_FORMAT", "MAX_SAMPLES", "MAX_PAIRS",
           "MAX_WORKERS", "validate_options"]

DEFAULT_SEED = 20240531
CACHE_FORMAT = "flowdata-task-v1"
MAX_SAMPLES = 100_000  # about 14 h of solves on 2 cores
MAX_PAIRS = 100_000
MAX_WORKERS = 64
MAX_SEED = 2**64 - 1
_PACKAGE_DIR = Path(__file__).resolve().parent


def code_digest() -> str:
    """SHA-256 over flowdata's own .py sources (file names and bytes, sorted by name)."""
    h = hashlib.sha256()
    for f in sorted(_PACKAGE_DIR.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def cache_key(n_samples: int, n_pairs: int, seed: int, resolution: Resolution) -> str:
    """SHA-256 of every setting that changes the generated set (see the module docstring)."""
    settings = {"format": CACHE_FORMAT, "n_samples": int(n_samples), "n_pairs": int(n_pairs),
                "seed": int(seed), "resolution": asdict(resolution),
                "package_version": __version__, "code_sha256": code_digest(),
                "numpy": np.__version__, "scipy": scipy.__version__}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()


def cache_dir(out: Path, seed: int, key: str) -> Path:
    """Cache directory of a run: beside the output, named by seed and key."""
    return Path(out).parent / f".generate-{seed}-{key[:16]}"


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


def _plain(v):
    if isinstance(v, np.ndarray):
        return [float(x) for x in v.ravel()]
    if isinstance(v, (np.floating, float)):
        return float(v)
    if isinstance(v, (np.integer, int)) and not isinstance(v, bool):
        return int(v)
    return v


def _encode(recs: list) -> bytes:
    return json.dumps([{k: _plain(v) for k, v in r.items()} for r in recs],
                      allow_nan=False, separators=(",", ":")).encode()


def _entry(key: str, k: int, payload: bytes) -> bytes:
    return encode_entry(CACHE_FORMAT, key, ("task", k), payload)


def _task_path(cache: Path, k: int) -> Path:
    return Path(cache) / f"task_{k:05d}.json"


def read_task(path: Path, key: str, k: int) -> list:
    """Verified records of cache entry ``path`` for task k of run ``key``.

    Raises CacheEntryError (saying what is wrong) unless the header parses, its format, key,
    task index, payload length and SHA-256 all match and the payload decodes.
    """
    recs = read_entry_payload(path, CACHE_FORMAT, key, ("task", k))
    if not isinstance(recs, list) or not all(isinstance(r, dict) for r in recs):
        raise CacheEntryError("payload is not a list of records")
    return recs


def _work(args):
    k, seed, n_samples, n_pairs, res, cache, key = args
    payload = _encode(task_records(k, seed, n_samples, n_pairs, res))
    write_atomic(_task_path(cache, k), _entry(key, k, payload))
    return k, payload


def validate_options(n_samples, n_pairs, seed, workers, out, resolution,
                     names: dict | None = None) -> Path:
    """Check every generate option before anything is written; returns the output path.

    ``names`` renames the options in the messages (the CLI passes its flags).
    """
    nm = {"n_samples": "n_samples", "n_pairs": "n_pairs", "workers": "workers",
          "seed": "seed", "out": "out", **(names or {})}
    for name, v, lo, hi in (("n_samples", n_samples, 1, MAX_SAMPLES),
                            ("n_pairs", n_pairs, 0, MAX_PAIRS),
                            ("workers", workers, 1, MAX_WORKERS), ("seed", seed, 0, MAX_SEED)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise ValueError(f"{nm[name]} must be an integer in [{lo}, {hi}], got {v!r}")
    if not isinstance(resolution, Resolution):
        raise ValueError(f"resolution must be a flowdata.Resolution, got {resolution!r}")
    validate_resolution(resolution)
    o = nm["out"]
    out = Path(out) if out is not None else DATA_DIR / "samples.parquet"
    return check_parquet_path(out, o)


def generate(n_samples: int = 1000, n_pairs: int = 100, seed: int = DEFAULT_SEED,
             workers: int = 2, out: Path | None = None, resolution: Resolution = PRODUCTION,
             progress: bool = True) -> dict:
    """Generate (or resume) the sample set; returns the metadata written.

    All options are checked before anything is written (ValueError naming the option).
    Damaged cache entries are recomputed with a warning (module docstring).
    """
    out = validate_options(n_samples, n_pairs, seed, workers, out, resolution)
    n_samples, n_pairs, seed, workers = int(n_samples), int(n_pairs), int(seed), int(workers)
    key = cache_key(n_samples, n_pairs, seed, resolution)
    cache = cache_dir(out, seed, key)
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"out: cannot create the cache directory {cache}: "
                      f"{exc.strerror or exc}") from exc
    remove_stale_partials(cache, "task_*.json")
    n_tasks = n_samples + n_pairs
    records, todo = load_entries(range(n_tasks), lambda k: _task_path(cache, k),
                                 lambda path, k: read_task(path, key, k), "flowdata generate")
    t0 = time.perf_counter()
    with single_threaded_workers():
        ctx = mp.get_context("spawn")
        args = [(k, seed, n_samples, n_pairs, resolution, str(cache), key) for k in todo]
        if todo:
            from tqdm import tqdm

            with ctx.Pool(min(workers, len(todo))) as pool:
                it = pool.imap_unordered(_work, args, chunksize=1)
                for k, payload in tqdm(it, total=len(todo), disable=not progress,
                                       desc="flowdata", unit="task"):
                    records[k] = json.loads(payload)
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
        "generator": "flowdata.generate", "package_version": __version__, "seed": seed,
        "n_samples": n_samples, "n_motion_pairs": n_pairs,
        "n_train": int(0.8 * n_samples), "n_test": n_samples - int(0.8 * n_samples),
        "n_phi": N_PHI, "motion_dt_s": MOTION_DT, "resolution": asdict(resolution),
        "model": "infinite straight vessel, disturbance single layer, walls truncated at "
                 f"|x - x_c| = {resolution.length_over_d} d and closed by zero-disturbance "
                 "cross-sections",
        "mu_pa_s": 1e-3, "radius_um": 1.0, "cache_key": key, "code_sha256": code_digest(),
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
