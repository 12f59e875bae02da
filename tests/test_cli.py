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
        (["snr", "--n", "0"], "count"),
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
         "speed_scale must lie in [1e-06, 1000]"),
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


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    # port 9 (discard) on the loopback: nothing listens, the connection is refused
    code = main(["design", "--n", "15", "--time", "1e-2", "--realizations", "1",
                 "--max-samples", "2", "--rotation", "off", "--scheduler",
                 "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unreachable" in err


@pytest.mark.parametrize("argv", [
    ["finite-time"], ["reproduce", "--bootstrap", "0"],
    ["design", "--n", "15", "--time", "1e-2", "--realizations", "1", "--workers", "1"],
    ["scenarios"], ["report", "--workers", "1"],
])
@pytest.mark.parametrize("package", ["noisekit", "flowdata/data", "reprokit"])
def test_out_inside_an_installed_package_is_refused(tmp_path, capsys, monkeypatch, argv,
                                                    package):
    """No noisekit command writes inside the installed packages (flowdata's stored data is
    replaced only by flowdata, on request): refused in one line before any work (a command
    that starts its work fails the test instead of writing)."""
    import flowdata.datasets.store as store
    import noisekit.cli as cli

    def started(args):
        raise AssertionError(f"{args.command} started: --out was not refused first")

    for name in ("cmd_finite_time", "cmd_reproduce", "cmd_design", "cmd_scenarios",
                 "cmd_report"):
        monkeypatch.setattr(cli, name, started)
    root = Path(__file__).resolve().parents[1]
    folder = root / package / "i20-out"
    before = sorted(p.name for p in store.DATA_DIR.iterdir())
    assert main([*argv, "--out", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "inside the installed package" in err[0]
    assert not folder.exists() and sorted(p.name for p in store.DATA_DIR.iterdir()) == before
