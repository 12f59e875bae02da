"""The result of a simulation: time-averaged readings of a batch of sensor axes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Readings:
    """Time-averaged readings of a batch of sensor axes.

    ``displacement`` is A(t)/t (m); ``stress`` the calibrated k A(t) / (t s^2) (Pa).
    ``steps`` is the number of time steps per oscillator (0 for the exact path).
    ``velocity`` and ``position`` are the final V (m/s) and X (m) where the integrator
    tracks them (Euler-Maruyama), else ``None``.
    """

    displacement: np.ndarray
    stress: np.ndarray
    time: float
    dt: float | None
    steps: int
    velocity: np.ndarray | None = None
    position: np.ndarray | None = None
