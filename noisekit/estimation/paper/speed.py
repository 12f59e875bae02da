"""Speed ratio and speed (paper, sections "Speed Ratio" and "Speed").

speed ratio s = |v / (omega r)| (equation "speed ratio"), fitted by least squares as
s = a + b (1 - rp) / rp (equation "speed ratio fit"); speed v = s |omega| r.

Weighting. The scatter of s about the line grows in proportion to s (about 10 % relative at
every rp of the stored set), and the odds diverge near the axis, so an unweighted fit is
dominated by the few samples nearest the axis. The default ``weighting="relative"`` is the
weighted least-squares fit for variance proportional to the squared mean (weights 1/mu^2
from the fitted line, iterated to convergence: the quasi-likelihood estimator of a gamma-type
model with identity link); ``"uniform"`` is ordinary least squares. The fitted values on the
stored set are in reports/paper-reproduction.md.
Units: v in um/s, omega in rad/s, r in um (s is dimensionless).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SpeedRatioFit", "speed_ratio", "odds", "fit_speed_ratio", "speed"]


def speed_ratio(v, omega, radius: float = 1.0) -> np.ndarray:
    """|v / (omega r)| (equation "speed ratio")."""
    return np.abs(np.asarray(v, dtype=float) / (np.asarray(omega, dtype=float) * radius))


def odds(rp) -> np.ndarray:
    """(1 - rp) / rp, the odds of the relative position; rp must lie in (0, 1]."""
    rp = np.asarray(rp, dtype=float)
    if np.any(~np.isfinite(rp)) or np.any((rp <= 0) | (rp > 1)):
        raise ValueError("relative position must lie in (0, 1] for the speed-ratio odds")
    return (1.0 - rp) / rp


@dataclass(frozen=True)
class SpeedRatioFit:
    """s = a + b (1 - rp)/rp. ``se``: classical (weighted) least squares; ``se_robust``: HC3
    sandwich; ``se_bootstrap``: case-resampling bootstrap (NaN when not computed)."""

    a: float
    b: float
    se: tuple[float, float]
    se_robust: tuple[float, float]
    se_bootstrap: tuple[float, float]
    n_obs: int
    weighting: str = "relative"

    def predict(self, rp) -> np.ndarray:
        return self.a + self.b * odds(rp)

    def to_dict(self) -> dict:
        return {
            "a": self.a,
            "b": self.b,
            "se": list(self.se),
            "se_robust": list(self.se_robust),
            # JSON has no NaN: a skipped bootstrap is stored as null
            "se_bootstrap": [None if np.isnan(v) else v for v in self.se_bootstrap],
            "n_obs": self.n_obs,
            "weighting": self.weighting,
        }

    @classmethod
    def from_dict(cls, d: dict) -> SpeedRatioFit:
        return cls(
            a=float(d["a"]),
            b=float(d["b"]),
            se=tuple(map(float, d["se"])),
            se_robust=tuple(map(float, d["se_robust"])),
            se_bootstrap=tuple(float("nan") if v is None else float(v)
                               for v in d["se_bootstrap"]),
            n_obs=int(d["n_obs"]),
            weighting=str(d["weighting"]),
        )


WEIGHTINGS = ("relative", "uniform")


def fit_speed_ratio(rp, ratio, *, weighting: str = "relative", bootstrap: int = 0,
                    seed=None) -> SpeedRatioFit:
    """Least-squares fit of equation "speed ratio fit" with standard errors.

    ``weighting``: "relative" (weights 1/mu^2, default) or "uniform" (OLS); see the module
    docstring. ``bootstrap``: case-resampling replicates for ``se_bootstrap`` (0: skip).
    """
    # statsmodels.api's add_constant and WLS from their own modules (the same objects)
    from statsmodels.regression.linear_model import WLS
    from statsmodels.tools.tools import add_constant

    x = odds(rp)
    y = np.asarray(ratio, dtype=float)
    if y.shape != x.shape or x.ndim != 1 or x.size < 3:
        raise ValueError(f"rp and ratio must be 1-D of equal length >= 3; got {x.shape}, {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError("ratio must be finite (no NaN or inf)")
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}; got {weighting!r}")
    if weighting == "relative" and np.any(y <= 0):
        raise ValueError("ratio must be > 0 for the relative weighting")
    design = add_constant(x, has_constant="add")
    params = _least_squares(design, y, weighting)
    # Standard errors at the converged weights (classical and HC3 sandwich).
    w = _weights(design @ params, weighting)
    res = WLS(y, design, weights=w).fit()
    robust = WLS(y, design, weights=w).fit(cov_type="HC3")
    se_boot = (float("nan"), float("nan"))
    if bootstrap:
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, x.size, size=(int(bootstrap), x.size))
        coefs = np.array([_least_squares(design[i], y[i], weighting) for i in idx])
        se_boot = tuple(float(v) for v in coefs.std(axis=0, ddof=1))
    return SpeedRatioFit(
        a=float(params[0]),
        b=float(params[1]),
        se=(float(res.bse[0]), float(res.bse[1])),
        se_robust=(float(robust.bse[0]), float(robust.bse[1])),
        se_bootstrap=se_boot,
        n_obs=int(x.size),
        weighting=weighting,
    )


def _weights(mean, weighting: str) -> np.ndarray:
    if weighting == "uniform":
        return np.ones_like(mean)
    return 1.0 / np.maximum(mean, 1e-12 * np.max(np.abs(mean))) ** 2


def _least_squares(design, y, weighting: str, iterations: int = 100) -> np.ndarray:
    """OLS, or for "relative" iteratively reweighted least squares with weights 1/mu^2 from
    the fitted mean mu (the quasi-likelihood estimator for variance proportional to mu^2; the
    weights must not come from the observed s, which would bias the fit by ~ -2 x the squared
    relative scatter)."""
    params = np.linalg.lstsq(design, y, rcond=None)[0]
    if weighting == "uniform":
        return params
    for _ in range(iterations):
        sw = np.sqrt(_weights(design @ params, weighting))
        new = np.linalg.lstsq(design * sw[:, None], y * sw, rcond=None)[0]
        if np.allclose(new, params, rtol=1e-13, atol=0.0):
            return new
        params = new
    return params


def speed(ratio, omega, radius: float = 1.0) -> np.ndarray:
    """v = s |omega| r (equation "speed ratio" solved for the speed), um/s."""
    return np.asarray(ratio, dtype=float) * np.abs(np.asarray(omega, dtype=float)) * radius
