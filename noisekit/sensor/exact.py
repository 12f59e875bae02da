"""Exact fast path: readings without time-stepping the noise.

Because the thermal noise in eq. "noise" is additive, a reading A(t)/t splits into the
deterministic response to the stress history plus zero-mean Gaussian noise whose variance
does not depend on the stress (only on the oscillator, the averaging time and whether it
starts at rest or in equilibrium). The response is propagated exactly through each
piecewise-linear piece of the history with :func:`noisekit.sensor.propagator.transition`; the noise
costs one standard normal per reading. Exact for any step length; no dt.
"""

from __future__ import annotations

import math

import numpy as np

from ..validation import require_random_state
from .design import Oscillator, check_oscillator
from .propagator import transition
from .readings import Readings
from .stress_history import StressHistory, stress_history
from .theory import displacement_variance, initial_mean


def mean_response(osc: Oscillator, history: StressHistory, start: str) -> np.ndarray:
    """Deterministic A(t) (m s) of each oscillator of ``history``, shape (batch,)."""
    alpha = osc.alpha(history.values)
    if history.is_constant:
        # Linear in the stress: A = p * (Phi[2] . y0(p = 1) + b0[2] alpha(p = 1)).
        tr = transition(osc, history.duration)
        per_pascal = tr.phi[2] @ initial_mean(osc, 1.0, start) + tr.b0[2] * osc.alpha(1.0)
        return per_pascal * history.values[:, 0]
    y = initial_mean(osc, history.values[:, 0], start)
    cache: dict[float, object] = {}
    steps = np.diff(history.times)
    for j, h in enumerate(steps):
        tr = cache.get(h)
        if tr is None:
            tr = cache[h] = transition(osc, h)
        slope = (alpha[:, j + 1] - alpha[:, j]) / h
        y = y @ tr.phi.T + np.outer(alpha[:, j], tr.b0) + np.outer(slope, tr.b1)
    return y[:, 2]


def simulate_exact(
    osc: Oscillator,
    stress,
    time: float,
    *,
    times=None,
    start: str = "rest",
    seed=None,
) -> Readings:
    """Readings of a batch of sensor axes from the exact Gaussian law (same API as EM).

    ``stress`` (Pa) has shape (batch,) for constant stress or (batch, K) on ``times``
    (piecewise linear); ``seed`` is an int, SeedSequence, Generator or None.
    """
    check_oscillator(osc)
    history = stress_history(stress, time, times)
    a_mean = mean_response(osc, history, start)
    rng = np.random.default_rng(require_random_state("seed", seed))
    sd = math.sqrt(displacement_variance(osc, history.duration, start))
    displacement = rng.standard_normal(history.batch)
    displacement *= sd
    displacement += a_mean / history.duration
    return Readings(displacement=displacement, stress=osc.calibration * displacement,
                    time=history.duration, dt=None, steps=0)
