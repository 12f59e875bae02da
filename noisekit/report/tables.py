"""Stored result tables: parquet + CSV + JSON sidecar, written atomically, validated on load.

The sidecar ``<name>.json`` holds the schema version, the SHA-256 of the parquet file, the
row count, the columns, free-form provenance (command, seed, version) and the numerical
environment that made it (:func:`reprokit.numerical_environment`). ``load_table``
refuses a table whose checksum, row count or schema version does not match.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from reprokit import numerical_environment

from ..storage import atomic_write, file_sha256, write_text_atomic

__all__ = ["TABLE_SCHEMA_VERSION", "TableError", "write_table", "load_table"]

TABLE_SCHEMA_VERSION = 1


class TableError(ValueError):
    """A stored table is missing, altered, truncated or of another schema version."""


def write_table(frame: pd.DataFrame, path, provenance: dict | None = None) -> Path:
    """Write ``path`` (.parquet), its .csv twin and its .json sidecar; return the parquet path."""
    path = Path(path).with_suffix(".parquet")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda p: frame.to_parquet(p, index=False))
    atomic_write(path.with_suffix(".csv"), lambda p: frame.to_csv(p, index=False))
    meta = {"schema_version": TABLE_SCHEMA_VERSION, "sha256": file_sha256(path),
            "rows": int(len(frame)), "columns": [str(c) for c in frame.columns],
            "provenance": provenance or {}, "environment": numerical_environment()}
    write_text_atomic(path.with_suffix(".json"), json.dumps(meta, indent=1))
    return path


def load_table(path) -> tuple[pd.DataFrame, dict]:
    """Load a table written by :func:`write_table` after checking its sidecar."""
    path = Path(path).with_suffix(".parquet")
    side = path.with_suffix(".json")
    if not path.exists() or not side.exists():
        raise TableError(f"table {path} or its sidecar {side.name} is missing")
    try:
        meta = json.loads(side.read_text())
    except ValueError as exc:  # UnicodeDecodeError too
        raise TableError(f"sidecar {side} is not valid JSON") from exc
    if not isinstance(meta, dict):
        raise TableError(f"sidecar {side} must hold a JSON object; got {type(meta).__name__}")
    if meta.get("schema_version") != TABLE_SCHEMA_VERSION:
        raise TableError(f"schema_version must be {TABLE_SCHEMA_VERSION}; "
                         f"got {meta.get('schema_version')!r} in {side}")
    if "sha256" not in meta:
        raise TableError(f"sidecar {side} has no sha256 checksum of {path.name}: refused")
    if file_sha256(path) != meta["sha256"]:
        raise TableError(f"checksum mismatch: {path} was altered or truncated")
    try:
        frame = pd.read_parquet(path)
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise TableError(f"{path} is not a readable parquet file: {exc}") from exc
    if len(frame) != meta.get("rows") or list(frame.columns) != meta.get("columns"):
        raise TableError(f"{path} does not hold the rows and columns its sidecar lists")
    return frame, meta
