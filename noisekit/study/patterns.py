"""Noise-free stress patterns at the sensors, from the stored flow solutions.

The vessel-frame pattern of each stored state (720 angles phi_j = 2 pi j / 720, Pa) is held
as its Fourier series F_s(phi) = sum_{|k| <= K} D_{k,s} exp(i k phi), D_{-k} = conj(D_k).
Sensor j of a robot with orientation psi sits at phi = psi + theta_j, theta_j = 2 pi j / n
(DESIGN.md). A robot turning at omega while it averages over [0, t] reads the time average

    (1/t) int_0^t F(psi + omega tau + theta_j) dtau
        = sum_k D_k exp(i k (psi + theta_j + omega t / 2)) sinc(k omega t / 2),

with sinc(x) = sin(x) / x: exact for the quasi-static pattern, whose vessel-frame shape is
steady in a straight vessel (v_y = 0, so the robot keeps its distance to the wall; the stored
motion pairs confirm it to 6e-14 Pa). The stored patterns are band-limited: over the whole
set |D_k| < 2e-14 Pa for k > 60 and < 2e-16 Pa for k > 96, so K = ``VESSEL_MODES`` = 96 is
exact to round-off (test).
"""

from __future__ import annotations

import numpy as np

from ..sensor.forward import evaluate_modes
from ..sensor.response import window_average
from ..validation import require_count

__all__ = ["VESSEL_MODES", "vessel_modes", "sensor_stresses"]

VESSEL_MODES = 96


def vessel_modes(fn, ft, modes: int = VESSEL_MODES) -> np.ndarray:
    """D_{k,s}, k = 0..K, of vessel-frame patterns sampled on uniform phi: (..., 2, K + 1).

    ``fn``, ``ft``: arrays (..., P) of normal and tangential stress (Pa), P > 2K.
    """
    f = np.stack([np.asarray(fn, dtype=float), np.asarray(ft, dtype=float)], axis=-2)
    modes = require_count("modes", modes, 1)
    if f.shape[-1] <= 2 * modes:
        raise ValueError(f"need more than {2 * modes} stored angles for {modes} modes")
    return np.fft.fft(f, axis=-1)[..., : modes + 1] / f.shape[-1]


def sensor_stresses(modes, psi, n: int, *, omega=None, time: float = 0.0) -> np.ndarray:
    """Noise-free (time-averaged) stresses at n sensors: shape (..., 2, n), Pa.

    ``modes``: (..., 2, K + 1) from :func:`vessel_modes`; ``psi``: orientation at the start of
    the average (rad), broadcastable to the batch; ``omega`` (rad/s) and ``time`` (s): the
    rotation during the average (None or time = 0: a snapshot at psi). An ideal sensor:
    see :mod:`noisekit.study.sensor_array` for the oscillator's own response.
    The readings are :func:`noisekit.sensor.forward.evaluate_modes` (the forward model).
    """
    modes, psi = _check_modes(modes, psi)
    n = require_count("n", n, 1)
    if omega is None or not time:
        return evaluate_modes(modes, psi, n, check=False)
    k = np.arange(modes.shape[-1])
    nu = k * np.asarray(omega, dtype=float)[..., None, None]  # (..., 1, K + 1)
    return evaluate_modes(modes, psi, n, window_average(nu, float(time)), check=False)


def _check_modes(modes, psi) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(modes)
    if d.ndim < 2 or d.shape[-2] != 2:
        raise ValueError(f"modes must have shape (..., 2, K + 1); got {d.shape}")
    psi = np.asarray(psi, dtype=float)
    if not np.all(np.isfinite(psi)):
        raise ValueError("psi must be finite (rad)")
    return d, psi
