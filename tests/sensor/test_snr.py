"""SNR: the paper's closed forms, the exact finite-time value, scaling laws, Monte Carlo CI."""

import math

import numpy as np
import pytest
import scipy.stats

from noisekit import Fluid, SensorDesign, simulate_exact
from noisekit.sensor.snr import (
    snr_exact,
    snr_monte_carlo,
    snr_multiple,
    snr_oscillator,
    snr_single,
    to_db,
)
from noisekit.sensor.theory import finite_time_correction
from tests._stats import ALPHA

PAPER = SensorDesign.from_coverage(30, 0.5, 1e-6)


def test_paper_snr_n():
    # Paper, appendix "Sensor Noise": SNR_n ~ 210 (23 dB) for n=30, lambda=0.5, p=1 Pa, t=5 ms.
    value = snr_multiple(1.0, 30, 0.5, 5e-3)
    assert 200 <= value <= 220
    assert to_db(value) == pytest.approx(23.0, abs=0.5)


def test_closed_forms_agree():
    # "signal to noise multiple" is n x "signal to noise 2" with s^2 = 4 pi r^2 lambda / n,
    # and "signal to noise 2" is "signal to noise" with alpha = p s^2 / m, sigma from FDT.
    osc = PAPER.oscillator()
    single = snr_single(1.0, PAPER.size, 5e-3)
    assert snr_oscillator(osc, 1.0, 5e-3) == pytest.approx(single, rel=1e-13)
    assert snr_multiple(1.0, 30, 0.5, 5e-3) == pytest.approx(30 * single, rel=1e-13)


@pytest.mark.parametrize("stiffness_factor", [1e-2, 0.3, 1.0, 10.0, 1e2])
@pytest.mark.parametrize("density", [300.0, 1000.0, 8000.0])
def test_long_time_snr_independent_of_stiffness_and_mass(stiffness_factor, density):
    d = SensorDesign.from_coverage(30, 0.5, 1e-6, density=density)
    d = SensorDesign.from_coverage(30, 0.5, 1e-6, density=density,
                                   stiffness=stiffness_factor * d.spring_constant)
    osc = d.oscillator()
    t = 0.5  # long compared with every relaxation time here (soft springs relax slowly)
    exact = snr_exact(osc, 1.0, t, "equilibrium")
    closed = snr_single(1.0, d.size, t)
    # Exact / closed = 1 / (1 - c) with the derived finite-time correction c << 1.
    c = finite_time_correction(osc, t)
    assert c < 1e-3
    assert exact == pytest.approx(closed / (1.0 - c), rel=1e-9)


def test_finite_time_snr_falls_below_closed_form_at_short_times():
    osc = PAPER.oscillator()
    tau = osc.relaxation_time
    ratios = [snr_exact(osc, 1.0, k * tau, "rest") / snr_oscillator(osc, 1.0, k * tau)
              for k in (0.5, 2, 10, 100, 1e4)]
    assert all(np.diff(ratios) > 0)  # converges upward to the closed form
    assert ratios[0] < 1.0 and abs(ratios[-1] - 1) < 1e-3


def fitted_exponent(xs, make_osc, t_of=lambda x: 5e-3, n=40_000, seed=0):
    """log-log slope of Monte Carlo SNR (exact path) and its standard error."""
    logs, weights = [], []
    for i, x in enumerate(xs):
        osc = make_osc(x)
        r = simulate_exact(osc, np.full(n, 1.0), t_of(x), start="equilibrium", seed=seed + i)
        est = snr_monte_carlo(r.stress)
        logs.append(math.log(est.snr))
        # Var[SNR_hat] ~ (4 SNR + 2 SNR^2) / n  =>  Var[log SNR_hat] ~ (4 / SNR + 2) / n
        weights.append(n / (4.0 / est.snr + 2.0))
    lx, ly, w = np.log(xs), np.array(logs), np.array(weights)
    slope = np.polyfit(lx, ly, 1, w=np.sqrt(w))[0]
    xm = np.sum(w * lx) / np.sum(w)
    return slope, 1.0 / math.sqrt(np.sum(w * (lx - xm) ** 2))


K = scipy.stats.norm.isf(ALPHA / 2)  # 4.4 standard errors: false alarm 1e-5 per exponent


@pytest.mark.parametrize(
    "name, xs, make, t_of, expected",
    [
        ("size", [2e-7, 3e-7, 4.5e-7, 7e-7], lambda s: SensorDesign(size=s).oscillator(),
         None, 3.0),
        ("time", [1e-4, 1e-3, 1e-2], lambda t: PAPER.oscillator(), lambda t: t, 1.0),
        ("shape", [3.0, 8.0, 20.0], lambda g: SensorDesign(size=PAPER.size, shape_normal=g)
         .oscillator(), None, -1.0),
        ("viscosity", [5e-4, 1e-3, 4e-3], lambda eta: SensorDesign(
            size=PAPER.size, fluid=Fluid(viscosity=eta)).oscillator(), None, -1.0),
    ],
)
def test_monte_carlo_scaling_exponents(name, xs, make, t_of, expected):
    # Equation "signal to noise 2" at fixed stress: SNR ~ s^3 t / (g eta).
    slope, se = fitted_exponent(xs, make, t_of or (lambda x: 5e-3))
    assert abs(slope - expected) < K * se, (name, slope, se)


def test_viscosity_scaling_at_fixed_flow_speed():
    # Stresses scale as p ~ u eta, so at fixed flow speed SNR ~ eta (paper, "Sensor Noise").
    etas = np.array([5e-4, 1e-3, 4e-3])
    snrs = [snr_single(1.0 * eta / 1e-3, PAPER.size, 5e-3, viscosity=eta) for eta in etas]
    assert np.polyfit(np.log(etas), np.log(snrs), 1)[0] == pytest.approx(1.0, abs=1e-12)


def test_confidence_interval_coverage():
    # 95 % intervals from 2000 independent Gaussian data sets of 30 readings: the number that
    # cover the true SNR is Binomial(2000, 0.95); accept inside its central 1 - 1e-5 range.
    rng = np.random.default_rng(123)
    trials, true = 2000, 2.25
    covered = 0
    for _ in range(trials):
        est = snr_monte_carlo(rng.normal(1.5, 1.0, 30))
        covered += est.low <= true <= est.high
    lo, hi = scipy.stats.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], trials, 0.95)
    assert lo <= covered <= hi, covered


def test_snr_monte_carlo_bad_input():
    with pytest.raises(ValueError, match="at least 3"):
        snr_monte_carlo([1.0, 2.0])
    with pytest.raises(ValueError, match="zero variance"):
        snr_monte_carlo([1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="coverage"):
        snr_multiple(1.0, 30, 1.5, 5e-3)
    with pytest.raises(ValueError, match="count"):
        snr_multiple(1.0, 0, 0.5, 5e-3)


def test_zero_snr_is_minus_infinity_db():
    """Found by tests/test_fuzz.py: noisekit snr --stress 0 (or 1e-300) failed with "math
    domain error"; an SNR of 0 is -inf dB (null in JSON), a negative one is refused."""
    assert to_db(0.0) == -math.inf
    with pytest.raises(ValueError, match="snr must be >= 0"):
        to_db(-1.0)
    with pytest.raises(ValueError, match="snr must be >= 0"):
        to_db(float("nan"))


def test_monte_carlo_interval_of_a_huge_snr():
    """Found by tests/test_fuzz.py: at t statistics beyond 1e6 scipy's noncentral t returns
    NaN after seconds per call (13 s for noisekit simulate --size 0.01); the normal
    approximation, which was the result anyway, is now used there directly."""
    x = 1.0 + 1e-9 * np.random.default_rng(5).standard_normal(1000)
    est = snr_monte_carlo(x)
    assert est.low < est.snr < est.high
    spread = math.sqrt(1.0 + 1000 * est.snr / (2.0 * 999))
    t = math.sqrt(1000 * est.snr)
    z = scipy.stats.norm.ppf(0.975)
    assert est.low == pytest.approx((t - z * spread) ** 2 / 1000, rel=1e-12)
    assert est.high == pytest.approx((t + z * spread) ** 2 / 1000, rel=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_monte_carlo_refuses_non_finite_readings(bad):
    """Issue 20: snr_monte_carlo returned NaN on a NaN reading (and an infinite SNR interval
    on an infinite one); now such readings are refused, naming the parameter."""
    x = np.append(np.random.default_rng(1).standard_normal(99) + 3.0, bad)
    with pytest.raises(ValueError, match="readings must be finite"):
        snr_monte_carlo(x)
    for junk in (None, ["a", "b", "c"], [1.0, 2.0, 3.0j]):
        with pytest.raises(ValueError, match="readings must be an array of real numbers"):
            snr_monte_carlo(junk)
