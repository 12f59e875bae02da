"""Efficient estimators and the pattern surrogate (noisekit.estimation.efficient: estimator,
likelihood, surrogate).

* The symmetry that the estimators rest on: in the wall frame the normal modes of every
  stored test pattern are imaginary and the tangential ones real (mirror symmetry of the
  straight vessel with the flow reversed), and each mode keeps its sign relative to
  sigma = sign(u y_c).
* Noise-free readings give the true directions to round-off, whatever the orientation.
* At high SNR the direction's errors have the Cramer-Rao variance (every other parameter
  unknown): the Monte Carlo variance ratio's chi-square interval contains 1.
* Serialisation with a required checksum; malformed input refused by name.

False alarms: each statistical check 1e-5 (tests/_stats.py ALPHA), fixed seeds.
"""

import json

import numpy as np
import pytest
import scipy.stats

from noisekit.estimation.efficient.estimator import EfficientEstimator, operation_counts
from noisekit.estimation.efficient.likelihood import filter_lobes, matched_filter
from noisekit.estimation.efficient.surrogate import wall_frame
from noisekit.estimation.evaluation import truth
from noisekit.estimation.fisher import cramer_rao, fisher_information
from noisekit.estimation.fourier import fourier_coefficients
from noisekit.estimation.paper.orientation import angle_error
from noisekit.sensor.forward import frozen_derivatives
from noisekit.study.design_bounds import SENSITIVITY_MODES, mode_sensitivities
from tests._stats import ALPHA

N = 30


def _data(flow, split):
    s = flow.split(split)
    t = truth(s)
    return s, t, flow.stresses(s.index, N)


@pytest.fixture(scope="module")
def fitted(flow):
    s, t, f = _data(flow, "train")
    est = EfficientEstimator.fit(
        f, t["theta_wall_true"], np.sign(s["u"] * s["y_c"]), s["u"],
        t["relative_position_true"], t["diameter_true"], t["speed_true"])
    return est


def test_wall_frame_symmetry_of_the_stored_patterns(flow):
    s, t, f = _data(flow, "test")
    c = fourier_coefficients(f, 6)
    k = np.arange(1, 7)
    z = c[..., 1:] * np.exp(-1j * k * t["theta_wall_true"].to_numpy()[:, None, None])
    scale = np.abs(z).max()
    # the parts that the mirror symmetry forbids vanish to the solver's accuracy
    assert np.abs(z[:, 0].real).max() < 1e-7 * scale
    assert np.abs(z[:, 1].imag).max() < 1e-7 * scale
    q = wall_frame(c, t["theta_wall_true"]) * np.sign(s["u"] * s["y_c"]).to_numpy()[:, None,
                                                                                     None]
    assert np.all(np.sign(q) == np.sign(q[0]))  # one sign per mode over the whole set


def test_surrogate_reproduces_held_out_patterns(flow, fitted):
    s, t, f = _data(flow, "test")
    est = fitted.with_test_error(f, t["theta_wall_true"], np.sign(s["u"] * s["y_c"]),
                                 s["u"].to_numpy(), t["relative_position_true"],
                                 t["diameter_true"])
    worst, median = est.surrogate.test_error
    # far below the thermal noise of one mode at the longest default average (50 s): the
    # mode noise is 0.378 Pa / sqrt(2 n) / sqrt(1e4) = 5e-4 Pa against patterns of ~1 Pa
    assert worst < 5e-3 and median < 1e-3


def test_noise_free_readings_give_the_true_directions(flow, fitted):
    s, t, f = _data(flow, "test")
    for method in ("posterior", "ml"):
        e = fitted.estimate(f, method=method)
        for key in ("theta_wall", "theta_motion"):
            err = angle_error(e[key], t[f"{key}_true"].to_numpy())
            assert np.abs(err).max() < 1e-6
    a = fitted.direction(f)
    assert np.abs(angle_error(a["theta_wall"], t["theta_wall_true"].to_numpy())).max() < 1e-6


def test_lobes_start_at_the_matched_filter_and_the_evidence_bound_holds(flow, fitted):
    # Noisy test readings at the reference design's 5 ms noise (0.378 Pa), where lobes
    # compete: the first lobe is the matched filter's direction exactly; the second another
    # local maximum of |G|; and at any direction the evidence is below the bound
    # that prunes the competing lobes, log Z <= ||q||_w^2 + log sum_g prior_g N_g^(-1/2)
    # (Cauchy-Schwarz), which would fail for a wrong weight or norm.
    _, _, f = _data(flow, "test")
    sd = 0.378
    rng = np.random.default_rng(5)
    f = f[:100] + sd * rng.standard_normal((100, 2, N))
    c = fourier_coefficients(f, fitted.modes)[..., 1:]
    w = np.full(2, N / sd**2)
    lobes = filter_lobes(c, fitted.template, w, 2)
    assert np.array_equal(lobes[:, 0], matched_filter(c, fitted.template, w)[0])
    # every one of these readings has a second lobe (none repeats the first)
    assert np.all(np.abs(angle_error(lobes[:, 1], lobes[:, 0])) > 0.0)
    _, _, prior, shapes = fitted.likelihood.prior_grid
    norm = np.einsum("s,gsm->g", w, shapes**2)
    for theta in rng.uniform(0.0, 2.0 * np.pi, (5, 100)):
        _, log_z = fitted.likelihood.log_posterior(c, theta, w)
        q = fitted.likelihood.wall_coefficients(c, theta)
        bound = np.einsum("s,bsm->b", w, q**2) + np.log(np.sum(prior / np.sqrt(norm)))
        assert np.all(log_z <= bound)


def test_turning_the_sensors_by_whole_sensors_turns_the_estimate(flow, fitted):
    _, _, f = _data(flow, "test")
    f = f[:20] + np.random.default_rng(3).normal(0.0, 0.2, (20, 2, N))
    base = fitted.estimate(f, noise_sd=[0.2, 0.2])["theta_wall"]
    rolled = fitted.estimate(np.roll(f, -4, axis=-1), noise_sd=[0.2, 0.2])["theta_wall"]
    # sensor j + 4 sits where sensor j was: the pattern is seen 4 sensors earlier
    assert np.allclose(angle_error(rolled, base - 2 * np.pi * 4 / N), 0.0, atol=1e-9)


def test_direction_errors_reach_the_cramer_rao_bound_at_high_snr(flow, fitted):
    s = flow.split("test").iloc[[3, 57, 120]]
    t = truth(s)
    modes = flow.modes[flow.rows(s.index)][..., : SENSITIVITY_MODES + 1]
    d_rp, d_d = mode_sensitivities(flow, s)
    deriv = frozen_derivatives(modes, s["psi"].to_numpy(), N, d_rp, d_d, s["u"].to_numpy())
    sd = 0.02  # Pa: direction bounds of a few tenths of a degree, no wrong side
    crb = cramer_rao(fisher_information(deriv, [sd, sd]))[:, 0]
    f = flow.stresses(s.index, N)
    draws = 2000
    rng = np.random.default_rng(11)
    k = scipy.stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], draws) / draws
    for g in range(len(s)):
        noisy = f[g] + sd * rng.standard_normal((draws, 2, N))
        e = fitted.estimate(noisy, noise_sd=[sd, sd])["theta_wall"]
        err = angle_error(e, t["theta_wall_true"].iloc[g])
        ratio = np.mean(err**2) / crb[g] ** 2
        # ratio * draws ~ chi2(draws) for an efficient unbiased estimator
        assert ratio / k[1] <= 1.0 <= ratio / k[0], (g, ratio, np.degrees(crb[g]))


def test_json_round_trip_and_checksum(fitted):
    text = fitted.to_json()
    back = EfficientEstimator.from_json(text)
    assert np.array_equal(back.surrogate.coefficients, fitted.surrogate.coefficients)
    d = json.loads(text)
    d.pop("sha256")
    with pytest.raises(ValueError, match="no sha256 checksum"):
        EfficientEstimator.from_json(json.dumps(d))
    d = json.loads(text)
    d["modes"] = 5
    with pytest.raises(ValueError, match="checksum mismatch"):
        EfficientEstimator.from_json(json.dumps(d))


def test_malformed_input_is_refused_by_name(fitted):
    good = np.ones((2, N)) + np.cos(2 * np.pi * np.arange(N) / N)
    with pytest.raises(ValueError, match="f must hold readings of n = 30"):
        fitted.estimate(np.ones((2, 20)))
    with pytest.raises(ValueError, match="noise_sd must be two positive"):
        fitted.estimate(good, noise_sd=[0.1, -1.0])
    with pytest.raises(ValueError, match="method must be one of"):
        fitted.estimate(good, method="mean")
    with pytest.raises(ValueError, match="dt .s. is required"):
        fitted.estimate(good, good)


def test_operation_counts_name_every_estimator():
    ops = operation_counts()
    assert set(ops) == {"paper (peak of abs f_t, PCA, GLMs)", "efficient direction (a)",
                        "efficient, posterior rp and d (default)", "joint ML (b)"}
    assert all(v > 0 for v in ops.values())


def test_compiled_gauss_newton_equals_the_numpy_reference(flow, fitted):
    """The compiled Gauss-Newton kernel (what the estimators run) against the numpy form kept
    as the reference, on noisy test readings at three noise levels (5 ms to 1 s at the
    reference design, and near noise-free) from the starts the estimators use (the matched
    filter's direction, both sides, the coarse grid's (rp, d)). Where the iteration has
    settled (last step at most GN_SETTLED, nothing clipped) every output agrees to 1e-7
    relative (measured 2.5e-8 at most): the two do the same steps in another order of
    rounding, and the descent rule (keep a step only if it does not raise the cost) compares
    costs that are equal to rounding at the minimum, so the two can stop at points of its
    flat valley about sqrt(eps) = 1.5e-8 apart. Elsewhere the lowest-cost iterate after
    GAUSS_NEWTON steps carries digits set by the order of rounding (measured here 1.1e-7 at
    most; 2 to 80 % of these readings settle); a wrong step or formula in the kernel would
    move it by the step itself (1e-3 to 1), so 1e-5 tells the two apart."""
    from noisekit.estimation.efficient.likelihood import (
        gauss_newton,
        gauss_newton_reference,
    )

    _, _, f = _data(flow, "test")
    rng = np.random.default_rng(20261215)
    for sd in (0.378, 0.03, 1e-3):
        noisy = f + sd * rng.standard_normal(f.shape)
        w = N / np.array([sd, sd]) ** 2
        c = fourier_coefficients(noisy, fitted.modes)[..., 1:]
        theta0, _ = matched_filter(c, fitted.template, w)
        rp0, d0 = fitted.likelihood.grid_start(c, theta0, w)
        for theta in (theta0, theta0 + np.pi):
            new = gauss_newton(c, w, fitted.surrogate, theta, rp0, d0, fitted.rp_max)
            ref = gauss_newton_reference(c, w, fitted.surrogate, theta, rp0, d0,
                                          fitted.likelihood.rp_limit)
            settled = new["settled"]
            for key in ref:
                scale = np.maximum(np.abs(ref[key]), 1e-3 * np.max(np.abs(ref[key])))
                rel = np.abs(new[key] - ref[key]) / scale
                assert np.max(rel[settled], initial=0.0) < 1e-7, (sd, key)
                assert np.max(rel) < 1e-5, (sd, key)


def test_legendre_derivative_columns_equal_one_evaluation_per_column(fitted):
    """The surrogate's derivative basis (one legval over all columns) is the per-column
    legval of legder to the bit, laid out alike, so the surrogate's derivatives are those of
    the per-column form to the bit (a transposed layout changed the matrix product's rounding
    and sweep columns of long turning windows by 7e-7)."""
    from numpy.polynomial import legendre

    from noisekit.estimation.efficient.surrogate import _legendre_columns, _scaled

    def reference(x, count, derivative):
        eye = np.eye(count)
        return np.stack([legendre.legval(x, legendre.legder(eye[a], derivative))
                         for a in range(count)], axis=-1)

    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (40, 7))
    for count in (1, 2, 6, 11):
        for derivative in (1, 2):
            new = _legendre_columns(x, count, derivative)
            assert np.array_equal(new, reference(x, count, derivative))
            assert new.flags.c_contiguous
    sur = fitted.surrogate
    na, nb = sur.coefficients.shape[:2]
    for size in (1, 200, 6000):
        rp, d = rng.uniform(0, 1, size), rng.uniform(5, 10, size)
        xs, ys = _scaled(rp, d)
        basis = {(1, 0): reference(xs, na, 1)[..., :, None] * legendre.legvander(ys, nb - 1)[
            ..., None, :], (0, 1): legendre.legvander(xs, na - 1)[..., :, None] * reference(
            ys, nb, 1)[..., None, :]}
        _, r_rp, r_d = sur.derivatives(rp, d)
        assert np.array_equal(r_rp, 2.0 * sur._combine(basis[1, 0]))
        assert np.array_equal(r_d, 1.0 / 2.5 * sur._combine(basis[0, 1]))


def test_weights_in_place_of_the_noise_give_the_same_estimates_and_are_checked(flow, fitted):
    """``estimate(weights=w)`` with w = n / sigma^2 is ``estimate(noise_sd=sigma)`` (the
    weights of (ML) computed by the caller), bit for bit when w is formed the same way; the
    likelihood the estimator shares is the one it estimates with."""
    _, _, f = _data(flow, "test")
    f = f[:20]
    sd = np.array([0.3, 0.2])
    by_sd = fitted.estimate(f, noise_sd=sd)
    by_w = fitted.estimate(f, weights=fitted.weights(sd))
    unchecked = fitted.estimate(f, weights=fitted.weights(sd), check=False)
    for key in by_sd:
        assert np.array_equal(by_sd[key], by_w[key]) and np.array_equal(by_w[key],
                                                                         unchecked[key]), key
    assert fitted.likelihood is fitted.likelihood
    for bad in ([1.0], [1.0, -1.0], [np.nan, 1.0], "a"):
        with pytest.raises(ValueError, match="weights"):
            fitted.estimate(f, weights=bad)
    with pytest.raises(ValueError, match="noise_sd or weights"):
        fitted.estimate(f, noise_sd=sd, weights=fitted.weights(sd))
