"""Fourier features of a stress pattern (DESIGN.md "Fourier features").

c_k = (1/n) sum_j f_j exp(+2 pi i j k / n), k = 0..M (M < n/2); relative magnitudes
m_{k,s} = |c_{k,s}| / C with C = sqrt(sum_{k=1}^{M} sum_s |c_{k,s}|^2) over both components.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fourier_coefficients", "relative_magnitudes"]


def fourier_coefficients(f: np.ndarray, M: int = 6) -> np.ndarray:
    """c_k, k = 0..M, of n equispaced readings f (n,) or (n, s); returns (M+1,) or (M+1, s)."""
    f = np.asarray(f, dtype=float)
    n = f.shape[0]
    if not (isinstance(M, (int, np.integer)) and 0 <= M < n / 2):
        raise ValueError(f"M must be an integer with 0 <= M < n/2 = {n / 2}, got {M!r}")
    j = np.arange(n)
    E = np.exp(2j * np.pi * np.outer(np.arange(M + 1), j) / n) / n
    return E @ f


def relative_magnitudes(fn: np.ndarray, ft: np.ndarray, M: int = 6) -> np.ndarray:
    """m_{k,s} for k = 1..M (rows) and s = (normal, tangential) (columns)."""
    c = np.abs(fourier_coefficients(np.column_stack([fn, ft]), M))[1:]
    C = np.sqrt(np.sum(c**2))
    return c / C if C > 0 else c
