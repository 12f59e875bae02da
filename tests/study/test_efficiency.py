"""The oracles of the efficiency study: the exact log-likelihood in the direction, its maximum
and posterior mean against brute force, the maximum's efficiency at high SNR against the
Cramer-Rao bound of :mod:`noisekit.study.information` (an independent code path: the
solver's sensitivities and the Fisher information), the pairing with the Monte Carlo's draws
and the posterior mean's error against the efficient estimator's."""

import numpy as np
import pytest

from noisekit.estimation.orientation import angle_error
from noisekit.sensor.design import SensorDesign
from noisekit.study.efficiency import (
    ORACLE_MODES,
    _likelihood_series,
    _oracles,
    chance_exceedance,
    efficiency_study,
    oracle_directions,
)
from noisekit.study.information import bounds_per_geometry
from noisekit.study.montecarlo import monte_carlo
from noisekit.study.sensor_array import SensorArray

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
    # noisekit.study.information. Pooled over the N = sum of realizations, the RMS of the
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
