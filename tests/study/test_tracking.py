"""The studies behind the information-limit page run end to end on a few geometries, and the
page is written from their tables (the numbers themselves are tested in
tests/estimation/test_efficient.py, test_sequence.py and tests/study/test_information.py)."""

import numpy as np
import pytest

from noisekit.report.information_report import write_information_report
from noisekit.sensor.design import SensorDesign
from noisekit.study.bound_attainment import efficiency_study
from noisekit.study.sweep import SweepConfig, design_grid, run_sweep
from noisekit.study.tracking import rms_right_side, slope, tracking_study

DESIGN = SensorDesign.from_coverage(30, 0.5, 1e-6)


@pytest.mark.reproducibility
def test_rms_right_side_and_slope():
    wall = np.array([[1.0, 3.0, 170.0], [100.0, 120.0, 95.0]])
    out = rms_right_side(wall, wall > 90)
    assert out[0] == np.sqrt(5.0) and np.isnan(out[1])
    # a least-squares fit of exact powers: -0.5 to the rounding of the logs and the solve
    # (a few eps times the design's condition, about 10; -0.49999999999999956 seen)
    assert abs(slope([1.0, 4.0, 16.0], [8.0, 4.0, 2.0]) + 0.5) < 1e-13


def test_studies_and_the_page(flow, tmp_path):
    tracking, per_w = tracking_study(flow, DESIGN, windows=(2, 4), realizations=2,
                                     max_samples=6)
    assert list(tracking["windows"]) == [2, 4] and len(per_w) == 12
    assert np.all(tracking["turning_over_frozen_bound"] > 1.0)  # the turn costs information
    eff, per_g = efficiency_study(flow, DESIGN, (2e-2,), realizations=2)
    assert len(eff) == 1 and len(per_g) == 200
    table = run_sweep(design_grid(n=(30,), time=(2e-2,), rotation=(True,)),
                      SweepConfig(realizations=1, max_samples=5), workers=1, progress=False)
    paths = write_information_report(eff, per_g, tracking, table, tmp_path, command="test",
                                     seed=0, version="0")
    page = (tmp_path / "information-limit.md").read_text()
    assert "## Robot turning" in page and "floating-point operations" in page
    assert (tmp_path / paths["figures"]["information_tracking"]).stat().st_size > 10_000
