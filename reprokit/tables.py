"""Stored tables: a parquet file and its JSON sidecar with the file's SHA-256, written
atomically, verified when loaded.

One store for every package above. A :class:`TableFormat` says how the files are written
and what the sidecar holds; two are in use, and neither may change a byte of what it
writes (stored files are compared by checksum):

* :data:`DATASET` (flowdata's sample set, sensitivities and scenarios): zstd parquet; the
  sidecar is the caller's metadata plus ``schema_version``, ``sidecar_version``, ``file``,
  ``sha256``, ``n_rows``, ``bytes``, ``environment`` and ``meta_sha256``, as JSON with
  sorted keys, indent 2 and a final newline;
* :data:`RESULT` (noisekit's result tables): snappy parquet (pandas' default) and a CSV
  twin; the sidecar is ``schema_version``, ``sidecar_version``, ``sha256``, ``rows``,
  ``columns``, the caller's metadata (``provenance``), ``environment`` and ``meta_sha256``,
  in that order, indent 1.

``environment`` is :func:`reprokit.numerical_environment`: bit-identical regeneration is to
be expected only in an equal one. ``sha256`` is the SHA-256 of the parquet file's bytes;
``meta_sha256`` (:func:`meta_digest`) the SHA-256 of the canonical JSON (sorted keys, no
spaces) of every other field of the sidecar, ``environment`` and ``sha256`` included, so
that neither the data nor any recorded field (a seed, a version, a setting) can change
unnoticed. ``sidecar_version`` is :data:`SIDECAR_VERSION` (2); a sidecar of the first
format (no ``sidecar_version``, no ``meta_sha256``) is refused, with the fix named:
regenerate the table, or rewrite the sidecar of a table whose fields have been checked
with :func:`upgrade_sidecar` (the parquet file is not touched).

:func:`load_table` refuses, with the caller's error type (a ``ValueError`` subclass) and a
message naming the file, a missing file or sidecar, a sidecar that is not a JSON object,
of another sidecar format or schema version or of another writer (``require``), a file
that fails its SHA-256 (truncated or altered) or cannot be read as parquet, a table whose
rows or columns are not those its sidecar records, and a sidecar whose fields fail their
``meta_sha256`` ("sidecar fields altered").
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .environment import numerical_environment
from .files import atomic_write, check_output_files, file_sha256, write_atomic

__all__ = ["TableFormat", "DATASET", "RESULT", "StoredTable", "write_table", "load_table",
           "read_sidecar", "check_sha256", "read_table", "check_parquet_path",
           "SIDECAR_VERSION", "meta_digest", "check_meta_digest", "upgrade_sidecar"]

#: The caller's metadata among a format's sidecar keys.
META = "*"
#: The sidecar's own format: 2 adds ``sidecar_version`` and ``meta_sha256`` (the checksum
#: of the sidecar's fields); 1, the first format, had neither.
SIDECAR_VERSION = 2


@dataclass(frozen=True)
class TableFormat:
    """How a stored table is written: the parquet codec, the sidecar's keys in order
    (``META`` standing for the caller's metadata; the row count is ``n_rows`` or ``rows``;
    ``file``, ``bytes`` and ``columns`` are optional), the JSON layout, and whether a CSV
    twin is written beside the parquet file."""

    compression: str
    keys: tuple[str, ...]
    indent: int
    sort_keys: bool = False
    newline: bool = False
    csv: bool = False
    name: str = ""

    @property
    def rows_key(self) -> str:
        return "n_rows" if "n_rows" in self.keys else "rows"


    def text(self, side: dict, allow_nan: bool = True) -> bytes:
        """The sidecar ``side`` as this format writes it (UTF-8 JSON)."""
        text = json.dumps(side, indent=self.indent, sort_keys=self.sort_keys,
                          allow_nan=allow_nan)
        return (text + ("\n" if self.newline else "")).encode()


DATASET = TableFormat("zstd", (META, "schema_version", "sidecar_version", "file", "sha256",
                               "n_rows", "bytes", "environment", "meta_sha256"),
                      indent=2, sort_keys=True, newline=True, name="DATASET")
RESULT = TableFormat("snappy", ("schema_version", "sidecar_version", "sha256", "rows",
                                "columns", META, "environment", "meta_sha256"),
                     indent=1, csv=True, name="RESULT")


def meta_digest(side: dict) -> str:
    """The ``meta_sha256`` of a sidecar: hex SHA-256 of the canonical JSON (sorted keys,
    separators without spaces, ASCII) of every field of ``side`` but ``meta_sha256``
    itself, as the JSON text holds them (:func:`write_table` digests the parsed text)."""
    fields = {k: v for k, v in side.items() if k != "meta_sha256"}
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def check_meta_digest(side: Path, meta: dict, error: type[ValueError]) -> None:
    """Raise ``error`` unless ``meta`` (the sidecar ``side``'s fields) holds the
    ``meta_sha256`` of its other fields: a mismatch means an edited field."""
    recorded = meta.get("meta_sha256")
    if recorded is None:
        raise error(f"{side}: the sidecar has no meta_sha256 (the checksum of its fields): "
                    "refused")
    digest = meta_digest(meta)
    if digest != recorded:
        raise error(f"{side}: sidecar fields altered: their SHA-256 {digest} is not the "
                    f"recorded meta_sha256 {recorded} (an edited seed, version, setting or "
                    "checksum); refused")


@dataclass(frozen=True)
class StoredTable:
    """A stored table, verified when loaded, and its sidecar metadata (``meta``: the
    sidecar's JSON object, with its schema version and SHA-256)."""

    table: pd.DataFrame
    meta: dict


def write_table(frame: pd.DataFrame, path, fmt: TableFormat, schema_version: int,
                meta: dict | None = None, *, allow_nan: bool = True) -> dict:
    """Write ``frame`` to ``path`` (parquet, no index), its CSV twin if ``fmt`` has one and
    its .json sidecar, each atomically and durably (a partial file fsynced and renamed into
    place); returns the sidecar's content. ``allow_nan=False`` refuses NaN in ``meta``
    (strict JSON)."""
    path = Path(path)
    atomic_write(path, lambda p: frame.to_parquet(p, engine="pyarrow",
                                                  compression=fmt.compression, index=False),
                 fsync=True)
    if fmt.csv:
        atomic_write(path.with_suffix(".csv"), lambda p: frame.to_csv(p, index=False),
                     fsync=True)
    record = {"schema_version": schema_version, "sidecar_version": SIDECAR_VERSION,
              "file": path.name, "sha256": file_sha256(path), "n_rows": int(len(frame)),
              "rows": int(len(frame)), "bytes": path.stat().st_size,
              "columns": [str(c) for c in frame.columns],
              "environment": numerical_environment()}
    side = {}
    for k in fmt.keys:
        if k == META:
            side.update(meta or {})
        elif k != "meta_sha256":
            side[k] = record[k]
    side.update({k: record[k] for k in fmt.keys if k not in (META, "meta_sha256")})
    side.pop("meta_sha256", None)  # the record wins; the fields' digest comes last
    # digested as the JSON text holds the fields (tuples as lists, float subclasses as floats)
    side["meta_sha256"] = meta_digest(json.loads(json.dumps(side, allow_nan=allow_nan)))
    write_atomic(path.with_suffix(".json"), fmt.text(side, allow_nan))
    return side


def read_sidecar(side: Path, error: type[ValueError]) -> dict:
    """The metadata of the JSON sidecar ``side`` (a dict); raises ``error`` (a ValueError
    subclass) if it cannot be read, is not UTF-8 JSON or is not a JSON object."""
    try:
        meta = json.loads(Path(side).read_bytes().decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"sidecar {side} is not valid JSON: {exc}") from exc
    except OSError as exc:
        raise error(f"sidecar {side} cannot be read: {exc}") from exc
    if not isinstance(meta, dict):
        raise error(f"sidecar {side} is not a JSON object (it holds a {type(meta).__name__})")
    return meta


def check_sha256(path: Path, recorded, error: type[ValueError]) -> None:
    """Raise ``error`` unless the SHA-256 of file ``path`` (hex) is ``recorded``, the checksum
    its sidecar holds: a mismatch means the file was truncated or altered; a sidecar
    without one (``recorded`` None) is refused too."""
    if recorded is None:
        raise error(f"{path}: its sidecar has no sha256 checksum (the file's SHA-256): "
                    "refused")
    try:
        digest = file_sha256(path)
    except OSError as exc:
        raise error(f"{path} cannot be read: {exc}") from exc
    if digest != recorded:
        raise error(f"{path}: checksum mismatch, SHA-256 {digest} is not the recorded "
                    f"{recorded} (file truncated or altered)")


def read_table(path: Path, columns, n_rows, error: type[ValueError],
               sidecar: str = "its sidecar") -> pd.DataFrame:
    """The parquet table ``path``, checked to have every name of ``columns`` and ``n_rows``
    rows (the count its sidecar, called ``sidecar`` in the message, records); raises
    ``error`` otherwise or if the file cannot be read as parquet."""
    try:
        df = pd.read_parquet(path, engine="pyarrow")
    except Exception as exc:  # noqa: BLE001 - any reader failure means a damaged file
        raise error(f"{path} is not a readable parquet file: {exc}") from exc
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise error(f"{path}: missing columns {missing}")
    if len(df) != n_rows:
        raise error(f"{path}: {len(df)} rows, {sidecar} says {n_rows!r}")
    return df


def load_table(path, fmt: TableFormat, schema_version: int, error: type[ValueError], *,
               columns=(), require: dict | None = None, verify: bool = True,
               what: str = "table", hint: str = "") -> StoredTable:
    """Load the table ``path`` written by :func:`write_table` in format ``fmt``, after
    checking (module docstring) its sidecar: ``schema_version`` and every item of
    ``require`` must be as given, the file's SHA-256 must match (unless not ``verify``),
    the table must hold every name of ``columns`` (exactly the sidecar's ``columns`` where
    the format records them) and the sidecar's row count, and the sidecar's fields must
    match their ``meta_sha256`` (checked whatever ``verify``: it costs nothing). Raises
    ``error``; a missing file is called ``what`` in the message, followed by ``hint`` (how
    to make it)."""
    path = Path(path)
    side = path.with_suffix(".json")
    for f, name in ((path, what), (side, f"sidecar of {path.name}")):
        if not f.exists():
            raise error(f"{name} {f} not found{hint}")
        if not f.is_file():
            raise error(f"{f} is not a regular file")
    meta = read_sidecar(side, error)
    _check_sidecar_version(side, path, meta, fmt, error)
    for key, want in {"schema_version": schema_version, **(require or {})}.items():
        if meta.get(key) != want:
            raise error(f"{side}: {key} must be {want!r}, got {meta.get(key)!r} (a table of "
                        "another version, writer or name is not read)")
    if verify:
        check_sha256(path, meta.get("sha256"), error)
    frame = _read_checked(path, fmt, meta, columns, error)
    check_meta_digest(side, meta, error)
    return StoredTable(frame, meta)


def _read_checked(path: Path, fmt: TableFormat, meta: dict, columns, error) -> pd.DataFrame:
    frame = read_table(path, columns, meta.get(fmt.rows_key), error)
    if "columns" in fmt.keys and list(frame.columns) != meta.get("columns"):
        raise error(f"{path}: columns {list(frame.columns)}, its sidecar lists "
                    f"{meta.get('columns')!r}")
    return frame


def _check_sidecar_version(side: Path, path: Path, meta: dict, fmt: TableFormat,
                           error: type[ValueError]) -> None:
    version = meta.get("sidecar_version")
    if version is None and "meta_sha256" not in meta:
        call = f"reprokit.tables.upgrade_sidecar({str(path)!r}, reprokit.tables.{fmt.name})"
        raise error(f"{side}: a sidecar of the first format (no sidecar_version, no "
                    "meta_sha256: its fields are not covered by a checksum) is refused; "
                    f"regenerate the table, or, once its fields are checked, run {call}")
    if version != SIDECAR_VERSION:
        raise error(f"{side}: sidecar_version must be {SIDECAR_VERSION}, got {version!r} (a "
                    "sidecar of another format is not read)")


def upgrade_sidecar(path, fmt: TableFormat, error: type[ValueError] = ValueError) -> dict:
    """Rewrite the first-format sidecar of the stored table ``path`` in the current one
    (``sidecar_version`` and ``meta_sha256`` added, every other field and the layout of
    ``fmt`` kept, the parquet file untouched); returns the new sidecar's content.

    The table must pass its SHA-256 and row count (and columns) first; the fields
    themselves cannot be checked here: upgrade only a sidecar whose fields are known to be
    those its writer recorded. A sidecar already in the current format is verified
    (:func:`load_table`'s checks but the schema version) and returned unchanged."""
    path = Path(path)
    side = path.with_suffix(".json")
    for f in (path, side):
        if not f.is_file():
            raise error(f"{f} is not a regular file")
    meta = read_sidecar(side, error)
    if meta.get("sidecar_version") is not None or "meta_sha256" in meta:
        _check_sidecar_version(side, path, meta, fmt, error)
        check_sha256(path, meta.get("sha256"), error)
        _read_checked(path, fmt, meta, (), error)
        check_meta_digest(side, meta, error)
        return meta
    check_sha256(path, meta.get("sha256"), error)
    _read_checked(path, fmt, meta, (), error)
    own = [k for k in fmt.keys if k != META]
    new = {}
    for k in fmt.keys:
        if k == META:
            new.update({m: v for m, v in meta.items() if m not in own})
        elif k == "sidecar_version":
            new[k] = SIDECAR_VERSION
        elif k in meta:
            new[k] = meta[k]
    new["meta_sha256"] = meta_digest(new)
    write_atomic(side, fmt.text(new))
    return new


def check_parquet_path(out: Path, option: str, fmt: TableFormat = DATASET) -> Path:
    """A table path ``out`` ending in .parquet whose files (the .json sidecar beside it,
    and the CSV twin if ``fmt`` has one) can be written (:func:`reprokit.files.
    check_output_files`); raises ValueError naming ``option``."""
    out = Path(out)
    if out.suffix != ".parquet":
        raise ValueError(f"{option} must be a file path ending in .parquet (its sidecar is the "
                         f".json beside it), got {str(out)!r}")
    if out.is_dir():
        raise ValueError(f"{option} {str(out)!r} is a directory; give a .parquet file path")
    twins = (".json", ".csv") if fmt.csv else (".json",)
    check_output_files((out, *(out.with_suffix(s) for s in twins)), out.parent, option)
    return out
