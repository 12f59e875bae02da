"""The paper reproduction (noisekit.study.reproduce) through `noisekit reproduce --json`."""

import json

from noisekit.estimation.paper.navigation import NavigationEstimator


def test_cli_reproduce_json_meets_the_issue_targets(tmp_path):
    """`noisekit reproduce --json`: the stable keys, and the done-when limits of the issue
    (noise-free, n = 30, M = 6), which come from the paper's own numbers with margins."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "noisekit.cli", "reproduce", "--json", "--out",
                        str(tmp_path), "--bootstrap", "20"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    keys = {"rp_rms", "diameter_rms", "diameter_rms_by_group", "distance_rms_by_group",
            "wall_direction_mean_error_deg", "motion_direction_mean_error_deg",
            "omega_mean_abs_error", "omega_min_correlation", "speed_ratio_a", "speed_ratio_b",
            "speed_ratio_median_rel_error", "speed_mean_rel_error",
            "speed_mean_rel_error_by_group", "pca_explained_2", "logit_coefficients",
            "gamma_coefficients"}
    assert keys <= set(m)
    assert m["wall_direction_mean_error_deg"] < 1 and m["motion_direction_mean_error_deg"] < 1
    assert m["rp_rms"] <= 0.045 and m["diameter_rms"] <= 0.7
    assert m["omega_mean_abs_error"] <= 1 and m["omega_min_correlation"] > 0.999
    assert m["speed_ratio_median_rel_error"] <= 0.12
    assert m["pca_explained_2"] >= 0.95
    page = (tmp_path / "paper-reproduction.md").read_text()
    assert "UNEXPLAINED" not in page  # every row that differs by > 1/3 has its sentence
    est = NavigationEstimator.from_json((tmp_path / "navigation-estimator.json").read_text())
    assert est.n_sensors == 30
