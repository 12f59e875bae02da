"""The main job's pooled run: its stages and the sweep's designs on one process pool give
what the serial path gives (the stages' results and the sweep table, exactly); its output
paths and scheduler are checked before any work (issue 20)."""

import math
import subprocess
from pathlib import Path

import pandas as pd
import pytest

import noisekit.report.main_report as job
import reprokit.tasks
from noisekit.report.main_report import _run_pooled, report_files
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


#: Files under reports/ that other commands write (the benchmark script, flowdata plot,
#: noisekit reproduce --out), not the main job.
NOT_THE_MAIN_JOB = {"benchmarks.md", "figures/flow_example.png", "figures/flow_sample0.png",
                    "navigation-estimator.json", "paper-reproduction.json"}


def test_the_main_jobs_output_list_is_what_it_wrote_in_reports():
    """The files checked before the main job (issue 20) are the files it writes: every
    tracked file of reports/ but those of other commands, and no other."""
    root = Path(__file__).resolve().parents[2]
    tracked = subprocess.run(["git", "ls-files", "reports"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.split()
    if not tracked:
        pytest.skip("reports/ is not tracked in this checkout")
    written = {str(Path(p).relative_to("reports")) for p in tracked} - NOT_THE_MAIN_JOB
    listed = {str(p.relative_to(root / "reports")) for p in report_files(root / "reports")}
    assert listed == written


def test_run_report_checks_outputs_and_connects_before_any_work(tmp_path, monkeypatch):
    """The API as the command line (issue 20): a folder in place of an output file and an
    unreachable scheduler are refused before a stage runs or a file is written."""
    def stages(out, *args):
        raise AssertionError("a stage started")

    monkeypatch.setattr(job, "_stages", stages)
    (tmp_path / "o" / "information_tracking.json").mkdir(parents=True)
    with pytest.raises(ValueError, match="information_tracking.json' exists and is not a "
                                         "regular file"):
        job.run_report(tmp_path / "o", workers=1, progress=False)
    pytest.importorskip("distributed")
    monkeypatch.setattr(reprokit.tasks, "CONNECT_TIMEOUT", 1)
    with pytest.raises(OSError, match="scheduler tcp://127.0.0.1:9 is unreachable"):
        job.run_report(tmp_path / "p", scheduler="tcp://127.0.0.1:9", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_the_diagnostics_are_opt_in_on_their_own_page(tmp_path):
    """Issue 21 item 6: the ambiguity diagnosis runs only with --diagnostics (its stage
    gets the flag, its page is checked before the work only then) and goes on its own page,
    with the summary's numbers."""
    from noisekit.report.information_report import information_files, write_diagnostics_page

    stages = job._stages(tmp_path, 30, 0, "x")
    assert stages["efficiency"][1] == (30, 0, False)
    assert job._stages(tmp_path, 30, 0, "x", True)["efficiency"][1] == (30, 0, True)
    assert tmp_path / "diagnostics.md" not in report_files(tmp_path)
    assert tmp_path / "diagnostics.md" in report_files(tmp_path, diagnostics=True)
    assert information_files(tmp_path, True)[1] == tmp_path / "diagnostics.md"
    ambiguity = pd.DataFrame({"time": [5e-3], "failing": [7], "tight": [41], "outliers": [9],
                              "data_favoured": [8], "search_failures": [1],
                              "global_ml_failing": [6]})
    page = write_diagnostics_page(ambiguity, tmp_path, command="c", seed=0, version="x",
                                  efficiency=pd.DataFrame({"time": [5e-3]}))  # no oracles
    text = page.read_text()
    assert text.startswith("# Diagnostics") and "at 5 ms 7 of 41 geometries fail" in text
    assert "9 outlier draws 8 fit the wrong mode better and 1 are search failures" in text
