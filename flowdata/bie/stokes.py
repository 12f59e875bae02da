"""2D Stokes kernels and the Poiseuille background flow.

All kernels here omit the factor 1/(4 pi mu); the solver works with the scaled density
sigma = q / (4 pi mu), where q (Pa) is the single-layer density (force per length applied to
the fluid). Units: um, um/s, Pa s.

Stokeslet (velocity at x from a point force F on the fluid at y, r = x - y):
    u_i = (1 / (4 pi mu)) G_ij F_j,   G_ij = -log(r / R0) delta_ij + r_i r_j / r^2.
The constant log R0 adds (log R0 / 4 pi mu) * (total force) to the velocity; the solver picks
R0 beyond the geometry's diameter so that the discrete single layer is not degenerate, and the
physical answers do not depend on it (checked in the tests).
Pressure of a point force: p = (1 / (2 pi)) r . F / r^2.
"""

from __future__ import annotations

import numpy as np

__all__ = ["stokeslet", "stokeslet_pressure", "poiseuille_velocity", "poiseuille_stress"]


def stokeslet(targets: np.ndarray, sources: np.ndarray, R0: float) -> np.ndarray:
    """Kernel blocks G (m, 2, n, 2) between targets (m, 2) and sources (n, 2).

    Coincident points give non-finite entries; the caller replaces them.
    """
    rx = targets[:, 0][:, None] - sources[:, 0][None, :]
    ry = targets[:, 1][:, None] - sources[:, 1][None, :]
    r2 = rx * rx + ry * ry
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = -0.5 * np.log(r2 / (R0 * R0))
        inv = 1.0 / r2
    G = np.empty((targets.shape[0], 2, sources.shape[0], 2))
    with np.errstate(invalid="ignore"):
        G[:, 0, :, 0] = lg + rx * rx * inv
        G[:, 1, :, 1] = lg + ry * ry * inv
        G[:, 0, :, 1] = G[:, 1, :, 0] = rx * ry * inv
    return G


def stokeslet_pressure(targets: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Pressure kernel P (m, n, 2): p(x) = (1/(2 pi)) sum_y P . q w, P = r / r^2 (no 1/(2 pi))."""
    rx = targets[:, 0][:, None] - sources[:, 0][None, :]
    ry = targets[:, 1][:, None] - sources[:, 1][None, :]
    r2 = rx * rx + ry * ry
    return np.stack([rx / r2, ry / r2], axis=-1)


def poiseuille_velocity(x: np.ndarray, d: float, u: float) -> np.ndarray:
    """Plane Poiseuille flow u_x = u (1 - 4 y^2 / d^2), u_y = 0 (um/s); walls at y = +-d/2."""
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    out[..., 0] = u * (1.0 - 4.0 * x[..., 1] ** 2 / d**2)
    return out


def poiseuille_stress(x: np.ndarray, d: float, u: float, mu: float) -> np.ndarray:
    """Stress tensor (..., 2, 2) of plane Poiseuille flow, in Pa.

    du_x/dy = -8 u y / d^2; dp/dx = mu d^2u_x/dy^2 = -8 mu u / d^2; pressure zero at x = 0.
    At the lower wall y = -d/2 the shear stress is 4 mu u / d.
    """
    x = np.asarray(x, dtype=float)
    p = -8.0 * mu * u / d**2 * x[..., 0]
    shear = mu * (-8.0 * u * x[..., 1] / d**2)
    s = np.zeros(x.shape[:-1] + (2, 2))
    s[..., 0, 0] = -p
    s[..., 1, 1] = -p
    s[..., 0, 1] = s[..., 1, 0] = shear
    return s
