"""Stored result tables: parquet + CSV + JSON sidecar, written atomically, validated on load.

The sidecar ``<name>.json`` holds the schema version, the SHA-256 of the parquet file, the
row count, the columns, free-form provenance (command, seed, version) and the numerical
environment that made it (:func:`reprokit.numerical_environment`). ``load_table``
refuses a table whose checksum, row count, columns or schema version does not match. Both
are noisekit's names for the one table store below both packages, :mod:`reprokit.tables`
(format ``reprokit.tables.RESULT``).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from reprokit import tables

__all__ = ["TABLE_SCHEMA_VERSION", "TableError", "write_table", "load_table"]

TABLE_SCHEMA_VERSION = 1


class TableError(ValueError):
    """A stored table is missing, altered, truncated or of another schema version."""


def write_table(frame: pd.DataFrame, path, provenance: dict | None = None) -> Path:
    """Write ``path`` (.parquet), its .csv twin and its .json sidecar; return the parquet path."""
    path = Path(path).with_suffix(".parquet")
    tables.write_table(frame, path, tables.RESULT, TABLE_SCHEMA_VERSION,
                       {"provenance": provenance or {}})
    return path


def table_files(path) -> list[Path]:
    """The files :func:`write_table` writes for ``path``: the .parquet, .csv and .json."""
    path = Path(path).with_suffix(".parquet")
    return [path, path.with_suffix(".csv"), path.with_suffix(".json")]


def load_table(path) -> tuple[pd.DataFrame, dict]:
    """Load a table written by :func:`write_table` after checking its sidecar."""
    stored = tables.load_table(Path(path).with_suffix(".parquet"), tables.RESULT,
                               TABLE_SCHEMA_VERSION, TableError)
    return stored.table, stored.meta
