"""Versioned on-disk sample set: parquet table + JSON sidecar with a SHA-256 checksum.

Files (default in ``flowdata/data/``): ``samples.parquet`` (zstd-compressed, float64) and
``samples.json`` (metadata). Both are written atomically (temporary file, then os.replace)
by the one table store below both packages, :mod:`reprokit.tables` (format
``reprokit.tables.DATASET``: the sidecar's ``sha256`` covers the data, its ``meta_sha256``
every other field); this module keeps flowdata's names for it.

Stored data is replaced only on request. Nothing is written inside the installed package
(``PACKAGE_DIR``) unless the writer is asked to replace the package's stored data
(``replace_stored=True``, ``--replace-stored`` on the command line), and then only in
``DATA_DIR``; the pipelines accept then exactly the stored file of their kind
(:func:`check_stored_target`, checked before any work). A pipeline's resumable cache goes
beside its output, or, for an output in the package, in the per-user cache
(:func:`run_cache`).

The sample set's sidecar must agree with its table: ``n_samples``, ``n_motion_pairs``,
``n_train`` and ``n_test`` with the rows of each split, ``n_phi`` with the arrays.

Schema (one row per solved state, ``SCHEMA_VERSION`` = 1):

=====================  ========================================================================
sample_id              int; 0..n_samples-1 for the geometry samples, then the motion pairs
split                  "train" | "test" | "motion_t0" | "motion_t1"
pair_id                int; motion pair index (-1 for train/test rows)
u, d, segment_length   signed max Poiseuille speed (um/s), vessel diameter (um), segment (um)
x_c, y_c, psi          robot centre (um; y_c signed, from the axis) and orientation (rad)
time                   s; 0, or MOTION_DT for motion_t1 rows
vx, vy, omega          robot velocity (um/s) and angular velocity (rad/s, counterclockwise > 0)
relative_position      |y_c| / (d/2 - r)
distance_to_wall       d/2 - |y_c| (um, robot centre to nearest wall)
force_residual, ...    solver force/torque residuals and spectral tail (accuracy proxies)
fn, ft                 list<float64> of length n_phi: f_n, f_t (Pa) at phi_j = 2 pi j / n_phi
                       in the vessel frame (mean normal stress removed)
=====================  ========================================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from reprokit import tables
from reprokit.files import check_output_files, is_inside
from reprokit.files import file_sha256 as sha256_file
from reprokit.paths import user_cache_dir
from reprokit.tables import StoredTable, check_parquet_path, check_sha256, read_sidecar, read_table

__all__ = ["SCHEMA_VERSION", "StoredTable", "DatasetError", "DATA_DIR", "write_dataset",
           "write_table", "read_dataset", "sha256_file", "check_parquet_path", "check_output_files",
           "read_sidecar", "check_sha256", "read_table", "PACKAGE_DIR", "GENERATOR",
           "stored_path", "check_stored_target", "run_cache"]

SCHEMA_VERSION = 1
PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the installed flowdata package
DATA_DIR = PACKAGE_DIR / "data"  # flowdata/data: the package's stored data
#: The sample set's format name in its sidecar (not a module path).
GENERATOR = "flowdata.generate"
SCALAR_COLUMNS = ["sample_id", "split", "pair_id", "u", "d", "segment_length", "x_c", "y_c",
                  "psi", "time", "vx", "vy", "omega", "relative_position", "distance_to_wall",
                  "force_residual", "torque_residual", "spectral_tail"]


class DatasetError(ValueError):
    """The stored sample set is missing, truncated, altered or of the wrong version."""


def stored_path(*parts: str) -> Path:
    """A path of the package's stored data: ``DATA_DIR`` (read when called) / ``parts``."""
    return DATA_DIR.joinpath(*parts)


def run_cache(folder, name: str) -> Path:
    """The folder of a pipeline's resumable entries named ``name``: in ``folder`` (where
    its output goes), or in ``reprokit.paths.user_cache_dir("flowdata")`` when ``folder``
    lies inside the installed package (a ``--replace-stored`` run), which nothing but the
    stored data is written into."""
    inside = is_inside(folder, PACKAGE_DIR) or is_inside(folder, DATA_DIR)
    return (user_cache_dir("flowdata") if inside else Path(folder)) / name


def check_stored_target(target, stored=None, replace_stored: bool = False, *,
                        option: str = "out", flag: str = "replace_stored",
                        what: str = "the stored table") -> Path:
    """Return ``target`` (a Path) if it may be written: outside the installed package
    (``PACKAGE_DIR``, and ``DATA_DIR``) when not ``replace_stored``; with it, exactly the
    stored file ``stored`` (or, if ``stored`` is None, any path in ``DATA_DIR``).

    Raises ValueError naming ``option`` and ``flag`` (the CLI passes ``--out`` and
    ``--replace-stored``); ``replace_stored`` must be a bool."""
    if not isinstance(replace_stored, bool):
        raise ValueError(f"{flag} must be True or False, got {replace_stored!r}")
    target = Path(target)
    inside = is_inside(target, PACKAGE_DIR) or is_inside(target, DATA_DIR)
    if replace_stored:
        ok = (target.resolve() == Path(stored).resolve() if stored is not None
              else is_inside(target, DATA_DIR))
        if not ok:
            which = (f"{what} ({stored})" if stored is not None
                     else f"in the package's stored data ({DATA_DIR})")
            raise ValueError(f"with {flag}, {option} must be {which}, got {str(target)!r} "
                             f"(or leave out {flag})")
    elif inside:
        if stored is not None and target.resolve() == Path(stored).resolve():
            raise ValueError(f"{option} {str(target)!r} is {what} of the installed package: "
                             f"it is replaced only on request, with {flag}")
        raise ValueError(f"{option} {str(target)!r} is inside the installed package "
                         f"({PACKAGE_DIR}): nothing is written there unless {flag} is given "
                         "to replace its stored data; choose a path outside the package")
    return target


def write_dataset(df: pd.DataFrame, meta: dict, parquet_path: Path, *,
                  replace_stored: bool = False) -> dict:
    """Write the table and its sidecar atomically; returns the metadata written.
    ``replace_stored``: :func:`write_table`."""
    return write_table(df, meta, parquet_path, SCHEMA_VERSION, replace_stored=replace_stored)


def write_table(df: pd.DataFrame, meta: dict, path: Path, schema_version: int, *,
                allow_nan: bool = True, replace_stored: bool = False) -> dict:
    """Write a stored table ``path`` (.parquet, zstd) and its .json sidecar, each atomically
    (:func:`reprokit.tables.write_table`, format ``DATASET``): the sidecar is ``meta`` with
    the schema version, the file name, its SHA-256, row count and size, the numerical
    environment that made it (:func:`reprokit.numerical_environment`: bit-identical
    regeneration is to be expected only in an equal one) and the SHA-256 of all these
    fields (``meta_sha256``). Returns the metadata written; ``allow_nan=False`` refuses NaN
    in the metadata (strict JSON). A path inside the installed package is refused unless
    ``replace_stored`` (and then it must be in ``DATA_DIR``: :func:`check_stored_target`)."""
    check_stored_target(path, None, replace_stored, option="path")
    return tables.write_table(df, path, tables.DATASET, schema_version, meta,
                              allow_nan=allow_nan)


def read_dataset(parquet_path: Path, verify: bool = True) -> tuple[pd.DataFrame, dict]:
    """Read and validate (schema version, checksum, row count, columns, array lengths)."""
    parquet_path = Path(parquet_path)
    stored = tables.load_table(parquet_path, tables.DATASET, SCHEMA_VERSION, DatasetError,
                               columns=SCALAR_COLUMNS + ["fn", "ft"], verify=verify,
                               what="sample set", hint="; run `flowdata generate`")
    df, meta = stored.table, stored.meta
    n_phi = meta.get("n_phi")
    try:
        lens = df["fn"].map(len).to_numpy()
        lens_t = df["ft"].map(len).to_numpy()
    except TypeError as exc:
        raise DatasetError(f"{parquet_path}: stress columns are not arrays") from exc
    if not np.all(lens == n_phi) or not np.all(lens_t == n_phi):
        raise DatasetError(f"{parquet_path}: stress arrays do not all have n_phi = {n_phi}")
    _check_counts(parquet_path, df, meta)
    return df, meta


def _check_counts(path: Path, df: pd.DataFrame, meta: dict) -> None:
    """The sidecar's counts against the table's rows (DatasetError naming both)."""
    split = df["split"].astype(str)
    n_t0, n_t1 = int((split == "motion_t0").sum()), int((split == "motion_t1").sum())
    have = {"n_train": int((split == "train").sum()), "n_test": int((split == "test").sum()),
            "n_motion_pairs": n_t0}
    have["n_samples"] = have["n_train"] + have["n_test"]
    if n_t0 != n_t1 or have["n_samples"] + n_t0 + n_t1 != len(df):
        raise DatasetError(f"{path}: splits must be train, test and paired motion_t0, "
                           f"motion_t1 rows (motion_t0 {n_t0}, motion_t1 {n_t1} of {len(df)})")
    for key, n in have.items():
        if key in meta and meta[key] != n:
            raise DatasetError(f"{path}: its sidecar says {key} = {meta[key]!r}, the table "
                               f"holds {n} (the sidecar does not describe this table)")
