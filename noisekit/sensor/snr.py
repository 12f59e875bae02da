"""Signal-to-noise ratios: the paper's closed forms, the exact finite-time value, Monte Carlo.

SNR is mean^2 / variance of a reading (paper, appendix "Sensor Noise").

* eq. "signal to noise":          SNR = alpha^2 t / sigma^2
* eq. "signal to noise 2":        SNR = p^2 s^3 t / (2 kB T g eta)
* eq. "signal to noise multiple": SNR_n = (4 p^2 r^3 t / (kB T g eta)) sqrt((pi lambda)^3 / n),
  which is n times eq. "signal to noise 2" with s^2 = 4 pi r^2 lambda / n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.stats

from ..validation import (
    require_count,
    require_in_range,
    require_physical,
    require_real_array,
)
from .constants import BOLTZMANN
from .design import Oscillator, check_oscillator
from .theory import reading_mean, reading_variance


def snr_oscillator(osc: Oscillator, stress: float, time: float) -> float:
    """Eq. "signal to noise": alpha^2 t / sigma^2 (dimensionless)."""
    check_oscillator(osc)
    time = require_physical("time", time)
    stress = require_physical("stress", stress)
    return float(osc.alpha(stress) ** 2 * time / osc.sigma**2)


def snr_single(
    stress: float, size: float, time: float, shape: float = 8.0,
    temperature: float = 310.0, viscosity: float = 1.0e-3,
) -> float:
    """Eq. "signal to noise 2": p^2 s^3 t / (2 kB T g eta); SI units, dimensionless."""
    stress = require_physical("stress", stress)
    size = require_physical("size", size)
    time = require_physical("time", time)
    shape = require_physical("shape", shape)
    temperature = require_physical("temperature", temperature)
    viscosity = require_physical("viscosity", viscosity)
    return stress**2 * size**3 * time / (2.0 * BOLTZMANN * temperature * shape * viscosity)


def snr_multiple(
    stress: float, count: int, coverage: float, time: float, robot_radius: float = 1.0e-6,
    shape: float = 8.0, temperature: float = 310.0, viscosity: float = 1.0e-3,
) -> float:
    """Eq. "signal to noise multiple": (4 p^2 r^3 t / (kB T g eta)) sqrt((pi lambda)^3 / n)."""
    stress = require_physical("stress", stress)
    count = require_count("count", count, 1)
    coverage = require_in_range("coverage", coverage, 0.0, 1.0)
    robot_radius = require_physical("robot_radius", robot_radius)
    time = require_physical("time", time)
    shape = require_physical("shape", shape)
    temperature = require_physical("temperature", temperature)
    viscosity = require_physical("viscosity", viscosity)
    return (4.0 * stress**2 * robot_radius**3 * time / (BOLTZMANN * temperature * shape * viscosity)
            * math.sqrt((math.pi * coverage) ** 3 / count))


def snr_exact(osc: Oscillator, stress: float, time: float, start: str = "equilibrium") -> float:
    """Exact finite-time SNR of one reading: mean^2 / variance (:mod:`noisekit.sensor.theory`)."""
    return reading_mean(osc, stress, time, start) ** 2 / reading_variance(osc, time, start)


def to_db(snr: float) -> float:
    """10 log10(SNR), dB; -inf for SNR = 0 (no stress, or one whose square underflows)."""
    snr = float(snr)
    if not snr >= 0.0:
        raise ValueError(f"snr must be >= 0 to be expressed in dB; got {snr!r}")
    return 10.0 * math.log10(snr) if snr > 0.0 else -math.inf


@dataclass(frozen=True)
class SNREstimate:
    """Monte Carlo SNR with a confidence interval (``level``, two-sided)."""

    snr: float
    low: float
    high: float
    level: float
    samples: int


#: t statistic beyond which scipy's noncentral t distribution returns NaN (measured at 1e6,
#: with a cost linear in t: 1.6 s per call at 1e8); the normal approximation is used there.
NCT_LIMIT = 1e6


def snr_monte_carlo(readings, level: float = 0.95) -> SNREstimate:
    """SNR = mean^2 / variance of Gaussian readings, with an exact confidence interval.

    For N Gaussian readings, sqrt(N) * mean / sd follows a noncentral t distribution with
    N - 1 degrees of freedom and noncentrality sqrt(N) mu / sigma; inverting it in the
    noncentrality gives an exact interval for |mu| / sigma and hence for SNR = (mu/sigma)^2.
    """
    x = require_real_array("readings", readings).ravel()
    n = x.size
    if n < 3:
        raise ValueError(f"readings must hold at least 3 values; got {n}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"readings must be finite (no NaN or inf); got {n - np.isfinite(x).sum()} "
                         "non-finite values")
    level = require_in_range("level", level, 0.0, 1.0, high_open=True)
    mean, sd = float(np.mean(x)), float(np.std(x, ddof=1))
    if sd == 0.0:
        raise ValueError("readings have zero variance; SNR is undefined")
    tstat = math.sqrt(n) * abs(mean) / sd
    df = n - 1
    alpha = 1.0 - level
    # Standard deviation of the t statistic near delta = tstat (large-sample noncentral t).
    spread = math.sqrt(1.0 + tstat**2 / (2.0 * df))

    def delta_for(prob: float) -> float:
        # noncentrality delta with P(T <= tstat; delta) = prob (decreasing in delta)
        f = lambda d: scipy.stats.nct.cdf(tstat, df, d) - prob  # noqa: E731
        lo, hi = tstat - 12.0 * spread, tstat + 12.0 * spread
        normal = tstat - scipy.stats.norm.ppf(prob) * spread
        if tstat > NCT_LIMIT:
            return normal  # where scipy's noncentral t gives NaN anyway, after seconds
        f_lo, f_hi = f(lo), f(hi)
        if not (math.isfinite(f_lo) and math.isfinite(f_hi)):
            return normal  # scipy's noncentral t gives up far out: normal approximation
        if f_lo < 0.0:
            return lo
        if f_hi > 0.0:
            return hi
        try:
            return scipy.optimize.brentq(f, lo, hi, xtol=1e-10 * spread)
        except ValueError:  # a NaN inside the bracket
            return normal

    d_high = delta_for(alpha / 2.0)
    d_low = delta_for(1.0 - alpha / 2.0)
    low = max(d_low, 0.0) ** 2 / n
    high = max(d_high, 0.0) ** 2 / n
    return SNREstimate(snr=mean**2 / sd**2, low=low, high=high, level=level, samples=n)


def snr_from_residuals(residuals, stress: float = 1.0, count: int = 1,
                       level: float = 0.95) -> SNREstimate:
    """SNR_n = n p^2 / sigma_hat^2 from readings minus their known noise-free means.

    With the mean known, N sigma_hat^2 / sigma^2 follows chi^2 with N degrees of freedom
    (sigma_hat^2 = mean of squared residuals), which gives an exact interval. ``count`` = n
    sensors whose independent readings the SNR_n of eq. "signal to noise multiple" counts.
    """
    r = np.asarray(residuals, dtype=float).ravel()
    if r.size < 2 or not np.all(np.isfinite(r)):
        raise ValueError("residuals must hold at least 2 finite values")
    level = require_in_range("level", level, 0.0, 1.0, high_open=True)
    count = require_count("count", count, 1)
    var = float(np.mean(r**2))
    if var == 0.0:
        raise ValueError("residuals are all zero; SNR is infinite")
    snr = count * stress**2 / var
    alpha = 1.0 - level
    n = r.size
    low = float(snr * scipy.stats.chi2.ppf(alpha / 2.0, n) / n)
    high = float(snr * scipy.stats.chi2.ppf(1.0 - alpha / 2.0, n) / n)
    return SNREstimate(snr=snr, low=low, high=high, level=level, samples=n)
