"""Stored scenarios (flowdata.datasets.scenarios): round trip, refusals of a wrong version or
an altered file, the pipeline's resume and worker independence, the regeneration of stored
cases, and the ``flowdata scenario`` CLI's errors."""

import json
import math
import shutil
import warnings

import numpy as np
import pandas as pd
import pytest

from flowdata.cli import main
from flowdata.datasets import scenarios as S
from flowdata.datasets.scenarios import tasks as T
from flowdata.datasets.scenarios.store import (
    SCENARIO_COLUMNS,
    SCENARIO_DIR,
    SCENARIO_SCHEMA_VERSION,
    ScenarioError,
    read_scenario,
    write_scenario,
)
from reprokit import TableMismatch, assert_tables_close, numerical_environment, same_environment
from tests.flowdata._shared import fails

STORED = ("ellipse", "cells", "group", "locomotion")


def _table(n=3, n_phi=8):
    rows = []
    for i in range(n):
        r = {c: 0.0 for c in SCENARIO_COLUMNS}
        r.update(scenario="demo", case=f"c{i}", state=i, body=0, role="robot",
                 shape="circle", free=True, x_c=0.1 * i, y_c=-0.5, angle=1.0 + i,
                 fn=np.linspace(-1, 1, n_phi) * (i + 1), ft=np.cos(np.arange(n_phi) + i))
        rows.append(r)
    return pd.DataFrame(rows)[SCENARIO_COLUMNS + ["fn", "ft"]]


def test_store_round_trip(tmp_path):
    df = _table()
    meta = write_scenario(df, {"description": "demo", "choices": {"x": "why"}}, "demo",
                          tmp_path)
    assert meta["schema_version"] == SCENARIO_SCHEMA_VERSION and meta["n_rows"] == 3
    back, m2 = read_scenario("demo", tmp_path)
    assert m2 == json.loads((tmp_path / "demo.json").read_text())
    pd.testing.assert_frame_equal(back.drop(columns=["fn", "ft"]),
                                  df.drop(columns=["fn", "ft"]))
    for a, b in zip(back["fn"], df["fn"], strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(back["ft"], df["ft"], strict=True):
        np.testing.assert_array_equal(a, b)


def test_store_refuses_wrong_version_and_altered_files(tmp_path):
    write_scenario(_table(), {"description": "demo"}, "demo", tmp_path)
    side = tmp_path / "demo.json"
    good = side.read_text()
    meta = json.loads(good)
    meta["schema_version"] = SCENARIO_SCHEMA_VERSION + 1
    side.write_text(json.dumps(meta))
    with pytest.raises(ScenarioError, match="schema_version"):
        read_scenario("demo", tmp_path)
    side.write_text(good)
    pq = tmp_path / "demo.parquet"
    raw = bytearray(pq.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    pq.write_bytes(bytes(raw))
    with pytest.raises(ScenarioError, match="SHA-256"):
        read_scenario("demo", tmp_path)
    pq.write_bytes(bytes(raw[: len(raw) // 3]))
    with pytest.raises(ScenarioError, match="SHA-256"):
        read_scenario("demo", tmp_path)
    side.write_text("{not json")
    with pytest.raises(ScenarioError, match="JSON"):
        read_scenario("demo", tmp_path)
    side.unlink()
    with pytest.raises(ScenarioError, match="not found"):
        read_scenario("demo", tmp_path)
    with pytest.raises(ValueError, match="lacks columns"):
        write_scenario(_table().drop(columns=["omega"]), {}, "demo", tmp_path)


def _resign(side, change):
    """Edit a sidecar's fields and give it a matching meta_sha256 (a forged sidecar: only
    the checks of the fields against the table can see it)."""
    from reprokit.tables import DATASET, meta_digest

    meta = json.loads(side.read_text())
    change(meta)
    meta["meta_sha256"] = meta_digest(meta)
    side.write_bytes(DATASET.text(meta))


def test_a_scenario_stored_under_another_name_is_refused(tmp_path):
    """The issue's case: the cells files copied over ellipse.parquet/.json were read as the
    ellipse. Now the sidecar's scenario must be the name asked for, the table's scenario
    column too (under a forged sidecar), and the sidecar's row count the table's."""
    for suffix in (".parquet", ".json"):
        shutil.copy(SCENARIO_DIR / f"cells{suffix}", tmp_path / f"ellipse{suffix}")
    with pytest.raises(ScenarioError, match="scenario must be 'ellipse', got 'cells'") as exc:
        read_scenario("ellipse", tmp_path)
    assert "ellipse.json" in str(exc.value) and "\n" not in str(exc.value)
    _resign(tmp_path / "ellipse.json", lambda m: m.update(scenario="ellipse"))
    with pytest.raises(ScenarioError, match="rows of scenario 'cells' in the table of "
                                            "scenario 'ellipse'"):
        read_scenario("ellipse", tmp_path)
    for suffix in (".parquet", ".json"):
        shutil.copy(SCENARIO_DIR / f"cells{suffix}", tmp_path / f"cells{suffix}")
    read_scenario("cells", tmp_path)
    _resign(tmp_path / "cells.json", lambda m: m.update(n_rows=m["n_rows"] + 1))
    with pytest.raises(ScenarioError, match="rows, its sidecar says 9"):
        read_scenario("cells", tmp_path)


@pytest.mark.parametrize("edit", [
    lambda m: m.update(package_version="0.0.1"),
    lambda m: m["choices"].update(position="elsewhere"),
    lambda m: m.update(scenario="cells"),
], ids=["package_version", "choices", "scenario"])
def test_edited_scenario_sidecar_fields_are_refused(tmp_path, edit):
    for suffix in (".parquet", ".json"):
        shutil.copy(SCENARIO_DIR / f"ellipse{suffix}", tmp_path / f"ellipse{suffix}")
    side = tmp_path / "ellipse.json"
    meta = json.loads(side.read_text())
    edit(meta)
    side.write_text(json.dumps(meta))
    with pytest.raises(ScenarioError, match="sidecar fields altered|scenario must be"):
        read_scenario("ellipse", tmp_path)


def test_write_scenario_needs_a_folder_and_writes_the_package_only_on_request(tmp_path,
                                                                              monkeypatch):
    import reprokit.tables

    def written(*a, **k):  # a refusal that failed writes nothing: it fails the test
        raise AssertionError("write_scenario wrote a table it should have refused")

    monkeypatch.setattr(reprokit.tables, "write_table", written)
    before = {p.name: p.read_bytes() for p in SCENARIO_DIR.iterdir() if p.is_file()}
    with pytest.raises(ValueError, match="folder must be the output folder"):
        write_scenario(_table(), {"description": "demo"}, "demo")
    with pytest.raises(ValueError, match="inside the installed package.*replace_stored"):
        write_scenario(_table(), {"description": "demo"}, "demo", SCENARIO_DIR)
    with pytest.raises(ValueError, match="replace_stored must be True or False"):
        write_scenario(_table(), {"description": "demo"}, "demo", tmp_path,
                       replace_stored="no")
    with pytest.raises(ValueError, match="with replace_stored, path must be in the package"):
        write_scenario(_table(), {"description": "demo"}, "demo", tmp_path,
                       replace_stored=True)
    assert {p.name: p.read_bytes() for p in SCENARIO_DIR.iterdir() if p.is_file()} == before
    assert list(tmp_path.iterdir()) == []


def _tiny_plan():
    """Three one-solve cases (passive and slip circles): a cheap plan for the pipeline."""
    tasks = []
    for k, (y, b1) in enumerate(((-0.5, 0.0), (0.8, 100.0), (1.2, 50.0))):
        spec = S.BodySpec("circle", 0.0, y, 0.3 * k, actuation=b1)
        tasks.append(S.Task(f"c{k}", T.static_task, ("tiny", f"c{k}", [spec.to_dict()], 6.0,
                                                     1000.0)))
    return S.ScenarioPlan("tiny", tuple(tasks), {"description": "test", "choices": {}})


def test_pipeline_resumes_and_does_not_depend_on_workers(tmp_path):
    plan = _tiny_plan()
    df1, meta1 = S.compute_plan(plan, workers=2, cache=tmp_path / "c1", progress=False)
    df2, _ = S.compute_plan(plan, workers=1, cache=None, progress=False)
    assert list(df1["case"]) == ["c0", "c1", "c2"]
    a = write_scenario(df1, meta1, "tiny", tmp_path / "a")
    b = write_scenario(df2, meta1, "tiny", tmp_path / "b")
    assert a["sha256"] == b["sha256"]
    # resume: untouched entries are reused, a damaged one is recomputed with a warning
    entries = sorted((tmp_path / "c1").glob("task_*.json"))
    assert len(entries) == 3
    stamp = {p.name: p.stat().st_mtime_ns for p in entries}
    raw = bytearray(entries[1].read_bytes())
    raw[-5] ^= 0x01
    entries[1].write_bytes(bytes(raw))
    stamp[entries[1].name] = entries[1].stat().st_mtime_ns
    with pytest.warns(UserWarning, match="recomputing"):
        df3, _ = S.compute_plan(plan, workers=1, cache=tmp_path / "c1", progress=False)
    after = {p.name: p.stat().st_mtime_ns for p in sorted((tmp_path / "c1").glob("task_*"))}
    assert after[entries[0].name] == stamp[entries[0].name]
    assert after[entries[2].name] == stamp[entries[2].name]
    assert after[entries[1].name] != stamp[entries[1].name]
    c = write_scenario(df3, meta1, "tiny", tmp_path / "c")
    assert c["sha256"] == a["sha256"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        S.compute_plan(plan, workers=1, cache=tmp_path / "c1", progress=False)


def test_rows_hold_the_truth_columns():
    plan = _tiny_plan()
    res = plan.tasks[1].func(*plan.tasks[1].args)
    (row,) = res.rows
    assert row["wall_direction"] == pytest.approx(math.pi / 2)
    assert row["wall_distance"] == pytest.approx(3.0 - 0.8)
    assert row["local_diameter"] == 6.0 and row["contact_radius"] == pytest.approx(1.0)
    assert row["actuation"] == 100.0 and len(row["fn"]) == T.N_PHI


@pytest.mark.parametrize("name", STORED)
def test_stored_scenarios_load_and_are_complete(name):
    df, meta = read_scenario(name)
    assert set(df["scenario"]) == {name}
    assert meta["choices"] and meta["description"]
    assert {len(v) for v in df["fn"]} == {T.N_PHI}
    assert np.isfinite(df[["vx", "vy", "omega", "x_c", "y_c", "angle"]].to_numpy()).all()
    free = df[df["free"]]
    assert free["force_residual"].max() < 1e-8 and free["torque_residual"].max() < 1e-8
    if name in ("ellipse", "cells", "group"):  # motion pairs: t = -5 ms and t = 0
        for _, g in df.groupby("case"):
            assert sorted(set(g["time"])) == [-0.005, 0.0]
    if name == "cells":
        assert (df["role"] == "cell").sum() == 4
        cells = df[df["role"] == "cell"]
        assert np.allclose(cells["vx"], 1000.0)


@pytest.mark.reproducibility
def test_stored_locomotion_static_cases_regenerate():
    """Recompute the locomotion scenario's four one-solve cases through the pipeline
    (spawned worker, single-threaded BLAS): every stored value agrees to 1e-12 of its
    column's scale (a row's array for f_n, f_t), the solver's rounding being about 1e-15 of
    it (1e-15 relative seen between two BLAS kernels; the solver's discretisation error,
    1e-8 and more, is far above both), and bit for bit where the sidecar records this
    numerical environment. The message names the environment that made the stored file."""
    df, meta = read_scenario("locomotion")
    full = S.plan_scenario("locomotion")
    plan = S.ScenarioPlan("locomotion", tuple(t for t in full.tasks
                                              if t.case.startswith("static_")), full.meta)
    assert len(plan.tasks) == 4
    fresh, _ = S.compute_plan(plan, workers=1, progress=False)
    stored = df[df["case"].str.startswith("static_")].reset_index(drop=True)
    # the accuracy proxies (relative force and torque residuals, spectral tail) are
    # rounding-sized numbers themselves: they agree to 1e-12 absolute
    proxies = {c: 1e-12 for c in ("force_residual", "torque_residual", "spectral_tail")}
    assert_tables_close(fresh, stored, rtol=1e-12, atol=proxies,
                        stored_environment=meta.get("environment"),
                        what="the locomotion scenario's static cases")


def test_a_table_mismatch_names_both_environments():
    """The tolerant comparison fails where a value moves beyond the tolerance, and says which
    environment made the stored table; equal tables within rounding pass."""
    df, meta = read_scenario("locomotion")
    stored = df[df["case"].str.startswith("static_")].reset_index(drop=True)
    nudged = stored.copy()
    nudged["vx"] = nudged["vx"] * (1 + 4 * np.finfo(float).eps)
    assert_tables_close(nudged, stored, rtol=1e-12, stored_environment=None)
    nudged.loc[1, "vx"] *= 1 + 1e-9
    with pytest.raises(TableMismatch, match="vx.*made in an unrecorded environment.*this run"):
        assert_tables_close(nudged, stored, rtol=1e-12, stored_environment=None)
    with pytest.raises(TableMismatch, match="bit for bit"):
        assert_tables_close(stored.assign(vx=stored["vx"] * (1 + 4e-16)), stored,
                            stored_environment=numerical_environment())


@pytest.mark.slow
def test_stored_ellipse_scenario_regenerates(tmp_path):
    """The whole ellipse scenario recomputed: byte-identical where the stored sidecar records
    this numerical environment, else equal to 1e-12 of each column's scale (the accuracy
    proxies, rounding-sized, to 1e-12 absolute)."""
    meta = S.generate_scenario("ellipse", tmp_path, workers=2, progress=False)
    stored, stored_meta = read_scenario("ellipse")
    if same_environment(stored_meta.get("environment")):
        assert meta["sha256"] == stored_meta["sha256"]
    fresh, _ = read_scenario("ellipse", tmp_path)
    proxies = {c: 1e-12 for c in ("force_residual", "torque_residual", "spectral_tail")}
    assert_tables_close(fresh, stored, rtol=1e-12, atol=proxies,
                        stored_environment=stored_meta.get("environment"),
                        what="the ellipse scenario")


def test_cli_scenario_errors(capsys, tmp_path):
    out = ["--out", str(tmp_path / "o")]
    fails(capsys, ["scenario", "nope", *out], "NAME must be one of")
    fails(capsys, ["scenario", *out], "NAME")
    fails(capsys, ["scenario", "ellipse"], "--out")  # required: never the package's folder
    fails(capsys, ["scenario", "ellipse", "--out", ""], "--out must be the output directory")
    fails(capsys, ["scenario", "ellipse", "--workers", "0", *out], "--workers")
    fails(capsys, ["scenario", "ellipse", "--workers", "x", *out], "--workers")
    f = tmp_path / "file"
    f.write_text("x")
    fails(capsys, ["scenario", "ellipse", "--out", str(f)], "--out")
    (tmp_path / "d" / "ellipse.parquet").mkdir(parents=True)
    fails(capsys, ["scenario", "ellipse", "--out", str(tmp_path / "d")], "not a regular file")
    assert not list(tmp_path.glob("d/.scenario-*"))  # nothing written before the checks


def test_cli_scenario_help_names_every_option(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["scenario", "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    for text in ("NAME", "--out", "required", "installed package", "--workers", "default 2",
                 "--json", "--replace-stored", "default: off", *STORED):
        assert text in out
