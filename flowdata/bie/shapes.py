"""Smooth closed bodies beyond the circle: ellipses and mirror-symmetric Fourier curves
(cross-sections of axisymmetric cells).

A *Fourier curve* with coefficients (a_k), (b_k), k = 0..K, is, in its own frame,

    X(t) = sum_k a_k cos(k t),   Y(t) = sum_k b_k sin(k t),   t in [0, 2 pi),

symmetric about its X axis (its axis of symmetry, pointing to its *front* at t = 0), then
rotated by ``angle`` (rad, counterclockwise from +x) and moved to ``center`` (um). The curve is
analytic in t, so the solver's periodic trapezoidal rule with Kress weights stays spectrally
accurate; ``param`` gives the exact parametrisation for its upsampled quadrature. The ellipse
with semi-axes a (along the front) and b is a_1 = a, b_1 = b.

``cell_shape`` builds the cross-section of a bullet-shaped red blood cell in a capillary
(paper, section "Vessels With Cells Near the Robot"; the cell model of Secomb et al. 2001):
a body of revolution about its X axis with a given volume, surface area and largest radius.
A red cell's reduced volume is low (90 um^3 in the 135 um^2 of membrane that would hold
148 um^3 as a sphere), so in a capillary it is a thick shell with a deep concave rear: a
shell of constant thickness about a paraboloid-like mid-curve (``CellShape``). The paper
gives no coordinates; these are our choices, written down in ``flowdata/README.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, fsolve

from .geometry import Body

__all__ = ["fourier_body", "ellipse_body", "curve_points", "CellShape", "cell_shape",
           "revolution_volume_area", "body_distance", "contact_distance"]


def _frame(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def curve_points(a, b, t, center=(0.0, 0.0), angle: float = 0.0):
    """Positions (m, 2) and derivatives d/dt (m, 2) of the Fourier curve at parameters t."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.asarray(t, dtype=float)
    k = np.arange(max(len(a), len(b)))
    a = np.pad(a, (0, len(k) - len(a)))
    b = np.pad(b, (0, len(k) - len(b)))
    ct, st = np.cos(np.outer(t, k)), np.sin(np.outer(t, k))
    local = np.column_stack([ct @ a, st @ b])
    dlocal = np.column_stack([-(st * k) @ a, (ct * k) @ b])
    R = _frame(angle)
    return np.asarray(center, dtype=float) + local @ R.T, dlocal @ R.T


def fourier_body(a, b, center, angle: float, N: int, free: bool = True,
                 velocity=(0.0, 0.0, 0.0)) -> Body:
    """The Fourier curve (a_k, b_k) (um) as a ``Body`` with N nodes, traversed
    counterclockwise (needs b_1 > 0 for a curve near an ellipse), centre ``center`` (the
    reference point of its rotation and torque), front along ``angle`` (rad)."""
    if N < 8 or N % 2:
        raise ValueError(f"N must be an even node count >= 8, got {N}")

    def param(t):
        return curve_points(a, b, t, center, angle)

    x, dx = param(2.0 * np.pi * np.arange(N) / N)
    # counterclockwise: the enclosed area (shoelace) is positive
    if np.sum(x[:, 0] * dx[:, 1] - x[:, 1] * dx[:, 0]) <= 0:
        raise ValueError("the Fourier curve must run counterclockwise (b_1 > 0)")
    c = np.asarray(center, dtype=float)
    return Body(x=x, dx=dx, center=(float(c[0]), float(c[1])), free=free,
                velocity=tuple(float(v) for v in velocity), param=param)


def ellipse_body(center, a: float, b: float, angle: float, N: int, free: bool = True,
                 velocity=(0.0, 0.0, 0.0)) -> Body:
    """Ellipse with semi-axis a (um) along its front ``angle`` (rad from +x) and b across."""
    if not (a > 0 and b > 0):
        raise ValueError(f"semi-axes must be positive (um), got a = {a}, b = {b}")
    return fourier_body([0.0, a], [0.0, b], center, angle, N, free=free, velocity=velocity)


def revolution_volume_area(a, b, n: int = 2048) -> tuple[float, float]:
    """Volume (um^3) and area (um^2) of the body of revolution of the upper half of the
    Fourier curve about its X axis (Pappus), by the n-point Gauss–Legendre rule on [0, pi]."""
    x, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * np.pi * (x + 1.0)
    w = 0.5 * np.pi * w
    p, dp = curve_points(a, b, t)
    V = np.pi * np.sum(w * p[:, 1] ** 2 * (-dp[:, 0]))
    A = 2.0 * np.pi * np.sum(w * p[:, 1] * np.hypot(dp[:, 0], dp[:, 1]))
    return float(V), float(A)


@dataclass(frozen=True)
class CellShape:
    """Bullet-shaped cell cross-section (um): a shell of thickness ``tau`` about the
    mid-curve X = -kappa s^2 - lam s^4, Y = s, |s| <= rim (a paraboloid cap opening to the
    rear; the nose at s = 0 is the front, +X).

    The closed curve is, for t in [0, 2 pi) with s = rim sin t,
    p(t) = m(s) + (tau / 2) (cos t n(s) + sin t T(s)), T the unit tangent of m (toward +s)
    and n its unit normal toward the front: the outer (front) face for |t| < pi/2, the rim
    at t = +-pi/2, the inner (rear, concave) face for |t - pi| < pi/2. It is analytic in t.
    """

    kappa: float
    lam: float
    rim: float
    tau: float

    def points(self, t):
        """Positions (m, 2) and derivatives d/dt (m, 2), centred on the axial midpoint."""
        t = np.asarray(t, dtype=float)
        k, lm, h = self.kappa, self.lam, 0.5 * self.tau
        s, ds = self.rim * np.sin(t), self.rim * np.cos(t)
        g = -2.0 * k * s - 4.0 * lm * s**3
        dg = -2.0 * k - 12.0 * lm * s**2
        q = np.sqrt(1.0 + g * g)
        dq = g * dg / q
        T = np.column_stack([g, np.ones_like(s)]) / q[:, None]
        n = np.column_stack([np.ones_like(s), -g]) / q[:, None]
        dT = (np.column_stack([dg, np.zeros_like(s)]) / q[:, None]
              - T * (dq / q)[:, None]) * ds[:, None]
        dn = (np.column_stack([np.zeros_like(s), -dg]) / q[:, None]
              - n * (dq / q)[:, None]) * ds[:, None]
        c, sn = np.cos(t)[:, None], np.sin(t)[:, None]
        m = np.column_stack([-k * s**2 - lm * s**4, s])
        dm = np.column_stack([g, np.ones_like(s)]) * ds[:, None]
        p = m + h * (c * n + sn * T)
        dp = dm + h * (-sn * n + c * dn + c * T + sn * dT)
        return p - np.array([self._x_mid, 0.0]), dp

    @property
    def _x_mid(self) -> float:
        t = np.linspace(0.0, 2.0 * np.pi, 4001)
        s = self.rim * np.sin(t)
        g = -2.0 * self.kappa * s - 4.0 * self.lam * s**3
        q = np.sqrt(1.0 + g * g)
        x = (-self.kappa * s**2 - self.lam * s**4
             + 0.5 * self.tau * (np.cos(t) + np.sin(t) * g) / q)
        return 0.5 * float(x.max() + x.min())

    def volume_area(self, n: int = 2048) -> tuple[float, float]:
        """Volume (um^3) and surface area (um^2) of the body of revolution about X (Pappus:
        V = pi int_0^pi Y^2 (-X') dt, A = 2 pi int_0^pi Y |p'| dt, Gauss–Legendre)."""
        x, w = np.polynomial.legendre.leggauss(n)
        t = 0.5 * np.pi * (x + 1.0)
        w = 0.5 * np.pi * w
        p, dp = self.points(t)
        V = np.pi * np.sum(w * p[:, 1] ** 2 * (-dp[:, 0]))
        A = 2.0 * np.pi * np.sum(w * p[:, 1] * np.hypot(dp[:, 0], dp[:, 1]))
        return float(V), float(A)

    def max_radius(self) -> float:
        return float(self.points(np.linspace(0.0, np.pi, 4001))[0][:, 1].max())

    def body(self, center, angle: float, N: int, free: bool = False,
             velocity=(0.0, 0.0, 0.0)) -> Body:
        """The cell as a ``Body`` with N nodes, front along ``angle`` (rad from +x)."""
        if N < 8 or N % 2:
            raise ValueError(f"N must be an even node count >= 8, got {N}")
        R = _frame(angle)
        c = np.asarray(center, dtype=float)

        def param(t):
            p, dp = self.points(t)
            return c + p @ R.T, dp @ R.T

        x, dx = param(2.0 * np.pi * np.arange(N) / N)
        return Body(x=x, dx=dx, center=(float(c[0]), float(c[1])), free=free,
                    velocity=tuple(float(v) for v in velocity), param=param)


CELL_CURVATURE_THICKNESS = 0.5  # kappa * tau: the rear face's centre keeps a curvature
# radius 1/(2 kappa) - tau/2 = tau/2 (no cusp)


def cell_shape(volume: float = 90.0, area: float = 135.0, max_radius: float = 2.6) -> CellShape:
    """The ``CellShape`` with the given volume (um^3), surface area (um^2) and largest
    radius (um), with kappa tau = ``CELL_CURVATURE_THICKNESS``: the three sizes fix tau, lam
    and rim (``scipy.optimize.fsolve``, residuals below 1e-10). Raises ValueError if no
    such shape is found.
    """
    for name, v in (("volume", volume), ("area", area), ("max_radius", max_radius)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v <= 0:
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    sphere_area = (36.0 * math.pi * volume**2) ** (1.0 / 3.0)
    if area <= sphere_area:
        raise ValueError(f"area must exceed the sphere's {sphere_area:.4g} um^2 for volume "
                         f"{volume} um^3, got {area}")

    def shape(z):
        tau, lam, rim = z
        return CellShape(kappa=CELL_CURVATURE_THICKNESS / tau, lam=lam, rim=rim, tau=tau)

    def residual(z):
        c = shape(z)
        V, A = c.volume_area(512)
        return [V / volume - 1.0, A / area - 1.0, c.max_radius() / max_radius - 1.0]

    z, _, ok, msg = fsolve(residual, [0.45 * max_radius, 0.05, 0.85 * max_radius],
                           full_output=True, xtol=1e-13)
    if ok != 1 or np.max(np.abs(residual(z))) > 1e-10:
        raise ValueError(f"no cell shape with volume {volume} um^3, area {area} um^2 and "
                         f"largest radius {max_radius} um ({msg})")
    return shape(z)


def body_distance(points, bodies, upsample: int = 4) -> np.ndarray:
    """Distance (um) from points (..., 2) to the nearest of ``bodies``' surfaces, from their
    curves upsampled ``upsample`` times (accurate to about the squared node spacing over the
    curvature radius; used for grading wall panels)."""
    pts = np.asarray(points, dtype=float)
    out = np.full(pts.shape[:-1], np.inf)
    flat = pts.reshape(-1, 2)
    for B in bodies:
        M = upsample * B.N
        if B.param is not None:
            xs = B.param(2.0 * np.pi * np.arange(M) / M)[0]
        else:  # a circle
            rel = B.x - np.asarray(B.center)
            r = float(np.hypot(rel[:, 0], rel[:, 1]).mean())
            ph = 2.0 * np.pi * np.arange(M) / M
            xs = np.asarray(B.center) + r * np.column_stack([np.cos(ph), np.sin(ph)])
        dmin = np.full(len(flat), np.inf)
        for lo in range(0, len(flat), 4096):
            blk = flat[lo:lo + 4096]
            dd = np.hypot(blk[:, 0][:, None] - xs[:, 0][None, :],
                          blk[:, 1][:, None] - xs[:, 1][None, :])
            dmin[lo:lo + 4096] = dd.min(axis=1)
        out = np.minimum(out, dmin.reshape(pts.shape[:-1]))
    return out


def contact_distance(body: Body, direction: float) -> float:
    """Distance (um) from the body's centre to its surface along ``direction`` (rad from +x):
    the "radius" of a non-circular robot toward the wall (paper, section "Elongated Robots";
    the centre-to-contact distance of DESIGN.md's scenarios). Star-shaped bodies only."""
    e = np.array([math.cos(direction), math.sin(direction)])
    c = np.asarray(body.center)
    if body.param is None:
        rel = body.x - c
        return float(np.hypot(rel[:, 0], rel[:, 1]).mean())

    def cross(t):
        p = body.param(np.array([t]))[0][0] - c
        return p[0] * e[1] - p[1] * e[0]

    M = 4 * body.N
    ts = 2.0 * np.pi * np.arange(M + 1) / M
    pts = body.param(ts)[0] - c
    cr = pts[:, 0] * e[1] - pts[:, 1] * e[0]
    dot = pts @ e
    for j in range(M):
        if cr[j] == 0.0 and dot[j] > 0:
            return float(dot[j])
        if cr[j] * cr[j + 1] < 0 and dot[j] + dot[j + 1] > 0:
            t = brentq(cross, ts[j], ts[j + 1], xtol=1e-15)
            return float(body.param(np.array([t]))[0][0] @ e - c @ e)
    raise ValueError("the ray from the centre does not cross the body (not star-shaped)")
