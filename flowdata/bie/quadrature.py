"""Quadrature rules for boundary integrals with logarithmic kernels.

Three rules, all on reference parameters:

* ``gauss_legendre(n)``: n-point Gauss–Legendre nodes/weights on [-1, 1].
* ``kress_weights(N)``: Kress (1991) product weights R_j for the periodic log
  singularity, ``int_0^{2 pi} log(4 sin^2((t - s)/2)) phi(s) ds ~= sum_j R_{|i-j|} phi(s_j)``
  at equispaced nodes t_j = 2 pi j / N (N even); spectrally accurate for smooth phi.
* ``graded_rule(t_star, delta)``: composite Gauss–Legendre on [-1, 1], dyadically graded
  toward the parameter t_star of a (near-)singular point at parameter distance delta; used for
  log-singular self-panel and near-singular neighbour-panel integrals on Gauss–Legendre panels.

Plus interpolation matrices: Legendre (panel nodes -> any parameters) and trigonometric
(periodic nodes -> finer periodic nodes or any angle).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = [
    "gauss_legendre",
    "kress_weights",
    "graded_rule",
    "legendre_interpolation_matrix",
    "trig_upsample_matrix",
    "trig_interpolate",
]


@lru_cache(maxsize=32)
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [-1, 1] (read-only arrays)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


@lru_cache(maxsize=32)
def kress_weights(N: int) -> np.ndarray:
    """Kress product weights R_k, k = 0..N-1, for the periodic log singularity.

    With N = 2n nodes t_j = pi j / n,
    R(tau) = -(2 pi / n) sum_{m=1}^{n-1} cos(m tau) / m - (pi / n^2) cos(n tau),
    and ``int_0^{2pi} log(4 sin^2((t_i - s)/2)) phi(s) ds ~= sum_j R(t_i - t_j) phi(t_j)``.
    """
    if N % 2:
        raise ValueError(f"N must be even, got {N}")
    n = N // 2
    tau = 2.0 * np.pi * np.arange(N) / N
    m = np.arange(1, n)
    R = -(2.0 * np.pi / n) * (np.cos(np.outer(tau, m)) / m).sum(axis=1)
    R -= (np.pi / n**2) * np.cos(n * tau)
    R.setflags(write=False)
    return R


def graded_rule(t_star: float, delta: float = 0.0, n: int = 10, floor: float = 1e-12):
    """Composite Gauss–Legendre rule on [-1, 1] graded dyadically toward ``t_star``.

    Sub-intervals halve in length toward t_star until their length is below
    max(delta, floor) (for delta = 0 the last interval, of length <= floor, is dropped: its
    contribution is O(floor log floor)); each carries an n-point Gauss–Legendre rule, so an
    integrand that
    is analytic except for a (log or near-) singularity at parameter distance >= delta from
    t_star is integrated with relative error ~ (2 + sqrt 5)^(-2n) per interval.
    Returns (nodes, weights) on [-1, 1].
    """
    t_star = float(np.clip(t_star, -1.0, 1.0))
    stop = max(float(delta), floor)
    xg, wg = gauss_legendre(n)
    edges = []
    for side in (-1.0, 1.0):
        length = (1.0 - side * t_star)  # distance from t_star to the end on this side
        if length <= 0.0:
            continue
        bps = [length]
        while bps[-1] > stop:
            bps.append(bps[-1] * 0.5)
        if delta > 0.0:
            bps.append(0.0)  # a log-singular innermost interval (delta = 0) is dropped: O(floor)
        pts = t_star + side * np.asarray(bps)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            edges.append((min(a, b), max(a, b)))
    e = np.asarray(edges)
    mid = 0.5 * (e[:, 0] + e[:, 1])
    half = 0.5 * (e[:, 1] - e[:, 0])
    nodes = (mid[:, None] + half[:, None] * xg[None, :]).ravel()
    weights = (half[:, None] * wg[None, :]).ravel()
    return nodes, weights


@lru_cache(maxsize=8)
def _legendre_inverse_vandermonde(n: int) -> np.ndarray:
    x, _ = gauss_legendre(n)
    return np.linalg.inv(np.polynomial.legendre.legvander(x, n - 1))


def legendre_interpolation_matrix(s: np.ndarray, n: int) -> np.ndarray:
    """Matrix L (len(s), n): values at parameters s of the degree n-1 interpolant on GL nodes."""
    V = np.polynomial.legendre.legvander(np.asarray(s, dtype=float), n - 1)
    return V @ _legendre_inverse_vandermonde(n)


def _trig_coefficients(values: np.ndarray) -> np.ndarray:
    """Symmetric FFT coefficients (axis 0), with the Nyquist mode split evenly."""
    N = values.shape[0]
    c = np.fft.fft(values, axis=0) / N
    return c, N


def trig_upsample_matrix(N: int, M: int) -> np.ndarray:
    """Matrix P (M, N) mapping values at N equispaced nodes to M >= N equispaced nodes.

    Band-limited (trigonometric) interpolation, Nyquist mode split symmetrically so that
    real data stay real. Nodes are 2 pi j / N and 2 pi k / M.
    """
    phi = 2.0 * np.pi * np.arange(M) / M
    return trig_interpolate(np.eye(N), phi)


def trig_interpolate(values: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Trigonometric interpolant of periodic samples at arbitrary angles.

    ``values`` has shape (N, ...) at phi_j = 2 pi j / N (N even); returns shape
    (len(phi), ...). Exact for trigonometric polynomials of degree < N/2; for smooth data
    the error decays spectrally with N.
    """
    values = np.asarray(values, dtype=float)
    c, N = _trig_coefficients(values)
    phi = np.asarray(phi, dtype=float)
    k = np.fft.fftfreq(N, 1.0 / N)  # 0..N/2-1, -N/2..-1
    E = np.exp(1j * np.outer(phi, k))
    if N % 2 == 0:
        ny = N // 2
        # Nyquist coefficient sits at index ny with k = -N/2; use cos(N/2 phi) instead
        E[:, ny] = np.cos(ny * phi)
    out = E @ c.reshape(N, -1)
    return out.real.reshape((len(phi),) + values.shape[1:])
