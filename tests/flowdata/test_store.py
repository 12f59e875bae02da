"""Stored sample set: generation determinism, resumability, loader validation, CLI."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from threadpoolctl import threadpool_limits

import flowdata
from flowdata.cli import main
from flowdata.datasets.generate import DEFAULT_SEED, cache_dir, cache_key, generate, task_records
from flowdata.datasets.sampling import MIN_GAP, draw_geometry, sample_streams
from flowdata.datasets.store import DatasetError, write_dataset
from reprokit import same_environment
from tests.flowdata._shared import CHEAP


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("flow") / "s.parquet"
    meta = generate(4, 1, seed=7, workers=2, out=out, resolution=CHEAP, progress=False)
    return out, meta


def test_recipe_ranges():
    for seq in sample_streams(3, 200):
        g = draw_geometry(np.random.default_rng(seq))
        assert 200 <= abs(g.u) <= 1000 and 5 <= g.d <= 10 and 18 <= g.segment_length <= 20
        assert abs(g.x_c - g.segment_length / 2) <= 2 and 0 <= g.psi < 2 * np.pi
        assert abs(g.y_c) <= g.d / 2 - 1 - MIN_GAP


def test_tiny_set_loads_with_accessors(tiny):
    out, meta = tiny
    s = flowdata.load(out)
    assert len(s.train) == 3 and len(s.test) == 1 and len(s.motion_pairs) == 1
    row = s.train.iloc[0]
    ref = flowdata.solve_vessel(row["d"], row["y_c"], row["u"], row["x_c"], resolution=CHEAP)
    assert np.isclose(row["vx"], ref.vx, rtol=1e-12)
    fn, ft = s.stresses(int(row["sample_id"]), 30)
    rn, rt = ref.traction_at(row["psi"] + 2 * np.pi * np.arange(30) / 30)
    assert np.max(np.abs(fn - rn)) < 1e-10 and np.max(np.abs(ft - rt)) < 1e-10
    mp = s.motion_pairs.iloc[0]
    assert np.isclose(mp["psi_t1"] % (2 * np.pi), (mp["psi"] + mp["omega"] * 5e-3)
                      % (2 * np.pi), atol=1e-8)
    assert np.isclose(mp["x_c_t1"], mp["x_c"] + mp["vx"] * 5e-3, rtol=1e-10)
    with pytest.raises(ValueError, match="sample_id"):
        s.stresses(999, 30)


def test_same_output_for_any_worker_count_and_resume(tiny, tmp_path):
    out, meta = tiny
    other = tmp_path / "s.parquet"
    m1 = generate(4, 1, seed=7, workers=1, out=other, resolution=CHEAP, progress=False)
    assert m1["sha256"] == meta["sha256"]
    # resume: remove one cached task and regenerate -> identical file
    cache = cache_dir(other, 7, cache_key(4, 1, 7, CHEAP))
    (cache / "task_00002.json").unlink()
    again = generate(4, 1, seed=7, workers=1, out=other, resolution=CHEAP, progress=False)
    assert again["sha256"] == m1["sha256"]
    assert sorted(p.name for p in cache.iterdir()) == [f"task_{k:05d}.json" for k in range(5)]


def test_loader_rejects_truncated_altered_and_wrong_version(tiny, tmp_path):
    out, _ = tiny
    p = tmp_path / "s.parquet"
    shutil.copy(out, p)
    shutil.copy(out.with_suffix(".json"), p.with_suffix(".json"))
    flowdata.load(p)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="SHA-256"):
        flowdata.load(p)
    p.write_bytes(data[:100] + bytes([data[100] ^ 1]) + data[101:])
    with pytest.raises(DatasetError, match="SHA-256"):
        flowdata.load(p)
    p.write_bytes(data)
    meta = json.loads(p.with_suffix(".json").read_text())
    meta["schema_version"] = 99
    p.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="schema_version"):
        flowdata.load(p)
    with pytest.raises(DatasetError, match="not found"):
        flowdata.load(tmp_path / "missing.parquet")


def test_write_is_atomic_and_checksummed(tmp_path):
    small = pd.DataFrame({"a": [1.0, 2.0]})
    m = write_dataset(small, {"n_phi": 0}, tmp_path / "x.parquet")
    assert len(m["sha256"]) == 64
    assert not list(tmp_path.glob("*.partial*"))


def test_cli_solve_json(capsys):
    assert main(["solve", "--diameter", "6", "--yc", "-1.7", "--u", "1000", "--points", "30",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("vx", "vy", "omega", "phi", "fn", "ft", "seconds"):
        assert key in out
    assert 515 < out["vx"] < 545 and -155 < out["omega"] < -145 and len(out["fn"]) == 30


def test_cli_bad_input(capsys):
    assert main(["solve", "--diameter", "6", "--yc", "2.5", "--u", "1000", "--json"]) == 2
    assert "y_c" in json.loads(capsys.readouterr().out)["error"]
    assert main(["info", "--path", "/nonexistent/x.parquet"]) == 2


def test_cli_info_and_plot(tiny, tmp_path, capsys):
    out, _ = tiny
    assert main(["info", "--path", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["checksum"] == "verified" and info["rows"] == 6
    png = tmp_path / "f.png"
    assert main(["plot", "0", "--path", str(out), "--out", str(png), "--json"]) == 0
    assert png.stat().st_size > 10_000


def test_stored_set_if_present():
    if not flowdata.datasets.samples.DEFAULT_PATH.exists():
        pytest.skip("stored set not generated")
    s = flowdata.load()
    assert len(s.train) == 800 and len(s.test) == 200 and len(s.motion_pairs) == 100
    assert s.meta["n_phi"] >= 720
    assert s.samples["force_residual"].max() < 1e-8


@pytest.mark.reproducibility
def test_stored_rows_are_reproduced_by_regeneration():
    """Rows of the stored set (never rewritten) are reproduced by today's code: the sample
    with the smallest gap (0.5 um floor of the recipe) and sample 0, to 1e-10 on any
    machine, and bit for bit where the sidecar's numerical environment is this one (the
    whole set regenerated byte-identically in the environment it records). The pipeline's
    workers run single-threaded BLAS, and so does this test: a second BLAS thread moves the
    last bit of a solve (1 ulp of vx seen)."""
    if not flowdata.datasets.samples.DEFAULT_PATH.exists():
        pytest.skip("stored set not generated")
    s = flowdata.load()
    t = s.table.set_index("sample_id")
    geo = t[t["split"].isin(["train", "test"])]
    gaps = geo["d"] / 2 - geo["y_c"].abs() - 1.0
    for k in (int(gaps.idxmin()), 0):
        with threadpool_limits(limits=1, user_api="blas"):
            (rec,) = task_records(k, DEFAULT_SEED, 1000, 100, flowdata.PRODUCTION)
        row = t.loc[k]
        assert rec["split"] == row["split"] and rec["d"] == row["d"] and rec["y_c"] == row["y_c"]
        for c in ("vx", "omega"):
            assert abs(rec[c] - row[c]) <= 1e-10 * abs(row[c])
        scale = np.max(np.abs(row["fn"]))
        assert np.max(np.abs(rec["fn"] - row["fn"])) <= 1e-10 * scale
        assert np.max(np.abs(rec["ft"] - row["ft"])) <= 1e-10 * scale
        if same_environment(s.meta.get("environment")):
            for c in ("vx", "vy", "omega", "fn", "ft"):
                np.testing.assert_array_equal(rec[c], row[c])


# ------------------------------------------------------- sidecar fields and counts (issue 20)

def _copy(src, dst):
    shutil.copy(src, dst)
    shutil.copy(src.with_suffix(".json"), dst.with_suffix(".json"))
    return dst


def _edit_sidecar(p, change, resign=False):
    from reprokit.tables import DATASET, meta_digest

    side = p.with_suffix(".json")
    meta = json.loads(side.read_text())
    change(meta)
    if resign:  # a matching meta_sha256: only the counts' check can see the edit
        meta["meta_sha256"] = meta_digest(meta)
    side.write_bytes(DATASET.text(meta))


@pytest.mark.parametrize("edit", [
    lambda m: m.update(seed=m["seed"] + 1),
    lambda m: m.update(package_version="0.0.9"),
    lambda m: m.update(n_samples=5),
    lambda m: m["resolution"].update(n_robot=128),
    lambda m: m["environment"]["packages"].update(numpy="1.0"),
], ids=["seed", "package_version", "n_samples", "resolution", "environment"])
def test_edited_sidecar_fields_are_refused_by_load_and_info(tiny, tmp_path, capsys, edit):
    """The issue's case: an edited seed, version or n_samples was reported with "checksum
    verified"; now the sidecar's own checksum refuses it, in the loader and in `info`."""
    p = _copy(tiny[0], tmp_path / "s.parquet")
    flowdata.load(p)
    _edit_sidecar(p, edit)
    with pytest.raises(DatasetError, match="sidecar fields altered"):
        flowdata.load(p)
    assert main(["info", "--path", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sidecar fields altered" in err[0]


@pytest.mark.parametrize("key, value, held", [
    ("n_samples", 5, 4), ("n_motion_pairs", 3, 1), ("n_train", 4, 3), ("n_test", 0, 1)])
def test_counts_that_disagree_with_the_table_are_refused(tiny, tmp_path, key, value, held):
    """Even under a matching meta_sha256 (a sidecar re-signed by hand), the counts must be
    the table's: n_samples = train + test rows, n_motion_pairs = motion_t0 rows."""
    p = _copy(tiny[0], tmp_path / "s.parquet")
    _edit_sidecar(p, lambda m: m.update({key: value}), resign=True)
    with pytest.raises(DatasetError, match=f"says {key} = {value}, the table holds {held}"):
        flowdata.load(p)


def test_the_committed_sample_set_with_an_edited_sidecar_is_refused(tmp_path):
    """The stored set (1,200 rows) with n_samples edited to 5, or its seed edited."""
    p = _copy(flowdata.datasets.samples.DEFAULT_PATH, tmp_path / "samples.parquet")
    assert len(flowdata.load(p).table) == 1200
    good = p.with_suffix(".json").read_bytes()
    for edit in (lambda m: m.update(n_samples=5), lambda m: m.update(seed=1)):
        _edit_sidecar(p, edit)
        with pytest.raises(DatasetError, match="sidecar fields altered"):
            flowdata.load(p, verify=False)
        p.with_suffix(".json").write_bytes(good)
    _edit_sidecar(p, lambda m: m.update(n_samples=5), resign=True)
    with pytest.raises(DatasetError, match="n_samples = 5, the table holds 1000"):
        flowdata.load(p, verify=False)
