"""Free circular robot in an infinite straight vessel with Poiseuille flow (DESIGN.md).

Model solved: the infinite vessel y in [-d/2, d/2] with plane Poiseuille flow of signed
maximum speed u, in disturbance form. The disturbance of a force- and torque-free robot decays
like exp(-4.21 |x - x_c| / d) at fixed flux, so the walls are truncated at
|x - x_c| = ``length_over_d`` * d and closed by cross-sections on which the disturbance is set
to zero (box contour, ``geometry.vessel_box``). Robot: circle of radius r (default 1 um) at
(x_c, y_c). Conventions: phi from +x counterclockwise; traction f = sigma . n_out of the fluid
on the robot, f_n = f . n_out, f_t = f . t (t counterclockwise), mean normal stress removed.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from .geometry import circle_body, vessel_box
from .quadrature import trig_interpolate
from .solver import BoundarySolution, solve_boundaries
from .stokes import poiseuille_stress, poiseuille_velocity

__all__ = ["Resolution", "VesselSolution", "solve_vessel", "validate_geometry", "MU",
           "RADIUS", "PRODUCTION", "FINE"]

MU = 1e-3  # Pa s
RADIUS = 1.0  # um


@dataclass(frozen=True)
class Resolution:
    """Discretisation knobs.

    ``n_robot``: trapezoidal nodes on the robot; ``grading``: wall panel length / distance to
    the robot; ``h_max_over_d``: largest wall panel / d; ``n_gl``: nodes per panel;
    ``length_over_d``: wall half-length / d.
    """

    n_robot: int = 128
    grading: float = 0.6
    h_max_over_d: float = 0.75
    n_gl: int = 16
    length_over_d: float = 5.0

    def refined(self, factor: int = 2) -> Resolution:
        """Resolution ``factor`` times finer in every discretisation parameter."""
        return Resolution(n_robot=self.n_robot * factor, grading=self.grading / factor,
                          h_max_over_d=self.h_max_over_d / factor, n_gl=self.n_gl,
                          length_over_d=self.length_over_d)


PRODUCTION = Resolution()
FINE = PRODUCTION.refined(2)


def validate_geometry(d, y_c, u, x_c=0.0, radius=RADIUS, min_gap=0.0):
    """Raise ValueError (naming the parameter and its allowed range) for bad vessel input."""
    for name, v in (("d", d), ("y_c", y_c), ("u", u), ("x_c", x_c), ("radius", radius)):
        if not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    if radius <= 0:
        raise ValueError(f"radius must be > 0 um, got {radius}")
    if d <= 2 * radius:
        raise ValueError(f"d must exceed the robot diameter 2r = {2 * radius} um, got {d}")
    lim = d / 2 - radius - min_gap
    if abs(y_c) >= lim:
        raise ValueError(
            f"y_c must satisfy |y_c| < d/2 - r = {lim:g} um (robot would touch or cross "
            f"the wall), got {y_c}")


@dataclass(frozen=True)
class VesselSolution:
    """Solved vessel geometry. Velocities in um/s, omega in rad/s, tractions in Pa.

    ``phi``: robot node angles; ``fn``, ``ft``: traction components at ``phi``.
    """

    d: float
    y_c: float
    u: float
    x_c: float
    radius: float
    vx: float
    vy: float
    omega: float
    phi: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    force_residual: float
    torque_residual: float
    spectral_tail: float
    seconds: float
    n_unknowns: int
    resolution: Resolution
    raw: BoundarySolution

    def traction_at(self, phi) -> tuple[np.ndarray, np.ndarray]:
        """(f_n, f_t) at arbitrary angles phi (rad, vessel frame) by trigonometric
        interpolation of the node values (spectrally accurate)."""
        phi = np.asarray(phi, dtype=float)
        vals = trig_interpolate(np.column_stack([self.fn, self.ft]), phi.ravel())
        return vals[:, 0].reshape(phi.shape), vals[:, 1].reshape(phi.shape)

    def max_traction(self, n: int = 8192) -> float:
        """max |f| over the surface (Pa), from the interpolant on n angles."""
        fn, ft = self.traction_at(2.0 * np.pi * np.arange(n) / n)
        return float(np.hypot(fn, ft).max())

    def summary(self) -> dict:
        return {"d": self.d, "y_c": self.y_c, "u": self.u, "x_c": self.x_c,
                "radius": self.radius, "vx": self.vx, "vy": self.vy, "omega": self.omega,
                "force_residual": self.force_residual,
                "torque_residual": self.torque_residual,
                "spectral_tail": self.spectral_tail, "seconds": self.seconds,
                "n_unknowns": self.n_unknowns, "resolution": asdict(self.resolution)}


def _box(d, x_c, bodies_xy_r, res: Resolution):
    def distance(pts):
        pts = np.asarray(pts, dtype=float)
        out = np.full(pts.shape[:-1], np.inf)
        for (cx, cy), r in bodies_xy_r:
            out = np.minimum(out, np.hypot(pts[..., 0] - cx, pts[..., 1] - cy) - r)
        return out

    h_max = res.h_max_over_d * d
    return vessel_box(d, x_c, res.length_over_d * d, distance, h_min=1e-3, h_max=h_max,
                      c=res.grading, n_gl=res.n_gl)


def spectral_tail(values: np.ndarray) -> float:
    """max |c_k| over the top quarter of resolved modes, relative to max |f| (resolution proxy)."""
    c = np.abs(np.fft.rfft(values, axis=0)) / values.shape[0]
    K = c.shape[0]
    return float(c[3 * K // 4:].max() / max(np.abs(values).max(), 1e-300))


def solve_vessel(d: float, y_c: float, u: float, x_c: float = 0.0, *,
                 resolution: Resolution = PRODUCTION, radius: float = RADIUS,
                 mu: float = MU, free: bool = True, velocity=(0.0, 0.0, 0.0),
                 R0: float | None = None) -> VesselSolution:
    """Solve the free (or prescribed-motion) circular robot in the infinite vessel.

    d: vessel diameter (um), y_c: robot centre height from the axis (um, signed),
    u: signed maximum Poiseuille speed (um/s), x_c: axial position (um, irrelevant for the
    infinite vessel). With ``free=False`` the robot moves with ``velocity`` (vx, vy, omega).
    """
    validate_geometry(d, y_c, u, x_c, radius)
    if not (isinstance(resolution.n_robot, int) and resolution.n_robot >= 16
            and resolution.n_robot % 2 == 0):
        raise ValueError(f"n_robot must be an even integer >= 16, got {resolution.n_robot}")
    t0 = time.perf_counter()
    body = circle_body((x_c, y_c), radius, resolution.n_robot, free=free, velocity=velocity)
    box = _box(d, x_c, [((x_c, y_c), radius)], resolution)

    def bg(p):
        return poiseuille_velocity(p, d, u)

    sol = solve_boundaries([body], [box], bg, mu=mu, R0=R0)
    f = sol.traction[0]
    nrm = body.normal
    tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    fn = np.einsum("nc,nc->n", f, nrm)
    ft = np.einsum("nc,nc->n", f, tan)
    vx, vy, om = sol.motion[0]
    phi = 2.0 * np.pi * np.arange(body.N) / body.N
    return VesselSolution(
        d=float(d), y_c=float(y_c), u=float(u), x_c=float(x_c), radius=float(radius),
        vx=vx, vy=vy, omega=om, phi=phi, fn=fn, ft=ft,
        force_residual=sol.force_residual[0], torque_residual=sol.torque_residual[0],
        spectral_tail=spectral_tail(np.column_stack([fn, ft])),
        seconds=time.perf_counter() - t0, n_unknowns=sol.n_unknowns,
        resolution=resolution, raw=sol)


def poiseuille_wall_shear(d: float, u: float, mu: float = MU) -> float:
    """Wall shear stress of the empty vessel, sigma_xy at y = -d/2: 4 mu u / d (Pa)."""
    return float(poiseuille_stress(np.array([0.0, -d / 2]), d, u, mu)[0, 1])
