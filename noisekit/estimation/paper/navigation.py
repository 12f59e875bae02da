"""The fitted navigation estimator: every estimator of the paper in one serialisable object.

From the readings of n sensors (stresses (..., 2, n), Pa) it estimates, in the paper's order:
direction to the wall and of motion (rad from the front), the principal components p1, p2,
relative position (logit GLM), vessel diameter (gamma GLM, um), distance from the robot's
centre to the wall d/2 - rp (d/2 - r) (um); and, given a second reading dt seconds later,
the angular velocity (rad/s) with its maximal correlations, the speed ratio and the speed
(um/s).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ...sensor.constants import ROBOT_RADIUS_UM
from ...validation import require_count, require_in_range, require_positive, require_stress_array
from ..fourier import DEFAULT_MODES, feature_vector, fourier_coefficients, relative_magnitudes
from .angular_velocity import angular_velocity
from .orientation import direction_of_motion, direction_to_wall
from .pca import PrincipalComponents, fit_principal_components
from .regression import GLMFit, fit_diameter, fit_relative_position
from .speed import WEIGHTINGS, SpeedRatioFit, fit_speed_ratio, speed

__all__ = ["NavigationEstimator", "features", "readings_part", "check_readings",
           "SCHEMA_VERSION"]

SCHEMA_VERSION = 1


def check_readings(f, f_next, dt, modes: int, n_sensors: int):
    """(f, f_next, dt) checked at an estimator's door: readings (..., 2, n) of the estimator's
    n sensors, enough for its M modes; ``f_next`` (optional) of the same shape, with the
    interval ``dt`` > 0 s between them."""
    def one(name, value):
        value = require_stress_array(name, value, n_min=2 * modes + 1)
        if value.shape[-1] != n_sensors:
            raise ValueError(f"{name} must hold readings of n = {n_sensors} sensors (the "
                             f"training count); got n = {value.shape[-1]}")
        return value

    f = one("f", f)
    if f_next is None:
        return f, None, dt
    if dt is None:
        raise ValueError("dt (s) is required with f_next")
    dt = require_positive("dt", dt)
    f_next = one("f_next", f_next)
    if f_next.shape != f.shape:
        raise ValueError(f"f_next must have the shape of f {f.shape}; got {f_next.shape}")
    return f, f_next, dt


def features(f, modes: int = DEFAULT_MODES):
    """(Fourier coefficients (..., 2, M + 1), feature vectors (..., 2M)) of readings f."""
    modes = require_count("modes", modes, 1)
    return _features(require_stress_array("f", f, n_min=2 * modes + 1), modes)


def _features(f: np.ndarray, modes: int, c=None):
    c = fourier_coefficients(f, modes, check=False) if c is None else c
    return c, feature_vector(relative_magnitudes(c, check=False), check=False)


def readings_part(f: np.ndarray, f_next: np.ndarray | None, dt: float | None, modes: int,
                  coefficients=None) -> dict[str, np.ndarray]:
    """What :meth:`NavigationEstimator.estimate` computes from the readings alone, whatever
    its fit: the Fourier coefficients k = 0..M (``coefficients``, eq. "fourier series"), the
    features (relative magnitudes, eq. "relative magnitudes"), the directions to the wall
    and of motion (rad), and with ``f_next`` (``dt`` s later) its coefficients, the angular
    velocity (rad/s) and the maximal correlations. Two estimators of M modes on the same
    readings (the Monte Carlo's snapshot and rotation-aware families) share it: pass it as
    their ``estimate(..., part=)``. ``coefficients``: the pair (of ``f``, of ``f_next`` or
    None) where the caller has them. Checked readings; the result is read only."""
    c, c_next = (None, None) if coefficients is None else coefficients
    c, x = _features(f, modes, c)
    theta_wall = direction_to_wall(c, check=False)
    part = {"coefficients": c, "features": x, "theta_wall": theta_wall,
            "theta_motion": direction_of_motion(c, theta_wall, check=False)}
    if f_next is not None:
        if c_next is None:
            c_next = fourier_coefficients(f_next, modes, check=False)
        part["coefficients_next"] = c_next
        part["omega"], part["correlation"] = angular_velocity(c, c_next, dt, check=False)
    return part


@dataclass(frozen=True)
class NavigationEstimator:
    """Fitted parameters of all estimators; see :meth:`fit` and :meth:`estimate`.

    ``p_range``: (2, 2) array of the training minimum and maximum of p1, p2 (the paper's
    plausibility rule: components far outside it mark an estimate unreliable).
    """

    modes: int
    n_sensors: int
    radius: float
    pca: PrincipalComponents
    relative_position: GLMFit
    diameter: GLMFit
    speed_ratio: SpeedRatioFit
    p_range: np.ndarray

    @classmethod
    def fit(
        cls,
        f,
        relative_position,
        diameter,
        ratio,
        *,
        modes: int = DEFAULT_MODES,
        radius: float = ROBOT_RADIUS_UM,
        bootstrap: int = 0,
        seed=None,
    ) -> NavigationEstimator:
        """Fit on training readings ``f`` (N, 2, n) with their true relative positions,
        diameters (um) and speed ratios |v / (omega r)|; the speed-ratio fit uses the true
        relative positions (``bootstrap`` replicates for its bootstrap standard errors)."""
        modes = require_count("modes", modes, 1)
        f = require_stress_array("f", f, n_min=2 * modes + 1)
        if f.ndim != 3:
            raise ValueError(f"training readings must have shape (N, 2, n); got {f.shape}")
        _, x = _features(f, modes)
        pca = fit_principal_components(x, 2)
        p = pca.transform(x)
        rp = np.asarray(relative_position, dtype=float)
        return cls(
            modes=int(modes),
            n_sensors=int(f.shape[-1]),
            radius=require_positive("radius", radius),
            pca=pca,
            relative_position=fit_relative_position(p, rp),
            diameter=fit_diameter(p, diameter),
            speed_ratio=fit_speed_ratio(rp, ratio, bootstrap=bootstrap, seed=seed),
            p_range=np.stack([p.min(axis=0), p.max(axis=0)], axis=-1),
        )

    def estimate(self, f, f_next=None, dt: float | None = None, *, check: bool = True,
                 part: dict | None = None) -> dict[str, np.ndarray]:
        """Estimates from readings ``f`` (2, n) or (..., 2, n); ``f_next`` ``dt`` s later
        adds angular velocity, correlations, speed ratio and speed. Returns arrays of the
        batch shape keyed by: theta_wall, theta_motion (rad), p1, p2, relative_position,
        diameter (um), distance_to_wall (um) [, omega (rad/s), correlation_n, correlation_t,
        speed_ratio, speed (um/s)].
        ``check=False``: the readings checked by the caller (the Monte Carlo's own draws);
        ``part``: :func:`readings_part` of the same readings and M, where the caller has it.
        """
        if check:
            f, f_next, dt = check_readings(f, f_next, dt, self.modes, self.n_sensors)
        if part is None:
            part = readings_part(f, f_next, dt, self.modes)
        p = self.pca.transform(part["features"])
        rp = self.relative_position.predict(p)
        d = self.diameter.predict(p)
        out = {
            "theta_wall": part["theta_wall"],
            "theta_motion": part["theta_motion"],
            "p1": p[..., 0],
            "p2": p[..., 1],
            "relative_position": rp,
            "diameter": d,
            "distance_to_wall": d / 2.0 - rp * (d / 2.0 - self.radius),
        }
        if f_next is None:
            return out
        corr = part["correlation"]
        ratio = self.speed_ratio.predict(rp)
        out.update(
            omega=part["omega"],
            correlation_n=corr[..., 0],
            correlation_t=corr[..., 1],
            speed_ratio=ratio,
            speed=speed(ratio, part["omega"], self.radius),
        )
        return out

    def outside_training_range(self, p, margin: float = 0.5) -> np.ndarray:
        """True where (p1, p2) lies beyond the training range widened by ``margin`` times its
        width on each side (the paper's plausibility rule, made quantitative)."""
        p = np.asarray(p, dtype=float)
        lo, hi = self.p_range[:, 0], self.p_range[:, 1]
        pad = margin * (hi - lo)
        return np.any((p < lo - pad) | (p > hi + pad), axis=-1)

    # -- serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "schema_version": SCHEMA_VERSION,
            "kind": "noisekit.NavigationEstimator",
            "modes": self.modes,
            "n_sensors": self.n_sensors,
            "radius_um": self.radius,
            "pca": self.pca.to_dict(),
            "relative_position": self.relative_position.to_dict(),
            "diameter": self.diameter.to_dict(),
            "speed_ratio": self.speed_ratio.to_dict(),
            "p_range": self.p_range.tolist(),
        }

    def to_json(self) -> str:
        """Strict JSON (no NaN) with a SHA-256 of the payload, verified by :meth:`from_json`."""
        d = self.to_dict()
        d["sha256"] = _payload_digest(d)
        return json.dumps(d, indent=1, allow_nan=False)

    @classmethod
    def from_dict(cls, d: dict) -> NavigationEstimator:
        """Rebuild from :meth:`to_dict`; every field is checked (shape, range, finiteness)."""
        if not isinstance(d, dict) or d.get("kind") != "noisekit.NavigationEstimator":
            raise ValueError("not a serialised NavigationEstimator (missing kind)")
        if d.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(
                f"schema_version must be {SCHEMA_VERSION}; got {d.get('schema_version')!r}"
            )
        missing = [k for k in _FIELDS if k not in d]
        if missing:
            raise ValueError(f"serialised NavigationEstimator lacks the fields {missing}")
        modes = require_count("modes", d["modes"], 1)
        est = cls(
            modes=modes,
            n_sensors=require_count("n_sensors", d["n_sensors"], 2 * modes + 1),
            radius=require_in_range("radius_um", d["radius_um"], 0.0, 1e4),
            pca=_field("pca", PrincipalComponents.from_dict, d),
            relative_position=_field("relative_position", GLMFit.from_dict, d),
            diameter=_field("diameter", GLMFit.from_dict, d),
            speed_ratio=_field("speed_ratio", SpeedRatioFit.from_dict, d),
            p_range=_field("p_range", lambda v: np.asarray(v, dtype=float), d),
        )
        est._check_fields()
        return est

    def _check_fields(self) -> None:
        """Refuse parameters that no fit produces: wrong shapes, NaN, an empty range."""
        f = 2 * self.modes
        pca = self.pca
        shapes = {"pca.mean": (pca.mean, (f,)), "pca.weights": (pca.weights, (2, f)),
                  "pca.explained_variance": (pca.explained_variance, (2,)),
                  "pca.explained_variance_ratio": (pca.explained_variance_ratio, (2,)),
                  "p_range": (self.p_range, (2, 2))}
        for name, (value, shape) in shapes.items():
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape} for modes = {self.modes}; "
                                 f"got {value.shape}")
        numbers = [pca.mean, pca.weights, pca.explained_variance, self.p_range,
                   self.relative_position.params, self.diameter.params,
                   np.array([pca.total_variance, self.speed_ratio.a, self.speed_ratio.b])]
        if not all(np.all(np.isfinite(v)) for v in numbers):
            raise ValueError("the serialised estimator's parameters must be finite")
        if np.any(self.p_range[:, 0] > self.p_range[:, 1]):
            raise ValueError("p_range must hold (minimum, maximum) pairs with minimum <= maximum")
        if self.speed_ratio.weighting not in WEIGHTINGS:
            raise ValueError(f"speed_ratio.weighting must be one of {WEIGHTINGS}; "
                             f"got {self.speed_ratio.weighting!r}")

    @classmethod
    def from_json(cls, text: str) -> NavigationEstimator:
        """Load :meth:`to_json` output; refuses text without its checksum, altered text, another
        schema, or any field out of shape or range."""
        if not isinstance(text, (str, bytes)):
            raise ValueError(f"text must be a JSON string; got {type(text).__name__}")
        try:
            d = json.loads(text)
        except ValueError as exc:
            raise ValueError(f"not valid JSON: {exc}") from None
        if not isinstance(d, dict) or "sha256" not in d:
            raise ValueError("the serialised estimator has no sha256 checksum: refused "
                             "(write it with NavigationEstimator.to_json)")
        if d.pop("sha256") != _payload_digest(d):
            raise ValueError("checksum mismatch: the serialised estimator was altered")
        return cls.from_dict(d)


def _field(name: str, build, d: dict):
    """``build(d[name])``, any failure reported as a malformed field ``name``."""
    try:
        return build(d[name])
    except (KeyError, TypeError, AttributeError, ValueError, OverflowError, IndexError) as exc:
        raise ValueError(f"malformed serialised NavigationEstimator: field {name} "
                         f"({type(exc).__name__}: {exc})") from None


_FIELDS = ("modes", "n_sensors", "radius_um", "pca", "relative_position", "diameter",
           "speed_ratio", "p_range")


def _payload_digest(d: dict) -> str:
    import hashlib

    payload = {k: v for k, v in d.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
