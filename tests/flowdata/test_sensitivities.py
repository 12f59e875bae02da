"""Pattern sensitivities (flowdata.datasets.sensitivities): table, loader, pipeline, symmetry.

Tiny runs use two stored samples (ids 800, test, and 1000, motion_t0) at a cheap resolution
(``CHEAP``: 32 robot nodes, coarse walls; about 0.1 s per solve); the checks of the stored
table and of the physics use the production resolution (about 0.5 s per solve).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import flowdata
from flowdata.cli import main
from flowdata.datasets.sensitivities import (
    H_D,
    H_RP,
    MIN_STENCIL_GAP,
    SensitivityError,
    cache_dir,
    compute_sensitivities,
    load_sensitivities,
    pattern_sensitivities,
    step_study,
    write_sensitivities,
)
from tests.flowdata._shared import CHEAP

TINY_IDS = [800, 1000]
KILL_IDS = [801, 802, 803, 804, 1002, 1004]
REPO = Path(__file__).resolve().parents[2]
_KILL_SCRIPT = """
import sys
from flowdata import Resolution
from flowdata.datasets.sensitivities import compute_sensitivities
if __name__ == "__main__":
    res = Resolution(n_robot=32, grading=1.2, h_max_over_d=1.5, n_gl=8, length_over_d=3.0)
    compute_sensitivities(sys.argv[1], 2, sample_ids=[801, 802, 803, 804, 1002, 1004],
                          resolution=res, progress=False)
"""


def _tiny(out, workers):
    return compute_sensitivities(out, workers, sample_ids=TINY_IDS, resolution=CHEAP,
                                 progress=False)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("sens") / "s.parquet"
    return out, _tiny(out, workers=2)


def _copy(out, tmp_path):
    p = tmp_path / "s.parquet"
    shutil.copy(out, p)
    shutil.copy(out.with_suffix(".json"), p.with_suffix(".json"))
    return p


def test_loader_refuses_wrong_version_altered_truncated_and_foreign(tiny, tmp_path):
    out, meta = tiny
    p = _copy(out, tmp_path)
    s = load_sensitivities(p)
    assert s.table["sample_id"].tolist() == TINY_IDS and s.meta["sha256"] == meta["sha256"]
    assert s.derivatives(800)["d_fn_drp"].shape == (720,)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(SensitivityError, match="SHA-256"):
        load_sensitivities(p)
    p.write_bytes(data[:200] + bytes([data[200] ^ 1]) + data[201:])
    with pytest.raises(SensitivityError, match="SHA-256"):
        load_sensitivities(p)
    p.write_bytes(data)
    side = p.with_suffix(".json")
    good = side.read_text()
    m = json.loads(good)
    m["schema_version"] = 2
    side.write_text(json.dumps(m))
    with pytest.raises(SensitivityError, match="schema_version"):
        load_sensitivities(p)
    side.write_text(good)
    # a checksum-consistent table whose geometry is not the stored sample's
    df = pd.read_parquet(p)
    df.loc[0, "d"] += 1e-9
    write_sensitivities(df, {k: m[k] for k in m if k != "schema_version"}, p)
    with pytest.raises(SensitivityError, match="d of sample 800 differs"):
        load_sensitivities(p)


@pytest.mark.parametrize("edit, resigned", [
    (lambda m: m.update(h_rp=2 * m["h_rp"]), "h_rp = 0.00125, the table's h_rp column"),
    (lambda m: m.update(h_d_um=0.1), "h_d_um = 0.1, the table's h_d column"),
    (lambda m: m.update(n_stencil={"stencil_rp=central": 300}), "n_stencil"),
    (lambda m: m.update(splits=["test"]), "splits"),
    (lambda m: m.update(package_version="9.9"), None),
], ids=["h_rp", "h_d", "n_stencil", "splits", "package_version"])
def test_edited_sidecar_settings_are_refused(tiny, tmp_path, edit, resigned):
    """An edited step (the issue's h_rp case) or version is refused by the sidecar's own
    checksum; re-signed by hand, a step, split or stencil count that is not the table's is
    still refused by the settings' check."""
    from reprokit.tables import DATASET, meta_digest

    p = _copy(tiny[0], tmp_path)
    side = p.with_suffix(".json")
    meta = json.loads(side.read_text())
    edit(meta)
    side.write_bytes(DATASET.text(meta))
    with pytest.raises(SensitivityError, match="sidecar fields altered"):
        load_sensitivities(p)
    meta["meta_sha256"] = meta_digest(meta)
    side.write_bytes(DATASET.text(meta))
    if resigned is None:
        load_sensitivities(p)  # a version field is covered by the checksum alone
    else:
        with pytest.raises(SensitivityError, match=resigned):
            load_sensitivities(p)


def test_stored_table_matches_fresh_central_difference():
    s = load_sensitivities()
    assert len(s.table) == 300 and s.meta["complete"]
    assert set(s.table["stencil_rp"]) == {"central"} == set(s.table["stencil_d"])
    for sid in (817, 1042):
        r = s.table.set_index("sample_id").loc[sid]
        d, y, u, h, hd = r["d"], r["y_c"], r["u"], r["h_rp"], r["h_d"]
        sign, rp = np.sign(y), r["relative_position"]
        x_c = float(flowdata.load().samples.loc[sid, "x_c"])

        def f(yc, dd, x_c=x_c, u=u):
            sol = flowdata.solve_vessel(dd, yc, u, x_c)
            return np.stack(sol.traction_at(2 * np.pi * np.arange(720) / 720))

        L = d / 2 - 1
        fresh_rp = (f(sign * (rp + h) * L, d) - f(sign * (rp - h) * L, d)) / (2 * h)
        fresh_d = (f(sign * rp * ((d + hd) / 2 - 1), d + hd)
                   - f(sign * rp * ((d - hd) / 2 - 1), d - hd)) / (2 * hd)
        for fresh, cols in ((fresh_rp, ("d_fn_drp", "d_ft_drp")),
                            (fresh_d, ("d_fn_dd", "d_ft_dd"))):
            stored = np.stack([np.asarray(r[c]) for c in cols])
            assert np.abs(stored - fresh).max() <= 1e-6 * np.abs(fresh).max()


def test_centred_robot_mirror_symmetry():
    """y -> -y at y_c = 0: d f_n/drp odd and d f_t/drp even in phi; d f/dd like f."""
    s = pattern_sensitivities(6.0, 0.0, 1000.0)
    mirror = (-np.arange(720)) % 720  # phi_j -> -phi_j
    for name, parity in (("d_fn_drp", -1), ("d_ft_drp", 1), ("d_fn_dd", 1), ("d_ft_dd", -1)):
        a = s[name]
        assert np.abs(a - parity * a[mirror]).max() <= 1e-8 * np.abs(a).max(), name
        assert np.abs(a).max() > 1e-3  # none of them vanishes
    assert abs(s["d_vy_dd"]) < 1e-8 and abs(s["d_omega_dd"]) < 1e-8
    assert abs(s["d_vy_drp"]) < 1e-8 and s["d_omega_drp"] > 0  # u > 0: turns ccw above


def test_worker_count_invariance_and_resume(tiny, tmp_path):
    out, meta = tiny
    other = tmp_path / "s.parquet"
    m1 = _tiny(other, workers=1)
    assert m1["sha256"] == meta["sha256"] and m1["computed_this_run"] == 2
    cache = cache_dir(other, m1["cache_key"])
    (cache / "sample_01000.json").unlink()
    m2 = _tiny(other, workers=1)
    assert m2["sha256"] == meta["sha256"] and m2["computed_this_run"] == 1
    entry = cache / "sample_00800.json"
    entry.write_bytes(entry.read_bytes()[:-10])
    with pytest.warns(UserWarning, match="truncated"):
        m3 = _tiny(other, workers=1)
    assert m3["sha256"] == meta["sha256"] and m3["computed_this_run"] == 1


@pytest.mark.slow  # a long validation (python3 -m pytest -m slow): 17 s; the stored table's
# fresh central-difference check stays in the default run
def test_step_halving_near_the_wall():
    """Fast version of the README step study at its worst geometries (0.5 um gap): the
    stored step against twice it, relative change (max over angles / max |D|) <= 1e-4,
    and the stored step's Richardson truncation estimate is <= 4e-5."""
    for geometry, param in (((10.0, 0.875), "rp"), ((5.0, 2.0 / 3.0), "d")):
        df = step_study(geometries=(geometry,), h_rp=2 * H_RP, h_d=2 * H_D, levels=2,
                        params=(param,))
        assert len(df) == 1 and df["change_1"].iloc[0] <= 1e-4, df
        assert df["finest_vs_richardson"].iloc[0] <= 4e-5, df


def test_one_sided_stencil_near_the_wall():
    """Below MIN_STENCIL_GAP at rp + h the rp stencil turns backward, and agrees with the
    central difference (cheap resolution, same discretisation)."""
    d, h = 5.0, 0.002
    y = 1.5 - MIN_STENCIL_GAP - 0.002  # gap 0.252 um; rp + h leaves 0.249 um
    one = pattern_sensitivities(d, y, 1000.0, h_rp=h, resolution=CHEAP, which=("rp",))
    assert one["stencil_rp"] == "backward" and one["solves"] == 3
    fm = [np.stack(flowdata.solve_vessel(d, y + s * h * 1.5, 1000.0, resolution=CHEAP)
                   .traction_at(2 * np.pi * np.arange(720) / 720)) for s in (-1, 1)]
    central = (fm[1] - fm[0]) / (2 * h)
    one_sided = np.stack([one["d_fn_drp"], one["d_ft_drp"]])
    assert np.abs(one_sided - central).max() <= 2e-3 * np.abs(central).max()


def test_cli_help_and_option_errors(capsys, tmp_path):
    with pytest.raises(SystemExit):
        main(["sensitivities", "--help"])
    text = capsys.readouterr().out
    for word in ("--out", "--workers", "--json", "default", "um", ".parquet"):
        assert word in text
    assert main(["sensitivities", "--workers", "0", "--out", str(tmp_path / "s.parquet"),
                 "--json"]) == 2
    assert "workers" in json.loads(capsys.readouterr().out)["error"]
    assert main(["sensitivities", "--out", str(tmp_path / "x.csv")]) == 2
    assert ".parquet" in capsys.readouterr().err


def test_cache_key_covers_the_modules_that_compute_an_entry():
    """The key fingerprints every flowdata module the task imports, found from its own
    module (reprokit.fingerprint.import_closure), not from a hand-kept list."""
    from flowdata.datasets.sensitivities import COMPUTE_ROOTS
    from reprokit.fingerprint import import_closure

    found = set(import_closure(COMPUTE_ROOTS, ("flowdata", "reprokit")))
    assert {"flowdata.datasets.sensitivities", "flowdata.vessels.straight", "flowdata.bie.solver",
            "flowdata.bie.geometry", "flowdata.bie.quadrature", "flowdata.bie.stokes",
            "flowdata.datasets.sampling"} <= found


def _pool_workers(pid: int) -> list[int]:
    """Pids of the spawned pool workers among the children of ``pid`` (Linux /proc)."""
    kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    out = []
    for k in kids:
        try:
            cmd = Path(f"/proc/{k}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd and b"resource_tracker" not in cmd:
            out.append(int(k))
    return out


@pytest.mark.slow  # a long validation: python3 -m pytest -m slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_killed_worker_ends_the_run_with_an_error_and_a_rerun_resumes(tmp_path):
    """SIGKILL of one worker mid-run: the run stops with ChildProcessError (it does not hang
    on the lost task), and the rerun gives the bytes of an uninterrupted run."""
    out = tmp_path / "k.parquet"
    proc = subprocess.Popen([sys.executable, "-c", _KILL_SCRIPT, str(out)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(tmp_path.glob(".sensitivities-*/*.json")):
            time.sleep(0.05)
        workers = _pool_workers(proc.pid)
        assert workers and proc.poll() is None
        os.kill(workers[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode != 0 and b"ChildProcessError" in err and b"resume" in err
    done = len(list(tmp_path.glob(".sensitivities-*/*.json")))
    resumed = compute_sensitivities(out, 2, sample_ids=KILL_IDS, resolution=CHEAP,
                                    progress=False)
    assert resumed["computed_this_run"] == len(KILL_IDS) - done < len(KILL_IDS)
    fresh = compute_sensitivities(tmp_path / "fresh" / "k.parquet", 1, sample_ids=KILL_IDS,
                                  resolution=CHEAP, progress=False)
    assert fresh["sha256"] == resumed["sha256"]
