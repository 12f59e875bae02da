"""Fault tests of ``flowdata generate``: a keyed cache, killed runs, damaged cache entries and
damaged output files.

Runs a tiny set (4 samples + 1 motion pair) at a cheap resolution (``CHEAP``: 32 robot nodes,
coarse walls; about 0.1 s per solve) so that each generation takes a few seconds.
Fixed seeds: kill points from ``numpy.random.default_rng(KILL_SEED)``, damaged entries from
``numpy.random.default_rng(CORRUPT_SEED)``; the data seed is 7.
"""

import dataclasses
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import flowdata
from flowdata.datasets.generate import (
    EntryError,
    cache_dir,
    cache_key,
    generate,
    task_store,
)
from flowdata.datasets.store import DatasetError
from reprokit.tables import meta_digest
from tests.flowdata._shared import CHEAP

KILL_SEED = 20261215
CORRUPT_SEED = 515
N_KILLS = 4
REPO = Path(__file__).resolve().parents[2]

_SCRIPT = """
import sys
from flowdata import Resolution
from flowdata.datasets.generate import generate
if __name__ == "__main__":
    res = Resolution(n_robot=32, grading=1.2, h_max_over_d=1.5, n_gl=8, length_over_d=3.0)
    generate(4, 1, seed=7, workers=1, out=sys.argv[1], resolution=res, progress=False)
"""


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _entries(out: Path) -> int:
    return len(list(Path(out).parent.glob(".generate-7-*/task_*.json")))


def _run(out: Path, kill_after_entries: int | None = None, delay: float = 0.0):
    """Run the generator as a subprocess (own process group). With ``kill_after_entries``,
    SIGKILL the whole group (generator and pool workers) ``delay`` seconds after that many
    cache entries exist (or after ``delay`` seconds if it is 0 entries). Returns
    (exit status, seconds)."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH",
                                                                            "")}
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-c", _SCRIPT, str(out)], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         start_new_session=True)
    if kill_after_entries is None:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err.decode()[-2000:]
        return 0, time.perf_counter() - t0
    while p.poll() is None and _entries(out) < kill_after_entries:
        if time.perf_counter() - t0 > 120:  # pragma: no cover - a hang is a failure
            os.killpg(p.pid, signal.SIGKILL)
            raise AssertionError("generator did not progress")
        time.sleep(0.005)
    try:
        p.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    p.stderr.close()
    return p.returncode, time.perf_counter() - t0


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run (in a subprocess, like the killed ones) and its duration."""
    out = tmp_path_factory.mktemp("ref") / "s.parquet"
    _, seconds = _run(out)
    return out, _sha(out), seconds


@pytest.mark.slow  # a long validation: python3 -m pytest -m slow
def test_killed_runs_resume_to_the_identical_file(reference, tmp_path):
    """SIGKILL the generator and its workers N_KILLS times on the same output, at points
    drawn from numpy.random.default_rng(KILL_SEED): during start-up or the first task (a
    random 0.3-2.5 s after launch), a random 0-0.2 s after the 1st and after the 3rd new
    cache entry, and a random 0-0.6 s after all 5 entries exist (assembly and the parquet /
    sidecar writes). After every kill the output is absent, refused by ``load``
    (DatasetError) or complete and identical; a final run gives the byte-identical file."""
    ref_out, ref_sha, seconds = reference
    out = tmp_path / "s.parquet"
    rng = np.random.default_rng(KILL_SEED)
    plan = [(0, rng.uniform(0.3, 2.5)), (1, rng.uniform(0.0, 0.2)), (3, rng.uniform(0.0, 0.2)),
            (5, rng.uniform(0.0, 0.6))]
    assert len(plan) == N_KILLS
    states = []
    for entries, delay in plan:
        rc, _ = _run(out, kill_after_entries=entries, delay=float(delay))
        state = "absent"
        if out.exists():
            try:
                flowdata.load(out)
            except DatasetError:
                state = "refused"  # parquet replaced, sidecar not yet: the next run repairs
            else:
                assert _sha(out) == ref_sha
                state = "complete"
        states.append((rc, _entries(out), state))
    print("kills (exit status, cache entries, output):", states)
    assert any(rc == -signal.SIGKILL for rc, _, _ in states)
    _run(out)
    assert _sha(out) == ref_sha
    assert flowdata.load(out).meta["sha256"] == ref_sha
    assert not list(out.parent.glob("**/*.partial*"))  # stale temporaries cleaned up


def _damage(path: Path, how: str, rng) -> None:
    data = path.read_bytes()
    head, _, payload = data.partition(b"\n")
    if how == "truncate":
        path.write_bytes(data[: int(rng.integers(1, len(data) - 1))])
    elif how == "flip":
        i = int(rng.integers(len(head) + 1, len(data)))
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:])
    elif how == "edit":  # change one stored number, keep the header
        recs = json.loads(payload)
        recs[0]["vx"] = recs[0]["vx"] * (1 + 1e-9)
        path.write_bytes(head + b"\n" + json.dumps(recs, separators=(",", ":")).encode())
    elif how == "no-checksum":
        h = json.loads(head)
        del h["sha256"]
        path.write_bytes(json.dumps(h).encode() + b"\n" + payload)
    elif how == "empty":
        path.write_bytes(b"")
    else:  # pragma: no cover
        raise AssertionError(how)


KINDS = {"truncate": "truncated|header|payload bytes", "flip": "SHA-256|header",
         "edit": "SHA-256|payload bytes", "no-checksum": "no SHA-256", "empty": "no header"}


def test_an_entry_with_any_kind_of_damage_is_refused(reference, tmp_path):
    ref_out, _, _ = reference
    key = cache_key(4, 1, 7, CHEAP)
    src = task_store(ref_out, 7, key).path(4)  # the motion pair
    assert src == cache_dir(ref_out, 7, key) / "task_00004.json"
    good = task_store(ref_out, 7, key).read(4)
    assert [r["split"] for r in good] == ["motion_t0", "motion_t1"]
    rng = np.random.default_rng(CORRUPT_SEED)
    store = task_store(tmp_path / "s.parquet", 7, key).open()
    for how, reason in KINDS.items():
        p = store.path(4)
        p.write_bytes(src.read_bytes())
        _damage(p, how, rng)
        with pytest.raises(EntryError, match=reason):
            store.read(4)
    store.path(3).write_bytes(src.read_bytes())
    with pytest.raises(EntryError, match="id"):  # another task's entry
        store.read(3)
    store.path(4).write_bytes(src.read_bytes())
    with pytest.raises(EntryError, match="key"):  # another run's entry
        dataclasses.replace(store, key=cache_key(5, 1, 7, CHEAP)).read(4)


def test_damaged_cache_entries_are_recomputed_with_a_warning(reference, tmp_path):
    """Damage the entries (in an order drawn with rng seed CORRUPT_SEED) in four ways, put a
    directory in place of the fifth and leave a damaged output; the rerun warns for each
    entry, recomputes them and writes the byte-identical file."""
    ref_out, ref_sha, _ = reference
    out = tmp_path / "s.parquet"
    key = cache_key(4, 1, 7, CHEAP)
    src, dst = cache_dir(ref_out, 7, key), cache_dir(out, 7, key)
    dst.mkdir(parents=True)
    for f in src.glob("task_*.json"):
        (dst / f.name).write_bytes(f.read_bytes())
    (dst / "task_00001.json.partial999999999").write_bytes(b"left by a killed run")
    rng = np.random.default_rng(CORRUPT_SEED)
    order = rng.permutation(5)
    kinds = ["truncate", "flip", "edit", "no-checksum"]
    for k, how in zip(order[:4], kinds, strict=True):
        _damage(dst / f"task_{k:05d}.json", how, rng)
    blocked = dst / f"task_{order[4]:05d}.json"  # a directory where an entry should be
    blocked.unlink()
    blocked.mkdir()
    out.write_bytes(b"PAR1 left half-written")  # a damaged earlier output is replaced
    out.with_suffix(".json").write_text("{")
    with pytest.warns(UserWarning, match="recomputing") as rec:
        meta = generate(4, 1, seed=7, workers=1, out=out, resolution=CHEAP, progress=False)
    assert len([w for w in rec if "recomputing" in str(w.message)]) == 5
    assert meta["sha256"] == ref_sha and _sha(out) == ref_sha
    for k in range(5):
        task_store(out, 7, key).read(k)  # repaired
    assert not list(dst.glob("*.partial*"))
    assert len(list(dst.glob(f"{blocked.name}.broken-*"))) == 1  # moved aside, not deleted


def test_cache_is_keyed_on_every_setting(tmp_path):
    """The issue's reproduction, cheaply: 6 samples + 1 pair, then 3 samples + 1 pair into the
    same directory. The old seed-only cache returned 4 rows all `train` with metadata claiming
    1 test sample; now the second run has its own cache and consistent splits."""
    out = tmp_path / "s.parquet"
    generate(6, 1, seed=7, workers=1, out=out, resolution=CHEAP, progress=False)
    meta = generate(3, 1, seed=7, workers=1, out=out, resolution=CHEAP, progress=False)
    s = flowdata.load(out)
    counts = s.table["split"].value_counts().to_dict()
    assert counts == {"train": 2, "test": 1, "motion_t0": 1, "motion_t1": 1}
    assert meta["n_train"] == 2 and meta["n_test"] == 1 and meta["n_rows"] == 5
    assert len(list(tmp_path.glob(".generate-7-*"))) == 2
    base = cache_key(3, 1, 7, CHEAP)
    others = [cache_key(4, 1, 7, CHEAP), cache_key(3, 2, 7, CHEAP), cache_key(3, 1, 8, CHEAP),
              cache_key(3, 1, 7, flowdata.PRODUCTION)]
    assert base not in others and len(set(others)) == len(others)


def test_cache_key_follows_the_code(monkeypatch):
    import reprokit.tasks as t
    from flowdata.datasets.generate import COMPUTE_ROOTS

    before = cache_key(3, 1, 7, CHEAP)
    seen = []
    monkeypatch.setattr(t, "code_fingerprint", lambda mods: seen.extend(mods) or "0" * 64)
    assert cache_key(3, 1, 7, CHEAP) != before
    # the modules of the solve are fingerprinted, found from the task's own module
    assert {*COMPUTE_ROOTS, "flowdata.bie.solver", "flowdata.datasets.sampling",
            "flowdata.bie.geometry", "flowdata.bie.quadrature",
            "flowdata.vessels.straight"} <= set(seen)


def test_options_are_checked_before_anything_is_written(tmp_path):
    for kw, name in (({"n_samples": 0}, "n_samples"), ({"n_pairs": -1}, "n_pairs"),
                     ({"workers": 0}, "workers"), ({"seed": -1}, "seed"),
                     ({"n_samples": 2.5}, "n_samples"), ({"n_samples": True}, "n_samples"),
                     ({"out": tmp_path / "s.csv"}, "parquet"), ({"out": tmp_path}, "parquet"),
                     ({"resolution": flowdata.Resolution(n_robot=15)}, "n_robot")):
        args = {"n_samples": 2, "n_pairs": 0, "seed": 7, "workers": 1,
                "out": tmp_path / "x" / "s.parquet", "resolution": CHEAP, **kw}
        with pytest.raises(ValueError, match=name):
            generate(progress=False, **args)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ damaged output files


def _copy_set(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    dst.with_suffix(".json").write_bytes(src.with_suffix(".json").read_bytes())
    return dst


def test_load_refuses_damaged_parquet_and_sidecar(reference, tmp_path):
    ref_out, _, _ = reference
    p = _copy_set(ref_out, tmp_path / "s.parquet")
    side = p.with_suffix(".json")
    flowdata.load(p)
    data, meta_text = p.read_bytes(), side.read_text()
    meta = json.loads(meta_text)
    rng = np.random.default_rng(CORRUPT_SEED)

    def refused(match):
        with pytest.raises(DatasetError, match=match):
            flowdata.load(p)
        p.write_bytes(data)
        side.write_text(meta_text)

    p.write_bytes(data[: int(rng.integers(1, len(data)))])
    refused("SHA-256")
    i = int(rng.integers(len(data)))
    p.write_bytes(data[:i] + bytes([data[i] ^ 0x80]) + data[i + 1:])
    refused("SHA-256")
    p.write_bytes(b"")
    refused("SHA-256")
    side.write_text(meta_text[: len(meta_text) // 2])
    refused("not valid JSON")
    side.write_bytes(b"\xff\xfe\x00garbage")
    refused("not valid JSON|UTF-8|cannot be read")
    side.write_text("[1, 2]")
    refused("not a JSON object")
    for edit, match in ((lambda m: m.pop("sha256"), "SHA-256"),
                        (lambda m: m.update(sha256="0" * 64), "SHA-256"),
                        (lambda m: m.update(n_rows=m["n_rows"] + 1), "rows"),
                        (lambda m: m.update(n_phi=719), "sidecar fields altered"),
                        (lambda m: m.update(seed=1), "sidecar fields altered"),
                        (lambda m: m.update(schema_version="1"), "schema_version")):
        m = dict(meta)
        edit(m)
        side.write_text(json.dumps(m))
        refused(match)
    # re-signed (a matching meta_sha256), a wrong n_phi is still refused by the arrays
    side.write_text(json.dumps({**meta, "n_phi": 719,
                                "meta_sha256": meta_digest({**meta, "n_phi": 719})}))
    refused("n_phi")
    # a consistent checksum over a table that lost rows is still refused (row count)
    df = pd.read_parquet(p).iloc[:-1]
    df.to_parquet(p, engine="pyarrow", compression="zstd", index=False)
    side.write_text(json.dumps({**meta, "sha256": _sha(p)}))
    refused("rows")
    side.unlink()
    refused("not found")
    p.unlink()
    refused("not found")
    p.unlink()
    p.mkdir()  # a directory where the table should be
    with pytest.raises(DatasetError, match="not a regular file"):
        flowdata.load(p)
