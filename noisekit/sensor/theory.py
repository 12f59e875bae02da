"""Exact finite-time statistics of one time-averaged reading under constant stress.

The reading of an averaging time t is A(t)/t (m); calibrated, k A(t) / (t s^2) (Pa). Both are
Gaussian. The sensor starts either at rest (V = X = 0) or from the equilibrium distribution
for the initial stress (V ~ N(0, kB T/m), X ~ N(alpha/omega^2, kB T/k)). The exact values come
from the one-step transition of :mod:`noisekit.sensor.propagator` over the whole averaging time.

The paper's closed form (appendix "Sensor Noise"), valid for t >> relaxation time, is
Var[A/t] = sigma^2 / (omega^4 t); in stress units 2 kB T g eta / (s^3 t). From equilibrium
the exact variance is

    Var[A(t)] = (kB T / k) [2 gamma t / omega^2 - 2 (gamma^2 - omega^2) / omega^4] + O(e^{-t/tau}),

so the equilibrium formula overstates the variance by the relative amount
(gamma / omega^2 - 1 / gamma) / t (derived from the stationary autocovariance of X; see
:func:`finite_time_correction`).
"""

from __future__ import annotations

import numpy as np

from ..validation import require_physical
from .design import Oscillator, check_oscillator
from .propagator import transition

STARTS = ("rest", "equilibrium")


def check_start(start: str) -> str:
    """Validate the initial-condition name."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}; got {start!r}")
    return start


def initial_mean(osc: Oscillator, stress: float | np.ndarray, start: str) -> np.ndarray:
    """Mean of the initial state (V, X, A) for ``start``; last axis has length 3."""
    check_start(start)
    stress = np.asarray(stress, dtype=float)
    y0 = np.zeros(stress.shape + (3,))
    if start == "equilibrium":
        y0[..., 1] = osc.alpha(stress) / osc.omega2
    return y0


def initial_covariance(osc: Oscillator, start: str) -> np.ndarray:
    """Covariance of the initial state (V, X, A) for ``start``."""
    check_start(start)
    p0 = np.zeros((3, 3))
    if start == "equilibrium":
        p0[:2, :2] = osc.stationary_covariance
    return p0


def displacement_variance(osc: Oscillator, time: float, start: str = "equilibrium") -> float:
    """Exact Var[A(t)/t], m^2, for an averaging time ``time`` (s)."""
    check_oscillator(osc)
    time = require_physical("time", time)
    tr = transition(osc, time)
    p0 = initial_covariance(osc, start)
    var_a = (tr.phi @ p0 @ tr.phi.T + tr.cov)[2, 2]
    return float(var_a) / time**2


def reading_variance(osc: Oscillator, time: float, start: str = "equilibrium") -> float:
    """Exact variance of one calibrated reading k A(t) / (t s^2), Pa^2."""
    check_oscillator(osc)
    return osc.calibration**2 * displacement_variance(osc, time, start)


def reading_mean(osc: Oscillator, stress: float, time: float, start: str = "equilibrium") -> float:
    """Exact mean of one calibrated reading under constant ``stress`` (Pa), Pa.

    From equilibrium it is the stress itself; from rest the sensor lags while it relaxes,
    giving p (1 - [b_V + gamma b_X] / t) with b the step response of (V, X) (module
    :mod:`noisekit.sensor.propagator`), about p (1 - gamma / (omega^2 t)) for t >> relaxation time.
    """
    check_oscillator(osc)
    time = require_physical("time", time)
    stress = require_physical("stress", stress)
    tr = transition(osc, time)
    y0 = initial_mean(osc, stress, start)
    a_t = tr.phi[2] @ y0 + tr.b0[2] * osc.alpha(stress)
    return float(osc.calibration * a_t / time)


def equilibrium_reading_variance(osc: Oscillator, time: float) -> float:
    """The paper's long-time variance of a calibrated reading, calib^2 sigma^2/(omega^4 t), Pa^2."""
    check_oscillator(osc)
    time = require_physical("time", time)
    return osc.calibration**2 * osc.sigma**2 / (osc.omega2**2 * time)


def finite_time_correction(osc: Oscillator, time: float) -> float:
    """Leading relative error of the equilibrium variance formula, started from equilibrium.

    Exact / equilibrium = 1 - (gamma / omega^2 - 1 / gamma) / t + O(e^{-t/tau}) (module
    docstring); returns the second term, (gamma / omega^2 - 1 / gamma) / t.
    """
    check_oscillator(osc)
    time = require_physical("time", time)
    return (osc.gamma / osc.omega2 - 1.0 / osc.gamma) / time
