"""The batch fit over a sequence of windows of a turning robot (noisekit.estimation.sequence).

Noise-free windows give back the turn rate and the direction at the reference time; at high
SNR the direction's error has the turning robot's Cramer-Rao variance (every other parameter
unknown, direction stated at the end): the chi-square interval of the variance ratio
contains 1 (false alarm ALPHA = 1e-5 per check, fixed seed).
"""

import numpy as np
import pytest
import scipy.stats

from noisekit.estimation.bounds import cramer_rao, fisher_information
from noisekit.estimation.evaluation import truth
from noisekit.estimation.orientation import angle_error
from noisekit.estimation.reading_derivatives import (
    oscillator_susceptibility,
    turning_derivatives,
    turning_readings,
)
from noisekit.estimation.sequence import sequence_estimate
from noisekit.sensor.design import AXES, SensorDesign
from noisekit.study.information import SENSITIVITY_MODES, mode_sensitivities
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
