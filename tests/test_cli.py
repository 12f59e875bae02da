"""The ``noisekit`` command line: paper defaults, simulate vs theory, errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

from noisekit.cli import main
from tests._stats import ALPHA


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_snr_defaults_reproduce_paper(capsys):
    rec = run_json(capsys, "snr")
    for key in ("sensor_size", "mass", "gamma", "damping_time", "snr_single", "snr_n",
                "snr_n_db"):
        assert key in rec
    assert 200 <= rec["snr_n"] <= 220
    assert 3.6e7 <= rec["gamma"] <= 4.0e7
    assert 26e-9 <= rec["damping_time"] <= 30e-9
    assert rec["snr_n_db"] == pytest.approx(23.0, abs=0.5)


def check_simulation(rec):
    """mean within z_{ALPHA/2} standard errors; std by the chi-square test (2 checks)."""
    n = rec["trials"]
    k = scipy.stats.norm.isf(ALPHA / 2)
    assert abs(rec["mean"] - rec["theory_mean"]) < k * rec["theory_std"] / np.sqrt(n)
    lo, hi = scipy.stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], n - 1)
    assert lo < (n - 1) * rec["std"] ** 2 / rec["theory_std"] ** 2 < hi


@pytest.mark.parametrize("start", ["rest", "equilibrium"])
@pytest.mark.parametrize("time", ["5e-3", "1e-7", "3e-8"])
def test_simulate_exact_agrees_with_theory(capsys, start, time):
    rec = run_json(capsys, "simulate", "--integrator", "exact", "--trials", "100000",
                   "--time", time, "--start", start)
    for key in ("mean", "std", "snr", "theory_mean", "theory_std", "readings_per_second"):
        assert key in rec
    check_simulation(rec)


@pytest.mark.parametrize("start", ["rest", "equilibrium"])
@pytest.mark.parametrize("time, trials", [
    ("1e-7", "20000"), ("3e-8", "20000"),
    pytest.param("5e-3", "48", marks=pytest.mark.slow)])  # 5 ms: 16 s each, slow
def test_simulate_em_agrees_with_theory(capsys, start, time, trials):
    # Default step (1 % stationary-variance bias): the reading's own O(dt/t) bias is below
    # the resolution of these sample sizes.
    rec = run_json(capsys, "simulate", "--integrator", "em", "--trials", trials,
                   "--time", time, "--start", start, "--seed", "3")
    assert rec["steps_per_second"] > 0 and rec["steps"] > 0
    check_simulation(rec)


def test_simulate_refuses_coarse_step(capsys):
    assert main(["simulate", "--integrator", "em", "--dt", "1e-6", "--time", "1e-4"]) == 2
    assert "dt" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, word",
    [
        (["snr", "--coverage", "0"], "coverage"),
        (["snr", "--n", "0"], "--n must be an integer >= 1"),  # named "count" before
        (["snr", "--temperature", "-1"], "temperature"),
        (["snr", "--shape", "cube"], "shape"),
        (["simulate", "--time", "0"], "time"),
        # found by tests/test_fuzz.py: no cost guard on the sensor count (196 s, 1.5 GB)
        (["reproduce", "--n", "99999", "--bootstrap", "0"], "--n 99999 would need about"),
        (["design", "--n", "99999", "--time", "1e-2", "--max-samples", "2", "--realizations",
          "1", "--workers", "1"], "would need about"),
        # found by tests/test_fuzz.py: "cannot convert float infinity to integer"
        (["design", "--n", "1e400"], "argument --n: expected comma-separated integers"),
        # found by tests/test_fuzz.py: "c: relative magnitudes are undefined ..." (the
        # noise-free floor underflowed)
        (["design", "--n", "15", "--time", "1e-2", "--speed-scale", "1e-300"],
         "--speed-scale must lie in [1e-06, 1000]"),
    ],
)
def test_bad_input_gives_message_and_nonzero_exit(capsys, argv, word):
    assert main(argv) == 2
    assert word in capsys.readouterr().err


def test_entry_point_help():
    out = subprocess.run([sys.executable, "-m", "noisekit.cli", "simulate", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "--integrator" in out and "--start" in out


def test_finite_time_report(tmp_path, capsys):
    rec = run_json(capsys, "finite-time", "--out", str(tmp_path))
    assert (tmp_path / "figures" / "finite_time.png").stat().st_size > 10_000
    import pandas as pd

    table = pd.read_csv(rec["table"])
    late = table[table.t_over_tau >= 1e3]
    # Both starts converge to the paper's formula, as the derived asymptote says.
    assert np.all(np.abs(late.ratio_equilibrium - late.ratio_asymptotic) < 1e-6)
    assert np.all(np.abs(late.ratio_rest - 1.0) < 1e-2)
    assert "| regime |" in (tmp_path / "finite_time.md").read_text()
    from noisekit.report.finite_time_report import finite_time_files

    # the files checked before the work are those written
    assert {p for p in tmp_path.rglob("*") if p.is_file()} == set(finite_time_files(tmp_path))


@pytest.mark.parametrize("argv", [
    ["design", "--n", "15", "--time", "1e-2", "--realizations", "1", "--max-samples", "3",
     "--workers", "1", "--rotation", "off", "--json"],
    ["finite-time", "--json"],
])
def test_a_query_without_out_writes_nothing(tmp_path, argv):
    """Files are written only where --out says: run in an empty folder, it stays empty."""
    # this checkout on the path: from another cwd, `python -m` would import whatever noisekit
    # is installed (the editable install may point at another checkout)
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [root, *filter(None, [os.environ.get("PYTHONPATH")])])}
    r = subprocess.run([sys.executable, "-m", "noisekit.cli", *argv], cwd=tmp_path,
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("stem", ["../x", "a/b", "..", ""])
def test_design_stem_may_not_leave_out(tmp_path, capsys, stem):
    out = tmp_path / "out"
    assert main(["design", "--stem", stem, "--out", str(out), "--workers", "1"]) == 2
    assert "--stem must be a plain file-name stem" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_em_job_of_an_hour_is_refused_with_its_estimate(capsys):
    # Regression: 10 trials of 10 s by Euler-Maruyama started a job of about an hour.
    assert main(["simulate", "--integrator", "em", "--trials", "10", "--time", "10",
                 "--json"]) == 2
    out = capsys.readouterr()
    msg = json.loads(out.out)["error"]
    assert "would take about" in msg and "--integrator exact" in msg and "--force" in msg
    assert len(out.err.strip().splitlines()) == 1


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import reprokit.tasks

    monkeypatch.setattr(reprokit.tasks, "CONNECT_TIMEOUT", 1)
    # port 9 (discard) on the loopback: nothing listens, the connection is refused
    code = main(["design", "--n", "15", "--time", "1e-2", "--realizations", "1",
                 "--max-samples", "2", "--rotation", "off", "--scheduler",
                 "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler tcp://127.0.0.1:9 is unreachable" in err
    assert list(tmp_path.iterdir()) == []  # issue 20: the sweep's cache folder was made first


# --- issue 20, item 4: every option and output path checked before any work ----------------

def refused(capsys, argv, match, root: Path) -> str:
    """``main(argv)`` run in ``root`` exits 2 with one line on stderr containing ``match``
    and leaves ``root`` as it was (nothing written); returns the line."""
    before = sorted(root.rglob("*"))
    cwd = os.getcwd()
    os.chdir(root)
    try:
        assert main(argv) == 2, argv
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert match in err, err
    assert sorted(root.rglob("*")) == before, "a refused command wrote files"
    return err


@pytest.fixture
def no_work(monkeypatch):
    """Every command's work, replaced by a failure: a refusal must come before it."""
    import noisekit.report.main_report
    import noisekit.study.reproduce
    import noisekit.study.scenarios
    import noisekit.study.sweep
    from noisekit.report import finite_time_report

    def fail(*args, **kwargs):
        raise AssertionError("the work started before the refusal")

    for module, name in [(noisekit.report.main_report, "run_report"),
                         (noisekit.study.sweep, "run_sweep"),
                         (noisekit.study.reproduce, "reproduce"),
                         (noisekit.study.scenarios, "run_scenarios"),
                         (noisekit.study.scenarios, "fit_scenario_estimators"),
                         (finite_time_report, "write_finite_time_report")]:
        monkeypatch.setattr(module, name, fail)


DESIGN_ARGS = ["--n", "15", "--time", "1e-2", "--realizations", "1", "--max-samples", "2",
               "--workers", "1", "--rotation", "off"]


@pytest.mark.parametrize("argv, taken", [
    # the case: the main job ran for 93 s, then named a temporary file
    (["report"], "design_table.parquet"),
    (["report"], "figures/finite_time.png"),
    (["report"], "README.md"),
    (["design", *DESIGN_ARGS], "design-custom_shortest_time.json"),
    (["design", *DESIGN_ARGS, "--stem", "s"], "figures/s_snr_heatmap.png"),
    (["reproduce"], "navigation-estimator.json"),
    (["reproduce"], "figures/reproduction_pca.png"),
    (["scenarios"], "generalizations_noise.csv"),
    (["finite-time"], "finite_time.csv"),
])
def test_an_output_name_taken_by_a_folder_is_refused_before_the_work(
        tmp_path, capsys, no_work, argv, taken):
    (tmp_path / "out" / taken).mkdir(parents=True)
    err = refused(capsys, [*argv, "--out", "out"], f"--out: 'out/{taken}' exists and is not "
                  "a regular file", tmp_path)
    assert ".partial" not in err and ".tmp" not in err


@pytest.mark.parametrize("argv, taken", [
    (["report"], "figures"), (["report"], ".cache/sweep"), (["report"], ".cache"),
    (["design", *DESIGN_ARGS], ".cache/sweep"), (["finite-time"], "figures"),
])
def test_an_output_folder_taken_by_a_file_is_refused_before_the_work(
        tmp_path, capsys, no_work, argv, taken):
    (tmp_path / "out" / taken).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / "out" / taken).write_text("a file")
    refused(capsys, [*argv, "--out", "out"], f"--out: 'out/{taken}' exists and is not a "
            "folder", tmp_path)


def test_design_without_its_cache_may_have_a_file_where_the_cache_would_be(tmp_path):
    from noisekit.cli import _check_outputs, build_parser

    (tmp_path / ".cache").write_text("a file")
    args = build_parser().parse_args(["design", "--no-cache", "--out", str(tmp_path)])
    _check_outputs(args)  # --no-cache writes no cache: nothing to refuse


def test_report_connects_to_its_scheduler_before_writing_anything(tmp_path, capsys,
                                                                   monkeypatch):
    """Issue 20: ``noisekit report --scheduler tcp://127.0.0.1:1`` wrote 34 files (the
    stages that run before the sweep) before it failed. The stages are replaced by one that
    writes a file, so that a late connection fails the test at once."""
    pytest.importorskip("distributed")
    import noisekit.report.main_report as job
    import reprokit.tasks

    monkeypatch.setattr(reprokit.tasks, "CONNECT_TIMEOUT", 1)

    def stages(out, *args):
        return {"marker": (Path.write_text, (Path(out) / "stage-ran.txt", "x"))}

    monkeypatch.setattr(job, "_stages", stages)
    refused(capsys, ["report", "--out", "out", "--scheduler", "tcp://127.0.0.1:1",
                     "--workers", "1"], "--scheduler tcp://127.0.0.1:1 is unreachable",
            tmp_path)


@pytest.mark.parametrize("argv, match", [
    # the case: "size must lie in [1e-10, 0.01]", a value the user never gave
    (["snr", "--n", "1000000000000"], "--n 1000000000000 with --coverage 0.5 and --radius "
                                      "1e-06 m gives sensors of size s"),
    (["simulate", "--n", "1000000000000"], "use --n <= 628318530"),
    (["finite-time", "--n", "1000000000000"], "--n 1000000000000 with --coverage"),
    (["snr", "--radius", "1e-2", "--coverage", "1", "--n", "1"], "use --n >= 13"),
    (["snr", "--radius", "-1"], "--radius must lie in"),  # was "robot_radius must"
    (["snr", "--shape", "0.01"], "--shape: shape factor g must lie in"),
    (["snr", "--stiffness", "-1"], "--stiffness must lie in"),
    (["snr", "--density", "0"], "--density must lie in"),
    (["snr", "--viscosity", "0"], "--viscosity must lie in"),
    (["snr", "--size", "1e-20"], "--size must lie in"),
    (["simulate", "--integrator", "em", "--dt", "1e-3"], "--dt=0.001 s makes Euler-Maruyama "
                                                         "unstable"),
    (["simulate", "--threads", "100000"], "--threads must be an integer in [1, "),
    (["design", "--n", "2"], "--n must be an integer >= 3"),
    (["design", "--time", "0"], "--time must lie in"),
    (["design", "--coverage", "2"], "--coverage must lie in"),
    (["design", "--size", "1e-20"], "--size must lie in"),
    (["design", "--workers", "0"], "--workers must be an integer >= 1"),
    (["design", "--workers", "2000"], "--workers must be an integer in [1, 1024]"),
    (["design", "--scheduler", "abc"], "--scheduler must be a Dask address"),
    (["report", "--workers", "0"], "--workers must be an integer >= 1"),
    (["report", "--scheduler", "abc"], "--scheduler must be a Dask address"),
])
def test_a_refusal_names_the_option_the_user_gave(tmp_path, capsys, no_work, argv, match):
    refused(capsys, [*argv, "--out", "out"] if argv[0] in ("design", "report") else argv,
            match, tmp_path)
