"""Noisy sensing end to end: the sensor array on a turning robot and the Monte Carlo.

Statistical checks have false-alarm probability ALPHA = 1e-5 each (tests/_stats.py), with
tolerances from the sample size; deterministic checks compare with an independent method.
"""


import numpy as np
import pytest
import scipy.stats

from noisekit.sensor.design import SensorDesign
from noisekit.sensor.exact import mean_response
from noisekit.sensor.forward import evaluate_modes
from noisekit.sensor.snr import snr_from_residuals
from noisekit.sensor.stress_history import stress_history
from noisekit.study.montecarlo import analytic_snr, monte_carlo
from noisekit.study.reproduce import reproduce
from noisekit.study.sensor_array import SensorArray
from tests._stats import ALPHA

PAPER_DESIGN = SensorDesign.from_coverage(30, 0.5, 1e-6)


def _one(flow, k=0):
    s = flow.split("test").iloc[[k]]
    return flow.modes[flow.rows(s.index)], s["psi"].to_numpy(), s["omega"].to_numpy()


def test_rotating_mean_matches_propagated_history(flow):
    """Closed-form susceptibility x window average vs the exact propagator driven by the
    swept stress as a fine piecewise-linear history (an independent method). The robot's
    turn is boosted to 0.4 rad in 20 us so that both the sweep and the lag matter."""
    modes, psi, _ = _one(flow)
    t, omega = 2e-5, np.array([2e4])
    arr = SensorArray(PAPER_DESIGN, t)
    closed = arr.mean_readings(modes, psi, omega)[0]  # (2, n)
    knots = np.linspace(0.0, t, 4097)
    hist = evaluate_modes(modes[:, None], psi[:, None] + omega[:, None] * knots, arr.n)[0]
    for s, axis in enumerate(("normal", "tangential")):
        osc = PAPER_DESIGN.oscillator(axis)
        h = stress_history(hist[:, s, :].T, t, knots)  # (n, Q)
        prop = osc.calibration * mean_response(osc, h, "equilibrium") / t
        # Piecewise-linear error <= (omega h)^2 k^2 / 8 |c_k|: < 1e-7 Pa here. The propagator
        # starts from the static deflection, the closed form from the periodic steady state;
        # the start-up transient differs by (4 nu / gamma) (gamma / omega^2) / t ~ 2e-5 k of
        # mode k. Tolerance 1e-4 of the pattern; the lag itself (4 nu / gamma ~ 2e-3 k) is
        # 10x larger, so the check resolves the susceptibility.
        scale = np.abs(closed).max()
        np.testing.assert_allclose(prop, closed[s], atol=1e-4 * scale)
    no_lag = flow_window_average(modes, psi, omega, t, arr.n)
    assert np.abs(no_lag - closed).max() > 1e-3 * scale


def flow_window_average(modes, psi, omega, t, n):
    """The ideal sensor (chi = 1): the pattern averaged over the window, no lag."""
    from noisekit.study.patterns import sensor_stresses

    return sensor_stresses(modes, psi, n, omega=omega, time=t)[0]


def test_no_rotation_is_the_snapshot_and_turning_is_the_window_average(flow):
    modes, psi, omega = _one(flow, 3)
    snap = SensorArray(PAPER_DESIGN, 5e-3, rotation=False).mean_readings(modes, psi, omega)
    np.testing.assert_allclose(snap, flow.stresses(flow.split("test").index[[3]], 30),
                               atol=1e-13)
    turn = SensorArray(PAPER_DESIGN, 5e-3).mean_readings(modes, psi, omega)
    ideal = flow.stresses(flow.split("test").index[[3]], 30, omega=omega, time=5e-3)
    # chi(nu) - 1 ~ i gamma nu / omega^2: a lag of 4/gamma = 0.1 us, i.e. < 1e-3 of the pattern
    np.testing.assert_allclose(turn, ideal, atol=1e-3 * np.abs(ideal).max())


@pytest.mark.slow  # a long validation (python3 -m pytest -m slow): 20 s; the sensor-level EM checks
# (tests/test_cli.py, tests/sensor/test_readings.py) stay in the default run
def test_em_and_exact_readings_have_the_same_distribution(flow):
    """Same design, same boosted turn, 20 us windows: per-axis means (chi-square of 60
    z-scores) and the pooled variance (chi-square) agree with the exact path."""
    modes, psi, _ = _one(flow, 1)
    omega = np.array([2e4])
    r = 150
    em = SensorArray(PAPER_DESIGN, 2e-5, integrator="em")
    f_em, _ = em.readings(modes, psi, omega, r, 11)
    ex = SensorArray(PAPER_DESIGN, 2e-5)
    mean = ex.mean_readings(modes, psi, omega)[0]  # (2, n)
    sd = ex.noise_sd()[:, None]
    z = (f_em[0].mean(axis=0) - mean) / (sd / np.sqrt(r))
    stat = float(np.sum(z**2))
    assert stat < scipy.stats.chi2.isf(ALPHA, z.size), f"chi2 of mean z-scores {stat:.1f}"
    resid = (f_em[0] - mean) / sd  # known mean: chi-square with r * 60 dof
    dof = resid.size
    lo, hi = scipy.stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], dof)
    # EM's 1 % stationary-variance bias (default dt) enters the 20 us average only through
    # its O(tau/t) boundary terms (the zero-frequency gain of the EM recursion is exact).
    # The band here is +-6.6 % (4.4 SE of 9000 values); larger runs measured a variance
    # ratio of 0.989 +- 0.006 (R = 1000) and 1.001, 0.987 +- 0.007 (R = 600, two seeds).
    assert lo < float(np.sum(resid**2)) < hi


def test_overlapping_windows_share_their_noise(flow):
    """Windows of 20 ms, 5 ms apart: white-noise limit correlation rho = 1 - 5/20 = 0.75.
    Fisher's z of the sample correlation has SE 1/sqrt(N - 3)."""
    modes, psi, omega = _one(flow, 2)
    arr = SensorArray(PAPER_DESIGN, 2e-2)
    assert arr.window_correlation == pytest.approx(0.75)
    f0, f1 = arr.readings(modes, psi, omega, 4000, 8)
    m0 = arr.mean_readings(modes, psi, omega)
    m1 = arr.mean_readings(modes, psi + omega * arr.window_interval, omega)
    x, y = (f0 - m0[:, None]).ravel(), (f1 - m1[:, None]).ravel()
    r = np.corrcoef(x, y)[0, 1]
    z = (np.arctanh(r) - np.arctanh(0.75)) * np.sqrt(x.size - 3)
    assert abs(z) < scipy.stats.norm.isf(ALPHA / 2)
    with pytest.raises(ValueError, match="interval >= time"):
        SensorArray(PAPER_DESIGN, 2e-2, integrator="em")


def test_monte_carlo_snr_agrees_with_analytic_where_equilibrium_holds(flow):
    arr = SensorArray(PAPER_DESIGN, 5e-3, rotation=False)
    modes, psi, omega = (flow.modes[flow.rows(flow.split("test").index[:50])],
                         flow.split("test")["psi"].to_numpy()[:50],
                         flow.split("test")["omega"].to_numpy()[:50])
    f0, _ = arr.readings(modes, psi, omega, 40, 5)
    resid = f0[:, :, 0, :] - arr.mean_readings(modes, psi, omega)[:, None, 0, :]
    est = snr_from_residuals(resid, 1.0, 30, level=1 - ALPHA)
    assert est.low < analytic_snr(arr) < est.high
    assert abs(analytic_snr(arr) / 209.95 - 1) < 1e-3  # the paper's ~210 (23 dB)
    # at t = 2 relaxation times the equilibrium formula is off by far more than the interval
    short = SensorArray(PAPER_DESIGN, 2 * PAPER_DESIGN.relaxation_time(), rotation=False)
    f0, _ = short.readings(modes, psi, omega, 40, 5)
    resid = f0[:, :, 0, :] - short.mean_readings(modes, psi, omega)[:, None, 0, :]
    est = snr_from_residuals(resid, 1.0, 30, level=1 - ALPHA)
    assert not est.low < analytic_snr(short) < est.high


def test_zero_temperature_reproduces_the_noise_free_errors_exactly(flow):
    rep = reproduce(flow, bootstrap=0)
    mc = monte_carlo(flow, SensorArray(PAPER_DESIGN, 5e-3, rotation=False, noise=False),
                     realizations=2)
    e = mc.estimates[(mc.estimates["realization"] == 1)
                     & (mc.estimates["variant"] == "snapshot")].reset_index(drop=True)
    for col in ("relative_position", "diameter", "distance_to_wall", "theta_wall", "omega",
                "speed"):
        np.testing.assert_allclose(e[col], rep.test[col], rtol=1e-12, atol=1e-12)
    s = mc.summary().iloc[0]
    assert s["rp_rms"] == pytest.approx(rep.metrics["rp_rms"], rel=1e-12)
    assert s["diameter_rms"] == pytest.approx(rep.metrics["diameter_rms"], rel=1e-12)


def test_errors_fall_with_averaging_time_at_the_snr_rate(flow):
    """Noise-dominated regime (no turn; the noise-free wall-direction error is ~1e-9 deg):
    the reading noise scales as t^(-1/2) and the draws are common to all times (same seed
    and n), so where the estimate is linear in the noise the wall-direction error scales
    exactly as t^(-1/2): 16x longer averaging divides it by 4, up to the second-order term,
    of relative size of the error in rad (< 0.02 here). Robots with rp >= 0.2 are in that
    regime (no estimate there picks the opposite wall); near the axis a few flips to the
    other wall (~180 deg, nonlinear) remain and are excluded."""
    errs = {}
    for t in (5.0, 80.0):
        mc = monte_carlo(flow, SensorArray(PAPER_DESIGN, t, rotation=False), realizations=20,
                         max_samples=100, variants=("snapshot",))
        e = mc.estimates[mc.estimates["relative_position_true"] >= 0.2]
        assert e["wall_direction_error_deg"].max() < 90.0
        errs[t] = e["wall_direction_error_deg"].mean()
    assert np.radians(errs[5.0]) < 0.02
    assert errs[5.0] / errs[80.0] == pytest.approx(4.0, rel=0.03)


def test_rotation_aware_estimators_remove_the_turn_bias_of_the_direction(flow):
    """With the turn, the paper's estimators read the direction at mid-window: their noise-
    free error is |omega| t / 2 on average; the rotation-aware ones advance it."""
    arr = SensorArray(PAPER_DESIGN, 2e-3, noise=False)
    mc = monte_carlo(flow, arr, realizations=1)
    s = mc.summary().set_index("variant")
    half_turn = np.degrees(np.abs(flow.split("test")["omega"]).mean() * 1e-3)
    assert s.loc["snapshot", "wall_direction_mean_error_deg"] == pytest.approx(half_turn,
                                                                                 rel=1e-3)
    assert s.loc["rotation-aware", "wall_direction_mean_error_deg"] < 1e-3 * half_turn


def test_sensor_array_refuses_bad_input(flow):
    with pytest.raises(ValueError, match="integrator"):
        SensorArray(PAPER_DESIGN, 1e-3, integrator="rk4")
    with pytest.raises(ValueError, match="time must"):
        SensorArray(PAPER_DESIGN, 0.0)
    with pytest.raises(ValueError, match="noise=False"):
        SensorArray(PAPER_DESIGN, 1e-3, integrator="em", noise=False)
    modes, psi, omega = _one(flow)
    with pytest.raises(ValueError, match="realizations"):
        SensorArray(PAPER_DESIGN, 1e-3).readings(modes, psi, omega, 0, 1)
    with pytest.raises(ValueError, match="psi and omega"):
        SensorArray(PAPER_DESIGN, 1e-3).readings(modes, np.r_[psi, psi], omega, 2, 1)
    with pytest.raises(ValueError, match="finite"):
        SensorArray(PAPER_DESIGN, 1e-3).readings(modes, psi, omega * np.nan, 2, 1)




def test_summary_records_are_the_summary_frames_records(flow):
    """What a sweep stores (``summary_records``, no frame) equals ``summary()``'s records:
    the same keys in the same order, values and Python types, with and without noise and
    the turn."""
    import math

    design = SensorDesign.from_coverage(15, 0.5, 1e-6)
    for rotation, noise in ((True, True), (False, True), (True, False)):
        array = SensorArray(design, 5e-3, rotation=rotation, noise=noise)
        res = monte_carlo(flow, array, realizations=2, max_samples=20)
        fast, ref = res.summary_records(), res.summary().to_dict("records")
        assert len(fast) == len(ref)
        for a, b in zip(fast, ref, strict=True):
            assert list(a) == list(b)
            for k in a:
                assert type(a[k]) is type(b[k]), k
                assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), k


def test_the_sweeps_frame_free_summary_equals_the_monte_carlo_results(flow):
    """run_design's path (``design_records``: no estimates frame) gives the records of
    ``monte_carlo(...).summary_records()``, its SNR, and each test sample's truth as the
    frame's first rows per sample (``drop_duplicates("sample_id")``)."""
    import math

    from noisekit.study.montecarlo import design_records

    design = SensorDesign.from_coverage(15, 0.5, 1e-6)
    for rotation in (True, False):
        array = SensorArray(design, 1e-2, rotation=rotation)
        kw = dict(realizations=3, seed=4, speed_scale=2.0, modes=6, max_samples=25)
        rows, snr, per_sample = design_records(flow, array, **kw)
        res = monte_carlo(flow, array, **kw)
        assert snr == res.snr
        ref = res.summary_records()
        assert [list(r) for r in rows] == [list(r) for r in ref]
        for a, b in zip(rows, ref, strict=True):
            assert all(a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in a)
        first = res.estimates.drop_duplicates("sample_id")
        for col in ("speed_true", "omega_true", "sample_id"):
            assert np.array_equal(per_sample[col], first[col].to_numpy())


def test_sequence_variant_applies_to_whole_numbers_of_short_windows():
    """The sequence variant runs where the turning robot's averaging time is 2 to
    SEQUENCE_MAX_WINDOWS back-to-back 5 ms windows, and nowhere else."""
    from noisekit.study.montecarlo import SEQUENCE_MAX_WINDOWS, sequence_windows

    def windows(t, rotation=True):
        return sequence_windows(SensorArray(PAPER_DESIGN, t, rotation=rotation))

    assert windows(0.02) == 4 and windows(0.01) == 2
    assert windows(5e-3 * SEQUENCE_MAX_WINDOWS) == SEQUENCE_MAX_WINDOWS
    assert windows(5e-3 * (SEQUENCE_MAX_WINDOWS + 1)) is None  # beyond the cost cap
    assert windows(5e-3) is None  # one window: omega unidentified
    assert windows(0.012) is None  # not a whole number of windows
    assert windows(0.02, rotation=False) is None  # a frozen robot has nothing to track


def test_sequence_variant_recovers_the_noise_free_turn_at_the_end_of_the_observation(flow):
    """Noise-free readings of 4 windows (20 ms): the batch fit gives the true direction at
    the end of the observation and the true omega. Scored at another time the direction
    would be off by omega x 10 ms or more (1.2 to 68 deg over these geometries; measured
    here: 7e-4 deg and 1e-4 rad/s)."""
    res = monte_carlo(flow, SensorArray(PAPER_DESIGN, 0.02, noise=False), realizations=1,
                      seed=0, variants=("sequence",), max_samples=20)
    e = res.estimates
    assert set(e["variant"]) == {"sequence"} and len(e) == 20
    assert e["wall_direction_error_deg"].max() < 0.05
    omega_true = e["omega_true"].to_numpy()
    assert np.max(np.abs(e["omega"].to_numpy() - omega_true)) < 1e-2 * np.max(np.abs(omega_true))


def test_every_design_metric_has_a_95_percent_interval_around_it(flow):
    """Issue 21 item 1: each design metric (every group) carries ``_low``/``_high`` columns
    that bracket it, computed over the geometries as clusters (the same interval functions
    on the same rows, noisekit.estimation.intervals: tested for coverage there)."""
    from noisekit.estimation.intervals import median_interval
    from noisekit.study.montecarlo import design_metrics, interval_names

    array = SensorArray(SensorDesign.reference(), 5e-3, rotation=False)
    mc = monte_carlo(flow, array, realizations=5, seed=2, max_samples=40,
                     variants=("snapshot",))
    e = mc.estimates
    m = design_metrics(e)
    names = [k for k in m if "_low" not in k and "_high" not in k]
    assert len(names) >= 15
    for name in names:
        low, high = interval_names(name)
        assert m[low] <= m[name] <= m[high], name
    low, high = median_interval(e["wall_direction_error_deg"].to_numpy(),
                                e["sample_id"].to_numpy())
    assert (m["wall_direction_median_error_deg_low"], m["wall_direction_median_error_deg_high"]
            ) == (low, high)
    assert interval_names("rp_rms:rp>=0.2") == ("rp_rms_low:rp>=0.2", "rp_rms_high:rp>=0.2")


@pytest.mark.slow
def test_seed_zeros_median_interval_covers_the_median_over_other_seeds(flow):
    """The real case the intervals are for (issue 21: the paper's 5 ms median is 33 deg at
    seed 0 and 39.7 +- 3.5 over 10 seeds). At the reference design, 5 ms, frozen, the
    paper's and the efficient families' median wall-direction errors over seeds 1-8 (new
    noise, the same 200 geometries) are compared with seed 0's 95 % interval: their mean
    lies inside it. (A 95 % interval covers a draw of the same statistic about 83 % of the
    time, the mean of eight much more often; the geometries are shared, so this checks the
    noise part of the interval and that it is not too narrow. Measured: the paper's 33.0
    [24.5, 47.4] at seed 0 against 40.5 +- 2.9 over seeds 1-8; the efficient 5.98 [4.99,
    7.13] against 6.06 +- 0.11.)"""
    from noisekit.study.montecarlo import design_metrics

    array = SensorArray(SensorDesign.reference(), 5e-3, rotation=False)
    medians, intervals = {}, {}
    for seed in range(9):
        mc = monte_carlo(flow, array, realizations=30, seed=seed,
                         variants=("snapshot", "efficient"))
        for variant, e in mc.estimates.groupby("variant"):
            m = design_metrics(e)
            medians.setdefault(variant, []).append(m["wall_direction_median_error_deg"])
            if seed == 0:
                intervals[variant] = (m["wall_direction_median_error_deg_low"],
                                      m["wall_direction_median_error_deg_high"])
    for variant, values in medians.items():
        low, high = intervals[variant]
        others = np.mean(values[1:])
        assert low <= others <= high, (variant, values, (low, high))
