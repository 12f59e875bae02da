"""The one table store (reprokit.tables): both sidecar formats round-trip and keep their
exact bytes, stored files are rewritten byte for byte, and each kind of damage is refused
with the caller's error type and a message naming it."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow
import pyarrow.parquet as pq
import pytest

from reprokit import numerical_environment
from reprokit.files import file_sha256
from reprokit.tables import DATASET, RESULT, check_parquet_path, load_table, write_table

ROOT = Path(__file__).resolve().parents[2]


class Damaged(ValueError):
    """The caller's error type: every refusal must raise it."""


def _frame() -> pd.DataFrame:
    rng = np.random.default_rng(3)
    return pd.DataFrame({"sample_id": np.arange(4, dtype=np.int64), "x": rng.normal(size=4),
                         "label": ["a", "b", "c", "d"],
                         "fn": [rng.normal(size=5) for _ in range(4)]})


def _codec(path: Path) -> str:
    return pq.ParquetFile(path).metadata.row_group(0).column(0).compression


def test_dataset_format_round_trips_with_its_exact_sidecar_text(tmp_path):
    df, path = _frame(), tmp_path / "s.parquet"
    meta = write_table(df, path, DATASET, 3, {"n_phi": 5, "seed": 1, "sha256": "stale"})
    back = load_table(path, DATASET, 3, Damaged, columns=["sample_id", "fn"])
    pd.testing.assert_frame_equal(back.table.drop(columns="fn"), df.drop(columns="fn"))
    assert all(np.array_equal(a, b) for a, b in zip(back.table["fn"], df["fn"], strict=True))
    assert back.meta == meta and list(meta)[:3] == ["n_phi", "seed", "sha256"]
    assert meta["sha256"] == file_sha256(path) != "stale"  # the record wins over the caller
    assert (meta["schema_version"], meta["file"], meta["n_rows"], meta["bytes"]) == \
        (3, "s.parquet", 4, path.stat().st_size)
    assert meta["environment"] == numerical_environment()
    assert path.with_suffix(".json").read_text() == \
        json.dumps(meta, indent=2, sort_keys=True) + "\n"
    assert _codec(path) == "ZSTD" and not path.with_suffix(".csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json", "s.parquet"]


def test_result_format_round_trips_with_its_exact_sidecar_text(tmp_path):
    df, path = _frame().drop(columns="fn"), tmp_path / "t.parquet"
    meta = write_table(df, path, RESULT, 1, {"provenance": {"seed": 7}})
    back = load_table(path, RESULT, 1, Damaged)
    pd.testing.assert_frame_equal(back.table, df)
    assert list(meta) == ["schema_version", "sha256", "rows", "columns", "provenance",
                          "environment"]
    assert meta["rows"] == 4 and meta["columns"] == list(df.columns)
    assert path.with_suffix(".json").read_text() == json.dumps(meta, indent=1)
    assert path.with_suffix(".csv").read_text() == df.to_csv(index=False)
    assert _codec(path) == "SNAPPY"
    with pytest.raises(ValueError, match="not JSON compliant"):
        write_table(df, tmp_path / "u.parquet", RESULT, 1, {"x": float("nan")},
                    allow_nan=False)


def _written_here(path: Path) -> bool:
    """Whether this pyarrow and pandas wrote the parquet file (its bytes name both)."""
    md = pq.ParquetFile(path).metadata
    return (md.created_by == f"parquet-cpp-arrow version {pyarrow.__version__}"
            and json.loads(md.metadata[b"pandas"])["pandas_version"] == pd.__version__)


@pytest.mark.parametrize("stored, fmt", [
    ("reports/information_efficiency.parquet", RESULT),
    ("flowdata/data/scenarios/cells.parquet", DATASET),
])
def test_a_stored_table_is_rewritten_byte_for_byte(tmp_path, stored, fmt):
    """The committed files were written by the stores this one replaced: the same frame
    written again gives the same parquet bytes (and CSV, and sidecar where the numerical
    environment is the one it records), so a change of format would show here."""
    stored = ROOT / stored
    if not _written_here(stored):
        pytest.skip("written by another pyarrow or pandas")
    s = load_table(stored, fmt, 1, Damaged)
    own = {k for k in fmt.keys if k != "*"}
    meta = write_table(s.table, tmp_path / stored.name, fmt, 1,
                       {k: v for k, v in s.meta.items() if k not in own})
    new = tmp_path / stored.name
    assert new.read_bytes() == stored.read_bytes() and meta["sha256"] == s.meta["sha256"]
    if fmt.csv:
        assert new.with_suffix(".csv").read_bytes() == stored.with_suffix(".csv").read_bytes()
    if s.meta.get("environment") == meta["environment"]:
        assert new.with_suffix(".json").read_bytes() == \
            stored.with_suffix(".json").read_bytes()


def _edit(side: Path, change) -> None:
    meta = json.loads(side.read_text())
    change(meta)
    side.write_text(json.dumps(meta))


DAMAGE = {
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[:-9]), "checksum mismatch"),
    "emptied": (lambda p: p.write_bytes(b""), "SHA-256"),
    "byte flipped": (lambda p: p.write_bytes(bytes([p.read_bytes()[0] ^ 1])
                                             + p.read_bytes()[1:]), "checksum mismatch"),
    "checksum tampered": (lambda p: _edit(p.with_suffix(".json"),
                                          lambda m: m.update(sha256="0" * 64)), "SHA-256"),
    "checksum deleted": (lambda p: _edit(p.with_suffix(".json"), lambda m: m.pop("sha256")),
                         "has no sha256 checksum"),
    "other schema": (lambda p: _edit(p.with_suffix(".json"),
                                     lambda m: m.update(schema_version=2)),
                     "schema_version must be 1"),
    "row count edited": (lambda p: _edit(p.with_suffix(".json"), lambda m: m.update(
        {k: m[k] + 1 for k in ("rows", "n_rows") if k in m})), "rows, its sidecar says"),
    "sidecar truncated": (lambda p: p.with_suffix(".json").write_text(
        p.with_suffix(".json").read_text()[:30]), "not valid JSON"),
    "sidecar not UTF-8": (lambda p: p.with_suffix(".json").write_bytes(b"\xff\xfe{"),
                          "not valid JSON"),
    "sidecar a list": (lambda p: p.with_suffix(".json").write_text("[1]"),
                       "not a JSON object"),
    "sidecar deleted": (lambda p: p.with_suffix(".json").unlink(), "sidecar of .* not found"),
    "table deleted": (lambda p: p.unlink(), "table .* not found"),
    "a folder in its place": (lambda p: (p.unlink(), p.mkdir()), "not a regular file"),
}


@pytest.mark.parametrize("fmt", [DATASET, RESULT], ids=["dataset", "result"])
@pytest.mark.parametrize("damage", list(DAMAGE))
def test_each_damage_is_refused_and_named(tmp_path, fmt, damage):
    path = tmp_path / "t.parquet"
    write_table(_frame(), path, fmt, 1, {"provenance": {}})
    load_table(path, fmt, 1, Damaged)
    corrupt, match = DAMAGE[damage]
    corrupt(path)
    with pytest.raises(Damaged, match=match):
        load_table(path, fmt, 1, Damaged)


def test_refusals_of_a_consistent_checksum_over_a_wrong_table(tmp_path):
    """The checksum is not the only check: a parquet file that is garbage, lacks a required
    column or other columns than the sidecar lists is refused under a matching checksum;
    ``require`` refuses another writer; ``verify=False`` skips the checksum alone."""
    path = tmp_path / "t.parquet"
    meta = write_table(_frame(), path, RESULT, 1)

    def refused(match, **kw):
        _edit(path.with_suffix(".json"), lambda m: m.update(sha256=file_sha256(path)))
        with pytest.raises(Damaged, match=match):
            load_table(path, RESULT, 1, Damaged, **kw)

    path.write_bytes(b"not a parquet file")
    refused("not a readable parquet file")
    _frame().drop(columns="label").to_parquet(path, index=False)
    refused("missing columns \\['label'\\]", columns=["label"])
    refused("columns .* its sidecar lists")
    write_table(_frame(), path, DATASET, 1, {"generator": "a"})
    with pytest.raises(Damaged, match="generator must be 'b'"):
        load_table(path, DATASET, 1, Damaged, require={"generator": "b"})
    path.write_bytes(path.read_bytes()[:-1] + b"!")  # damages the footer magic only
    assert meta["rows"] == 4
    with pytest.raises(Damaged, match="not a readable parquet file"):
        load_table(path, DATASET, 1, Damaged, verify=False)


def test_check_parquet_path_names_the_option(tmp_path):
    assert check_parquet_path(tmp_path / "a" / "t.parquet", "--out") == \
        tmp_path / "a" / "t.parquet"
    with pytest.raises(ValueError, match="--out must be a file path ending in .parquet"):
        check_parquet_path(tmp_path / "t.csv", "--out")
    (tmp_path / "d.parquet").mkdir()
    with pytest.raises(ValueError, match="--out .* is a directory"):
        check_parquet_path(tmp_path / "d.parquet", "--out")
    (tmp_path / "t.csv").mkdir()
    check_parquet_path(tmp_path / "t.parquet", "--out")  # DATASET writes no CSV
    with pytest.raises(ValueError, match="--out: .*t.csv' exists and is not a regular file"):
        check_parquet_path(tmp_path / "t.parquet", "--out", RESULT)
