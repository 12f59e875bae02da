"""reports/generalizations.md (noisekit.report.generalizations_report) and `noisekit scenarios`.

The page is written from scenario files in flowdata's stored format made here from fresh
solves (tests/study/test_scenarios.py builds the rows), so the checks do not depend on the
stored scenario data: the paper's numbers stand beside ours with ratios, a missing scenario
is named instead of failing, the tables carry checksums, and the command refuses bad options
in one line with exit 2 and writes nothing then.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from noisekit.report.generalizations_report import comparison_table, write_generalizations_report
from noisekit.report.paper_values import PAPER_GENERALIZATIONS
from noisekit.report.tables import load_table
from noisekit.study import scenarios as sc
from tests.study.test_scenarios import pair_rows

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def est(flow):
    return sc.fit_scenario_estimators(flow)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """An 'ellipse' scenario holding only its circle case (d = 8, y_c = 1.86, u = 1000)."""
    from flowdata.bie.geometry import circle_body
    from flowdata.datasets.scenarios.store import write_scenario
    from flowdata.vessels.scene import StraightVessel, solve_scene

    folder = tmp_path_factory.mktemp("scenarios")
    sol = solve_scene([circle_body((0.0, 1.86), 1.0, 128)], StraightVessel(8.0, 1000.0))
    df = pd.DataFrame(pair_rows(sol, "ellipse", "circle", 0.0))
    write_scenario(df, {"description": "test", "choices": {"position": "y_c = 1.86"}},
                   "ellipse", folder)
    return folder


def test_page_from_stored_files_with_missing_scenarios(tmp_path, data, est):
    rec = write_generalizations_report(tmp_path, est=est, folder=data, realizations=4,
                                       command="test")
    page = Path(rec["page"]).read_text()
    assert "## Elongated robot" in page and "| circle |" in page
    for name in ("cells", "group", "locomotion", "curved"):
        assert f"**{name}**: MISSING" in page
        assert name in rec["missing"]
    cmp = pd.DataFrame(rec["comparison"])
    row = cmp[(cmp["label"] == "circle") & (cmp["family"] == "paper")
              & (cmp["quantity"] == "speed")].iloc[0]
    assert row["paper"] == PAPER_GENERALIZATIONS["ellipse"]["circle"][0]
    assert row["ratio"] == pytest.approx(row["ours"] / row["paper"])
    table, meta = load_table(tmp_path / "generalizations_comparison.parquet")
    assert len(table) == len(cmp) and meta["provenance"]["command"] == "test"
    assert (tmp_path / "figures" / "generalizations_arrows_ellipse.png").is_file()
    noise, _ = load_table(tmp_path / "generalizations_noise.parquet")
    assert set(noise["averaging_time_s"]) == set(sc.NOISE_TIMES)


def test_comparison_gap_rule(data, est):
    """A row is a gap when ours / paper is outside [1/2, 2] (a sign change included)."""
    res = sc.run_scenarios(data, est, names=("ellipse",), noise=False)
    cmp = comparison_table(res)
    paper = cmp[cmp["family"] == "paper"]
    expect = ~((paper["ratio"] >= 0.5) & (paper["ratio"] <= 2.0))
    assert (paper["gap"] == expect).all()
    # a circle in a straight vessel turns rigidly with its pattern: omega error ~ 0
    om = paper[paper["quantity"] == "omega"].iloc[0]
    assert abs(om["ours"]) < 1e-9 and om["gap"]


def test_empty_folder_writes_a_page_naming_every_missing_scenario(tmp_path, est):
    rec = write_generalizations_report(tmp_path / "out", est=est, folder=tmp_path,
                                       command="test")
    page = Path(rec["page"]).read_text()
    assert page.count("MISSING") == len(sc.SCENARIOS)
    assert set(rec["missing"]) == set(sc.SCENARIOS)


def _cli(args, cwd):
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "noisekit.cli", "scenarios", *args],
                          capture_output=True, text=True, cwd=cwd, env=env)


@pytest.mark.parametrize("args, word", [
    (["--realizations", "0"], "--realizations"),
    (["--realizations", "x"], "--realizations"),
    (["--data", "no-such-folder"], "--data"),
    (["--out", "a-file"], "--out"),
    (["--seed", "-1"], "--seed"),
    (["--bogus"], "unrecognized"),
])
def test_cli_refuses_in_one_line_and_writes_nothing(tmp_path, args, word):
    (tmp_path / "a-file").write_text("x")
    r = _cli(args, tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_cli_refuses_a_scenario_stored_under_another_name(tmp_path):
    """The issue's case: the cells files copied over ellipse.parquet/.json were compared as
    the ellipse. Now `noisekit scenarios --data` refuses them in one line, exit 2, before
    any work, and writes nothing (an absent scenario is still only reported missing)."""
    import shutil

    from flowdata import ScenarioError
    from flowdata.datasets.scenarios.store import SCENARIO_DIR

    data = tmp_path / "data"
    data.mkdir()
    for suffix in (".parquet", ".json"):
        shutil.copy(SCENARIO_DIR / f"cells{suffix}", data / f"ellipse{suffix}")
    r = _cli(["--data", str(data), "--out", str(tmp_path / "o")], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--data" in lines[0]
    assert "scenario must be 'ellipse', got 'cells'" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]
    with pytest.raises(ScenarioError, match="scenario must be 'ellipse'"):
        sc.run_scenarios(data, est=object(), names=("cells", "ellipse"), noise=False)


def test_cli_query_json_writes_nothing(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    r = _cli(["--data", str(empty), "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert set(rec["missing"]) == set(sc.SCENARIOS) and rec["comparison"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]
    assert not any(empty.iterdir())


def test_paper_values_are_the_papers():
    g = PAPER_GENERALIZATIONS
    assert [v[0] for v in g["ellipse"].values()] == [-0.32, -0.44, -0.65, -0.020]
    assert g["group"]["group"][3] == (1.30, -10.50)
    assert math.isclose(g["group_robot3_measured_over_implied"], 1 / 40)
    assert np.isclose(sum(v[1] for v in g["group"]["alone"].values()), -0.086)


def test_the_papers_ellipse_omega_column_is_its_four_robots_alone_column():
    """The page says so (issue 21 item 7): the paper's ellipse omega errors (90, 45, 0 deg,
    circle) are, digit for digit, its robots 1-4 'by itself'."""
    ellipse = PAPER_GENERALIZATIONS["ellipse"]
    alone = PAPER_GENERALIZATIONS["group"]["alone"]
    assert [ellipse[k][1] for k in ("ellipse 90 deg", "ellipse 45 deg", "ellipse 0 deg",
                                    "circle")] == [alone[k][1] for k in (1, 2, 3, 4)]


@pytest.mark.slow
def test_the_ellipse_gap_stays_at_a_low_shear_position(tmp_path, est):
    """The page's explanation of the ellipse's omega gap, tested at the second position it
    names: the stored plan's code at y_c = 0.31 um (rp = 0.10) instead of 1.86 um. There
    the pattern's correlation stays above 0.995 and at 90 deg the turn rate changes by under
    2 % over the 5 ms (measured 1.3 %; 9.5 % at 45 deg), yet the paper's estimators' omega
    stays more than 15 % low at 90 and 45 deg (measured -31 % and -20 %)."""
    import flowdata.datasets.scenarios.ellipse as ellipse
    from flowdata.datasets.scenarios.pipeline import compute_plan
    from flowdata.datasets.scenarios.store import write_scenario

    saved = ellipse.ELLIPSE_Y
    try:
        ellipse.ELLIPSE_Y = 0.31
        df, meta = compute_plan(ellipse.plan_ellipse(), workers=2, progress=False)
    finally:
        ellipse.ELLIPSE_Y = saved
    write_scenario(df, meta, "ellipse", tmp_path)
    res = sc.run_scenarios(tmp_path, est, names=("ellipse",), noise=False)
    e = res["ellipse"].estimates
    cmp = comparison_table(res)
    for deg in (90, 45):
        rows = e[e["case"] == f"ellipse_{deg}"]["omega_true"].to_numpy()
        assert abs(rows[1] / rows[0] - 1.0) < (0.02 if deg == 90 else 0.12)  # over the 5 ms
        now = e[(e["case"] == f"ellipse_{deg}") & np.isfinite(e["paper_omega"])].iloc[0]
        assert min(now["paper_correlation_n"], now["paper_correlation_t"]) > 0.995
        ours = cmp[(cmp["label"] == f"ellipse {deg} deg") & (cmp["family"] == "paper")
                   & (cmp["quantity"] == "omega")]["ours"].iloc[0]
        assert ours < -0.15
