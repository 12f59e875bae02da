"""The one table store (reprokit.tables): both sidecar formats round-trip and keep their
exact bytes, stored files are rewritten byte for byte, each kind of damage is refused
with the caller's error type and a message naming it, every sidecar field is covered by the
sidecar's own checksum (meta_sha256), and a sidecar of the first format is refused with its
fix named (upgrade_sidecar, which leaves the parquet bytes as they are)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow
import pyarrow.parquet as pq
import pytest

from reprokit import numerical_environment
from reprokit.files import file_sha256
from reprokit.tables import (
    DATASET,
    RESULT,
    SIDECAR_VERSION,
    check_parquet_path,
    load_table,
    meta_digest,
    upgrade_sidecar,
    write_table,
)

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
    assert meta["sidecar_version"] == SIDECAR_VERSION == 2
    assert meta["meta_sha256"] == meta_digest(meta) and len(meta["meta_sha256"]) == 64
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
    assert list(meta) == ["schema_version", "sidecar_version", "sha256", "rows", "columns",
                          "provenance", "environment", "meta_sha256"]
    assert meta["meta_sha256"] == meta_digest(meta)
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


def _edit(side: Path, change, resign: bool = False) -> None:
    """Edit the sidecar's fields; ``resign``: with a matching meta_sha256 (an edit that the
    fields' checksum cannot see, for the checks behind it)."""
    meta = json.loads(side.read_text())
    change(meta)
    if resign:
        meta["meta_sha256"] = meta_digest(meta)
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
        _edit(path.with_suffix(".json"), lambda m: m.update(sha256=file_sha256(path)),
              resign=True)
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


# ------------------------------------------------------------------ the sidecar's own checksum

#: Edits of a sidecar field that no other check sees: each must be refused by meta_sha256.
FIELD_EDITS = {
    "seed": lambda m: m.update(seed=m["seed"] + 1),
    "package_version": lambda m: m.update(package_version="9.9.9"),
    "n_samples": lambda m: m.update(n_samples=5),
    "h_rp": lambda m: m.update(h_rp=m["h_rp"] * 2),
    "a nested setting": lambda m: m["settings"].update(n_robot=64),
    "environment": lambda m: m["environment"].update(machine="other"),
    "a field added": lambda m: m.update(note="trust me"),
    "a field removed": lambda m: m.pop("seed"),
    "checksum of altered data": lambda m: m.update(sha256="0" * 64),
}


@pytest.mark.parametrize("fmt", [DATASET, RESULT], ids=["dataset", "result"])
@pytest.mark.parametrize("edit", list(FIELD_EDITS))
def test_every_sidecar_field_is_covered_by_meta_sha256(tmp_path, fmt, edit):
    path = tmp_path / "t.parquet"
    fields = {"seed": 7, "package_version": "0.1.0", "n_samples": 4, "h_rp": 6.25e-4,
              "settings": {"n_robot": 32}}
    write_table(_frame(), path, fmt, 1, fields)
    load_table(path, fmt, 1, Damaged)
    side = path.with_suffix(".json")
    _edit(side, lambda m: None)  # the same fields in another JSON layout: still accepted
    load_table(path, fmt, 1, Damaged)
    _edit(side, FIELD_EDITS[edit])
    match = "checksum mismatch" if edit.startswith("checksum") else "sidecar fields altered"
    with pytest.raises(Damaged, match=match):
        load_table(path, fmt, 1, Damaged)
    with pytest.raises(Damaged, match="sidecar fields altered"):
        load_table(path, fmt, 1, Damaged, verify=False)  # cheap, checked whatever verify


def test_a_sidecar_without_meta_sha256_is_refused(tmp_path):
    path = tmp_path / "t.parquet"
    write_table(_frame(), path, DATASET, 1, {"seed": 7})
    _edit(path.with_suffix(".json"), lambda m: m.pop("meta_sha256"))
    with pytest.raises(Damaged, match="has no meta_sha256"):
        load_table(path, DATASET, 1, Damaged)
    _edit(path.with_suffix(".json"), lambda m: m.update(sidecar_version=3), resign=True)
    with pytest.raises(Damaged, match="sidecar_version must be 2, got 3"):
        load_table(path, DATASET, 1, Damaged)


def _first_format(side: Path, fmt) -> None:
    """Rewrite a sidecar as the first format wrote it: no sidecar_version, no meta_sha256."""
    meta = json.loads(side.read_text())
    for k in ("sidecar_version", "meta_sha256"):
        meta.pop(k)
    side.write_bytes(fmt.text(meta))


@pytest.mark.parametrize("fmt", [DATASET, RESULT], ids=["dataset", "result"])
def test_first_format_is_refused_naming_the_fix_and_upgraded_in_place(tmp_path, fmt):
    """The committed sidecars were upgraded so: the parquet bytes stay as they are, the
    upgraded sidecar is the one write_table writes for the same fields, and an upgrade
    refuses a table that fails its SHA-256 (it cannot vouch for altered data)."""
    path = tmp_path / "t.parquet"
    written = write_table(_frame(), path, fmt, 1, {"seed": 7, "provenance": {"a": 1}})
    side = path.with_suffix(".json")
    current, data = side.read_bytes(), path.read_bytes()
    _first_format(side, fmt)
    with pytest.raises(Damaged, match="first format .*upgrade_sidecar") as exc:
        load_table(path, fmt, 1, Damaged)
    assert f"reprokit.tables.{fmt.name}" in str(exc.value) and "\n" not in str(exc.value)
    assert upgrade_sidecar(path, fmt, Damaged) == written
    assert side.read_bytes() == current and path.read_bytes() == data
    assert upgrade_sidecar(path, fmt, Damaged) == written  # already current: unchanged
    assert side.read_bytes() == current
    _first_format(side, fmt)
    path.write_bytes(data[:-3])
    with pytest.raises(Damaged, match="checksum mismatch"):
        upgrade_sidecar(path, fmt, Damaged)
    assert b"meta_sha256" not in side.read_bytes()


def _committed_tables():
    dataset = sorted((ROOT / "flowdata" / "data").rglob("*.parquet"))
    result = sorted(p for p in (ROOT / "reports").glob("*.parquet"))
    return [(p, DATASET) for p in dataset] + [(p, RESULT) for p in result]


@pytest.mark.parametrize("stored, fmt", _committed_tables(),
                         ids=[str(p.relative_to(ROOT)) for p, _ in _committed_tables()])
def test_committed_sidecars_are_in_the_current_format(stored, fmt):
    """Every committed sidecar carries sidecar_version 2 and a meta_sha256 of its fields
    (the parquet files themselves were not rewritten: their SHA-256 is the one recorded
    before the sidecars were upgraded, checked by the loaders' tests)."""
    meta = json.loads(stored.with_suffix(".json").read_text())
    assert meta["sidecar_version"] == SIDECAR_VERSION
    assert meta["meta_sha256"] == meta_digest(meta)
    assert stored.with_suffix(".json").read_bytes() == fmt.text(meta)
