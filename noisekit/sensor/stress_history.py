"""Applied stress histories for a batch of sensors: piecewise-linear in time on a grid.

A history is given either as one constant stress per oscillator (shape ``(batch,)``) or as
values on a time grid (shape ``(batch, K)`` on ``times`` of shape ``(K,)``, starting at 0 and
ending at the averaging time). Between grid points the stress is linear in time; the
Euler-Maruyama kernel samples it at the left end of each step, the exact path integrates
each linear piece exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import PHYSICAL_RANGES, require_physical, require_real_array


@dataclass(frozen=True)
class StressHistory:
    """Validated stress history: ``values`` (batch, K) in Pa on ``times`` (K,) in s."""

    times: np.ndarray
    values: np.ndarray

    @property
    def batch(self) -> int:
        return self.values.shape[0]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def is_constant(self) -> bool:
        return self.values.shape[1] == 1


def stress_history(stress, time: float, times=None) -> StressHistory:
    """Normalise ``stress`` (Pa) for an averaging ``time`` (s) into a :class:`StressHistory`.

    ``stress`` of shape (batch,) (or a scalar, batch 1) is constant in time; with ``times``
    (shape (K,), K >= 2, strictly increasing from 0 to ``time``) it has shape (batch, K).
    """
    time = require_physical("time", time)
    values = require_real_array("stress", stress)
    low, high = PHYSICAL_RANGES["stress"]
    if values.size == 0:
        raise ValueError("stress must hold at least one value (one per oscillator)")
    if not np.all(np.isfinite(values)):
        raise ValueError("stress must be finite everywhere")
    if not (low <= values.min() and values.max() <= high):
        raise ValueError(f"stress must lie in [{low:g}, {high:g}] Pa (physical range); got "
                         f"values from {values.min():g} to {values.max():g}")
    if times is None:
        if values.ndim > 1:
            raise ValueError(
                f"stress must have shape (batch,) without a time grid; got {values.shape}"
            )
        values = np.atleast_1d(values)[:, None]
        grid = np.array([0.0, time])
        return StressHistory(times=grid, values=values)
    grid = require_real_array("times", times)
    if grid.ndim != 1 or grid.size < 2:
        raise ValueError("times must be a 1-D grid with at least 2 points")
    if grid[0] != 0.0 or not np.isclose(grid[-1], time, rtol=1e-12, atol=0.0):
        raise ValueError(f"times must run from 0 to time={time}; got {grid[0]} .. {grid[-1]}")
    if np.any(np.diff(grid) <= 0.0):
        raise ValueError("times must be strictly increasing")
    values = np.atleast_2d(values)
    if values.shape[1] != grid.size:
        raise ValueError(
            f"stress must have shape (batch, {grid.size}) to match times; got {values.shape}"
        )
    grid = grid.copy()
    grid[-1] = time
    return StressHistory(times=grid, values=values)
