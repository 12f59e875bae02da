"""The ``flowdata`` CLI: options checked before any work or write, one-line errors (exit 2,
``{"error": ...}`` with --json), strict JSON, the --points guard, plot --out."""

import math

import pytest

import flowdata.vessels.straight as V
from flowdata.cli import POINTS_LIMIT, main
from flowdata.datasets.generate import generate
from tests.flowdata._shared import CHEAP, fails, strict_json

SOLVE = ["solve", "--diameter", "6", "--yc", "0", "--u", "1000"]


@pytest.mark.parametrize("option,value", [
    ("--diameter", "1e300"), ("--diameter", "1e-300"), ("--diameter", "nan"),
    ("--diameter", "inf"), ("--diameter", "2.01"), ("--diameter", "2.0001"),
    ("--diameter", "-6"), ("--yc", "1e300"), ("--yc", "nan"), ("--yc", "2.999"),
    ("--yc", "1.995"), ("--u", "1e300"), ("--u", "1e-300"), ("--u", "-inf"), ("--u", "nan"),
    ("--xc", "1e300"), ("--xc", "nan"), ("--points", "1e300"), ("--points", "3"),
    ("--points", "nan"), ("--points", "-5"), ("--points", "4.5"),
])
def test_solve_refuses_extreme_numbers_naming_the_option(capsys, option, value):
    argv = list(SOLVE)
    if option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [option, value]
    fails(capsys, argv, option)


def test_solve_refusals_state_the_range_and_the_gap(capsys):
    err = fails(capsys, ["solve", "--diameter", "6", "--yc", "1.999", "--u", "1"], "--yc")
    assert "gap 0.001 um" in err and "0.01 um" in err
    err = fails(capsys, ["solve", "--diameter", "2.01", "--yc", "0", "--u", "1"],
                 "--diameter")
    assert "[2.02, 1000]" in err
    err = fails(capsys, SOLVE[:-2] + ["--u", "1e300"], "--u")
    assert "1e+06" in err


def test_points_guard_states_memory_and_alternative_and_force_overrides(capsys):
    err = fails(capsys, SOLVE + ["--points", "100000000"], "--points")
    assert f"[4, {POINTS_LIMIT}]" in err and "MB of memory" in err and "--force" in err
    assert "--points 720" in err
    assert main(SOLVE + ["--points", str(POINTS_LIMIT + 1), "--force", "--json"]) == 0
    out = strict_json(capsys.readouterr().out)
    assert len(out["fn"]) == POINTS_LIMIT + 1 and all(map(math.isfinite, out["fn"]))


def test_near_contact_solve_prints_finite_strict_json(capsys):
    """The issue's case (d = 6, y_c = 1.97, gap 0.03 um) printed bare NaN; now it solves."""
    assert main(["solve", "--diameter", "6", "--yc", "1.97", "--u", "1000", "--points", "30",
                 "--json"]) == 0
    out = strict_json(capsys.readouterr().out)
    assert math.isclose(out["gap"], 0.03, rel_tol=1e-9)
    assert 150 < out["vx"] < 300 and out["omega"] > 0 and 5 < out["max_abs_f"] < 100


def test_non_finite_output_is_an_error_never_printed(capsys, monkeypatch):
    import dataclasses

    real = V.solve_vessel

    def nan_solution(*a, **k):  # a solution that slipped through with a NaN
        return dataclasses.replace(real(*a, **k), vx=float("nan"))

    monkeypatch.setattr(V, "solve_vessel", nan_solution)
    err = fails(capsys, SOLVE + ["--points", "8"], "non-finite")
    assert "vx = nan" in err
    monkeypatch.setattr(V, "solve_vessel", lambda *a, **k: (_ for _ in ()).throw(MemoryError()))
    fails(capsys, SOLVE, "out of memory")


def test_generate_checks_every_option_before_writing(capsys, tmp_path):
    for argv, name in ((["--samples", "0"], "--samples"), (["--samples", "1e300"], "--samples"),
                       (["--motion-pairs", "-1"], "--motion-pairs"),
                       (["--workers", "0"], "--workers"), (["--workers", "1000"], "--workers"),
                       (["--seed", "-1"], "--seed"), (["--seed", "nan"], "--seed"),
                       (["--out", str(tmp_path)], "--out"),
                       (["--out", str(tmp_path / "s.csv")], "--out"),
                       (["--out", ""], "--out must be the output .parquet path")):
        fails(capsys, ["generate", "--samples", "2", "--motion-pairs", "0",
                        "--out", str(tmp_path / "d" / "s.parquet")] + argv, name)
    # no default output: the stored set inside the package is never the target by default
    for command in ("generate", "sensitivities"):
        fails(capsys, [command], "--out")
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "s.parquet"
    generate(2, 0, seed=3, workers=1, out=out, resolution=CHEAP, progress=False)
    return out


def test_plot_into_a_directory_reports_the_file_it_wrote(capsys, tiny_set, tmp_path):
    assert main(["plot", "1", "--path", str(tiny_set), "--out", str(tmp_path), "--json"]) == 0
    out = strict_json(capsys.readouterr().out)
    written = tmp_path / "flow_sample1.png"
    assert out["out"] == str(written) and written.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flow_sample1.png"]
    for argv, name in (([str(tmp_path / "f.pdf")], "--out"),
                       ([str(tmp_path / "missing" / "f.png")], "--out")):
        fails(capsys, ["plot", "1", "--path", str(tiny_set), "--out"] + argv, name)
    # named as given (SAMPLE), not as the loader calls it (sample_id)
    fails(capsys, ["plot", "99", "--path", str(tiny_set), "--out", str(tmp_path)],
          "SAMPLE must be an id in")
    fails(capsys, ["plot", "1e300", "--path", str(tiny_set), "--out", str(tmp_path)], "SAMPLE")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flow_sample1.png"]


def test_info_refuses_a_damaged_set_in_one_line(capsys, tiny_set, tmp_path):
    p = tmp_path / "s.parquet"
    p.write_bytes(tiny_set.read_bytes()[:-10])
    p.with_suffix(".json").write_bytes(tiny_set.with_suffix(".json").read_bytes())
    fails(capsys, ["info", "--path", str(p)], "SHA-256")
    assert main(["info", "--path", str(tiny_set), "--json"]) == 0
    assert strict_json(capsys.readouterr().out)["rows"] == 2


def test_usage_errors_are_one_line(capsys):
    fails(capsys, ["solve", "--diameter", "6", "--u", "1"], "--yc")
    fails(capsys, ["frobnicate"], "invalid choice")
