"""Efficient estimators: every mode of both components, the vessel's symmetry, and the
likelihood of the readings (issue "Estimation at the information limit", items 3a, 3b).

Model (:mod:`noisekit.estimation.efficient.surrogate`). Rotated to the wall frame, the readings'
Fourier coefficients are z_{k,n} = i a B_k(rp, d), z_{k,t} = a A_k(rp, d), k = 1..M, with one
signed amplitude a = sigma |u| (sigma = +-1: the side of the wall and the direction of the flow;
|u| the flow speed, um/s). The noise of c_{k,s} (1 <= k < n/2) is complex Gaussian with variance
sigma_s^2 / n per coefficient, independent between modes and components (DESIGN.md "Information
bounds"), so the log-likelihood is, up to a constant,

    -l = sum_{k,s} w_s |c_{k,s} - a exp(i k theta) j_s R_{k,s}(rp, d)|^2,
    w_s = n / sigma_s^2,  j_n = i, j_t = 1.                                       (ML)

a. ``direction``: the matched filter. For a fixed shape R the amplitude a profiles out and
   the likelihood is largest where |G(theta)| is, G(theta) = Re sum_k b_k exp(-i k theta),
   b_k = sum_s w_s R_{k,s} conj(j_s) c_{k,s}: a trigonometric polynomial of degree M in
   theta. R is the training mean shape; sign(G) is sigma, which gives the direction of
   motion theta_wall - sigma pi / 2 (the robot moves with the flow, v_y = 0).
b. ``estimate``: the joint maximum likelihood (ML) over (theta, a, rp, d) by Gauss-Newton
   with a Levenberg damping, from the matched filter's direction and both sides (theta and
   theta + pi, the wrong-side hypotheses of :mod:`noisekit.estimation.side_flip`) and from
   the best point of a coarse (rp, d) grid; the lower residual wins. rp stays in
   [0, rp_max(d)] (the training set's largest rp at that diameter) and d in [5, 10] um.
   ``estimate``'s default, the posterior: rp and d as posterior means under the stored set's
   prior, at the direction of whichever of the matched filter's two highest lobes has the
   larger evidence (the likelihood marginalised over a, rp and d). That is the Bayes
   decision between a lobe and its look-alike a quarter turn away, whose pattern another
   (rp, d) explains (``reports/information-limit.md``).

Units: angles rad from the robot's front; rp dimensionless; d, distances um; a, speeds um/s.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np

from ...sensor.constants import ROBOT_RADIUS_UM
from ...validation import (
    require_axis_pair,
    require_count,
    require_positive,
    require_stress_array,
)
from ..fourier import fourier_coefficients
from ..paper.navigation import check_readings
from .likelihood import (
    GAUSS_NEWTON,
    GRID,
    GRID_RP_NODES,
    NEWTON,
    NOISE_FREE_SD,
    PatternLikelihood,
    matched_filter,
    motion_direction,
    reading_weights,
    weighted_shift,
)
from .surrogate import PatternSurrogate, fit_surrogate, wall_frame

__all__ = ["EfficientEstimator", "SCHEMA_VERSION", "NOISE_FREE_SD", "operation_counts",
           "FLAG_LEVEL"]

SCHEMA_VERSION = 1
METHODS = ("posterior", "ml")
#: The plausibility test's false-alarm probability (its p-value threshold).
FLAG_LEVEL = 0.01


@dataclass(frozen=True)
class EfficientEstimator:
    """The fitted surrogate, the matched filter's template and the feasible (rp, d) region.

    ``template`` (2, M): the training mean of R; ``rp_max`` (2,): rp_max(d) = 1 - g / (d/2 -
    r) with g = rp_max[0] the smallest training gap (um) and r = rp_max[1] the robot radius
    (um); ``speed`` a surrogate of |v| / |u| over (rp, d).
    """

    modes: int
    n_sensors: int
    surrogate: PatternSurrogate
    speed: PatternSurrogate
    template: np.ndarray
    rp_max: np.ndarray
    radius: float = ROBOT_RADIUS_UM

    # -- fitting ---------------------------------------------------------------------------
    @classmethod
    def fit(cls, f, theta_wall, sign, u, rp, d, speed, *, modes: int = 6,
            degrees: tuple[int, int] = (10, 5), radius: float = ROBOT_RADIUS_UM,
            min_gap: float | None = None) -> EfficientEstimator:
        """Fit on noise-free training readings ``f`` (N, 2, n), Pa, with their true wall
        directions (rad), signs sigma = sign(u y_c), flow speeds ``u`` (um/s, signed),
        relative positions, diameters (um) and robot speeds |v| (um/s). ``min_gap``: the
        smallest robot-wall gap of the prior, um, rp_max(d) = 1 - min_gap / (d/2 - r) (give
        the sampling recipe's, flowdata's ``MIN_GAP`` = 0.5 um for the stored set; default:
        the training readings' smallest gap, which lies inside the recipe's support)."""
        modes = require_count("modes", modes, 1)
        if min_gap is not None:
            min_gap = require_positive("min_gap", min_gap)
        f = require_stress_array("f", f, n_min=2 * modes + 1)
        if f.ndim != 3:
            raise ValueError(f"training readings must have shape (N, 2, n); got {f.shape}")
        arrays = [np.asarray(v, dtype=float) for v in (theta_wall, sign, u, rp, d, speed)]
        if any(v.shape != (f.shape[0],) for v in arrays) or not all(
                np.all(np.isfinite(v)) for v in arrays):
            raise ValueError(f"theta_wall, sign, u, rp, d and speed must be finite arrays of "
                             f"shape ({f.shape[0]},)")
        theta_wall, sign, u, rp, d, speed = arrays
        c = fourier_coefficients(f, modes, check=False)
        q = wall_frame(c, theta_wall) * sign[:, None, None]
        surrogate = fit_surrogate(q, u, rp, d, degrees)
        speed_fit = fit_surrogate(speed[:, None], u, rp, d, degrees)
        gap = np.min((d / 2.0 - radius) * (1.0 - rp)) if min_gap is None else min_gap
        return cls(modes=modes, n_sensors=int(f.shape[-1]), surrogate=surrogate,
                   speed=speed_fit, template=np.mean(q / np.abs(u)[:, None, None], axis=0),
                   rp_max=np.array([gap, radius]),
                   radius=require_positive("radius", radius))

    def with_test_error(self, f, theta_wall, sign, u, rp, d) -> EfficientEstimator:
        """A copy whose surrogate records its relative error on held-out readings."""
        q = wall_frame(fourier_coefficients(np.asarray(f, dtype=float), self.modes, check=False),
                       np.asarray(theta_wall, dtype=float))
        q = q * np.asarray(sign, dtype=float)[:, None, None] / np.abs(u)[:, None, None]
        err = self.surrogate.evaluate(rp, d) - q
        rel = np.sqrt(np.sum(err**2, axis=(-2, -1)) / np.sum(q**2, axis=(-2, -1)))
        s = PatternSurrogate(self.surrogate.coefficients, (float(rel.max()),
                                                           float(np.median(rel))))
        return EfficientEstimator(self.modes, self.n_sensors, s, self.speed, self.template,
                                  self.rp_max, self.radius)

    # -- estimation ------------------------------------------------------------------------
    @functools.cached_property
    def likelihood(self) -> PatternLikelihood:
        """The readings' likelihood under this estimator's surrogate (shared with the
        sequence fit and the studies; its prior grid is computed once per estimator)."""
        return PatternLikelihood(self.surrogate, self.template, self.rp_max, self.radius)

    def weights(self, noise_sd=None) -> np.ndarray:
        """w_s = n / sigma_s^2 (1/Pa^2) of the noise ``noise_sd`` (normal, tangential; Pa per
        reading; None: ``NOISE_FREE_SD``), the weights of (ML) for this estimator's n."""
        return reading_weights(noise_sd) * self.n_sensors

    def misfit(self, coefficients, estimates: dict, weights) -> tuple[np.ndarray, np.ndarray]:
        """(X, p-value) of the readings against their fitted pattern: the goodness of fit
        that calibrates the plausibility flag (:meth:`implausible`).

        ``coefficients``: the readings' Fourier coefficients k = 0..M, (B, 2, M + 1);
        ``estimates``: this estimator's :meth:`estimate` of the same readings with the same
        ``weights`` w_s = n / sigma_s^2 (1/Pa^2, :meth:`weights`), flattened to (B,). X is
        :meth:`~noisekit.estimation.efficient.likelihood.PatternLikelihood.misfit` at the
        estimates, with the surrogate's largest test error as its model error (where it has
        been measured), and its p-value is that of chi-square with 4M - 4 degrees of
        freedom. Readings of a geometry of the stored set's family at the stated noise give
        p-values uniform on [0, 1] (measured on the stored test split: 1.0 to 1.6 % below
        0.01 from 5 ms to 1 s); a pattern that no (rp, d) of the prior explains, small ones."""
        from scipy.stats import chi2

        largest = self.surrogate.test_error[0]
        x = self.likelihood.misfit(
            np.asarray(coefficients)[..., 1:], np.asarray(weights, dtype=float),
            estimates["theta_wall"], estimates["amplitude"], estimates["relative_position"],
            estimates["diameter"], largest if np.isfinite(largest) else 0.0)
        return x, chi2.sf(x, 4 * self.modes - 4)

    def implausible(self, coefficients, estimates: dict, weights,
                    level: float = FLAG_LEVEL) -> np.ndarray:
        """The plausibility flag: True where :meth:`misfit`'s p-value is below ``level``
        (default ``FLAG_LEVEL`` = 1 %, the false-alarm probability on readings the model
        explains)."""
        return self.misfit(coefficients, estimates, weights)[1] < level

    def direction(self, f, noise_sd=None) -> dict[str, np.ndarray]:
        """Estimator (a): theta_wall and theta_motion (rad) and the amplitude a (um/s)."""
        f = check_readings(f, None, None, self.modes, self.n_sensors)[0]
        return self._direction(f, reading_weights(noise_sd))

    def _direction(self, f: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        c = fourier_coefficients(f, self.modes, check=False)[..., 1:]
        theta, amp = matched_filter(c, self.template, w)
        return {"theta_wall": theta, "theta_motion": motion_direction(theta, amp),
                "amplitude": amp}

    def estimate(self, f, f_next=None, dt: float | None = None, noise_sd=None,
                 method: str = "posterior", *, weights=None, check: bool = True,
                 coefficients=None) -> dict[str, np.ndarray]:
        """Estimates from readings ``f`` (..., 2, n), Pa, with the noise ``noise_sd`` (normal,
        tangential; Pa per reading) that weights the components and sets the posterior's
        width (default ``NOISE_FREE_SD`` = 1 mPa: readings as good as noise-free), or with
        the weights of (ML) themselves, ``weights`` w_s = n / sigma_s^2 (1/Pa^2; two positive
        numbers, instead of ``noise_sd``).

        ``method``: "posterior" (default; rp and d as posterior means under the stored set's
        prior, the direction by the matched filter of the posterior-mean shape) or "ml" (the
        joint maximum likelihood of (theta, a, rp, d), estimator (b)). With ``f_next`` ``dt``
        s later also omega (rad/s, from the two directions) and the speed (um/s, |a| times
        the surrogate of |v| / |u|). Keys: theta_wall, theta_motion, relative_position,
        diameter, distance_to_wall, flow_speed, amplitude (the signed a, um/s) [, omega,
        speed]. ``check=False``: the
        arguments checked by the caller (the Monte Carlo's own draws); ``coefficients``: the
        Fourier coefficients k = 0..M of ``f`` and ``f_next`` (or None), as (B, 2, M + 1)
        of the readings flattened to (B, 2, n), where the caller has them (read only)."""
        if check:
            if method not in METHODS:
                raise ValueError(f"method must be one of {METHODS}; got {method!r}")
            f, f_next, dt = check_readings(f, f_next, dt, self.modes, self.n_sensors)
            if weights is not None:
                if noise_sd is not None:
                    raise ValueError("give noise_sd or weights, not both")
                weights = require_axis_pair("weights", weights, "n / sigma_s^2 (normal, "
                                            "tangential), 1/Pa^2")
        w = self.n_sensors * reading_weights(noise_sd) if weights is None else weights
        window = self.likelihood.posterior if method == "posterior" else self.likelihood.ml
        shape = f.shape[:-2]
        n = f.shape[-1]
        if coefficients is None:
            coefficients = (fourier_coefficients(f.reshape(-1, 2, n), self.modes, check=False),
                            None if f_next is None else
                            fourier_coefficients(f_next.reshape(-1, 2, n), self.modes,
                                                 check=False))
        c0 = coefficients[0][..., 1:]
        first = window(c0, w)
        out = {key: v.reshape(shape) for key, v in first.items()}
        if f_next is None:
            return out
        # omega from the shift of the pattern between the windows (weighted correlation):
        # f(theta + Delta, t + dt) = f(theta, t) with Delta = -omega dt
        c1 = coefficients[1][..., 1:]
        out["omega"] = -weighted_shift(c0, c1, w).reshape(shape) / dt
        ratio = self.speed.evaluate(out["relative_position"], out["diameter"])[..., 0]
        out["speed"] = out["flow_speed"] * ratio
        return out

    # -- serialisation ---------------------------------------------------------------------
    def to_json(self) -> str:
        """Strict JSON with a SHA-256 of the payload, verified by :meth:`from_json`."""
        payload = {"schema_version": SCHEMA_VERSION, "kind": "noisekit.EfficientEstimator",
                   "modes": self.modes, "n_sensors": self.n_sensors, "radius_um": self.radius,
                   "surrogate": self.surrogate.to_dict(), "speed": self.speed.to_dict(),
                   "template": self.template.tolist(), "rp_max": self.rp_max.tolist()}
        return json.dumps({**payload, "sha256": _digest(payload)}, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> EfficientEstimator:
        """Load :meth:`to_json` output; refuses a missing or wrong checksum, another kind or
        schema, and fields of the wrong shape."""
        try:
            d = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"not valid JSON: {exc}") from None
        if not isinstance(d, dict) or "sha256" not in d:
            raise ValueError("the serialised estimator has no sha256 checksum: refused")
        if d.pop("sha256") != _digest(d):
            raise ValueError("checksum mismatch: the serialised estimator was altered")
        if d.get("kind") != "noisekit.EfficientEstimator":
            raise ValueError("not a serialised EfficientEstimator (kind)")
        if d.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(f"schema_version must be {SCHEMA_VERSION}; "
                             f"got {d.get('schema_version')!r}")
        try:
            modes = require_count("modes", d["modes"], 1)
            est = cls(modes=modes,
                      n_sensors=require_count("n_sensors", d["n_sensors"], 2 * modes + 1),
                      surrogate=PatternSurrogate.from_dict(d["surrogate"]),
                      speed=PatternSurrogate.from_dict(d["speed"]),
                      template=np.asarray(d["template"], dtype=float),
                      rp_max=np.asarray(d["rp_max"], dtype=float),
                      radius=require_positive("radius_um", d["radius_um"]))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed serialised EfficientEstimator: {exc!r}") from None
        if (est.template.shape != (2, modes) or est.surrogate.coefficients.shape[2:] != (2, modes)
                or est.rp_max.shape != (2,)):
            raise ValueError("serialised EfficientEstimator: template, surrogate or rp_max "
                             "has the wrong shape for its modes")
        return est


def _digest(payload: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def operation_counts(n: int = 30, modes: int = 6) -> dict[str, int]:
    """Floating-point operations per update of each estimator (counted from the formulas).

    A real FFT of n points costs about 2.5 n log2 n operations (two components here); a
    complex multiply-add 8. The paper's budget (section "Computational Requirements") is a few
    thousand operations per estimate.
    """
    fft = int(2 * 2.5 * n * np.log2(n))
    matched = 2 * modes * 8 + GRID * modes * 8 + NEWTON * 3 * modes * 8
    surrogate = 3 * 66 * 2 * modes * 2  # R and its two derivatives, 66 terms each
    gn_step = surrogate + 2 * modes * 4 * 4 * 2 + 4**3
    grid = 6 * 21 * 2 * modes * 2
    nodes = 11 * GRID_RP_NODES  # the posterior grid over (rp, d)
    posterior = nodes * (2 * 2 * modes + 30) + 2 * NEWTON * 3 * modes * 8
    return {
        "paper (peak of abs f_t, PCA, GLMs)": fft + 2 * 64 * modes * 8 + 4 * modes * 8 + 40,
        "efficient direction (a)": fft + matched,
        "efficient, posterior rp and d (default)": fft + matched + posterior,
        "joint ML (b)": fft + matched + grid + 2 * GAUSS_NEWTON * gn_step,
    }
