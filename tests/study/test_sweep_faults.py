"""Faults of the resumable sweep: killed runs, damaged cache entries, damaged table files.

Every run after a fault either resumes to the byte-identical result or refuses with a clear
error. The kill times are drawn from a fixed seed (20261215), as fractions of the measured
duration of an uninterrupted run.

Further below: a run killed as soon as its first cache entry exists resumes with that entry
reused as it is; more kinds of damaged entry (a random byte of the records flipped, another
design's entry, another schema, an empty file) are recomputed and rewritten byte for byte;
each kind of damage to the stored design table and to a copy of the stored flow set is
refused with an error naming it. Random choices come from ``default_rng([SEED, i])``.
"""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from noisekit.report.tables import TableError, load_table
from noisekit.study.flow import load_flow
from noisekit.study.sweep import SweepConfig, design_grid, design_key, design_store, run_sweep
from reprokit.files import file_sha256

ARGS = ["design", "--n", "15", "--time", "1e-2,0.1,1", "--rotation", "off",
        "--realizations", "1", "--max-samples", "3", "--workers", "1", "--quiet", "--json"]
ROOT = Path(__file__).resolve().parents[2]


#: Copy of this checkout's noisekit package that every child run of this module imports
#: (set by the ``code_snapshot`` fixture). A cache key holds the SHA-256 of the noisekit
#: sources, so a source file edited while the module runs (a shared working tree) would give
#: the runs of one test different keys, and a resumed run would recompute instead of reusing.
_SNAPSHOT: list[Path] = []


@pytest.fixture(scope="module", autouse=True)
def code_snapshot(tmp_path_factory):
    root = tmp_path_factory.mktemp("code")
    shutil.copytree(ROOT / "noisekit", root / "noisekit",
                    ignore=shutil.ignore_patterns("__pycache__"))
    _SNAPSHOT[:] = [root]
    yield root
    _SNAPSHOT.clear()


def _child_env() -> dict[str, str]:
    """The environment of a child run: the snapshot of noisekit, then this checkout (for
    flowdata), first on the path whatever the cwd (an installed noisekit elsewhere would
    otherwise be the code under test)."""
    path = os.environ.get("PYTHONPATH")
    first = os.pathsep.join([*map(str, _SNAPSHOT), str(ROOT)])
    return {**os.environ, "PYTHONPATH": first + (os.pathsep + path if path else "")}


def _design(out: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "noisekit.cli", *ARGS, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_child_env(),
                            cwd=out.parent, **kw)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.slow  # a long validation: python3 -m pytest -m slow
def test_killed_sweeps_resume_to_the_identical_table(tmp_path):
    ref = tmp_path / "ref"
    t0 = time.perf_counter()
    assert _design(ref).wait(timeout=300) == 0
    duration = time.perf_counter() - t0
    want = {name: _digest(ref / name) for name in ("design-custom_table.csv",
                                                    "design-custom_table.parquet")}
    rng = np.random.default_rng(20261215)
    out = tmp_path / "killed"
    for fraction in rng.uniform(0.2, 0.9, 3):
        proc = _design(out)
        time.sleep(fraction * duration)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    assert _design(out).wait(timeout=300) == 0
    for name, digest in want.items():
        assert _digest(out / name) == digest, name


def _head_and_payload(text: str) -> tuple[dict, str]:
    head, _, payload = text.partition("\n")
    return json.loads(head), payload


CORRUPTIONS = {  # an entry is a JSON header line (format, key, id, bytes, sha256), then records
    "truncate": lambda text: text[: len(text) // 2],
    "flip a byte": lambda text: text[:40] + chr(ord(text[40]) ^ 1) + text[41:],
    "edit a value": lambda text: text.partition("\n")[0] + "\n" + json.dumps([
        {**r, "rp_rms": 0.0} for r in json.loads(_head_and_payload(text)[1])]),
    "delete the checksum": lambda text: json.dumps(
        {k: v for k, v in _head_and_payload(text)[0].items() if k != "sha256"}) + "\n"
        + _head_and_payload(text)[1],
    "garbage": lambda text: "not json at all",
}


@pytest.mark.parametrize("how", list(CORRUPTIONS))
def test_a_damaged_cache_entry_is_recomputed_with_a_warning(tmp_path, how):
    points = design_grid(n=(15,), time=(1e-2, 0.1), rotation=(False,))
    config = SweepConfig(realizations=1, max_samples=3)
    cache = tmp_path / "cache"
    first = run_sweep(points, config, workers=0, progress=False, cache_dir=str(cache))
    entry = sorted(cache.glob("*.json"))[0]
    entry.write_text(CORRUPTIONS[how](entry.read_text()))
    with pytest.warns(UserWarning, match="recomputing"):
        again = run_sweep(points, config, workers=0, progress=False, cache_dir=str(cache))
    pd.testing.assert_frame_equal(first, again)
    # the entry was rewritten intact: a third run reads it without a warning
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        third = run_sweep(points, config, workers=0, progress=False, cache_dir=str(cache))
    pd.testing.assert_frame_equal(first, third)


def test_a_sweep_table_round_trips_through_the_table_store_and_a_truncated_one_is_refused(
        tmp_path):
    """The sweep's own table (every column type it has) through the table store; the other
    damages the store refuses are tested on small tables in tests/report/test_tables.py and
    tests/reprokit/test_tables.py."""
    points = design_grid(n=(15,), time=(1e-2,), rotation=(False,))
    config = SweepConfig(realizations=1, max_samples=3)
    table = run_sweep(points, config, workers=0, progress=False)
    from noisekit.report.tables import write_table

    path = write_table(table, tmp_path / "t")
    back, _ = load_table(path)
    pd.testing.assert_frame_equal(back, table)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 7])
    with pytest.raises(TableError, match="checksum"):
        load_table(path)


# --- more faults ----------------------------------------------------------------------------

SEED = 20261215
ARGS_2 = ["design", "--n", "15", "--time", "1e-2,0.1", "--rotation", "off", "--realizations",
          "1", "--max-samples", "3", "--workers", "1", "--json", "--quiet"]
TABLES = ("design-custom_table.csv", "design-custom_table.parquet")
POINTS = design_grid(n=(15,), time=(1e-2, 0.1), rotation=(False,))
CONFIG = SweepConfig(realizations=1, max_samples=3)


def _tables(out: Path) -> dict[str, str]:
    return {name: file_sha256(out / name) for name in TABLES}


def _entries(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in (out / ".cache" / "sweep").glob("*.json")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """``ARGS_2`` run uninterrupted by a child on the code snapshot, as the fault runs are:
    its folder, table digests and entries."""
    out = tmp_path_factory.mktemp("reference")
    run = subprocess.run([sys.executable, "-m", "noisekit.cli", *ARGS_2, "--out", str(out)],
                         capture_output=True, text=True, env=_child_env(), cwd=out)
    assert run.returncode == 0, run.stderr  # (cwd: ``-m`` puts it first on the path)
    assert len(_entries(out)) == len(POINTS)
    return {"out": out, "tables": _tables(out), "entries": _entries(out)}


@pytest.mark.slow  # a long validation (python3 -m pytest -m slow): 53 s; the damaged-entry
# tests stay in the default run
def test_a_sweep_killed_after_its_first_cache_entry_resumes_from_it(reference, tmp_path):
    """Killed (SIGKILL) as soon as one entry exists, then run again: the tables are those of
    the uninterrupted run, and the finished entry is reused as it is. Nothing here depends on
    timing: whether the kill lands after the first entry or later (a loaded machine), the
    kept entries are reused and the others computed; all runs import one code snapshot."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "noisekit.cli", *ARGS_2, "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            cwd=tmp_path, env=_child_env())
    cache = out / ".cache" / "sweep"
    while proc.poll() is None and not list(cache.glob("*.json")):
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    kept = _entries(out)
    assert 1 <= len(kept) <= len(POINTS)
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=_child_env())
    assert run.returncode == 0, run.stderr
    assert "damaged" not in run.stderr, run.stderr  # a killed write leaves no half entry
    assert _tables(out) == reference["tables"]
    after = _entries(out)
    assert all(after[name] == data for name, data in kept.items())
    assert after == reference["entries"]


@pytest.fixture(scope="module")
def sweep_case(tmp_path_factory):
    """``POINTS`` swept in this process with a cache: (table, {entry name: bytes})."""
    cache = tmp_path_factory.mktemp("cache")
    table = run_sweep(POINTS, CONFIG, workers=0, cache_dir=str(cache), progress=False)
    return table, {p.name: p.read_bytes() for p in cache.glob("*.json")}


def _flip_in_records(data: bytes, rng, other: bytes) -> bytes:
    """One random byte inside the records XORed with a random nonzero value."""
    start, end = data.index(b"\n") + 1, len(data)
    buf = bytearray(data)
    buf[int(rng.integers(start, end))] ^= int(rng.integers(1, 256))
    return bytes(buf)


def _other_schema(data: bytes, rng, other: bytes) -> bytes:
    head, _, payload = data.partition(b"\n")
    entry = json.loads(head)
    entry["format"] = "noisekit-sweep-v1"
    return json.dumps(entry).encode() + b"\n" + payload


ENTRY_DAMAGE = {
    "a random byte of the records flipped": _flip_in_records,
    "another design's entry": lambda data, rng, other: other,
    "another schema": _other_schema,
    "empty": lambda data, rng, other: b"",
}


@pytest.mark.parametrize("damage", list(ENTRY_DAMAGE))
def test_more_damaged_cache_entries_are_recomputed_and_rewritten(sweep_case, tmp_path, damage):
    table, pristine = sweep_case
    rng = np.random.default_rng([SEED, list(ENTRY_DAMAGE).index(damage)])
    for name, data in pristine.items():
        (tmp_path / name).write_bytes(data)
    names = sorted(pristine)
    victim = names[int(rng.integers(len(names)))]
    other = pristine[names[1 - names.index(victim)]]
    (tmp_path / victim).write_bytes(ENTRY_DAMAGE[damage](pristine[victim], rng, other))
    with pytest.warns(UserWarning, match="recomputing"):
        again = run_sweep(POINTS, CONFIG, workers=0, cache_dir=str(tmp_path), progress=False)
    pd.testing.assert_frame_equal(again, table, check_exact=True)
    assert (tmp_path / victim).read_bytes() == pristine[victim]  # rewritten byte for byte
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ident = victim.removeprefix("design_").removesuffix(".json")
        assert design_store(tmp_path).read(ident) is not None


def test_folders_in_place_of_cache_entries_do_not_block_the_sweep(sweep_case, tmp_path):
    """Issue 20: a folder in place of a sweep-cache entry blocked every later ``noisekit
    design``. A lone folder was already moved aside; a second one, once the first's
    ``.broken-<pid>`` name was taken (a process id recurs: in a container, on every run),
    and a folder named like a dead writer's partial file stopped the sweep with an OSError.
    Each is moved aside now, and the table and entries are those of a clean run."""
    table, pristine = sweep_case
    names = sorted(pristine)
    (tmp_path / f"{names[0]}.broken-{os.getpid()}" / "earlier").mkdir(parents=True)
    (tmp_path / names[0] / "x").mkdir(parents=True)
    (tmp_path / f"{names[1]}.partial999999999" / "x").mkdir(parents=True)
    with pytest.warns(UserWarning, match="recomputing"):
        again = run_sweep(POINTS, CONFIG, workers=0, cache_dir=str(tmp_path), progress=False)
    pd.testing.assert_frame_equal(again, table, check_exact=True)
    assert {p.name: p.read_bytes() for p in tmp_path.glob("*.json")} == pristine
    assert len(list(tmp_path.glob("*.broken-*"))) == 3  # the earlier copy kept, two moved


def test_an_unreachable_scheduler_leaves_no_cache_folder(tmp_path, monkeypatch):
    """Issue 20: the sweep created its cache folder, then tried the scheduler."""
    pytest.importorskip("distributed")
    import reprokit.tasks

    monkeypatch.setattr(reprokit.tasks, "CONNECT_TIMEOUT", 1)
    with pytest.raises(OSError, match="scheduler tcp://127.0.0.1:9 is unreachable"):
        run_sweep(POINTS, CONFIG, scheduler="tcp://127.0.0.1:9", progress=False,
                  cache_dir=str(tmp_path / "cache"))
    assert list(tmp_path.iterdir()) == []


def test_cache_entries_are_named_by_their_design_keys(sweep_case):
    _, pristine = sweep_case
    assert sorted(pristine) == sorted(f"design_{design_key(p, CONFIG)}.json" for p in POINTS)


def _flip_any(data: bytes, rng) -> bytes:
    buf = bytearray(data)
    buf[int(rng.integers(len(buf)))] ^= int(rng.integers(1, 256))
    return bytes(buf)


def _edit_sidecar(path: Path, edit) -> None:
    side = path.with_suffix(".json")
    meta = json.loads(side.read_text())
    edit(meta)
    side.write_text(json.dumps(meta))


TABLE_DAMAGE = {
    "parquet truncated": (lambda p, rng: p.write_bytes(
        p.read_bytes()[: int(rng.integers(0, p.stat().st_size))]), "checksum mismatch"),
    "parquet byte flipped": (lambda p, rng: p.write_bytes(_flip_any(p.read_bytes(), rng)),
                             "checksum mismatch"),
    "sidecar checksum deleted": (lambda p, rng: _edit_sidecar(p, lambda m: m.pop("sha256")),
                                 "has no sha256 checksum"),
    "sidecar row count edited": (lambda p, rng: _edit_sidecar(
        p, lambda m: m.update(rows=m["rows"] + 1)), "rows, its sidecar says"),
    "sidecar truncated": (lambda p, rng: p.with_suffix(".json").write_text(
        p.with_suffix(".json").read_text()[:40]), "not valid JSON"),
    "sidecar a list": (lambda p, rng: p.with_suffix(".json").write_text("[]"),
                       "not a JSON object"),
    "sidecar deleted": (lambda p, rng: p.with_suffix(".json").unlink(), "not found"),
    "sidecar of another schema": (lambda p, rng: _edit_sidecar(
        p, lambda m: m.update(schema_version=2)), "schema_version must be"),
}


@pytest.mark.parametrize("damage", list(TABLE_DAMAGE))
def test_each_damage_to_the_design_table_is_named(reference, tmp_path, damage):
    for suffix in (".parquet", ".csv", ".json"):
        name = f"design-custom_table{suffix}"
        shutil.copy(reference["out"] / name, tmp_path / name)
    path = tmp_path / "design-custom_table.parquet"
    assert len(load_table(path)[0]) > 0
    corrupt, match = TABLE_DAMAGE[damage]
    corrupt(path, np.random.default_rng([SEED, 100 + list(TABLE_DAMAGE).index(damage)]))
    with pytest.raises(TableError, match=match):
        load_table(path)


FLOW_DAMAGE = {
    "parquet truncated": lambda p, s, rng: p.write_bytes(
        p.read_bytes()[: int(rng.integers(0, p.stat().st_size))]),
    "parquet byte flipped": lambda p, s, rng: p.write_bytes(_flip_any(p.read_bytes(), rng)),
    "checksum deleted": lambda p, s, rng: s.write_text(json.dumps(
        {k: v for k, v in json.loads(s.read_text()).items() if k != "sha256"})),
    "sidecar truncated": lambda p, s, rng: s.write_bytes(s.read_bytes()[:50]),
}


@pytest.mark.parametrize("damage", list(FLOW_DAMAGE))
def test_a_damaged_flow_set_is_refused_by_load_flow_and_the_sweep(tmp_path, damage):
    """A damaged copy of the stored flow set (the stored files are only read)."""
    import flowdata.datasets.samples

    parquet = Path(flowdata.datasets.samples.DEFAULT_PATH)
    sidecar = parquet.with_suffix(".json")
    before = file_sha256(parquet), file_sha256(sidecar)
    copy = tmp_path / parquet.name
    shutil.copy(parquet, copy)
    shutil.copy(sidecar, copy.with_suffix(".json"))
    FLOW_DAMAGE[damage](copy, copy.with_suffix(".json"),
                        np.random.default_rng([SEED, 200 + list(FLOW_DAMAGE).index(damage)]))
    with pytest.raises(ValueError) as exc:
        load_flow(copy)
    assert copy.stem in str(exc.value)  # names the damaged file
    cache = tmp_path / "cache"
    config = SweepConfig(realizations=1, max_samples=3, flow_path=str(copy))
    with pytest.raises(ValueError):
        run_sweep(POINTS[:1], config, workers=0, cache_dir=str(cache), progress=False)
    assert not cache.exists() or not list(cache.iterdir())
    assert (file_sha256(parquet), file_sha256(sidecar)) == before
