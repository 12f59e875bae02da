"""Mean reading of a sensor under a sinusoidal stress (the rotating robot's drive).

A sensor on a robot turning at omega_r sees each Fourier mode k of the vessel-frame pattern
as a stress p_hat exp(i nu tau) with nu = k omega_r. In the periodic steady state of the mean
of eq. "noise" (the sensor has been sensing for many relaxation times, so the start-up
transient has died out) the displacement is X = chi(nu) p_hat s^2 / k exp(i nu tau) with the
normalised susceptibility

    chi(nu) = omega^2 / (omega^2 - nu^2 + i gamma nu),

and the calibrated reading k A(t) / (t s^2) over [0, t] averages it:

    E[reading] = p_hat chi(nu) (exp(i nu t) - 1) / (i nu t)
               = p_hat chi(nu) exp(i nu t / 2) sinc(nu t / 2).

chi -> 1 for nu << gamma, omega: the sensor follows the stress with a lag gamma / omega^2
(4 / gamma = 0.1 us at critical damping). The thermal noise is independent of the drive
(linear SDE), so it is added separately with the exact finite-time variance
(``theory.reading_variance``, thermal-equilibrium start).
"""

from __future__ import annotations

import numpy as np

from .design import Oscillator

__all__ = ["susceptibility", "window_average", "mean_reading_factor"]


def susceptibility(osc: Oscillator, nu) -> np.ndarray:
    """chi(nu) = omega^2 / (omega^2 - nu^2 + i gamma nu) (dimensionless); nu in rad/s."""
    nu = np.asarray(nu, dtype=float)
    return osc.omega2 / (osc.omega2 - nu**2 + 1j * osc.gamma * nu)


def window_average(nu, time: float) -> np.ndarray:
    """(1/t) int_0^t exp(i nu tau) dtau = exp(i nu t / 2) sinc(nu t / 2)."""
    half = 0.5 * np.asarray(nu, dtype=float) * time
    return np.exp(1j * half) * np.sinc(half / np.pi)  # numpy's sinc(x) = sin(pi x)/(pi x)


def mean_reading_factor(osc: Oscillator, nu, time: float) -> np.ndarray:
    """E[reading] / p_hat for the drive p_hat exp(i nu tau) averaged over [0, time] s."""
    return susceptibility(osc, nu) * window_average(nu, time)
