"""Versioned on-disk sample set: parquet table + JSON sidecar with a SHA-256 checksum.

Files (default in ``flowdata/data/``): ``samples.parquet`` (zstd-compressed, float64) and
``samples.json`` (metadata). Both are written atomically (temporary file, then os.replace)
by the one table store below both packages, :mod:`reprokit.tables` (format
``reprokit.tables.DATASET``); this module keeps flowdata's names for it.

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
from reprokit.files import check_output_files
from reprokit.files import file_sha256 as sha256_file
from reprokit.tables import StoredTable, check_parquet_path, check_sha256, read_sidecar, read_table

__all__ = ["SCHEMA_VERSION", "StoredTable", "DatasetError", "DATA_DIR", "write_dataset",
           "write_table", "read_dataset", "sha256_file", "check_parquet_path", "check_output_files",
           "read_sidecar", "check_sha256", "read_table"]

SCHEMA_VERSION = 1
DATA_DIR = Path(__file__).resolve().parents[1] / "data"  # flowdata/data
SCALAR_COLUMNS = ["sample_id", "split", "pair_id", "u", "d", "segment_length", "x_c", "y_c",
                  "psi", "time", "vx", "vy", "omega", "relative_position", "distance_to_wall",
                  "force_residual", "torque_residual", "spectral_tail"]


class DatasetError(ValueError):
    """The stored sample set is missing, truncated, altered or of the wrong version."""


def write_dataset(df: pd.DataFrame, meta: dict, parquet_path: Path) -> dict:
    """Write the table and its sidecar atomically; returns the metadata written."""
    return write_table(df, meta, parquet_path, SCHEMA_VERSION)


def write_table(df: pd.DataFrame, meta: dict, path: Path, schema_version: int, *,
                allow_nan: bool = True) -> dict:
    """Write a stored table ``path`` (.parquet, zstd) and its .json sidecar, each atomically
    (:func:`reprokit.tables.write_table`, format ``DATASET``): the sidecar is ``meta`` with
    the schema version, the file name, its SHA-256, row count and size, and the numerical
    environment that made it (:func:`reprokit.numerical_environment`: bit-identical
    regeneration is to be expected only in an equal one). Returns the metadata written;
    ``allow_nan=False`` refuses NaN in the metadata (strict JSON)."""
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
    return df, meta
