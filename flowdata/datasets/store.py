"""Versioned on-disk sample set: parquet table + JSON sidecar with a SHA-256 checksum.

Files (default in ``flowdata/data/``): ``samples.parquet`` (zstd-compressed, float64) and
``samples.json`` (metadata). Both are written atomically (temporary file, then os.replace).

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

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from reprokit import numerical_environment
from reprokit.tasks import write_atomic

__all__ = ["SCHEMA_VERSION", "StoredTable", "DatasetError", "DATA_DIR", "write_dataset",
           "write_table", "read_dataset", "sha256_file", "check_parquet_path", "check_output_files",
           "read_sidecar", "check_sha256", "read_table"]

SCHEMA_VERSION = 1
DATA_DIR = Path(__file__).resolve().parents[1] / "data"  # flowdata/data
SCALAR_COLUMNS = ["sample_id", "split", "pair_id", "u", "d", "segment_length", "x_c", "y_c",
                  "psi", "time", "vx", "vy", "omega", "relative_position", "distance_to_wall",
                  "force_residual", "torque_residual", "spectral_tail"]


@dataclass(frozen=True)
class StoredTable:
    """A stored table, verified when loaded, and its sidecar metadata (``meta``: the
    sidecar's JSON object, with its schema version and SHA-256)."""

    table: pd.DataFrame
    meta: dict


class DatasetError(ValueError):
    """The stored sample set is missing, truncated, altered or of the wrong version."""


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def check_output_files(files, folder: Path, option: str) -> None:
    """Raise ValueError (naming ``option``) unless each of ``files`` that exists is a regular
    file and the nearest existing ancestor of ``folder`` is a writable directory."""
    for f in files:
        if f.exists() and not f.is_file():
            raise ValueError(f"{option}: {str(f)!r} exists and is not a regular file")
    anc = Path(folder)
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise ValueError(f"{option}: {str(anc)!r} is not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ValueError(f"{option}: directory {str(anc)!r} is not writable")


def check_parquet_path(out: Path, option: str) -> Path:
    """A table path ``out`` ending in .parquet whose file and .json sidecar can be written
    (``check_output_files``); raises ValueError naming ``option``."""
    if out.suffix != ".parquet":
        raise ValueError(f"{option} must be a file path ending in .parquet (its sidecar is the "
                         f".json beside it), got {str(out)!r}")
    if out.is_dir():
        raise ValueError(f"{option} {str(out)!r} is a directory; give a .parquet file path")
    check_output_files((out, out.with_suffix(".json")), out.parent, option)
    return out


def write_dataset(df: pd.DataFrame, meta: dict, parquet_path: Path) -> dict:
    """Write the table and its sidecar atomically; returns the metadata written."""
    return write_table(df, meta, parquet_path, SCHEMA_VERSION)


def write_table(df: pd.DataFrame, meta: dict, path: Path, schema_version: int, *,
                allow_nan: bool = True) -> dict:
    """Write a stored table ``path`` (.parquet, zstd) and its .json sidecar, each atomically
    (a partial file renamed into place): the sidecar is ``meta`` with the schema version,
    the file name, its SHA-256, row count and size, and the numerical environment that
    made it (:func:`reprokit.numerical_environment`: bit-identical regeneration is to be
    expected only in an equal one). Returns the metadata written;
    ``allow_nan=False`` refuses NaN in the metadata (strict JSON)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".partial{os.getpid()}")
    df.to_parquet(tmp, engine="pyarrow", compression="zstd", index=False)
    os.replace(tmp, path)
    meta = dict(meta)
    meta.update(schema_version=schema_version, file=path.name, sha256=sha256_file(path),
                n_rows=int(len(df)), bytes=path.stat().st_size,
                environment=numerical_environment())
    text = json.dumps(meta, indent=2, sort_keys=True, allow_nan=allow_nan) + "\n"
    write_atomic(path.with_suffix(".json"), text.encode())
    return meta


def read_sidecar(side: Path, error: type[ValueError]) -> dict:
    """The metadata of the JSON sidecar ``side`` (a dict); raises ``error`` (a ValueError
    subclass) if it cannot be read, is not UTF-8 JSON or is not a JSON object."""
    try:
        meta = json.loads(side.read_bytes().decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"metadata {side} is not valid JSON: {exc}") from exc
    except OSError as exc:
        raise error(f"metadata {side} cannot be read: {exc}") from exc
    if not isinstance(meta, dict):
        raise error(f"metadata {side} is not a JSON object")
    return meta


def check_sha256(path: Path, recorded, error: type[ValueError]) -> None:
    """Raise ``error`` unless the SHA-256 of file ``path`` (hex) is ``recorded``, the checksum
    its sidecar holds: a mismatch means the file was truncated or altered."""
    try:
        digest = sha256_file(path)
    except OSError as exc:
        raise error(f"{path} cannot be read: {exc}") from exc
    if digest != recorded:
        raise error(f"{path}: SHA-256 {digest} does not match the recorded "
                    f"{recorded} (file truncated or altered)")


def read_table(path: Path, columns, n_rows, error: type[ValueError],
               sidecar: str = "metadata") -> pd.DataFrame:
    """The parquet table ``path``, checked to have every name of ``columns`` and ``n_rows``
    rows (the count its sidecar, called ``sidecar`` in the message, records); raises
    ``error`` otherwise or if the file cannot be read as parquet."""
    try:
        df = pd.read_parquet(path, engine="pyarrow")
    except Exception as exc:  # noqa: BLE001 - any reader failure means a damaged file
        raise error(f"{path} cannot be read as parquet: {exc}") from exc
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise error(f"{path}: missing columns {missing}")
    if len(df) != n_rows:
        raise error(f"{path}: {len(df)} rows, {sidecar} says {n_rows}")
    return df


def read_dataset(parquet_path: Path, verify: bool = True) -> tuple[pd.DataFrame, dict]:
    """Read and validate (schema version, checksum, row count, columns, array lengths)."""
    parquet_path = Path(parquet_path)
    side = parquet_path.with_suffix(".json")
    if not parquet_path.exists():
        raise DatasetError(f"sample set {parquet_path} not found; run `flowdata generate`")
    if not side.exists():
        raise DatasetError(f"metadata sidecar {side} not found")
    for f in (parquet_path, side):
        if not f.is_file():
            raise DatasetError(f"{f} is not a regular file")
    meta = read_sidecar(side, DatasetError)
    ver = meta.get("schema_version")
    if ver != SCHEMA_VERSION:
        raise DatasetError(f"{side}: schema_version {ver!r} is not supported "
                           f"(this flowdata reads version {SCHEMA_VERSION})")
    if verify:
        check_sha256(parquet_path, meta.get("sha256"), DatasetError)
    df = read_table(parquet_path, SCALAR_COLUMNS + ["fn", "ft"], meta.get("n_rows"),
                    DatasetError)
    n_phi = meta.get("n_phi")
    try:
        lens = df["fn"].map(len).to_numpy()
        lens_t = df["ft"].map(len).to_numpy()
    except TypeError as exc:
        raise DatasetError(f"{parquet_path}: stress columns are not arrays") from exc
    if not np.all(lens == n_phi) or not np.all(lens_t == n_phi):
        raise DatasetError(f"{parquet_path}: stress arrays do not all have n_phi = {n_phi}")
    return df, meta
