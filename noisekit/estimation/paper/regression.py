"""Regressions of the paper's appendix "Regressions for Relative Position and Vessel Diameter",
fitted with statsmodels so that every coefficient carries a standard error.

* relative position: logit link, binomial variance, fractional response in [0, 1]
  (equation "relative position regression"; a quasi-likelihood fit in the sense of
  Papke and Wooldridge, 1996);
* diameter: gamma GLM with log link, linear and quadratic terms in p_1, p_2 (equation
  "diameter regression"), diameter in um.

Standard errors: ``se`` is the model-based one with the paper's convention (binomial
dispersion fixed at 1; gamma dispersion estimated by Pearson chi^2 / dof, the statsmodels
default), ``se_robust`` the heteroskedasticity-robust sandwich (HC0).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GLMFit",
    "design_matrix",
    "fit_relative_position",
    "fit_diameter",
    "fit_glm",
]

TERMS = {
    "linear": ("const", "p1", "p2"),
    "quadratic": ("const", "p1", "p2", "p1^2", "p2^2", "p1*p2"),
}
FAMILIES = {"logit": "binomial with logit link", "gamma_log": "gamma with log link"}


def design_matrix(p, terms: str) -> np.ndarray:
    """Columns of ``TERMS[terms]`` from principal components p (..., 2)."""
    p = np.asarray(p, dtype=float)
    if p.shape[-1] != 2:
        raise ValueError(f"p must have last axis of length 2 (p1, p2); got shape {p.shape}")
    if terms not in TERMS:
        raise ValueError(f"terms must be one of {sorted(TERMS)}; got {terms!r}")
    p1, p2 = p[..., 0], p[..., 1]
    cols = [np.ones_like(p1), p1, p2]
    if terms == "quadratic":
        cols += [p1**2, p2**2, p1 * p2]
    return np.stack(cols, axis=-1)


@dataclass(frozen=True)
class GLMFit:
    """A fitted GLM: ``family`` in FAMILIES, ``terms`` in TERMS, coefficients by term name."""

    family: str
    terms: str
    params: np.ndarray
    se: np.ndarray
    se_robust: np.ndarray
    n_obs: int
    scale: float

    @property
    def names(self) -> tuple[str, ...]:
        return TERMS[self.terms]

    def linear_predictor(self, p) -> np.ndarray:
        return design_matrix(p, self.terms) @ self.params

    def predict(self, p) -> np.ndarray:
        """Inverse link of the linear predictor: rp in (0, 1) (logit) or d in um (gamma)."""
        eta = self.linear_predictor(p)
        if self.family == "logit":
            return 1.0 / (1.0 + np.exp(-eta))
        return np.exp(eta)

    def table(self) -> dict[str, dict[str, float]]:
        return {
            n: {"value": float(v), "se": float(s), "se_robust": float(r)}
            for n, v, s, r in zip(self.names, self.params, self.se, self.se_robust, strict=True)
        }

    def to_dict(self) -> dict:
        return {
            "family": self.family,
            "terms": self.terms,
            "params": self.params.tolist(),
            "se": self.se.tolist(),
            "se_robust": self.se_robust.tolist(),
            "n_obs": self.n_obs,
            "scale": self.scale,
        }

    @classmethod
    def from_dict(cls, d: dict) -> GLMFit:
        if d.get("terms") not in TERMS or d.get("family") not in FAMILIES:
            raise ValueError(f"malformed GLM fit (terms, family): {d!r}")
        fit = cls(
            family=d["family"],
            terms=d["terms"],
            params=np.asarray(d["params"], dtype=float),
            se=np.asarray(d["se"], dtype=float),
            se_robust=np.asarray(d["se_robust"], dtype=float),
            n_obs=int(d["n_obs"]),
            scale=float(d["scale"]),
        )
        if fit.family not in FAMILIES or fit.params.shape != (len(TERMS[fit.terms]),):
            raise ValueError(f"malformed GLM fit: {d!r}")
        return fit


def fit_glm(p, y, family: str, terms: str) -> GLMFit:
    """Fit y on the ``terms`` of p with the given ``family`` (see FAMILIES)."""
    # the modules that statsmodels.api re-exports these from (the same objects, without the
    # 0.7 s of importing every other model statsmodels.api offers)
    from statsmodels.genmod import families
    from statsmodels.genmod.generalized_linear_model import GLM

    x = design_matrix(p, terms)
    y = np.asarray(y, dtype=float)
    if x.ndim != 2 or y.shape != (x.shape[0],):
        raise ValueError(f"p must be (N, 2) and y (N,); got {np.shape(p)} and {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("p and y must be finite (no NaN or inf)")
    if x.shape[0] <= x.shape[1]:
        raise ValueError(f"need more than {x.shape[1]} observations; got {x.shape[0]}")
    if family == "logit":
        if np.any((y < 0) | (y > 1)):
            raise ValueError("relative position must lie in [0, 1]")
        fam, scale = families.Binomial(), 1.0
    elif family == "gamma_log":
        if np.any(y <= 0):
            raise ValueError("diameter must be > 0")
        fam, scale = families.Gamma(link=families.links.Log()), None
    else:
        raise ValueError(f"family must be one of {sorted(FAMILIES)}; got {family!r}")
    model = GLM(y, x, family=fam)
    with warnings.catch_warnings():
        # A fractional binomial response is legitimate quasi-likelihood; silence the
        # statsmodels "non-integer" domain warning for it.
        warnings.simplefilter("ignore")
        res = model.fit(scale=scale)
        robust = model.fit(scale=scale, cov_type="HC0")
    return GLMFit(
        family=family,
        terms=terms,
        params=np.asarray(res.params),
        se=np.asarray(res.bse),
        se_robust=np.asarray(robust.bse),
        n_obs=int(x.shape[0]),
        scale=float(res.scale),
    )


def fit_relative_position(p, rp) -> GLMFit:
    """Equation "relative position regression": rp = 1 / (1 + exp(-(b0 + b1 p1 + b2 p2)))."""
    return fit_glm(p, rp, "logit", "linear")


def fit_diameter(p, d) -> GLMFit:
    """Equation "diameter regression": d = exp(b0 + b1 p1 + b2 p2 + b11 p1^2 + b22 p2^2
    + b12 p1 p2), d in um."""
    return fit_glm(p, d, "gamma_log", "quadratic")
