"""Angular velocity from the shift of the stress pattern (paper, section "Angular Velocity"
and appendix "Estimating Angular Velocity").

The correlation over the circle of the interpolated pattern at t with the one at t + dt
shifted by Delta (both interpolations, equation "interpolation", mean removed) is

    R_s(Delta) = Re sum_{k=1}^M conj(c_k,s(t)) c_k,s(t+dt) exp(-i k Delta)
                 / sqrt(sum_k |c_k,s(t)|^2 sum_k |c_k,s(t+dt)|^2),

the exact Pearson correlation of f_s(theta, t) with f_s(theta + Delta, t + dt) over uniform
theta. Delta_s maximises R_s continuously; omega = -mean_s(Delta_s) / dt because the
pattern seen from the front moves backwards as the robot turns (f(theta + Delta, t + dt) =
f(theta, t) with Delta = -omega dt).
"""

from __future__ import annotations

import numpy as np

from ...validation import require_positive
from ..fourier import check_coefficients, trigonometric_maximum
from .orientation import angle_error

__all__ = ["pattern_shift", "angular_velocity"]


def _check_pair(c0, c1):
    c0 = check_coefficients(c0)
    c1 = check_coefficients(c1)
    if c0.shape != c1.shape:
        raise ValueError(f"c0 and c1 must have the same shape; got {c0.shape} and {c1.shape}")
    return c0, c1


def pattern_shift(c0, c1):
    """(Delta_s, R_s(Delta_s)) per component: shapes (..., 2), Delta in [-pi, pi) rad."""
    return _pattern_shift(*_check_pair(c0, c1))


def _pattern_shift(c0: np.ndarray, c1: np.ndarray):
    a, b = c0[..., 1:], c1[..., 1:]
    norm = np.sqrt(np.sum(np.abs(a) ** 2, axis=-1) * np.sum(np.abs(b) ** 2, axis=-1))
    if np.any(norm == 0):
        raise ValueError("c0, c1: pattern shift is undefined for a pattern with no mode k >= 1")
    poly = np.concatenate([np.zeros_like(a[..., :1]), np.conj(a) * b], axis=-1)
    shift, value = trigonometric_maximum(poly / norm[..., None])
    return angle_error(shift, 0.0), value


def angular_velocity(c0, c1, dt: float, *, check: bool = True):
    """(omega in rad/s, per-component maximal correlations (..., 2)).

    ``c0``, ``c1``: coefficients (..., 2, M + 1) of readings ``dt`` seconds apart. The shift
    is the average of the normal and tangential shifts (paper's choice), averaged on the
    circle so that shifts straddling +-pi combine correctly. ``check=False``: the arguments
    checked by the caller.
    """
    if check:
        dt = require_positive("dt", dt)
        c0, c1 = _check_pair(c0, c1)
    shift, corr = _pattern_shift(c0, c1)
    mean_shift = shift[..., 0] + 0.5 * angle_error(shift[..., 1], shift[..., 0])
    return -angle_error(mean_shift, 0.0) / dt, corr
