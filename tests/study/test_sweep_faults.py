"""Faults of the resumable sweep: killed runs, damaged cache entries, damaged table files.

Every run after a fault either resumes to the byte-identical result or refuses with a clear
error. The kill times are drawn from a fixed seed (20261215), as fractions of the measured
duration of an uninterrupted run.
"""

import hashlib
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from noisekit.report.tables import TableError, load_table
from noisekit.study.sweep import SweepConfig, design_grid, run_sweep

ARGS = ["design", "--n", "15", "--time", "1e-2,0.1,1", "--rotation", "off",
        "--realizations", "1", "--max-samples", "3", "--workers", "1", "--quiet", "--json"]


def _design(out: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "noisekit.cli", *ARGS, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **kw)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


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


CORRUPTIONS = {
    "truncate": lambda text: text[: len(text) // 2],
    "flip a byte": lambda text: text[:40] + chr(ord(text[40]) ^ 1) + text[41:],
    "edit a value": lambda text: json.dumps({**json.loads(text), "records": [
        {**r, "rp_rms": 0.0} for r in json.loads(text)["records"]]}),
    "delete the checksum": lambda text: json.dumps(
        {k: v for k, v in json.loads(text).items() if k != "sha256"}),
    "garbage": lambda text: "not json at all",
}


@pytest.mark.parametrize("how", list(CORRUPTIONS))
def test_a_damaged_cache_entry_is_recomputed_with_a_warning(tmp_path, how):
    points = design_grid(n=(15,), time=(1e-2, 0.1), rotation=(False,))
    config = SweepConfig(realizations=1, max_samples=3)
    cache = tmp_path / "cache"
    first = run_sweep(points, config, workers=1, progress=False, cache_dir=str(cache))
    entry = sorted(cache.glob("*.json"))[0]
    entry.write_text(CORRUPTIONS[how](entry.read_text()))
    with pytest.warns(RuntimeWarning, match="damaged or stale"):
        again = run_sweep(points, config, workers=1, progress=False, cache_dir=str(cache))
    pd.testing.assert_frame_equal(first, again)
    # the entry was rewritten intact: a third run reads it without a warning
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        third = run_sweep(points, config, workers=1, progress=False, cache_dir=str(cache))
    pd.testing.assert_frame_equal(first, third)


def test_damaged_table_files_are_refused(tmp_path):
    points = design_grid(n=(15,), time=(1e-2,), rotation=(False,))
    config = SweepConfig(realizations=1, max_samples=3)
    table = run_sweep(points, config, workers=1, progress=False)
    from noisekit.report.tables import write_table

    path = write_table(table, tmp_path / "t")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 7])
    with pytest.raises(TableError, match="checksum"):
        load_table(path)
    path.write_bytes(data)
    side = path.with_suffix(".json")
    meta = json.loads(side.read_text())
    side.write_text(json.dumps({k: v for k, v in meta.items() if k != "sha256"}))
    with pytest.raises(TableError, match="checksum"):
        load_table(path)
    side.write_text("{")
    with pytest.raises(TableError, match="not valid JSON"):
        load_table(path)
