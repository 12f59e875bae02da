"""The main job end to end (slow: about 1.5 minutes on 2 cores; run with -m slow). Its run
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
    for name in ("README.md", "paper-reproduction.md", "design.md", "finite_time.md",
                 "information-limit.md", "generalizations.md"):
        assert (tmp_path / name).exists()
    table, meta = load_table(tmp_path / "design_table.parquet")
    assert meta["rows"] == len(table) > 400
    for fig in out["figures"].values():
        assert (tmp_path / fig).exists()
    # the design answer: the frozen reference design's shortest time to a 1 deg median
    # direction error, one record per family (paper's, efficient, bound), each reached
    ref = [a for a in out["answer"] if a["target"] == "wall_direction_median_error_deg"
           and a["value"] == 1.0 and not a["rotation"]]
    assert sorted(a["variant"] for a in ref) == ["bound", "efficient", "snapshot"]
    assert all(a["reached"] and a["time"] > 0 for a in ref)
    assert set(table["variant"]) >= {"snapshot", "rotation-aware", "efficient", "sequence",
                                     "bound"}
