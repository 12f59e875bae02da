"""A smooth surrogate of the stress pattern over (relative position, diameter), in the wall frame.

Symmetry (DESIGN.md "Fourier features"; verified on the stored set to 6e-9 relative). In a
straight vessel the flow is mirror-symmetric about the line through the robot's centre
normal to the wall, with the flow reversed. Measured from the direction to the wall, the
normal stress is therefore odd and the tangential stress even, so the Fourier coefficients of
the readings, rotated to the wall frame, are

    z_{k,s} = c_{k,s} exp(-i k theta_wall),   z_{k,n} = i sigma u B_k(rp, d),
                                              z_{k,t} =   sigma u A_k(rp, d),

with sigma = sign(u y_c) = +-1 (one overall sign, set by the side of the wall and the
direction of the flow) and u the signed maximum flow speed (um/s): Stokes flow is linear in
u. Every A_k, B_k (k >= 1) keeps its sign over the whole stored set. This module fits
R_{k,s}(rp, d) = (B_k, A_k) per unit |u| (Pa per um/s) with a tensor Legendre series in
x = 2 rp - 1 and y = (d - 7.5) / 2.5 on the training split, so that the efficient estimators
(:mod:`noisekit.estimation.efficient.estimator`) have the pattern and its derivatives at any
(rp, d).
Its own error on the test split is part of the estimator's report.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre

from ...validation import require_count

__all__ = ["PatternSurrogate", "fit_surrogate", "wall_frame", "DIAMETER_RANGE"]

#: The stored set's vessel diameters, um (flowdata's sampling recipe).
DIAMETER_RANGE = (5.0, 10.0)
_D_CENTRE, _D_HALF = 7.5, 2.5


def wall_frame(c: np.ndarray, theta_wall) -> np.ndarray:
    """Real wall-frame mode values q = (Im z_n, Re z_t), k = 1..M: shape (..., 2, M).

    ``c``: Fourier coefficients (..., 2, M + 1) of the readings; ``theta_wall``: direction to
    the wall (rad, shape (...)). For a pattern of the vessel's symmetry the discarded parts
    (Re z_n, Im z_t) vanish.
    """
    k = np.arange(1, c.shape[-1])
    z = c[..., 1:] * np.exp(-1j * k * np.asarray(theta_wall, dtype=float)[..., None, None])
    return np.stack([z[..., 0, :].imag, z[..., 1, :].real], axis=-2)


def _scaled(rp, d) -> tuple[np.ndarray, np.ndarray]:
    x = 2.0 * np.asarray(rp, dtype=float) - 1.0
    return x, (np.asarray(d, dtype=float) - _D_CENTRE) / _D_HALF


@dataclass(frozen=True)
class PatternSurrogate:
    """R_{k,s}(rp, d) = sum_{a,b} C_{ab,ks} P_a(x) P_b(y), Pa per (um/s), k = 1..M.

    ``coefficients``: (degree_rp + 1, degree_d + 1, *shape), shape (2, M) for a pattern (any
    trailing shape works: a scalar such as the robot's speed per unit flow speed is (1,));
    ``test_error``: the largest and
    the median relative error sqrt(sum (R - q/|u|)^2 / sum (q/|u|)^2) over a held-out set
    (filled by the caller that has one, NaN otherwise).
    """

    coefficients: np.ndarray
    test_error: tuple[float, float] = (float("nan"), float("nan"))

    @property
    def degrees(self) -> tuple[int, int]:
        return self.coefficients.shape[0] - 1, self.coefficients.shape[1] - 1

    def evaluate(self, rp, d) -> np.ndarray:
        """R (..., 2, M) at relative positions ``rp`` and diameters ``d`` (um), per um/s."""
        x, y = _scaled(rp, d)
        return self._combine(self._basis(x, y, 0, 0))

    def derivatives(self, rp, d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R, dR/drp, dR/dd (per um)), each (..., 2, M)."""
        x, y = _scaled(rp, d)
        out = []
        for dx, dy, scale in ((0, 0, 1.0), (1, 0, 2.0), (0, 1, 1.0 / _D_HALF)):
            basis = self._basis(x, y, dx, dy)
            out.append(scale * self._combine(basis))
        return tuple(out)

    def _combine(self, basis: np.ndarray) -> np.ndarray:
        return np.tensordot(basis, self.coefficients, axes=([-2, -1], [0, 1]))

    def _basis(self, x, y, dx: int, dy: int) -> np.ndarray:
        """P_a^(dx)(x) P_b^(dy)(y): (..., degree_rp + 1, degree_d + 1)."""
        na, nb = self.coefficients.shape[:2]
        px = _legendre_columns(x, na, dx)
        py = _legendre_columns(y, nb, dy)
        return px[..., :, None] * py[..., None, :]

    def to_dict(self) -> dict:
        return {"coefficients": self.coefficients.tolist(),
                "test_error": [None if not np.isfinite(e) else float(e)
                               for e in self.test_error]}

    @classmethod
    def from_dict(cls, d: dict) -> PatternSurrogate:
        coef = np.asarray(d["coefficients"], dtype=float)
        if coef.ndim < 3 or not np.all(np.isfinite(coef)):
            raise ValueError("surrogate coefficients must be a finite (a, b, ...) array")
        err = tuple(float("nan") if e is None else float(e) for e in d.get("test_error",
                                                                          (None, None)))
        return cls(coefficients=coef, test_error=err)


def _legendre_columns(x, count: int, derivative: int) -> np.ndarray:
    """P_0..P_{count-1} (or their derivatives) at x: shape (..., count)."""
    x = np.asarray(x, dtype=float)
    if derivative:
        # one Clenshaw evaluation for all columns (legval treats each column of the
        # coefficient matrix on its own: the same operations as one call per column), laid
        # out C-contiguous as np.stack made it (the products downstream are then the same)
        return np.ascontiguousarray(np.moveaxis(
            legendre.legval(x, _derivative_coefficients(count, derivative)), 0, -1))
    return legendre.legvander(x, count - 1)


@functools.lru_cache(maxsize=32)
def _derivative_coefficients(count: int, derivative: int) -> np.ndarray:
    """Legendre coefficients of P_a^(derivative), a = 0..count-1, as columns (read-only)."""
    c = legendre.legder(np.eye(count), derivative)
    c.setflags(write=False)
    return c


def fit_surrogate(q: np.ndarray, u, rp, d, degrees: tuple[int, int] = (10, 5)
                  ) -> PatternSurrogate:
    """Least-squares fit of R to training values ``q`` (N, ...), e.g. wall-frame modes (N, 2,
    M) with the sign corrected (q = (Im z_n, Re z_t) / sigma), at flow speeds ``u`` (um/s,
    signed; R = q / |u|), positions ``rp`` and diameters ``d`` (um). ``degrees``: Legendre
    degrees in rp and d (default (10, 5): on the stored test split a relative error of 2e-4
    median and 2e-3 at worst, 4e-4 Pa at u = 1000 um/s)."""
    q = np.asarray(q, dtype=float)
    if q.ndim < 2 or q.shape[0] != np.size(u):
        raise ValueError(f"q must have shape (N, ...) with one row per u; got {q.shape}")
    da = require_count("degrees[0]", degrees[0], 0)
    db = require_count("degrees[1]", degrees[1], 0)
    if q.shape[0] < (da + 1) * (db + 1):
        raise ValueError(f"need at least {(da + 1) * (db + 1)} training patterns for degrees "
                         f"{degrees}; got {q.shape[0]}")
    target = q / np.abs(np.asarray(u, dtype=float)).reshape(-1, *([1] * (q.ndim - 1)))
    x, y = _scaled(rp, d)
    design = legendre.legvander2d(x, y, [da, db])  # (N, (da + 1)(db + 1))
    coef, *_ = np.linalg.lstsq(design, target.reshape(len(target), -1), rcond=None)
    return PatternSurrogate(coef.reshape(da + 1, db + 1, *q.shape[1:]))
