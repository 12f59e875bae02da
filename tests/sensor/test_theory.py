"""Exact propagator and finite-time reading statistics against independent methods."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from scipy.integrate import solve_ivp

from noisekit import SensorDesign
from noisekit.sensor.exact import mean_response
from noisekit.sensor.propagator import drift_matrix, transition
from noisekit.sensor.stress_history import stress_history
from noisekit.sensor.theory import (
    equilibrium_reading_variance,
    finite_time_correction,
    reading_mean,
    reading_variance,
)

BASE = SensorDesign.from_coverage(30, 0.5, 1e-6)
K_CRIT = BASE.spring_constant
REGIMES = {"underdamped": 25.0 * K_CRIT, "critical": None, "overdamped": 0.04 * K_CRIT}


def osc_for(regime):
    return SensorDesign.from_coverage(30, 0.5, 1e-6, stiffness=REGIMES[regime]).oscillator()


def var_a_equilibrium_closed_form(osc, t):
    """2 int_0^t (t - u) C_X(u) du, C_X(u) = (kT/k)(l1 e^{l2 u} - l2 e^{l1 u}) / (l1 - l2)."""
    l1, l2 = osc.eigenvalues
    kx = osc.thermal_energy / osc.stiffness

    def q(lam):
        return (np.exp(lam * t) - 1.0 - lam * t) / lam**2

    return float((2.0 * kx * (l1 * q(l2) - l2 * q(l1)) / (l1 - l2)).real)


@pytest.mark.parametrize("regime", ["underdamped", "overdamped"])
@pytest.mark.parametrize("t_over_tau", [0.3, 3.0, 30.0, 1e4])
def test_equilibrium_variance_matches_autocovariance_integral(regime, t_over_tau):
    osc = osc_for(regime)
    t = t_over_tau * osc.relaxation_time
    ours = reading_variance(osc, t, "equilibrium") / osc.calibration**2 * t**2
    assert ours == pytest.approx(var_a_equilibrium_closed_form(osc, t), rel=1e-7)


def quadrature_covariance(osc, h):
    """sigma^2 int_0^h e^{F u} e1 e1^T e^{F^T u} du by adaptive quadrature (no doubling)."""
    f = drift_matrix(osc)

    def integrand(u):
        col = scipy.linalg.expm(f * u)[:, 0] * osc.sigma
        return np.outer(col, col)

    return scipy.integrate.quad_vec(integrand, 0.0, h, epsrel=1e-12, epsabs=0.0)[0]


@pytest.mark.parametrize("regime", list(REGIMES))
@pytest.mark.parametrize("gamma_h", [1e-2, 1.0, 30.0, 300.0])
def test_transition_covariance_matches_quadrature(regime, gamma_h):
    osc = osc_for(regime)
    h = gamma_h / osc.gamma
    ours, ref = transition(osc, h).cov, quadrature_covariance(osc, h)
    scale = np.sqrt(np.outer(np.diag(ref), np.diag(ref)))
    assert np.max(np.abs(ours - ref) / scale) < 1e-9


@pytest.mark.parametrize("regime", list(REGIMES))
def test_transition_semigroup(regime):
    # Two steps h1 then h2 must equal one step h1 + h2 (Chapman-Kolmogorov for Gaussians).
    osc = osc_for(regime)
    h1, h2 = 0.7 / osc.gamma, 2.9 / osc.gamma
    a, b, c = transition(osc, h1), transition(osc, h2), transition(osc, h1 + h2)
    np.testing.assert_allclose(b.phi @ a.phi, c.phi, rtol=1e-9, atol=1e-12 * np.abs(c.phi).max())
    cov = b.phi @ a.cov @ b.phi.T + b.cov
    scale = np.sqrt(np.outer(np.diag(c.cov), np.diag(c.cov)))
    assert np.max(np.abs(cov - c.cov) / scale) < 1e-9
    b0 = b.phi @ a.b0 + b.b0  # constant drive over both steps
    np.testing.assert_allclose(b0, c.b0, rtol=1e-9)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_equilibrium_is_stationary_under_transition(regime):
    # Equipartition is a fixed point: E P E^T + Q = P for (V, X).
    osc = osc_for(regime)
    tr = transition(osc, 3.0 / osc.gamma)
    p = osc.stationary_covariance
    after = tr.phi[:2, :2] @ p @ tr.phi[:2, :2].T + tr.cov[:2, :2]
    scale = np.sqrt(np.outer(np.diag(p), np.diag(p)))
    assert np.max(np.abs(after - p) / scale) < 1e-12


def deterministic_a(osc, t, alpha_of_t, y0):
    """Mean A(t) by a high-accuracy ODE solve of the noise-free eq. "noise"."""

    def rhs(s, y):
        v, x, _ = y
        return [alpha_of_t(s) - osc.gamma * v - osc.omega2 * x, v, x]

    # Equilibrium units keep the tolerances meaningful.
    sol = solve_ivp(rhs, (0.0, t), y0, method="Radau", rtol=1e-11,
                    atol=[1e-14 * abs(osc.alpha(1.0)) / osc.gamma,
                          1e-14 * abs(osc.alpha(1.0)) / osc.omega2,
                          1e-14 * abs(osc.alpha(1.0)) / osc.omega2 * t],
                    jac=lambda s, y: [[-osc.gamma, -osc.omega2, 0], [1, 0, 0], [0, 1, 0]])
    return sol.y[2, -1]


@pytest.mark.parametrize("regime", list(REGIMES))
@pytest.mark.parametrize("start", ["rest", "equilibrium"])
def test_reading_mean_matches_ode(regime, start):
    osc = osc_for(regime)
    t, p = 5.0 * osc.relaxation_time, 1.3
    y0 = [0.0, osc.alpha(p) / osc.omega2 if start == "equilibrium" else 0.0, 0.0]
    a = deterministic_a(osc, t, lambda s: osc.alpha(p), y0)
    assert reading_mean(osc, p, t, start) == pytest.approx(osc.calibration * a / t, rel=1e-8)


def test_reading_mean_from_equilibrium_is_the_stress():
    # alpha / omega^2 calibrated is p for any averaging time.
    osc = osc_for("critical")
    for t in (1e-9, 1e-7, 5e-3):
        assert reading_mean(osc, 2.5, t, "equilibrium") == pytest.approx(2.5, rel=1e-12)


@pytest.mark.parametrize("regime", [pytest.param(r, marks=pytest.mark.slow)
                                    if r != "critical" else r for r in REGIMES])
def test_history_mean_matches_ode(regime):  # under- and overdamped: slow (31 s)
    # Piecewise-linear stress history: exact propagation through every piece vs an ODE solve.
    osc = osc_for(regime)
    t = 12.0 * osc.relaxation_time
    grid = np.linspace(0.0, t, 17)
    values = 1.0 + 0.6 * np.sin(2 * np.pi * 2.5 * grid / t) + 0.3 * (grid / t) ** 2
    history = stress_history(values[None, :], t, grid)
    for start in ("rest", "equilibrium"):
        ours = mean_response(osc, history, start)[0]
        y0 = [0.0, osc.alpha(values[0]) / osc.omega2 if start == "equilibrium" else 0.0, 0.0]
        ref = deterministic_a(osc, t, lambda s: osc.alpha(np.interp(s, grid, values)), y0)
        assert ours == pytest.approx(ref, rel=1e-7)


@pytest.mark.parametrize("regime", list(REGIMES))
def test_long_time_limit_is_the_papers_formula(regime):
    # Var[A/t] -> sigma^2 / (omega^4 t), with the derived 1/t correction.
    osc = osc_for(regime)
    for t_over_tau in (1e2, 1e4, 1e6):
        t = t_over_tau * osc.relaxation_time
        ratio = reading_variance(osc, t, "equilibrium") / equilibrium_reading_variance(osc, t)
        assert ratio == pytest.approx(1.0 - finite_time_correction(osc, t), rel=1e-9)
    t = 1e6 * osc.relaxation_time
    assert reading_variance(osc, t, "rest") == pytest.approx(
        equilibrium_reading_variance(osc, t), rel=1e-5)


def test_rest_start_variance_below_equilibrium_start():
    # Starting at rest removes the initial thermal fluctuation: strictly less variance.
    osc = osc_for("critical")
    for t in np.geomspace(0.1, 100, 7) * osc.relaxation_time:
        assert reading_variance(osc, t, "rest") < reading_variance(osc, t, "equilibrium")
