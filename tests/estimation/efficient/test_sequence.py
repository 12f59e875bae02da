"""The batch fit over a sequence of windows of a turning robot
(noisekit.estimation.efficient.sequence).

Noise-free windows give back the turn rate and the direction at the reference time; at high
SNR the direction's error has the turning robot's Cramer-Rao variance (every other parameter
unknown, direction stated at the end): the chi-square interval of the variance ratio
contains 1 (false alarm ALPHA = 1e-5 per check, fixed seed).
"""

import numpy as np
import pytest
import scipy.stats

from noisekit.estimation.efficient.sequence import sequence_estimate
from noisekit.estimation.evaluation import truth
from noisekit.estimation.fisher import cramer_rao, fisher_information
from noisekit.estimation.paper.orientation import angle_error
from noisekit.sensor.design import AXES, SensorDesign
from noisekit.sensor.forward import (
    oscillator_susceptibility,
    turning_derivatives,
    turning_readings,
)
from noisekit.study.design_bounds import SENSITIVITY_MODES, mode_sensitivities
from noisekit.study.montecarlo import efficient_on_array
from noisekit.study.sensor_array import SensorArray
from tests._stats import ALPHA

DESIGN = SensorDesign.from_coverage(30, 0.5, 1e-6)
WINDOW = 5e-3


@pytest.fixture(scope="module")
def setup(flow):
    est = efficient_on_array(flow, SensorArray(DESIGN, WINDOW, rotation=False))
    s = flow.split("test").iloc[[10, 150]]
    chi = oscillator_susceptibility(*(DESIGN.oscillator(a) for a in AXES))
    return est, s, flow.modes[flow.rows(s.index)][..., : SENSITIVITY_MODES + 1], chi


def _windows(setup, nw):
    est, s, modes, chi = setup
    kw = dict(windows=nw, interval=WINDOW, time=WINDOW, susceptibility=chi)
    return turning_readings(modes, s["psi"].to_numpy(), s["omega"].to_numpy(), 30, **kw), kw


@pytest.mark.parametrize("reference", ["start", "middle", "end"])
def test_noise_free_windows_give_the_turn_and_the_direction(setup, reference):
    est, s, _, _ = setup
    nw = 8
    mean, _ = _windows(setup, nw)
    e = sequence_estimate(est, mean, WINDOW, [1e-3, 1e-3], reference)
    t_ref = {"start": 0.0, "middle": 0.5, "end": 1.0}[reference] * nw * WINDOW
    t = truth(s.assign(psi=s["psi"] + s["omega"] * t_ref))
    np.testing.assert_allclose(e["omega"], s["omega"], rtol=1e-3)
    assert np.abs(angle_error(e["theta_wall"], t["theta_wall_true"].to_numpy())).max() < 1e-3


def test_sequence_direction_reaches_the_turning_bound_at_high_snr(setup, flow):
    est, s, modes, _ = setup
    nw = 8
    mean, kw = _windows(setup, nw)
    d_rp, d_d = mode_sensitivities(flow, s)
    sd = np.array([0.02, 0.02])
    deriv = turning_derivatives(modes, s["psi"].to_numpy(), s["omega"].to_numpy(), 30, d_rp,
                                d_d, s["u"].to_numpy(), reference=nw * WINDOW, **kw)
    crb = cramer_rao(fisher_information(deriv, sd, window_correlation=0.0))[:, 0]
    draws = 600
    rng = np.random.default_rng(5)
    k = scipy.stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], draws) / draws
    t = truth(s.assign(psi=s["psi"] + s["omega"] * nw * WINDOW))
    for g in range(len(s)):
        noisy = mean[g] + sd[:, None] * rng.standard_normal((draws, nw, 2, 30))
        e = sequence_estimate(est, noisy, WINDOW, sd, "end")["theta_wall"]
        ratio = np.mean(angle_error(e, t["theta_wall_true"].iloc[g]) ** 2) / crb[g] ** 2
        assert ratio / k[1] <= 1.0 <= ratio / k[0], (g, ratio, np.degrees(crb[g]))


def test_malformed_sequences_are_refused(setup):
    est = setup[0]
    with pytest.raises(ValueError, match="f must have shape"):
        sequence_estimate(est, np.ones((2, 30)), WINDOW, [0.1, 0.1])
    with pytest.raises(ValueError, match="reference must be one of"):
        sequence_estimate(est, np.ones((3, 2, 30)) + np.arange(30), WINDOW, [0.1, 0.1], "now")
    with pytest.raises(ValueError, match="window must lie in"):
        sequence_estimate(est, np.ones((3, 2, 30)) + np.arange(30), -1.0, [0.1, 0.1])
    with pytest.raises(ValueError, match="W >= 2 windows"):  # omega unidentified
        sequence_estimate(est, np.ones((1, 2, 30)) + np.arange(30), WINDOW, [0.1, 0.1])


def test_compiled_profile_equals_the_numpy_reference():
    """The compiled profiled likelihood (sequence._profiles) against the numpy reference
    (sequence._profile, one trial omega at a time) on random coefficients and templates, for
    M = 5 and 6 modes (the kernel's Horner chains go four at a time, with a remainder for odd
    M) and W = 1, 3 and 8 windows. Both compute the same expression; the kernel takes the
    exponentials as powers and sums in another order, so they agree to rounding (a few ulp,
    times the matched filter's Newton iteration): rtol 1e-11."""
    from noisekit.estimation.efficient.sequence import _profile, _profiles

    rng = np.random.default_rng(11)
    window = 5e-3
    w = np.array([2.0e3, 0.5e3])
    for m, nw in ((6, 1), (5, 3), (6, 8)):
        c = rng.standard_normal((9, nw, 2, m)) + 1j * rng.standard_normal((9, nw, 2, m))
        template = rng.standard_normal((2, m))
        trials = rng.normal(0.0, 150.0, (9, 7))
        trials[:, 0] = 0.0  # a robot that does not turn: sinc(0) = 1
        centres = window * (np.arange(nw) + 0.5)
        ref = np.stack([_profile(c, centres, trials[:, i], window, w, template)
                        for i in range(trials.shape[1])], axis=1)
        new = _profiles(np.ascontiguousarray(c.real).reshape(9, nw, -1),
                        np.ascontiguousarray(c.imag).reshape(9, nw, -1), trials, window, w,
                        template)
        np.testing.assert_allclose(new, ref, rtol=1e-11, err_msg=f"M = {m}, W = {nw}")


def test_compiled_joint_fit_equals_the_numpy_reference(setup):
    """The compiled normal equations of the joint fit (sequence._normal_equations_rows)
    against the numpy reference (sequence._normal_equations) at perturbed starts, and the
    whole estimator with both kernels against the estimator with both numpy references, on
    noisy windows at the study's noise (5 ms windows, reference design). h and g agree to
    rounding relative to their scale (sqrt(h_pp h_qq), sqrt(h_pp) |resid|); the estimates to
    1e-8 relative: Gauss-Newton readings that have not settled after its six steps amplify
    rounding (3e-10 measured on the tracking study's 10,000 noisy sequences)."""
    from unittest import mock

    from noisekit.estimation.efficient import sequence
    from noisekit.estimation.fourier import fourier_coefficients

    est, s, _, _ = setup
    nw = 4
    mean, _ = _windows(setup, nw)
    sd = SensorArray(DESIGN, WINDOW, rotation=False).noise_sd()
    rng = np.random.default_rng(7)
    noisy = mean[:, None] + sd[:, None] * rng.standard_normal((len(s), 15, nw, 2, 30))
    noisy = noisy.reshape(-1, nw, 2, 30)
    c = np.ascontiguousarray(fourier_coefficients(noisy, est.modes)[..., 1:])
    b = len(c)
    w = est.weights(sd)
    centres = WINDOW * (np.arange(nw) + 0.5)
    theta = rng.uniform(0.0, 2.0 * np.pi, b)
    omega = np.repeat(s["omega"].to_numpy(), 15) + rng.normal(0.0, 20.0, b)
    rp, d = rng.uniform(0.1, 0.6, b), rng.uniform(5.5, 9.5, b)
    r = est.surrogate.derivatives(rp, d)
    h_ref, g_ref = sequence._normal_equations(c, *r, theta, omega, centres, WINDOW, w)
    h, g = sequence._normal_equations_rows(c, *(np.ascontiguousarray(x) for x in r), theta,
                                           omega, centres, WINDOW, w)
    scale = np.sqrt(np.einsum("bpp->bp", h_ref))
    assert np.all(np.abs(h - h_ref) <= 1e-11 * scale[:, :, None] * scale[:, None, :])
    cost = np.sqrt(np.sum(w[:, None] * np.abs(c) ** 2, axis=(1, 2, 3)))  # >= |resid|
    assert np.all(np.abs(g - g_ref) <= 1e-11 * scale * cost[:, None])

    new = sequence.sequence_estimate(est, noisy, WINDOW, sd)
    with mock.patch.object(sequence, "_refine_omega", sequence._refine_omega_reference), \
            mock.patch.object(sequence, "_joint_fit", sequence._joint_fit_reference):
        ref = sequence.sequence_estimate(est, noisy, WINDOW, sd)
    for key in ref:
        np.testing.assert_allclose(new[key], ref[key], rtol=1e-8, atol=1e-12, err_msg=key)
