"""The main job end to end (slow: about 3 minutes on 2 cores; run with -m slow). Its run
time is measured, not asserted (reports/README.md states it)."""

import json
import subprocess
import sys

import pytest

from noisekit.report.tables import load_table


@pytest.mark.slow
def test_noisekit_report_writes_the_index_tables_and_figures(tmp_path):
    r = subprocess.run([sys.executable, "-m", "noisekit.cli", "report", "--out", str(tmp_path),
                        "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    for name in ("README.md", "paper-reproduction.md", "design.md", "finite_time.md"):
        assert (tmp_path / name).exists()
    table, meta = load_table(tmp_path / "design_table.parquet")
    assert meta["rows"] == len(table) > 400
    for fig in out["figures"].values():
        assert (tmp_path / fig).exists()
    ref = [a for a in out["answer"] if a["target"] == "wall_direction_mean_error_deg"]
    assert len(ref) == 3  # no turn; turns with either estimator
