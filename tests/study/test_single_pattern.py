"""One stress pattern through both families (noisekit.study.single_pattern): the Monte
Carlo's noise-free floor path, rotation invariance, the noise's 1/sqrt(t) scaling, refusals.

Statistical checks have false-alarm probability ALPHA = 1e-5 each (tests/_stats.py), with
tolerances from the number of realizations; the noise-free checks compare with the Monte
Carlo run on the stored set (its own readings and fits) and with the solver's geometry.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

import flowdata
from noisekit.estimation.paper.orientation import angle_error
from noisekit.sensor.design import SensorDesign
from noisekit.study import variants
from noisekit.study.montecarlo import monte_carlo
from noisekit.study.sensor_array import SensorArray
from noisekit.study.single_pattern import (
    MIN_ANGLES,
    estimate_pattern,
    pattern_from_arrays,
    read_pattern,
)
from tests._stats import ALPHA

ROOT = Path(__file__).resolve().parents[2]

#: The Monte Carlo's first test geometries, compared one by one.
GEOMETRIES = 4
#: Estimates read off the first window only (a CSV carries no omega: the second window,
#: omega and the snapshot's speed differ from the stored geometry's).
FIRST_WINDOW = ("theta_wall", "theta_motion", "relative_position", "diameter",
                "distance_to_wall")
ALL = (*FIRST_WINDOW, "omega", "speed")


@pytest.fixture(scope="module")
def stored():
    """The stored test split as flowdata gives it (fn, ft on 720 angles, the truth)."""
    t = flowdata.load().table
    return t[t["split"] == "test"].reset_index(drop=True)


def as_json(row) -> str:
    """The stored row as `flowdata solve --json` prints a pattern (phi on the stored grid)."""
    fn, ft = np.asarray(row["fn"]), np.asarray(row["ft"])
    phi = 2 * np.pi * np.arange(fn.size) / fn.size
    return json.dumps({"d": float(row["d"]), "y_c": float(row["y_c"]), "u": float(row["u"]),
                       "radius": 1.0, "vx": float(row["vx"]), "vy": float(row["vy"]),
                       "omega": float(row["omega"]), "phi": phi.tolist(), "fn": fn.tolist(),
                       "ft": ft.tolist()})


def as_csv(row) -> str:
    fn, ft = np.asarray(row["fn"]), np.asarray(row["ft"])
    phi = 2 * np.pi * np.arange(fn.size) / fn.size
    lines = ["angle,normal,tangential"] + [f"{a!r},{n!r},{t!r}" for a, n, t in zip(
        phi.tolist(), fn.tolist(), ft.tolist(), strict=True)]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def floor(flow):
    """The Monte Carlo's noise-free floor path on the first test geometries: the reference
    design, frozen robot, noise-free readings (what the sweep's *_floor columns come from)."""
    array = SensorArray(SensorDesign.reference(), 5e-3, rotation=False, noise=False)
    r = monte_carlo(flow, array, realizations=1, max_samples=GEOMETRIES,
                    variants=("snapshot", "efficient"))
    return {name: g.reset_index(drop=True) for name, g in r.estimates.groupby("variant")}


@pytest.mark.parametrize("k", range(GEOMETRIES))
def test_noise_free_json_and_csv_give_the_monte_carlos_floor(flow, stored, floor, k):
    row = stored.iloc[k]
    psi = float(row["psi"])
    from_json = estimate_pattern(flow, read_pattern(as_json(row)), orientation=psi)
    from_csv = estimate_pattern(flow, read_pattern(as_csv(row)), orientation=psi)
    assert from_json.realizations == 1 and not from_json.noise
    assert set(from_json.families) == {"snapshot", "efficient"}
    for name, mc in floor.items():
        assert mc["sample_id"][k] == row["sample_id"]
        ours, csv = from_json.families[name], from_csv.families[name]
        for key in ALL:
            want = mc[key][k]
            if key.startswith("theta"):
                assert abs(angle_error(ours[key][0], want)) < 1e-9, (name, key)
            else:
                assert ours[key][0] == pytest.approx(want, rel=1e-9, abs=1e-12), (name, key)
        for key in FIRST_WINDOW:  # the CSV: the same pattern, no omega
            assert csv[key][0] == pytest.approx(ours[key][0], rel=1e-12, abs=1e-12), key
        assert bool(ours["flagged"][0]) == bool(mc["flagged"][k])
    # the errors against the solver's own geometry: the efficient family recovers a stored
    # geometry (the design table's floor: rp RMS 0.0012, diameter RMS 0.066 um over 200)
    e = from_json.families["efficient"]
    assert abs(e["rp_error"][0]) < 0.05
    assert abs(e["diameter_error"][0]) < 0.5
    assert e["wall_direction_error_deg"][0] < 1e-6  # the floor's 0.0 deg
    rec = from_json.family_record("efficient")
    assert rec["intervals"] is None and rec["flagged_fraction"] in (0.0, 1.0)
    t = from_json.pattern.record()["truth"]
    assert t["relative_position"] == pytest.approx(row["relative_position"], rel=1e-12)
    assert t["distance_to_wall"] == pytest.approx(row["distance_to_wall"], rel=1e-12)


def test_turning_the_robot_turns_the_directions(flow, stored):
    """The robot's orientation psi + 0.7 rad moves each direction (theta = phi - psi) by
    -0.7 rad, noise-free: the floor of the direction error is 0.0 deg at n = 30 (the mirror
    symmetry of the pattern puts the maximum of |f_t| on its axis), so to round-off."""
    row = stored.iloc[7]
    pattern = read_pattern(as_json(row))
    a = estimate_pattern(flow, pattern, orientation=0.3)
    b = estimate_pattern(flow, pattern, orientation=1.0)
    for name in a.families:
        for key in ("theta_wall", "theta_motion"):
            shift = angle_error(a.families[name][key][0], b.families[name][key][0])
            assert abs(shift - 0.7) < 1e-9, (name, key, shift)
    # a CSV's grid starting elsewhere is the same pattern (phi_0 turned back)
    fn, ft = np.asarray(row["fn"]), np.asarray(row["ft"])
    phi = 2 * np.pi * np.arange(fn.size) / fn.size
    rolled = pattern_from_arrays(phi[5:].tolist() + (phi[:5] + 2 * np.pi).tolist(),
                                 np.roll(fn, -5), np.roll(ft, -5))
    c = estimate_pattern(flow, rolled, orientation=0.3)
    for name in a.families:
        assert abs(angle_error(c.families[name]["theta_wall"][0],
                               a.families[name]["theta_wall"][0])) < 1e-9


def design_table_median(variant: str, time: float) -> float:
    """The design table's median wall-direction error (deg) over the 200 test geometries at
    the reference design, frozen robot (reports/design_table.parquet)."""
    import pandas as pd

    t = pd.read_parquet(ROOT / "reports" / "design_table.parquet")
    sel = t[(t["n"] == 30) & (t["coverage"] == 0.5) & (t["shape"] == 8.0)
            & (t["speed_scale"] == 1.0) & ~t["rotation"].astype(bool)
            & np.isclose(t["time"], time) & (t["variant"] == variant)]
    assert len(sel) == 1
    return float(sel["wall_direction_median_error_deg"].iloc[0])


#: Per family, two averaging times ten times apart over which no realization of the chosen
#: geometry jumps to another lobe (checked: every error below 10 deg): the efficient family
#: from 50 ms, the paper's from 0.5 s (at 50 ms its maximum of |f_t| still jumps by 70 to
#: 90 deg in a few of 200 realizations).
LINEAR_TIMES = {"efficient": (5e-2, 5e-1), "snapshot": (5e-1, 5.0)}


def test_the_direction_error_spread_scales_with_the_reading_noise(flow, stored):
    """R = 200 realizations at the reference design of one stored geometry (rp near 0.7).

    At 5 ms the errors are far from Gaussian (wrong-side outliers: the design table's 14 %
    for the efficient family): the 95 % interval of this geometry's error contains the
    table's median over the 200 geometries (6.0 deg; its own median differs). Where the
    error is linear in the noise (``LINEAR_TIMES``, independent seeds) its variance scales
    as the readings' noise variance, about 1/t: two-sided F test at ALPHA on the ratio of
    the two sample variances (R - 1 degrees of freedom each)."""
    R = 200
    row = stored.iloc[int(np.argmin(np.abs(stored["relative_position"] - 0.7)))]
    pattern = read_pattern(as_json(row))
    psi = float(row["psi"])
    times = sorted({5e-3, *LINEAR_TIMES["efficient"], *LINEAR_TIMES["snapshot"]})
    runs = {t: estimate_pattern(flow, pattern, time=t, realizations=R, seed=seed,
                                orientation=psi) for seed, t in enumerate(times, start=1)}
    rec = runs[5e-3].family_record("efficient")
    low, high = rec["error_intervals"]["wall_direction_error_deg"]
    assert low < design_table_median("efficient", 5e-3) < high
    assert low <= rec["errors"]["wall_direction_error_deg"] <= high
    lo, hi = scipy.stats.f.ppf([ALPHA / 2, 1 - ALPHA / 2], R - 1, R - 1)
    for name, (short, long) in LINEAR_TIMES.items():
        sd = {t: runs[t].array.noise_sd()[1] for t in (short, long)}
        assert sd[short] / sd[long] == pytest.approx(np.sqrt(10), rel=1e-3)  # t >> relaxation
        var = {}
        for t in (short, long):
            c = runs[t].families[name]
            assert np.all(c["wall_direction_error_deg"] < 10.0)  # the linear regime
            var[t] = np.var(angle_error(c["theta_wall"], c["theta_wall_true"]), ddof=1)
        ratio = (var[short] / var[long]) / (sd[short] / sd[long]) ** 2
        assert lo < ratio < hi, (name, ratio, lo, hi)
        medians = [runs[t].family_record(name)["errors"]["wall_direction_error_deg"]
                   for t in times]
        assert all(a > b for a, b in zip(medians[:-1], medians[1:], strict=True)), (name, medians)


def test_angle_statistics_are_circular(flow, stored):
    """Directions near 0 rad: the median and interval come from the wrapped differences,
    not from values on both sides of 2 pi (whose plain median lies between the two
    groups, near pi)."""
    row = stored.iloc[int(np.argmin(np.abs(stored["relative_position"] - 0.7)))]
    truth_wall = np.mod(np.sign(row["y_c"]) * np.pi / 2, 2 * np.pi)
    r = estimate_pattern(flow, read_pattern(as_json(row)), time=5e-2, realizations=100,
                         orientation=float(truth_wall))  # the wall straight ahead: theta 0
    c = r.families["efficient"]["theta_wall"]
    assert np.any(c < 0.1) and np.any(c > 2 * np.pi - 0.1)  # both sides of 0
    rec = r.family_record("efficient")
    centre = rec["estimates"]["theta_wall"]
    assert abs(angle_error(centre, 0.0)) < 0.01
    low, high = rec["intervals"]["theta_wall"]
    assert abs(angle_error(low, 0.0)) < 0.1 and abs(angle_error(high, 0.0)) < 0.1
    assert angle_error(low, centre) < 0.0 < angle_error(high, centre)


def test_the_flags_come_from_the_variants_protocol(flow, stored, monkeypatch):
    """A family's flagged_fraction is the mean of what its variant's ``estimate`` flags (so
    a new plausibility rule there is reported with no change here)."""
    class Flagging(variants.Efficient):
        def estimate(self, est, draws):
            e, _ = super().estimate(est, draws)
            return e, np.arange(draws.rows) % 4 == 0  # one realization in four

    monkeypatch.setitem(variants.VARIANT_TYPES, "efficient", Flagging())
    r = estimate_pattern(flow, read_pattern(as_json(stored.iloc[1])), time=5e-3,
                         realizations=40)
    assert r.family_record("efficient")["flagged_fraction"] == 0.25


def test_rotation_adds_the_rotation_aware_family(flow, stored):
    row = stored.iloc[2]
    r = estimate_pattern(flow, read_pattern(as_json(row)), time=2e-2, realizations=5,
                         rotation=True)
    assert list(r.families) == ["snapshot", "rotation-aware", "efficient"]
    # scored at the end of the window: psi + omega t
    want = np.mod(np.sign(row["y_c"]) * np.pi / 2 - row["omega"] * 2e-2, 2 * np.pi)
    assert r.families["efficient"]["theta_wall_true"][0] == pytest.approx(want, abs=1e-12)


def row_arrays(stored, k=0):
    row = stored.iloc[k]
    fn, ft = np.asarray(row["fn"]), np.asarray(row["ft"])
    return 2 * np.pi * np.arange(fn.size) / fn.size, fn, ft


@pytest.mark.parametrize("case, match", [
    ("empty", "the pattern is empty"),
    ("blank", "the pattern is empty"),
    ("not json", "not valid JSON"),
    ("nonuniform", "the angles must be uniformly spaced"),
    ("degrees", "are they in degrees"),
    ("closed", "repeats the first one turn later"),
    ("nan", "1 tangential stress value(s) are not finite"),
    ("few", f"at least {MIN_ANGLES} uniformly spaced angles"),
    ("lengths", "differ in length"),
    ("csv columns", "the CSV lacks the column(s) tangential"),
    ("csv text", "column normal holds a value that is not a number"),
    ("partial truth", "but not vx, vy, omega"),
    ("error report", "an error report, not a pattern"),
    ("radius", "radius 2.0 um"),
    ("through the wall", "through the wall"),
])
def test_a_bad_pattern_is_refused_naming_the_input(stored, case, match):
    phi, fn, ft = row_arrays(stored)
    base = {"phi": phi.tolist(), "fn": fn.tolist(), "ft": ft.tolist()}
    text = {
        "empty": "", "blank": "  \n",
        "not json": "{phi: 1}",
        "nonuniform": json.dumps({**base, "phi": (phi + 1e-3 * np.sin(phi)).tolist()}),
        "degrees": json.dumps({**base, "phi": np.degrees(phi).tolist()}),
        "closed": json.dumps({"phi": np.append(phi, 2 * np.pi).tolist(),
                              "fn": np.append(fn, fn[0]).tolist(),
                              "ft": np.append(ft, ft[0]).tolist()}),
        "nan": json.dumps({**base, "ft": np.where(np.arange(ft.size) == 9, np.nan,
                                                  ft).tolist()}),
        "few": json.dumps({"phi": phi[::4].tolist(), "fn": fn[::4].tolist(),
                           "ft": ft[::4].tolist()}),
        "lengths": json.dumps({**base, "fn": fn[:-1].tolist()}),
        "csv columns": "angle,normal\n0,1\n",
        "csv text": "angle,normal,tangential\n0,abc,1\n",
        "partial truth": json.dumps({**base, "d": 8.0, "y_c": 1.0}),
        "error report": json.dumps({"error": "flowdata solve: error: --yc too large"}),
        "radius": json.dumps({**base, "radius": 2.0}),
        "through the wall": json.dumps({**base, "d": 6.0, "y_c": 2.5, "vx": 1.0, "vy": 0.0,
                                        "omega": 0.0}),
    }[case]
    with pytest.raises(ValueError, match="^my input: ") as info:
        read_pattern(text, source="my input")
    assert match in str(info.value)


def test_noise_options_without_a_time_are_refused(flow, stored):
    pattern = read_pattern(as_json(stored.iloc[0]))
    with pytest.raises(ValueError, match="realizations are noise draws"):
        estimate_pattern(flow, pattern, realizations=10)
    with pytest.raises(ValueError, match="rotation models the turn"):
        estimate_pattern(flow, pattern, rotation=True)
    with pytest.raises(ValueError, match="orientation must be a finite number"):
        estimate_pattern(flow, pattern, orientation=float("nan"))
