"""The oracles of the efficiency study: the exact log-likelihood in the direction, its maximum
and posterior mean against brute force, the maximum's efficiency at high SNR against the
Cramer-Rao bound of :mod:`noisekit.study.design_bounds` (an independent code path: the
solver's sensitivities and the Fisher information), the pairing with the Monte Carlo's draws
and the posterior mean's error against the efficient estimator's."""

import numpy as np
import pytest
import scipy.stats

from noisekit.estimation.efficient.estimator import NOISE_FREE_SD
from noisekit.estimation.evaluation import truth
from noisekit.estimation.fourier import fourier_coefficients
from noisekit.estimation.paper.orientation import angle_error
from noisekit.sensor.design import SensorDesign
from noisekit.study.bound_attainment import (
    ORACLE_MODES,
    _likelihood_series,
    _mode_fits,
    _oracles,
    ambiguity_diagnosis,
    bayes_directions,
    chance_exceedance,
    efficiency_study,
    oracle_directions,
)
from noisekit.study.design_bounds import bounds_per_geometry
from noisekit.study.montecarlo import efficient_on_array, monte_carlo
from noisekit.study.sensor_array import SensorArray
from noisekit.study.tracking import rms_right_side

DESIGN = SensorDesign.from_coverage(30, 0.5, 1e-6)


def _noisy(flow, t, g, r, seed):
    """Geometries 0..g-1 of the test split, r noisy first-window readings each at time t."""
    array = SensorArray(DESIGN, t, rotation=False)
    s = flow.split("test").iloc[:g]
    modes = flow.modes[flow.rows(s.index)][..., : ORACLE_MODES + 1]
    psi = s["psi"].to_numpy()
    mean = array.mean_readings(modes, psi, s["omega"].to_numpy())
    rng = np.random.default_rng(seed)
    f = mean[:, None] + rng.standard_normal((g, r, 2, array.n)) * array.noise_sd()[:, None]
    return array, modes, psi, f


@pytest.mark.parametrize("t", [5e-3, 1.0])
def test_likelihood_series_is_the_gaussian_log_likelihood(flow, t):
    # (OL) against -sum_s w_s |f_s - mu_s(delta)|^2 / 2 with mu from the public mean_readings,
    # at random rotations; the two differ by a constant per reading (f^2 and gamma_0)
    array, modes, psi, f = _noisy(flow, t, 6, 2, 1)
    w = 1.0 / array.noise_sd() ** 2
    gamma = _likelihood_series(modes, psi, f, w)
    delta = np.random.default_rng(2).uniform(0.0, 2.0 * np.pi, 7)
    omega = flow.split("test")["omega"].to_numpy()[:6]
    direct = np.stack([-0.5 * np.einsum("s,grsj->gr", w, (f - array.mean_readings(
        modes, psi + d, omega)[:, None]) ** 2) for d in delta], axis=-1)
    k = np.arange(gamma.shape[-1])
    series = np.real(np.exp(1j * np.multiply.outer(delta, k)) @ gamma[..., None])[..., 0]
    diff = direct - series
    spread = np.ptp(direct, axis=-1)
    assert np.all(np.ptp(diff, axis=-1) <= 1e-10 * spread)


@pytest.mark.parametrize("t", [5e-3, 1.0])
def test_oracles_agree_with_a_brute_force_grid(flow, t):
    # ML and posterior mean against a grid of 2^16 nodes (step 0.0055 deg, 0.05 of the
    # narrowest posterior here) evaluated by an FFT: the ML's log-likelihood is the grid's
    # maximum (or above it), its location within a grid step; the posterior means agree to
    # 1e-6 of the posterior's width
    _, modes, psi, f = _noisy(flow, t, 8, 3, 3)
    array = SensorArray(DESIGN, t, rotation=False)
    gamma = _likelihood_series(modes, psi, f, 1.0 / array.noise_sd() ** 2).reshape(24, -1)
    ml, mmse, sharp = _oracles(gamma)
    q = 2**16
    spec = np.zeros((24, q // 2 + 1), dtype=complex)
    spec[:, : gamma.shape[-1]] = gamma
    grid = np.fft.irfft(spec, n=q, axis=-1) * (q / 2.0)
    nodes = 2.0 * np.pi * np.arange(q) / q
    k = np.arange(gamma.shape[-1])
    at_ml = np.real(np.sum(gamma * np.exp(1j * k * ml[:, None]), axis=-1))
    curvature = -np.real(np.sum(gamma * k**2 * np.exp(1j * k * ml[:, None]), axis=-1))
    sigma = 1.0 / np.sqrt(-curvature)
    assert np.all(at_ml >= grid.max(axis=-1) - 1e-9 * np.ptp(grid, axis=-1))
    assert np.all(np.abs(angle_error(ml, nodes[np.argmax(grid, axis=-1)])) <= 2 * np.pi / q)
    weight = np.exp(grid - grid.max(axis=-1, keepdims=True))
    brute = np.angle(weight @ np.exp(1j * nodes))
    assert np.all(np.abs(angle_error(mmse, brute)) <= 1e-6 * sigma)
    assert (t == 1.0) == bool(sharp.any())  # both branches of the posterior are exercised


def test_oracle_ml_attains_the_bound_at_high_snr(flow):
    # t = 1 s, geometries whose bound is below 1 deg (SNR in the direction above 3000): the
    # oracle ML's errors are N(0, CRB^2), CRB from the Fisher information of
    # noisekit.study.design_bounds. Pooled over the N = sum of realizations, the RMS of the
    # errors in bound units has relative standard error 1/sqrt(2 N) (0.017 here); tolerance
    # 4 standard errors: two-sided false alarm 6e-5.
    array = SensorArray(DESIGN, 1.0, rotation=False)
    samples = flow.split("test").iloc[:60]
    crb = np.radians(bounds_per_geometry(flow, array, samples)["crb_direction_deg"].to_numpy())
    err = oracle_directions(flow, array, samples, realizations=40, seed=5)["ml"]
    keep = crb < np.radians(1.0)
    z = err[keep] / crb[keep, None]
    n = z.size
    assert n >= 1500
    assert abs(np.sqrt(np.mean(z**2)) - 1.0) <= 4.0 / np.sqrt(2.0 * n)
    assert abs(np.mean(z)) <= 4.0 / np.sqrt(n)  # unbiased (false alarm 6e-5)


def test_oracles_share_the_monte_carlos_draws_and_beat_the_efficient_estimator(flow):
    # The oracle reads the Monte Carlo's first-window readings (a prefix of the test split
    # draws the same first-window normals): at 1 s, where both estimators are near the
    # bound, their signed errors are nearly equal geometry by geometry (the median over 25
    # geometries of the correlation over 30 pairs is above 0.9; it is robust to the odd
    # wrong-side estimate; for independent draws each correlation has s.d. 0.19 about 0).
    def signed_errors(t, g, r, seed):
        array = SensorArray(DESIGN, t, rotation=False)
        mc = monte_carlo(flow, array, realizations=r, seed=seed, variants=("efficient",),
                         max_samples=g)
        e = mc.estimates
        eff = angle_error(e["theta_wall"].to_numpy(), e["theta_wall_true"].to_numpy())
        o = oracle_directions(flow, array, flow.split("test").iloc[:g], realizations=r,
                              seed=seed)
        return eff.reshape(g, r), o

    eff, o = signed_errors(1.0, 25, 30, 7)
    r = [np.corrcoef(a, b)[0, 1] for a, b in zip(eff, o["ml"], strict=True)]
    assert np.median(r) > 0.9
    # The posterior mean minimises the mean chord loss 4 sin^2(e / 2) over the direction:
    # at 20 ms, 200 geometries x 5 paired draws, its mean loss minus the efficient
    # estimator's is not above 3 standard errors of the paired differences (one-sided
    # false alarm 1.3e-3)
    eff, o = signed_errors(2e-2, 200, 5, 0)
    diff = (4.0 * np.sin(o["mmse"] / 2.0) ** 2 - 4.0 * np.sin(eff / 2.0) ** 2).ravel()
    assert diff.mean() <= 3.0 * diff.std(ddof=1) / np.sqrt(diff.size)


def test_chance_exceedance_is_the_rms_of_gaussian_errors_above_the_goal():
    # P(RMS of 30 standard normals > 1.3) by simulation (200000 draws: standard error
    # 2.3e-4, tolerance 4 of them)
    z = np.random.default_rng(11).standard_normal((200_000, 30))
    frequency = np.mean(np.sqrt(np.mean(z**2, axis=1)) > 1.3)
    assert abs(chance_exceedance(30) - frequency) <= 4.0 * np.sqrt(frequency / 200_000)
    assert np.isnan(chance_exceedance(0))


def test_efficiency_study_oracle_columns(flow):
    summary, per = efficiency_study(flow, DESIGN, (2e-2,), realizations=2)
    plain, plain_per = efficiency_study(flow, DESIGN, (2e-2,), realizations=2, oracle=False)
    assert set(plain.columns) < set(summary.columns)
    assert summary[plain.columns].equals(plain)  # the callers' columns are unchanged
    assert per[plain_per.columns].equals(plain_per)
    tight = per["crb_direction_deg"] < 3.0  # NaN elsewhere where both draws are wrong-side
    for key in ("oracle_ml_direction_ratio", "oracle_mmse_direction_ratio",
                "oracle_mmse_direction_ratio_all", "oracle_ml_wrong_side"):
        assert per.loc[tight, key].notna().all()
    row = summary.iloc[0]
    assert row["efficient_failures_also_oracle_mmse"] <= min(row["efficient_failures"],
                                                            row["oracle_mmse_failures"])
    tight = int(row["geometries_direction_bound_below_3deg"])
    assert row["oracle_ml_fraction_within_1.3"] * tight == pytest.approx(
        tight - row["oracle_ml_failures"])


def test_oracles_refuse_a_turning_robot(flow):
    with pytest.raises(ValueError, match="rotation=False"):
        oracle_directions(flow, SensorArray(DESIGN, 2e-2), flow.split("test").iloc[:2])


def _log_likelihood(f, fit, surrogate, sd):
    """The Gaussian log-likelihood of readings f (B, 2, n) given the fit's modes 1..M only,
    sum_{s,j} -(f_sj - mu_sj)^2 / (2 sigma_s^2), mu_sj = 2 Re sum_k m_{k,s} exp(-2 pi i j k / n)
    with m_{k,s} = a exp(i k theta) j_s R_{k,s}(rp, d) (j = (i, 1)): the model built from the
    surrogate's public evaluate, not the Gauss-Newton kernel."""
    n = f.shape[-1]
    r = surrogate.evaluate(fit["rp"], fit["d"])  # (B, 2, M)
    k = np.arange(1, r.shape[-1] + 1)
    m = (fit["amplitude"][:, None, None] * np.exp(1j * k * fit["theta"][:, None, None])
         * np.array([1j, 1.0])[None, :, None] * r)
    mu = 2.0 * np.real(m @ np.exp(-2j * np.pi * np.outer(k, np.arange(n)) / n))
    return -0.5 * np.sum((f - mu) ** 2 / sd[None, :, None] ** 2, axis=(-2, -1))


def test_ambiguity_diagnosis_classifies_by_the_likelihood(flow):
    # Sample 829 (position 29 of the test split) misses the goal at 5 ms through one draw
    # 84 deg off. Its outliers and their errors are the Monte Carlo's (a prefix of the
    # split draws the same first-window readings); the ratio is recomputed from the Monte
    # Carlo's errors and the bound. The classification is the sign of the log-likelihood
    # ratio of the two fits, computed from the raw readings with the surrogate's model
    # (modes 1..M): it equals the reported cost gap C_truth - C_estimate.
    t, pos, r = 5e-3, 29, 30
    array = SensorArray(DESIGN, t, rotation=False)
    summary, draws = ambiguity_diagnosis(flow, DESIGN, (t,), geometries=[pos])
    mc = monte_carlo(flow, array, realizations=r, seed=0, variants=("efficient",),
                     max_samples=pos + 1).estimates.iloc[-r:]
    err = mc["wall_direction_error_deg"].to_numpy()
    samples = flow.split("test").iloc[[pos]]
    crb = bounds_per_geometry(flow, array, samples)["crb_direction_deg"].to_numpy()
    ratio = rms_right_side(err[None], err[None] > 90.0)[0] / crb[0]
    assert crb[0] < 3.0 and ratio > 1.3
    expected = np.flatnonzero((err > 30.0) & (err <= 90.0))
    row = summary.iloc[0]
    assert (row["tight"], row["failing"], row["outliers"]) == (1, 1, expected.size)
    assert row["data_favoured"] + row["search_failures"] == row["outliers"]
    assert np.array_equal(draws["realization"].to_numpy(), expected)
    assert np.allclose(draws["efficient_error_deg"].to_numpy(), err[expected], atol=1e-9)
    # the Bayes rule errs on the same draw: the readings favour the look-alike
    assert row["shared_outlier_draws"] == row["bayes_outliers"] == expected.size
    assert np.all((draws["bayes_error_deg"] > 30.0) & (draws["bayes_error_deg"] <= 90.0))
    # the same readings, the fits again, and the direct log-likelihoods
    est = efficient_on_array(flow, array)
    rng = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(array.n,)))
    prefix = flow.split("test").iloc[: pos + 1]  # the prefix's first window is the split's
    modes = flow.modes[flow.rows(prefix.index)]
    psi, omega = prefix["psi"].to_numpy(), prefix["omega"].to_numpy()
    f = array.readings(modes, psi, omega, r, rng, 1.0)[0][pos, expected]
    w = array.n / array.noise_sd() ** 2
    e = est.estimate(f, weights=w, check=False)
    theta = np.full(expected.size, truth(samples)["theta_wall_true"].iloc[0])
    near_truth, near_estimate = _mode_fits(
        est, fourier_coefficients(f, est.modes)[..., 1:], w,
        (theta, np.repeat(samples["relative_position"].to_numpy(), expected.size),
         np.repeat(samples["d"].to_numpy(), expected.size)),
        (e["theta_wall"], e["relative_position"], e["diameter"]))
    gap = (_log_likelihood(f, near_estimate, est.surrogate, array.noise_sd())
           - _log_likelihood(f, near_truth, est.surrogate, array.noise_sd()))
    assert np.allclose(gap, draws["cost_gap"].to_numpy(), rtol=1e-8, atol=1e-8)
    assert np.array_equal(gap > 0, draws["data_favoured"].to_numpy())
    # the fit near the truth is near it, the other near the estimate
    assert np.all(draws["truth_fit_error_deg"] < 10.0)
    assert np.all(np.abs(draws["estimate_fit_error_deg"] - draws["efficient_error_deg"]) < 5.0)


def test_posterior_picks_the_bayes_rules_lobe_where_the_posterior_is_clear(flow):
    # A second method: the Bayes rule's marginal posterior of the direction on a 1 deg grid
    # (rp, d and the amplitude integrated out on the prior grid). Wherever it puts at least
    # 0.7 of its mass within 30 deg of its mode, the estimator's two-lobe evidence choice
    # must land there too (on the 20 ms draws of 200 geometries x 10 realizations the
    # template's first lobe alone, the former estimator, fails this).
    array = SensorArray(DESIGN, 2e-2, rotation=False)
    est = efficient_on_array(flow, array)
    s = flow.split("test")
    rng = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(array.n,)))
    f = array.readings(flow.modes[flow.rows(s.index)], s["psi"].to_numpy(),
                        s["omega"].to_numpy(), 10, rng, 1.0)[0].reshape(-1, 2, array.n)
    w = array.n / array.noise_sd() ** 2
    theta = est.estimate(f, weights=w, check=False)["theta_wall"]
    mode, p_out, p_near = bayes_directions(est, fourier_coefficients(f, est.modes)[..., 1:], w)
    clear = p_near >= 0.7
    assert clear.sum() >= 1500
    off = np.degrees(np.abs(angle_error(theta, mode)))
    assert np.all(off[clear] <= 30.0)
    assert np.all((p_out >= 0.0) & (p_out + p_near <= 1.0 + 1e-12))


def test_bayes_rule_on_noise_free_readings_is_the_truth(flow):
    # Limit case: noise-free readings. Weighted as the 0.1 s design's or as readings of
    # 1 mPa noise (the estimator's noise-free default), the rule's mode is the grid node
    # nearest the true direction: within half a node (0.5 deg) plus 0.1 deg, a tenth of
    # the narrowest lobe's width here, for the prior grid's shapes being off the true one.
    # At 1 mPa the posterior is one lobe far narrower than a node: no outlier mass.
    array = SensorArray(DESIGN, 0.1, rotation=False)
    est = efficient_on_array(flow, array)
    s = flow.split("test").iloc[:40]
    f = array.mean_readings(flow.modes[flow.rows(s.index)], s["psi"].to_numpy(),
                            s["omega"].to_numpy())
    c = fourier_coefficients(f, est.modes)[..., 1:]
    true = truth(s)["theta_wall_true"].to_numpy()
    for sd in (array.noise_sd(), np.full(2, NOISE_FREE_SD)):
        mode, p_out, p_near = bayes_directions(est, c, array.n / sd**2)
        assert np.all(np.degrees(np.abs(angle_error(mode, true))) <= 0.5 + 0.1)
    assert np.all(p_out < 1e-9) and np.all(p_near > 1.0 - 1e-9)


def test_mode_fits_on_noise_free_readings_find_the_truth(flow):
    # Noise-free readings weighted as the 5 ms design's: from starts 80 deg off (a wrong mode
    # like the failures') the fit near the truth returns the true direction and a cost far
    # below one noise unit per coefficient (the surrogate's error only), below the other's.
    array = SensorArray(DESIGN, 5e-3, rotation=False)
    samples = flow.split("test").iloc[[0, 7, 29]]
    est = efficient_on_array(flow, array)
    f = array.mean_readings(flow.modes[flow.rows(samples.index)], samples["psi"].to_numpy(),
                            samples["omega"].to_numpy())
    w = array.n / array.noise_sd() ** 2
    theta = truth(samples)["theta_wall_true"].to_numpy()
    rp, d = samples["relative_position"].to_numpy(), samples["d"].to_numpy()
    near_truth, near_estimate = _mode_fits(
        est, fourier_coefficients(f, est.modes)[..., 1:], w, (theta, rp, d),
        (theta + np.radians(80.0), np.full(3, 0.5), np.full(3, 7.5)))
    assert np.all(np.degrees(np.abs(angle_error(near_truth["theta"], theta))) < 0.01)
    assert np.all(near_truth["cost"] < 1e-3)
    assert np.all(near_truth["cost"] <= near_estimate["cost"])


def test_ambiguity_diagnosis_without_tight_geometries_counts_nothing(flow):
    # test geometry 0 has a 5 ms direction bound above 3 deg: nothing to diagnose, and the
    # Bayes rule runs on no draw (an empty batch, not an error)
    summary, draws = ambiguity_diagnosis(flow, DESIGN, (5e-3,), geometries=[0],
                                         realizations=3)
    row = summary.iloc[0]
    assert row["tight"] == 0 and len(draws) == 0
    assert row["bayes_outliers"] == row["efficient_outliers"] == 0
    assert row["bayes_expected_outliers"] == 0.0


def test_ml_reaches_the_local_bounds_of_rp_and_d_where_they_are_small(flow):
    # At 1 s the joint ML's rp and d errors on the geometries whose local bounds are below
    # 0.05 and 0.5 um (137 and 101 of them) have, for an unbiased efficient estimator, per
    # geometry RMS / bound = sqrt(chi2_30 / 30): s.d. 1 / sqrt(60) = 0.129 each, median
    # 0.989, and the median over N geometries has s.d. 1.2533 x 0.129 / sqrt(N). The median
    # ratio is within 4 of those s.d. of 0.989 (two-sided false alarm 6e-5 each): a bias
    # of a third of the bound on every geometry would move it by 0.05, about 3 s.d.
    summary, g = efficiency_study(flow, DESIGN, (1.0,), oracle=False)
    row = summary.iloc[0]
    for name in ("rp", "diameter"):  # the local diagnosis classifies every outlier once
        assert (row[f"{name}_ml_likelihood_outliers"] + row[f"{name}_ml_search_failures"]
                == row[f"{name}_ml_outliers"])
        assert row[f"{name}_ml_failing"] <= len(g)
    for bound, threshold, ratio in (("crb_rp", 0.05, "rp_ratio_ml"),
                                    ("crb_diameter_um", 0.5, "diameter_ratio_ml")):
        r = g.loc[g[bound] < threshold, ratio].to_numpy()
        assert len(r) >= 50
        sd = 1.2533 * (1.0 / np.sqrt(60.0)) / np.sqrt(len(r))
        centre = np.sqrt(scipy.stats.chi2.ppf(0.5, 30) / 30.0)
        assert abs(np.median(r) - centre) <= 4.0 * sd, (ratio, np.median(r), centre, sd)


def test_bayes_rule_pruning_leaves_out_only_negligible_mass(flow):
    # Against every node evaluated: the same modes and, to 1e-12, the same outlier and near
    # masses, on 5 ms and 0.1 s readings (many nodes pruned at 0.1 s, few at 5 ms)
    s = flow.split("test").iloc[:30]
    for t in (5e-3, 0.1):
        array = SensorArray(DESIGN, t, rotation=False)
        est = efficient_on_array(flow, array)
        rng = np.random.default_rng(9)
        f = array.mean_readings(flow.modes[flow.rows(s.index)], s["psi"].to_numpy(),
                                s["omega"].to_numpy())
        f = f + rng.standard_normal(f.shape) * array.noise_sd()[:, None]
        c = fourier_coefficients(f, est.modes)[..., 1:]
        w = array.n / array.noise_sd() ** 2
        mode, p_out, p_near = bayes_directions(est, c, w)
        theta = 2.0 * np.pi * np.arange(360) / 360
        lik = est.likelihood
        logz = np.stack([lik.log_posterior(c, np.full(len(c), a), w)[1] for a in theta], -1)
        post = np.exp(logz - logz.max(axis=-1, keepdims=True))
        post /= post.sum(axis=-1, keepdims=True)
        assert np.array_equal(mode, theta[np.argmax(post, axis=-1)])
        off = np.degrees(np.abs(angle_error(theta[None, :], mode[:, None])))
        assert np.allclose(p_near, np.sum(post * (off <= 30.0), axis=-1), rtol=0, atol=1e-12)
        assert np.allclose(p_out, np.sum(post * ((off > 30.0) & (off <= 90.0)), axis=-1),
                           rtol=0, atol=1e-12)
