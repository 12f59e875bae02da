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

from flowdata.bie.geometry import (
    check_radius,
    circle_body,
    cluster_angle,
    cluster_parameter,
    clustered_circle_body,
    finite_numbers,
    require_flag,
    vessel_box,
)
from flowdata.bie.quadrature import trig_interpolate
from flowdata.bie.solver import BoundarySolution, solve_boundaries
from flowdata.bie.stokes import poiseuille_stress, poiseuille_velocity

__all__ = ["Resolution", "VesselSolution", "solve_vessel", "validate_geometry", "MU",
           "RADIUS", "PRODUCTION", "FINE", "NEAR_CONTACT_GAP", "MIN_SOLVE_GAP", "U_MAX",
           "D_MAX", "X_MAX", "MU_MIN", "MU_MAX", "SolveError", "robot_nodes",
           "validate_resolution", "check_viscosity"]

MU = 1e-3  # Pa s
RADIUS = 1.0  # um
NEAR_CONTACT_GAP = 0.03  # um: below this robot-wall gap the robot nodes are refined
MIN_SOLVE_GAP = 0.01  # um: smallest robot-wall gap solved (smaller gaps are refused)
NEAR_CONTACT_NODES = 2  # robot-node multiplier in the near-contact layout
U_MAX = 1e6  # um/s: largest |u| accepted (1 m/s; Stokes flow needs Re << 1 long before)
U_MIN = 1e-6  # um/s: smallest nonzero |u| accepted (the problem is linear in u)
D_MAX = 1000.0  # um: largest vessel diameter accepted
X_MAX = 1e4  # um: largest |x_c| accepted (coordinates keep ~1e-12 um resolution)
MU_MIN, MU_MAX = 1e-6, 1e3  # Pa s: viscosities accepted (noisekit's physical range)


class SolveError(ValueError):
    """The solver produced a non-finite or otherwise unusable result for valid input."""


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


def _number(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
            or not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {v!r}")


def validate_geometry(d, y_c, u, x_c=0.0, radius=RADIUS, min_gap=0.0):
    """Raise ValueError (naming the parameter and its allowed range) for bad vessel input.

    Allowed: radius > 0; 2 r + 2 min_gap <= d <= D_MAX r; robot-wall gap
    d/2 - |y_c| - r >= min_gap; u = 0 or U_MIN <= |u| <= U_MAX; |x_c| <= X_MAX (um, um/s).
    """
    for name, v in (("d", d), ("y_c", y_c), ("u", u), ("x_c", x_c), ("radius", radius)):
        _number(name, v)
    if not 1e-3 <= radius <= 1e3:
        raise ValueError(f"radius must be in [0.001, 1000] um, got {radius}")
    if d <= 2 * radius:
        raise ValueError(f"d must exceed the robot diameter 2r = {2 * radius} um, got {d}")
    if d > D_MAX * radius:
        raise ValueError(f"d must be in ({2 * radius:g}, {D_MAX * radius:g}] um, got {d}")
    if d < 2 * radius + 2 * min_gap:
        raise ValueError(
            f"d must be >= 2r + 2 x {min_gap:g} um = {2 * radius + 2 * min_gap:g} um: the "
            f"smallest robot-wall gap this solver resolves is {min_gap:g} um, got d = {d}")
    if u != 0 and not U_MIN <= abs(u) <= U_MAX:
        raise ValueError(f"u must be 0 or have {U_MIN:g} <= |u| <= {U_MAX:g} um/s, got {u}")
    if abs(x_c) > X_MAX:
        raise ValueError(f"x_c must be in [-{X_MAX:g}, {X_MAX:g}] um, got {x_c}")
    lim = d / 2 - radius
    if abs(y_c) >= lim:
        raise ValueError(
            f"y_c must satisfy |y_c| < d/2 - r = {lim:g} um (robot would touch or cross "
            f"the wall), got {y_c}")
    gap = d / 2 - abs(y_c) - radius
    if gap < min_gap - 8 * np.finfo(float).eps * d:  # rounding of d/2 - |y_c| - r allowed
        raise ValueError(
            f"y_c = {y_c} leaves a robot-wall gap d/2 - |y_c| - r = {gap:.3g} um, below the "
            f"smallest gap this solver resolves, {min_gap:g} um: need |y_c| <= "
            f"{lim - min_gap:g} um")


def check_viscosity(mu, name: str = "mu") -> float:
    """``mu`` as a float if it is a viscosity in [MU_MIN, MU_MAX] Pa s (ValueError naming
    ``name``): > 0, since a fluid without viscosity has no Stokes flow and no stress."""
    _number(name, mu)
    if not MU_MIN <= mu <= MU_MAX:
        raise ValueError(f"{name} must be a viscosity in [{MU_MIN:g}, {MU_MAX:g}] Pa s (> 0); "
                         f"got {mu!r}")
    return float(mu)


def validate_resolution(res: Resolution, name: str = "resolution") -> None:
    """Raise ValueError naming the field unless ``res`` is a usable discretisation."""
    if not isinstance(res, Resolution):
        raise ValueError(f"{name} must be a flowdata.Resolution (flowdata.PRODUCTION, "
                         f"flowdata.FINE or Resolution(...)); got {res!r}")
    if not (isinstance(res.n_robot, int) and not isinstance(res.n_robot, bool)
            and 16 <= res.n_robot <= 8192 and res.n_robot % 2 == 0):
        raise ValueError(f"n_robot must be an even integer in [16, 8192], got {res.n_robot!r}")
    if not (isinstance(res.n_gl, int) and not isinstance(res.n_gl, bool)
            and 4 <= res.n_gl <= 64):
        raise ValueError(f"n_gl must be an integer in [4, 64], got {res.n_gl!r}")
    for name, v, lo, hi in (("grading", res.grading, 0.01, 2.0),
                            ("h_max_over_d", res.h_max_over_d, 0.01, 2.0),
                            ("length_over_d", res.length_over_d, 1.0, 50.0)):
        _number(name, v)
        if not lo <= v <= hi:
            raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {v!r}")


def robot_nodes(d: float, y_c: float, radius: float = RADIUS,
                resolution: Resolution | None = None) -> dict:
    """Robot-node layout: uniform (production) or clustered toward a nearby wall.

    Gaps are in units of the robot radius (the constants are for r = RADIUS = 1 um).
    For a robot-wall gap g >= NEAR_CONTACT_GAP the robot has ``n_robot`` nodes uniform in
    phi (production, unchanged). Below it the lubrication region has angular width
    ~ sqrt(2 g / r); the nodes are clustered toward the wall by ``cluster_angle`` with
    k = sqrt(g / NEAR_CONTACT_GAP), which maps that region onto the width it has at
    NEAR_CONTACT_GAP, and their number is multiplied by NEAR_CONTACT_NODES (the far side is
    compressed by k). Both walls near (d - 2r small): two clusters (m = 2).
    Returns {"n", "phi0", "k", "m", "gap"} (k = 1, m = 0: uniform).
    """
    res = PRODUCTION if resolution is None else resolution
    gap = d / 2 - abs(y_c) - radius
    far = d / 2 + abs(y_c) - radius
    switch = NEAR_CONTACT_GAP * radius / RADIUS  # the angular width scales with g / r
    if gap >= switch:
        return {"n": res.n_robot, "phi0": 0.0, "k": 1.0, "m": 0, "gap": gap}
    k = math.sqrt(max(gap, 0.0) / switch)
    m = 2 if far < switch else 1
    phi0 = 0.5 * math.pi if y_c >= 0 else -0.5 * math.pi
    return {"n": NEAR_CONTACT_NODES * res.n_robot, "phi0": phi0, "k": k, "m": m, "gap": gap}


@dataclass(frozen=True)
class VesselSolution:
    """Solved vessel geometry. Velocities in um/s, omega in rad/s, tractions in Pa.

    ``phi``: robot node angles (uniform 2 pi j / N in production; clustered toward the wall
    near contact, see ``robot_nodes`` / ``nodes``); ``fn``, ``ft``: traction components at
    ``phi``.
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
    nodes: dict | None = None

    def traction_at(self, phi) -> tuple[np.ndarray, np.ndarray]:
        """(f_n, f_t) at arbitrary angles phi (rad, vessel frame) by trigonometric
        interpolation of the node values in the node parameter (spectrally accurate)."""
        phi = np.asarray(phi, dtype=float)
        t = phi.ravel()
        if self.nodes is not None and self.nodes["m"]:
            t = cluster_parameter(t - self.nodes["phi0"], self.nodes["k"], self.nodes["m"])
        vals = trig_interpolate(np.column_stack([self.fn, self.ft]), t)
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
                "n_unknowns": self.n_unknowns, "resolution": asdict(self.resolution),
                "gap": self.d / 2 - abs(self.y_c) - self.radius,
                "robot_nodes": None if self.nodes is None else
                {k: self.nodes[k] for k in ("n", "k", "m")}}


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
    ``resolution``: a ``Resolution`` (``PRODUCTION``, ``FINE``); ``mu``: viscosity in
    [``MU_MIN``, ``MU_MAX``] Pa s; ``free``: True or False; ``R0``: the log kernel's reference
    length (um, > 0; default from the geometry). Bad input: ValueError naming the parameter.
    """
    validate_geometry(d, y_c, u, x_c, radius, min_gap=MIN_SOLVE_GAP * radius / RADIUS)
    validate_resolution(resolution)
    mu = check_viscosity(mu)
    free = require_flag("free", free)
    velocity = finite_numbers("velocity", velocity, 3)
    if R0 is not None:
        check_radius("R0", R0)
    t0 = time.perf_counter()
    lay = robot_nodes(d, y_c, radius, resolution)
    if lay["m"] == 0:  # production layout (bit-identical to the stored set's solver)
        body = circle_body((x_c, y_c), radius, resolution.n_robot, free=free,
                           velocity=velocity)
    else:
        body = clustered_circle_body((x_c, y_c), radius, lay["n"], lay["phi0"], lay["k"],
                                     lay["m"], free=free, velocity=velocity)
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
    if lay["m"] == 0:
        phi = 2.0 * np.pi * np.arange(body.N) / body.N
    else:
        t = 2.0 * np.pi * np.arange(body.N) / body.N
        phi = lay["phi0"] + cluster_angle(t, lay["k"], lay["m"])[0]
    out = VesselSolution(
        d=float(d), y_c=float(y_c), u=float(u), x_c=float(x_c), radius=float(radius),
        vx=vx, vy=vy, omega=om, phi=phi, fn=fn, ft=ft,
        force_residual=sol.force_residual[0], torque_residual=sol.torque_residual[0],
        spectral_tail=spectral_tail(np.column_stack([fn, ft])),
        seconds=time.perf_counter() - t0, n_unknowns=sol.n_unknowns,
        resolution=resolution, raw=sol, nodes=None if lay["m"] == 0 else lay)
    vals = np.array([vx, vy, om, out.force_residual, out.torque_residual])
    if not (np.isfinite(vals).all() and np.isfinite(fn).all() and np.isfinite(ft).all()):
        raise SolveError(
            f"the solve of d = {d} um, y_c = {y_c} um, u = {u} um/s gave a non-finite result "
            f"(gap {lay['gap']:.3g} um, {sol.n_unknowns} unknowns); not returned")
    return out


def poiseuille_wall_shear(d: float, u: float, mu: float = MU) -> float:
    """Wall shear stress of the empty vessel, sigma_xy at y = -d/2: 4 mu u / d (Pa)."""
    return float(poiseuille_stress(np.array([0.0, -d / 2]), d, u, mu)[0, 1])
