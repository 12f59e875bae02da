"""Principal components of the relative magnitudes (paper, appendix "Principal Components of
Fourier Coefficients"): p_h = sum_{k,s} a_{h,k,s} (m_{k,s} - mean m_{k,s}).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...validation import require_count

__all__ = ["PrincipalComponents", "fit_principal_components"]


@dataclass(frozen=True)
class PrincipalComponents:
    """Fitted components. ``mean`` (F,), ``weights`` (H, F) with rows a_h (unit length),
    ``explained_variance`` (H,) and ``explained_variance_ratio`` (H,) as fractions of the total
    variance of the training features; ``total_variance`` is that total.

    Sign convention: each a_h has its largest-magnitude weight positive (deterministic; the
    sign of a principal component is otherwise arbitrary).
    """

    mean: np.ndarray
    weights: np.ndarray
    explained_variance: np.ndarray
    explained_variance_ratio: np.ndarray
    total_variance: float

    @property
    def n_components(self) -> int:
        return self.weights.shape[0]

    def transform(self, features) -> np.ndarray:
        """p = a (m - mean) for features (..., F); returns (..., H)."""
        x = np.asarray(features, dtype=float)
        if x.shape[-1:] != self.mean.shape:
            raise ValueError(
                f"features must have last axis of length {self.mean.size}; got shape {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("features must be finite (no NaN or inf)")
        return (x - self.mean) @ self.weights.T

    def to_dict(self) -> dict:
        return {
            "mean": self.mean.tolist(),
            "weights": self.weights.tolist(),
            "explained_variance": self.explained_variance.tolist(),
            "explained_variance_ratio": self.explained_variance_ratio.tolist(),
            "total_variance": self.total_variance,
        }

    @classmethod
    def from_dict(cls, d: dict) -> PrincipalComponents:
        return cls(
            mean=np.asarray(d["mean"], dtype=float),
            weights=np.asarray(d["weights"], dtype=float),
            explained_variance=np.asarray(d["explained_variance"], dtype=float),
            explained_variance_ratio=np.asarray(d["explained_variance_ratio"], dtype=float),
            total_variance=float(d["total_variance"]),
        )


def fit_principal_components(features, n_components: int = 2) -> PrincipalComponents:
    """Principal components of training features (N, F) by SVD of the centred matrix.

    Variances use the 1/(N - 1) sample normalisation.
    """
    x = np.asarray(features, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"features must have shape (N, F) with N >= 2; got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("features must be finite (no NaN or inf)")
    h = require_count("n_components", n_components, 1)
    if h > min(x.shape):
        raise ValueError(f"n_components must be <= min(N, F) = {min(x.shape)}; got {h}")
    mean = x.mean(axis=0)
    _, sv, vt = np.linalg.svd(x - mean, full_matrices=False)
    variance = sv**2 / (x.shape[0] - 1)
    weights = vt[:h]
    flip = np.sign(weights[np.arange(h), np.argmax(np.abs(weights), axis=1)])
    weights = weights * flip[:, None]
    total = float(variance.sum())
    return PrincipalComponents(
        mean=mean,
        weights=weights,
        explained_variance=variance[:h],
        explained_variance_ratio=variance[:h] / total,
        total_variance=total,
    )
