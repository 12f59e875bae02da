"""The straight-vessel estimators on scenario records (noisekit.study.scenarios).

Records are built here in flowdata's stored scenario format from fresh solves
(``flowdata.vessels.scene.solve_scene``), so every check is independent of the stored scenario data:

* a circle in a straight vessel at a stored test geometry reproduces the reproduction's
  noise-free estimates (a second path: a new solve, the 720-angle polar pattern, the
  scenario code; against the stored set's modes and the reproduction's readings);
* the generalised radius is 1 for a circle and, for an ellipse, the centre-to-surface
  distance along the estimated wall direction, both by the analytic formula and by root
  finding on the solver's own curve (``flowdata.bie.shapes.contact_distance``);
* the magnitude plausibility ratio scales exactly with the pattern (Stokes linearity: the
  estimates are scale-free), so a pattern 40x too weak is flagged;
* linear extrapolation of the stresses at 2x and 0.5x actuation to zero recovers the passive
  solve to solver precision when the robot does not move;
* the noise-amplification formula against a Monte Carlo of the extrapolation.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from noisekit.estimation.paper.orientation import angle_error
from noisekit.sensor.design import SensorDesign
from noisekit.study import scenarios as sc
from noisekit.study.sensor_array import SensorArray
from tests._stats import ALPHA, assert_variance

PHI = 2.0 * np.pi * np.arange(720) / 720
DT = 0.005
ELLIPSE = sc.PAPER_ELLIPSE_AXES


def polar_pattern(sol, i: int, shape: str, angle: float, axes=ELLIPSE):
    """(fn, ft) of body i at the 720 polar angles: for an ellipse by its exact polar
    parameter t = atan2(a sin(phi - angle), b cos(phi - angle)) and trigonometric
    interpolation of the node values; for a circle the solver's own ``pattern``."""
    if shape != "ellipse":
        return sol.pattern(i, PHI)
    from flowdata.bie.quadrature import trig_interpolate

    a, b = axes
    loc = PHI - angle
    t = np.mod(np.arctan2(a * np.sin(loc), b * np.cos(loc)), 2.0 * np.pi)
    v = trig_interpolate(np.column_stack([sol.fn[i], sol.ft[i]]), t)
    return v[:, 0], v[:, 1]


def scene_rows(sol, scenario, case, state, time, angles, shapes, actuation=0.0):
    """Rows of the stored scenario format for every body of a straight-vessel solve."""
    from flowdata.bie.shapes import contact_distance

    d, u = sol.vessel.d, sol.vessel.u
    rows = []
    for i, body in enumerate(sol.bodies):
        fn, ft = polar_pattern(sol, i, shapes[i], angles[i])
        vx, vy, om = sol.motion[i]
        xc, yc = body.center
        wall = math.copysign(0.5 * math.pi, yc)
        rows.append(dict(
            scenario=scenario, case=case, state=state, time=time, body=i, role="robot",
            shape=shapes[i], free=True, x_c=xc, y_c=yc, angle=angles[i], vx=vx, vy=vy,
            omega=om, actuation=actuation, u=u, d=d, wall_direction=wall,
            wall_distance=0.5 * d - abs(yc), local_diameter=d,
            contact_radius=contact_distance(body, wall), force_residual=0.0,
            torque_residual=0.0, spectral_tail=0.0, fn=np.asarray(fn), ft=np.asarray(ft)))
    return rows


def pair_rows(sol, scenario, case, angle, shape="circle"):
    """The two states of a static scenario: the same solve at t = -5 ms (orientation turned
    back by omega dt) and t = 0 (in a straight vessel the circle's vessel-frame pattern is
    steady, so one solve serves both)."""
    om = sol.motion[0][2]
    return (scene_rows(sol, scenario, case, 0, -DT, [angle - om * DT], [shape])
            + scene_rows(sol, scenario, case, 1, 0.0, [angle], [shape]))


@pytest.fixture(scope="module")
def est(flow):
    return sc.fit_scenario_estimators(flow)


@pytest.fixture(scope="module")
def circle_case(flow):
    """A stored test geometry solved again as a one-circle scene."""
    from flowdata.bie.geometry import circle_body
    from flowdata.vessels.scene import StraightVessel, solve_scene

    s = flow.split("test").iloc[3]
    sol = solve_scene([circle_body((0.0, s["y_c"]), 1.0, 128)], StraightVessel(s["d"], s["u"]))
    return s, sol


def test_circle_reproduces_the_stored_set_estimates(flow, est, circle_case):
    s, sol = circle_case
    df = pd.DataFrame(pair_rows(sol, "t", "circle", s["psi"]))
    e = sc.estimate_scenario(df, {}, est)
    assert np.isnan(e["paper_omega"].iloc[0])  # the t = -5 ms state has no partner
    r = e.iloc[1]
    sid = [s["sample_id"]]
    f1 = flow.stresses(sid, 30, [s["psi"]])
    f0 = flow.stresses(sid, 30, [s["psi"] - s["omega"] * DT])
    ref = est.paper.estimate(f1)
    ref_pair = est.paper.estimate(f0, f1, DT)
    for key in ("theta_wall", "theta_motion"):
        assert abs(angle_error(r[f"paper_{key}"], ref[key][0])) < 1e-9
    for key in ("relative_position", "diameter", "distance_to_wall"):
        assert r[f"paper_{key}"] == pytest.approx(ref[key][0], rel=1e-9)
    for key in ("omega", "speed"):
        assert r[f"paper_{key}"] == pytest.approx(ref_pair[key][0], rel=1e-9)
    # the truth of the record is the stored sample's
    assert r["relative_position_true"] == pytest.approx(s["relative_position"], rel=1e-12)
    assert r["omega_true"] == pytest.approx(s["omega"], rel=1e-9)
    assert r["paper_radius"] == 1.0 and r["efficient_radius"] == 1.0
    # in a straight vessel -d theta_wall / dt over the 5 ms is the turn rate itself
    assert r["wall_rate_5ms_true"] == pytest.approx(r["omega_true"], rel=1e-12)
    assert not (r["pc_flag"] or r["paper_magnitude_flag"] or r["correlation_flag"])
    # the efficient family on the same noise-free readings
    eff = est.efficient.estimate(f1)
    assert r["efficient_diameter"] == pytest.approx(eff["diameter"][0], rel=1e-9)


def test_magnitude_ratio_scales_with_the_pattern(est, circle_case):
    """Estimates use scale-free features, so scaling the pattern by 1/40 (the paper's robot 3)
    scales the measured/predicted magnitude ratio by exactly 1/40, and the test flags it."""
    s, sol = circle_case
    df = pd.DataFrame(pair_rows(sol, "t", "circle", s["psi"]))
    weak = df.copy()
    weak["fn"] = [v / 40.0 for v in df["fn"]]
    weak["ft"] = [v / 40.0 for v in df["ft"]]
    a = sc.estimate_scenario(df, {}, est).iloc[1]
    b = sc.estimate_scenario(weak, {}, est).iloc[1]
    assert b["paper_speed"] == pytest.approx(a["paper_speed"], rel=1e-9)
    assert b["paper_magnitude_ratio"] == pytest.approx(a["paper_magnitude_ratio"] / 40.0,
                                                       rel=1e-9)
    assert not a["paper_magnitude_flag"] and b["paper_magnitude_flag"]


def test_ellipse_radius_is_the_contact_distance():
    from flowdata.bie.shapes import contact_distance, ellipse_body

    a, b = ELLIPSE
    assert sc.ellipse_radius(0.0, a, b) == pytest.approx(a)
    assert sc.ellipse_radius(0.5 * np.pi, a, b) == pytest.approx(b)
    assert sc.ellipse_radius(0.3, 1.0, 1.0) == pytest.approx(1.0)
    assert sc.ellipse_support(0.0, a, b) == pytest.approx(a)
    body = ellipse_body((0.4, -0.2), a, b, 0.8, 128)
    for theta in np.linspace(0.0, 2.0 * np.pi, 7, endpoint=False):
        assert sc.ellipse_radius(theta, a, b) == pytest.approx(
            contact_distance(body, 0.8 + theta), rel=1e-10)


def test_ellipse_record_uses_its_contact_distance(est):
    """A solved ellipse: the radius in its relative-position formula is the centre-to-surface
    distance along its *estimated* wall direction (root finding on the curve), and the
    record's own truth is consistent with it at the true direction."""
    from flowdata.bie.shapes import contact_distance, ellipse_body
    from flowdata.vessels.scene import StraightVessel, solve_scene

    a, b = ELLIPSE
    angle = math.radians(45.0)
    body = ellipse_body((0.0, 1.5), a, b, angle, 128)
    sol = solve_scene([body], StraightVessel(8.0, 1000.0))
    df = pd.DataFrame(pair_rows(sol, "ellipse", "ellipse_45", angle, shape="ellipse"))
    e = sc.estimate_scenario(df, {"choices": {"a": a, "b": b}}, est)
    for _, r in e[e["time"] == 0.0].iterrows():  # the solved state
        for fam in ("paper", "efficient"):
            theta = r[f"{fam}_theta_wall"]
            assert r[f"{fam}_radius"] == pytest.approx(
                contact_distance(body, r["angle"] + theta), rel=1e-9)
            rp, d = r[f"{fam}_relative_position"], r[f"{fam}_diameter"]
            assert r[f"{fam}_distance_to_wall"] == pytest.approx(
                d / 2 - rp * (d / 2 - r[f"{fam}_radius"]), rel=1e-12)
        assert r["contact_radius"] == pytest.approx(
            sc.ellipse_radius(r["wall_direction"] - r["angle"], a, b), rel=1e-9)
    assert sc.body_axes({})[:2] == ELLIPSE
    assert sc.body_axes({"choices": {"a": 2.0, "b": 0.5}})[:2] == (2.0, 0.5)


def test_time_interpolated_pairs_in_a_straight_vessel(est, circle_case):
    """A trajectory whose states (0.3 ms apart) miss t - 5 ms: readings interpolated in time;
    in a straight vessel the estimate must still be the turn rate, and -d theta_wall / dt
    (central differences) equals omega."""
    s, sol = circle_case
    om = sol.motion[0][2]
    times = np.arange(0.0, 0.012, 0.0003)
    rows = []
    for i, t in enumerate(times):
        rows += scene_rows(sol, "curved", "curved", i, float(t), [s["psi"] + om * t], ["circle"])
    e = sc.estimate_scenario(pd.DataFrame(rows), {}, est)
    ok = e[np.isfinite(e["paper_omega"])]
    assert len(ok) == np.sum(times >= DT - 1e-12)
    # linear interpolation of readings across a turn of om * 0.3 ms: error O((k om h)^2)
    assert np.allclose(ok["paper_omega"], om, rtol=2e-3)
    assert np.allclose(e["wall_rate_true"], om, rtol=1e-9)


def test_extrapolation_without_drift_recovers_the_passive_stresses(est):
    from flowdata.bie.geometry import circle_body
    from flowdata.vessels.scene import StraightVessel, solve_scene

    vessel = StraightVessel(8.0, 1000.0)
    rows = []
    for case, act in (("passive", 0.0), ("half", 150.0), ("double", 600.0)):
        body = circle_body((0.0, 1.0), 1.0, 128, slip=lambda p, a=act: a * np.sin(p - 0.4))
        rows += scene_rows(solve_scene([body], vessel), "locomotion", case, 0, 0.0, [0.4],
                           ["circle"], actuation=act)
        rows[-1]["body"] = 0
    out = sc.locomotion_analysis(pd.DataFrame(rows), est)
    (rec,) = out["static"]
    assert rec["a1_vs_passive_rel"] > 0.05  # the actuation changes the pattern
    assert rec["rel_error"] < 1e-10
    assert out["amplification"]["per_window"] == pytest.approx(math.sqrt(17.0) / 3.0)


def test_noise_amplification_against_monte_carlo():
    """f0 = w1 f(a1) + w2 f(a2) with independent readings of sd sigma: the Monte Carlo
    variance of f0 passes the chi-square test (false-alarm probability ALPHA) against
    (w1^2 + w2^2) sigma^2; and a passive window of 2T has sd sigma(T) / sqrt(2)."""
    design = SensorDesign.from_coverage(30, 0.5, 1e-6)
    array = SensorArray(design, 5e-3)
    sd = array.noise_sd()[0]
    amp = sc.noise_amplification(1200.0, 300.0)
    w1, w2 = amp["w1"], amp["w2"]
    assert w1 + w2 == pytest.approx(1.0) and w1 * 1200.0 + w2 * 300.0 == pytest.approx(0.0)
    rng = np.random.default_rng(20261215)
    f1, f2 = 1.7, -0.4  # Pa, any means
    n = 200_000
    x = w1 * (f1 + sd * rng.standard_normal(n)) + w2 * (f2 + sd * rng.standard_normal(n))
    assert_variance(x, (amp["per_window"] * sd) ** 2, alpha=ALPHA)
    two = SensorArray(design, 1e-2).noise_sd()[0]
    assert two == pytest.approx(sd / math.sqrt(2.0), rel=1e-4)
    assert amp["vs_passive_same_total_time"] == pytest.approx(math.sqrt(34.0) / 3.0)


def test_extrapolation_weights_refuse_equal_actuations():
    with pytest.raises(ValueError, match="differ"):
        sc.extrapolation_weights(1.0, 1.0)


def test_noise_spread_is_reproducible_and_centred(est, circle_case):
    s, sol = circle_case
    df = pd.DataFrame(pair_rows(sol, "t", "circle", s["psi"]))
    e = sc.estimate_scenario(df, {}, est)
    a = sc.noise_spread(e, df, est, realizations=8, seed=3)
    b = sc.noise_spread(e, df, est, realizations=8, seed=3)
    pd.testing.assert_frame_equal(a, b)
    assert set(a["averaging_time_s"]) == set(sc.NOISE_TIMES)
    assert set(a["family"]) == {"paper", "efficient"}
    assert np.all(a["q05"] <= a["median"]) and np.all(a["median"] <= a["q95"])


def test_missing_scenarios_are_reported_not_raised(tmp_path, est):
    res = sc.run_scenarios(tmp_path, est, noise=False)
    assert set(res) == set(sc.SCENARIOS)
    assert all(r.missing and f"is not stored in {tmp_path}" in r.missing for r in res.values())
