"""The sensor array: noisy time-averaged readings of n sensors on a turning robot.

Sensor j (theta_j = 2 pi j / n from the front) measures the normal and the tangential stress
with two independent oscillators of a :class:`~noisekit.sensor.design.SensorDesign` (DESIGN.md,
"Sensor noise"). While it averages over a window of ``time`` seconds the robot turns at its
angular velocity omega_r, so sensor j sees the vessel-frame pattern sweep past:
p_j(tau) = F(psi_0 + omega_r tau + theta_j). Mode k of F is then a drive at nu = k omega_r,
and the exact mean reading is the mode times chi(nu) exp(i nu t/2) sinc(nu t/2)
(:mod:`noisekit.sensor.response`; the sensor in the periodic steady state of its mean). The thermal
noise, additive, has the exact finite-time variance of a thermal-equilibrium start and is
independent between sensors, axes and (disjoint) windows. ``rotation=False`` reproduces the
paper's snapshot (omega_r = 0 during the average).

Two windows feed the angular-velocity estimate: the first starts at psi_0, the second
``interval`` seconds later (default 5 ms, the paper's, so that |omega| interval < pi: no
aliasing at the robot speeds of the stored set). Windows longer than the interval overlap,
and their noise is then correlated: for t >> the relaxation time the integrated noise is
that of a white force, so the two averages have correlation rho = 1 - interval / t (exact up
to O(relaxation time / t), below 1e-5 for t >= 5 ms), which the draws reproduce.

``integrator="em"`` draws the same readings with the numba Euler-Maruyama reference, driving
each oscillator with the swept stress as a piecewise-linear history on ``em_knots`` knots
(start: static deflection under the initial stress, thermal covariance). It costs
time / dt steps per oscillator and is meant for cross-checks at short windows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..sensor.design import AXES, SensorDesign
from ..sensor.forward import evaluate_modes, window_factor
from ..sensor.theory import reading_variance
from ..validation import (
    PHYSICAL_RANGES,
    require_bool,
    require_count,
    require_physical,
    require_random_state,
    require_real_array,
)

__all__ = ["SensorArray", "MOTION_INTERVAL"]

MOTION_INTERVAL = 0.005  # s, the paper's interval between the two patterns


@dataclass(frozen=True)
class SensorArray:
    """A sensor design operated with an averaging window.

    Parameters: ``design`` (the n sites are ``design.count``); ``time`` t, s; ``rotation``
    (model the turn during the average; default True); ``noise`` (False: the T -> 0 limit,
    noise-free readings through the same response); ``integrator`` "exact" (default) or "em";
    ``interval`` between the starts of the two windows, s (None: 5 ms).
    """

    design: SensorDesign
    time: float
    rotation: bool = True
    noise: bool = True
    integrator: str = "exact"
    interval: float | None = None
    em_dt: float | None = None
    em_knots: int = 257

    def __post_init__(self):
        require_physical("time", self.time)
        if not isinstance(self.design, SensorDesign):
            raise ValueError(f"design must be a SensorDesign; got {type(self.design).__name__}")
        require_bool("rotation", self.rotation)
        require_bool("noise", self.noise)
        if self.integrator not in ("exact", "em"):
            raise ValueError(f"integrator must be 'exact' or 'em'; got {self.integrator!r}")
        if self.interval is not None:
            require_physical("interval", self.interval)
        if self.em_dt is not None:
            require_physical("em_dt", self.em_dt, "time")
        require_count("em_knots", self.em_knots, 2)
        if self.integrator == "em" and not self.noise:
            raise ValueError("noise=False needs integrator='exact' (EM always has noise)")
        if self.integrator == "em" and self.window_correlation > 0.0:
            raise ValueError("integrator='em' simulates the two windows separately: it needs "
                             "interval >= time (non-overlapping windows)")

    @property
    def n(self) -> int:
        return self.design.count

    @property
    def window_interval(self) -> float:
        """Start-to-start interval of the two windows, s."""
        return self.interval if self.interval is not None else MOTION_INTERVAL

    @property
    def window_correlation(self) -> float:
        """Correlation of the noise of the two windows: max(0, 1 - interval / t)."""
        return max(0.0, 1.0 - self.window_interval / self.time)

    def noise_sd(self) -> np.ndarray:
        """Standard deviation of one calibrated reading of each axis (normal, tangential), Pa
        (exact finite-time value, thermal-equilibrium start)."""
        return np.array([math.sqrt(reading_variance(self.design.oscillator(a), self.time))
                         for a in AXES])

    def mean_key(self) -> SensorArray:
        """An array whose noise-free readings (:meth:`mean_readings`, :meth:`window_means`)
        are this one's, the same for every array that has them (a cache key): noise on, the
        exact integrator and, for a frozen robot, whose mean readings are the snapshot
        pattern at its n sensors whatever the design's size, shape and averaging time, the
        reference design of its count and a unit time (the window interval is kept)."""
        key = replace(self, noise=True, integrator="exact", em_dt=None)
        if not self.rotation:
            key = replace(key, design=_count_design(self.n), time=1.0)
        return key

    def mean_readings(self, modes, psi, omega, speed_scale: float = 1.0, *,
                      check: bool = True) -> np.ndarray:
        """Noise-free readings (..., 2, n), Pa, of windows starting at orientation ``psi``.

        ``modes``: vessel-frame modes (..., 2, K + 1) (:mod:`noisekit.study.patterns`), Pa at the
        stored flow speed; ``omega``: the robot's angular velocity at that speed, rad/s;
        ``speed_scale`` multiplies the flow speed (stresses and omega scale with it). The
        forward model's :func:`~noisekit.sensor.forward.evaluate_modes` with the window's
        :func:`~noisekit.sensor.forward.window_factor`. ``check=False``: the arguments
        checked by the caller (the Monte Carlo's stored modes).
        """
        if check:
            speed_scale = require_physical("speed_scale", speed_scale)
            modes = _finite_modes(modes)
            if modes.ndim < 2 or modes.shape[-2] != 2:
                raise ValueError(f"modes must have shape (..., 2, K + 1); got {modes.shape}")
            psi, omega = _finite_motion(psi, omega)
            try:
                np.broadcast_shapes(modes.shape[:-2], psi.shape, omega.shape)
            except ValueError:
                raise ValueError(f"modes (..., 2, K + 1), psi and omega must have broadcastable "
                                 f"leading shapes; got modes {modes.shape}, psi {psi.shape}, "
                                 f"omega {omega.shape}") from None
        modes = modes * speed_scale
        if not self.rotation:
            return evaluate_modes(modes, psi, self.n, check=False)
        k = np.arange(modes.shape[-1])
        nu = k * (speed_scale * omega)[..., None]  # (..., K + 1)
        factor = window_factor(self.design, nu, self.time)  # (..., 2, K + 1)
        return evaluate_modes(modes, psi, self.n, factor, check=False)

    def window_means(self, modes, psi, omega, speed_scale: float = 1.0, *,
                     check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The noise-free readings (G, 2, n), Pa, of both windows (:meth:`mean_readings`):
        the first starts at ``psi``, the second ``window_interval`` later. The robot turns
        between the windows in either model; rotation=False only freezes it during each
        average (the paper's snapshot). ``check=False`` as for :meth:`mean_readings`."""
        if check:
            modes, (psi, omega) = self._check_batch(modes, psi, omega)
            speed_scale = require_physical("speed_scale", speed_scale)
        psi1 = psi + speed_scale * omega * self.window_interval
        return tuple(self.mean_readings(modes, p, omega, speed_scale, check=False)
                     for p in (psi, psi1))

    def readings(self, modes, psi, omega, realizations: int, rng, speed_scale: float = 1.0,
                 means: tuple[np.ndarray, np.ndarray] | None = None, *, check: bool = True):
        """Noisy readings of both windows: two arrays (G, R, 2, n), Pa.

        ``modes`` (G, 2, K + 1), ``psi`` and ``omega`` (G,) at the stored speed; ``rng``: a
        numpy Generator (or seed). The standard normals are drawn in one block of shape
        (2 windows, G, R, 2, n), so a result depends on the seed alone. ``means``:
        :meth:`window_means` of the same arguments where the caller has them already.
        ``check=False``: the arguments checked by the caller (``rng`` a Generator).
        """
        if check:
            realizations = require_count("realizations", realizations, 1)
            modes, (psi, omega) = self._check_batch(modes, psi, omega)
            speed_scale = require_physical("speed_scale", speed_scale)
            rng = np.random.default_rng(require_random_state("rng", rng))
        if self.integrator == "em":
            psi1 = psi + speed_scale * omega * self.window_interval
            return tuple(self._em_readings(modes, p, omega, realizations, rng, speed_scale)
                         for p in (psi, psi1))
        if means is None:
            means = self.window_means(modes, psi, omega, speed_scale, check=False)
        means = [m[:, None] for m in means]
        if not self.noise:
            return tuple(np.repeat(m, realizations, axis=1) for m in means)
        z = rng.standard_normal((2, len(psi), realizations, 2, self.n))
        rho = self.window_correlation
        if rho > 0.0:  # overlapping windows share part of their noise
            z[1] = rho * z[0] + np.sqrt(1.0 - rho**2) * z[1]
        z *= self.noise_sd()[:, None]
        return means[0] + z[0], means[1] + z[1]

    @staticmethod
    def _check_batch(modes, psi, omega):
        """(modes (G, 2, K + 1), (psi, omega) (G,)) checked, else ValueError."""
        modes = _finite_modes(modes)
        psi, omega = _finite_motion(psi, omega)
        shape = np.shape(modes)
        if len(shape) != 3 or shape[1] != 2 or psi.shape != (shape[0],) or \
                omega.shape != psi.shape:
            raise ValueError(f"modes must be (G, 2, K + 1) with psi and omega of shape (G,); "
                             f"got {shape}, {psi.shape}, {omega.shape}")
        return np.asarray(modes), (psi, omega)

    def _em_readings(self, modes, psi, omega, realizations, rng, speed_scale):
        from ..sensor.euler_maruyama import simulate_em

        g = len(psi)
        knots = np.linspace(0.0, self.time, self.em_knots)
        turn = speed_scale * omega[:, None] * knots if self.rotation else 0.0 * knots
        # stress at every knot: the snapshot pattern at psi + omega tau, (G, Q, 2, n)
        hist = evaluate_modes(modes[:, None] * speed_scale,
                              psi[:, None] + turn, self.n, check=False)
        out = np.empty((g, realizations, 2, self.n))
        for s, axis in enumerate(AXES):
            osc = self.design.oscillator(axis)
            stress = np.moveaxis(hist[:, :, s, :], 1, -1)  # (G, n, Q)
            stress = np.repeat(stress[:, None], realizations, axis=1).reshape(-1, knots.size)
            seed = rng.integers(0, 2**63)
            r = simulate_em(osc, stress, self.time, times=knots, dt=self.em_dt,
                            start="equilibrium", seed=int(seed))
            out[:, :, s, :] = r.stress.reshape(g, realizations, self.n)
        return out


def _finite_modes(modes) -> np.ndarray:
    """Vessel-frame modes as a numeric array, refused unless finite and within the stress
    range (Pa)."""
    try:
        d = np.asarray(modes)
    except (TypeError, ValueError):  # a ragged nesting
        d = None
    if d is None or d.dtype.kind not in "iufc":
        raise ValueError("modes must be an array of numbers (complex vessel-frame modes, Pa)")
    high = PHYSICAL_RANGES["stress"][1]
    if not np.all(np.isfinite(d)) or (d.size and np.max(np.abs(d)) > high):
        raise ValueError(f"modes must be finite with |modes| <= {high:g} Pa")
    return d


def _finite_motion(psi, omega) -> tuple[np.ndarray, np.ndarray]:
    """psi (rad) and omega (rad/s) as float arrays, refused unless finite."""
    psi = require_real_array("psi", psi)
    omega = require_real_array("omega", omega)
    if not (np.all(np.isfinite(psi)) and np.all(np.isfinite(omega))):
        raise ValueError("psi and omega must be finite")
    return psi, omega


@lru_cache(maxsize=16)
def _count_design(n: int) -> SensorDesign:
    """The reference design of n sensors (:meth:`SensorArray.mean_key`)."""
    return SensorDesign.from_coverage(n)  # the reference coverage and robot radius
