"""The main job's pooled run: its stages and the sweep's designs on one process pool give
what the serial path gives (the stages' results and the sweep table, exactly)."""

import math

import pandas as pd

from noisekit.report.main_report import _run_pooled
from noisekit.study.sweep import SweepConfig, design_grid, run_sweep


def test_pooled_stages_and_designs_equal_the_serial_run(tmp_path):
    pts = design_grid(n=(15,), time=(1e-2, 0.1), rotation=(False,))
    cfg = SweepConfig(realizations=2, max_samples=6, seed=3)
    stages = {"hypot": (math.hypot, (3.0, 4.0)), "pow": (pow, (2, 10))}
    done, table = _run_pooled(stages, pts, cfg, 2, str(tmp_path / "cache"), progress=False)
    assert done == {"hypot": 5.0, "pow": 1024}
    serial = run_sweep(pts, cfg, workers=1, progress=False)
    pd.testing.assert_frame_equal(table, serial, check_exact=True)
    # the pooled run's cache entries are those a serial run reads back
    again = run_sweep(pts, cfg, workers=1, progress=False, cache_dir=str(tmp_path / "cache"))
    pd.testing.assert_frame_equal(again, serial, check_exact=True)
