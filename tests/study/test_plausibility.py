"""The efficient family's calibrated plausibility flag (issue 21 item 3): the chi-square
misfit of the readings against the fitted pattern (``EfficientEstimator.implausible``, level
1 %), in the Monte Carlo and on patterns outside the stored set's family.

Independent expectations: (1) on readings the model explains, p-values are uniform, so the
flag's false-alarm rate on the stored test split is its level, 1 %; the issue asks for 0.5x
to 2x of it, the band asserted (its sampling spread over 200 geometries x 30 realizations is
about 0.15 %, so an exact flag leaves the band with probability below 1e-6); (2) a geometry
outside the sampling recipe's support, a 0.3 um robot-wall gap (d = 6 um, y_c = 1.7 um; the
recipe keeps 0.5 um), whose noise-free pattern lies a non-centrality lambda = 40 (at 5 ms)
from every (rp, d) of the prior, is flagged with the power of chi-square(20, lambda) at 1 %,
0.96: at least 90 % of 200 draws are asserted (binomial: P(<= 180 | 0.96) ~ 1e-5)."""

import numpy as np
import pytest

from noisekit.estimation.efficient.estimator import FLAG_LEVEL
from noisekit.estimation.fourier import fourier_coefficients
from noisekit.sensor.design import SensorDesign
from noisekit.study.montecarlo import efficient_on_array, monte_carlo
from noisekit.study.patterns import vessel_modes
from noisekit.study.sensor_array import SensorArray


def test_the_flags_false_alarm_rate_on_the_test_split_is_its_level(flow):
    array = SensorArray(SensorDesign.reference(), 5e-3, rotation=False)
    mc = monte_carlo(flow, array, realizations=30, seed=11, variants=("efficient",))
    rate = mc.estimates["flagged"].mean()
    assert FLAG_LEVEL == 0.01 and 0.5 * FLAG_LEVEL <= rate <= 2.0 * FLAG_LEVEL, rate


@pytest.mark.parametrize("d, y_c, least", [(6.0, 1.7, 0.9), (6.0, 1.4, None)])
def test_a_pattern_outside_the_prior_is_flagged_and_one_inside_is_not(flow, d, y_c, least):
    """d = 6, y_c = 1.4 (gap 0.6 um, inside the recipe) is the control: flagged at the
    false-alarm rate (at most 5 % of 200 draws asserted: P(> 10 | 0.01) ~ 1e-5)."""
    from flowdata import solve_vessel

    sol = solve_vessel(d, y_c, 1000.0)
    phi = 2 * np.pi * np.arange(720) / 720
    modes = np.repeat(vessel_modes(*sol.traction_at(phi))[None], 10, axis=0)
    rng = np.random.default_rng(5)
    array = SensorArray(SensorDesign.reference(), 5e-3, rotation=False)
    psi = rng.uniform(0.0, 2 * np.pi, 10)
    f = array.readings(modes, psi, np.full(10, sol.omega), 20, rng)[0].reshape(-1, 2, array.n)
    est = efficient_on_array(flow, array)
    weights = est.weights(array.noise_sd())
    e = est.estimate(f, weights=weights)
    flagged = est.implausible(fourier_coefficients(f, est.modes), e, weights).mean()
    if least is None:
        assert flagged <= 0.05
    else:
        assert flagged >= least
