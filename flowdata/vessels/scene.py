"""Several bodies (robots, cells; circles, ellipses, curves; free, prescribed or with slip)
in a straight vessel, solved together: the general geometry of the paper's section
"Generalizations". The curved vessel is ``flowdata.vessels.curved``.

Straight vessel: plane Poiseuille flow of signed maximum speed u between walls y = +-d/2,
in disturbance form, truncated at ``length_over_d`` * d beyond the outermost body on either
side (``Resolution.length_over_d``) and closed by cross-sections where the disturbance is
set to zero (as ``flowdata.vessels.straight``; with one circular robot ``solve_scene`` reproduces
``solve_vessel``). Wall panels are graded by the distance to the nearest body.

A body's stress pattern is reported at polar angles phi (rad, vessel frame, from +x,
counterclockwise) about its centre: at the surface point hit by the ray from the centre in
direction phi (``pattern``). For a circle this is the stored sample set's convention; for an
ellipse or a cell it is where a ring of sensors evenly spaced in angle would sit.
Units: um, um/s, rad/s, Pa.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from flowdata.bie.geometry import Body, check_radius, finite_number, vessel_box
from flowdata.bie.quadrature import trig_interpolate
from flowdata.bie.shapes import body_distance
from flowdata.bie.solver import BoundarySolution, solve_boundaries
from flowdata.bie.stokes import poiseuille_velocity

from .straight import (
    MU,
    PRODUCTION,
    U_MAX,
    U_MIN,
    Resolution,
    SolveError,
    check_viscosity,
    spectral_tail,
    validate_resolution,
)

__all__ = ["StraightVessel", "SceneSolution", "solve_scene", "pattern", "polar_parameter",
           "min_gap", "MIN_GAP"]

#: Smallest gap (um) between two bodies' surfaces or a body and a wall that a scene accepts.
MIN_GAP = 1e-3


@dataclass(frozen=True)
class StraightVessel:
    """Straight vessel of diameter d (um), walls y = +-d/2, Poiseuille of max speed u (um/s)."""

    d: float
    u: float

    def __post_init__(self):
        d, u = finite_number("d", self.d), finite_number("u", self.u)
        if not d > 0:
            raise ValueError(f"d must be a vessel diameter > 0 um; got {d!r}")
        if u != 0 and not U_MIN <= abs(u) <= U_MAX:
            raise ValueError(f"u must be 0 or have {U_MIN:g} <= |u| <= {U_MAX:g} um/s; "
                             f"got {u!r}")
        object.__setattr__(self, "d", float(d))
        object.__setattr__(self, "u", float(u))

    def background(self, points):
        return poiseuille_velocity(points, self.d, self.u)


@dataclass(frozen=True)
class SceneSolution:
    """Solved scene: per body its motion (vx, vy, omega), traction (N, 2) at its nodes, and
    the normal/tangential components at the nodes; solver residuals; wall-clock seconds."""

    bodies: tuple
    vessel: object
    motion: tuple
    traction: tuple
    fn: tuple
    ft: tuple
    force_residual: tuple
    torque_residual: tuple
    spectral_tail: tuple
    seconds: float
    n_unknowns: int
    raw: BoundarySolution

    def pattern(self, i: int, phi) -> tuple[np.ndarray, np.ndarray]:
        """(f_n, f_t) (Pa) of body i at polar angles phi (rad, vessel frame), ``pattern``."""
        return pattern(self.bodies[i], self.fn[i], self.ft[i], phi)


def min_gap(bodies, d: float | None = None) -> float:
    """Smallest surface-to-surface distance (um) between bodies and (if d is given) from
    each body to the straight walls y = +-d/2, from the bodies' upsampled curves; negative
    where bodies overlap or a body crosses a wall (minus the depth reached)."""
    gaps = _gaps(bodies, d)
    return min(g[0] for g in gaps) if gaps else math.inf


def _gaps(bodies, d: float | None) -> list[tuple[float, str, bool | None]]:
    """(gap in um, the bodies it separates, whether they overlap; None for the walls) of
    every pair of bodies and of every body and the walls; a negative gap is an overlap:
    minus the depth of the deepest point of one curve inside the other (or beyond a wall)."""
    dense = [_dense(B) for B in bodies]
    # each curve and, where it lies inside, its body's centre (a coincident curve has every
    # point on the other's surface: its centre is what lies inside)
    probes = [pts if _depth_inside(np.asarray([B.center]), pts, B) == 0.0
              else np.vstack([pts, B.center]) for B, pts in zip(bodies, dense, strict=True)]
    gaps = []
    for i, pts in enumerate(dense):
        if d is not None:
            gaps.append((float(np.min(0.5 * d - np.abs(pts[:, 1]))), f"body {i}", None))
        for j in range(i + 1, len(bodies)):
            gap = float(body_distance(pts, [bodies[j]]).min())
            depth = max(_depth_inside(probes[i], dense[j], bodies[j]),
                        _depth_inside(probes[j], pts, bodies[i]))
            gaps.append((-depth if depth > 0.0 else gap, f"bodies {i} and {j}", depth > 0.0))
    return gaps


def _depth_inside(points: np.ndarray, polygon: np.ndarray, body: Body) -> float:
    """How far (um) the deepest of ``points`` lies inside the closed curve ``polygon`` (of
    ``body``): 0 if none is inside (even-odd rule on the upsampled curve)."""
    x, y = points[:, 0][:, None], points[:, 1][:, None]
    xa, ya = polygon[:, 0][None, :], polygon[:, 1][None, :]
    xb, yb = np.roll(polygon[:, 0], -1)[None, :], np.roll(polygon[:, 1], -1)[None, :]
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = xa + (y - ya) * (xb - xa) / (yb - ya)
    inside = (np.count_nonzero(straddle & (x < cross), axis=1) % 2).astype(bool)
    if not inside.any():
        return 0.0
    return float(body_distance(points[inside], [body]).max())


def _dense(B: Body, factor: int = 4) -> np.ndarray:
    M = factor * B.N
    if B.param is not None:
        return B.param(2.0 * np.pi * np.arange(M) / M)[0]
    rel = B.x - np.asarray(B.center)
    r = float(np.hypot(rel[:, 0], rel[:, 1]).mean())
    ph = 2.0 * np.pi * np.arange(M) / M
    return np.asarray(B.center) + r * np.column_stack([np.cos(ph), np.sin(ph)])


def solve_scene(bodies, vessel: StraightVessel, *, resolution: Resolution = PRODUCTION,
                mu: float = MU, R0: float | None = None) -> SceneSolution:
    """Solve ``bodies`` (``flowdata.bie.geometry.Body``, built by ``circle_body``,
    ``shapes.ellipse_body``, ``shapes.CellShape.body``) in the straight ``vessel``.

    Raises ValueError (naming the parameter) if a body overlaps or crosses a wall or another
    body (gap below ``MIN_GAP`` = 0.001 um), for a bad resolution, viscosity ``mu`` (> 0) or
    ``R0``, and SolveError for a non-finite result.
    """
    try:
        bodies = tuple(bodies)
    except TypeError:
        raise ValueError(f"bodies must be a sequence of Body; got {bodies!r}") from None
    if not bodies:
        raise ValueError("bodies must hold at least one body")
    for i, B in enumerate(bodies):
        if not isinstance(B, Body):
            raise ValueError(f"bodies[{i}] must be a flowdata.bie.geometry.Body (circle_body, "
                             f"shapes.ellipse_body, ...); got {type(B).__name__}")
    if not isinstance(vessel, StraightVessel):
        raise ValueError("vessel must be a StraightVessel (curved vessels: "
                         "flowdata.vessels.curved)")
    validate_resolution(resolution)
    mu = check_viscosity(mu)
    if R0 is not None:
        check_radius("R0", R0)
    gap, what, overlap = min(_gaps(bodies, vessel.d), key=lambda g: g[0])
    if gap < MIN_GAP:
        if overlap is None:
            how = (f"crosses a wall ({-gap:.3g} um beyond it)" if gap < 0 else
                   f"is {gap:.3g} um from a wall")
        else:
            how = f"overlap ({-gap:.3g} um deep)" if overlap else f"are {gap:.3g} um apart"
        raise ValueError(f"bodies: {what} {how}; at least {MIN_GAP:g} um between the "
                         "surfaces of any two bodies and from each body to the walls is "
                         "needed")
    t0 = time.perf_counter()
    xs = np.concatenate([_dense(B)[:, 0] for B in bodies])
    x_mid = 0.5 * (xs.min() + xs.max())
    half = 0.5 * (xs.max() - xs.min()) + resolution.length_over_d * vessel.d

    def distance(pts):
        return body_distance(pts, bodies)

    box = vessel_box(vessel.d, x_mid, half, distance, h_min=1e-3,
                     h_max=resolution.h_max_over_d * vessel.d, c=resolution.grading,
                     n_gl=resolution.n_gl)
    sol = solve_boundaries(bodies, [box], vessel.background, mu=mu, R0=R0)
    fns, fts, tails = [], [], []
    for B, f in zip(bodies, sol.traction, strict=True):
        nrm = B.normal
        fn = np.einsum("nc,nc->n", f, nrm)
        ft = np.einsum("nc,nc->n", f, B.tangent)
        if not (np.isfinite(fn).all() and np.isfinite(ft).all()):
            raise SolveError("the scene's solve gave a non-finite traction")
        fns.append(fn)
        fts.append(ft)
        tails.append(spectral_tail(np.column_stack([fn, ft])))
    if not np.isfinite(np.asarray(sol.motion, dtype=float)).all():
        raise SolveError("the scene's solve gave a non-finite motion")
    return SceneSolution(bodies=bodies, vessel=vessel, motion=sol.motion,
                         traction=sol.traction, fn=tuple(fns), ft=tuple(fts),
                         force_residual=sol.force_residual,
                         torque_residual=sol.torque_residual, spectral_tail=tuple(tails),
                         seconds=time.perf_counter() - t0, n_unknowns=sol.n_unknowns, raw=sol)


def polar_parameter(B: Body, phi) -> np.ndarray:
    """Curve parameters t at which the rays from B's centre in directions phi (rad) cross a
    star-shaped body's surface (the identity, shifted, for a uniformly sampled circle)."""
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    c = np.asarray(B.center)
    if B.param is None:
        rel0 = B.x[0] - c
        return np.mod(phi - math.atan2(rel0[1], rel0[0]), 2.0 * np.pi)
    M = 8 * B.N
    ts = 2.0 * np.pi * np.arange(M + 1) / M
    pts = B.param(ts)[0] - c
    ang = np.unwrap(np.arctan2(pts[:, 1], pts[:, 0]))
    if not np.all(np.diff(ang) > 0):
        raise ValueError("the body is not star-shaped about its centre")
    out = np.empty(len(phi))
    for i, p in enumerate(phi):
        target = ang[0] + np.mod(p - ang[0], 2.0 * np.pi)
        j = int(np.clip(np.searchsorted(ang, target) - 1, 0, M - 1))
        e = complex(math.cos(p), -math.sin(p))

        def g(t, e=e):  # signed angle from direction phi to the surface point at t
            q = B.param(np.array([t]))[0][0] - c
            return float(np.angle(complex(q[0], q[1]) * e))

        ga, gb = g(ts[j]), g(ts[j + 1])
        if ga * gb > 0.0:  # the ray passes (to rounding) through a sample point
            out[i] = ts[j] if abs(ga) <= abs(gb) else ts[j + 1]
        else:
            out[i] = brentq(g, ts[j], ts[j + 1], xtol=1e-15)
    return np.mod(out, 2.0 * np.pi)


def pattern(B: Body, fn, ft, phi) -> tuple[np.ndarray, np.ndarray]:
    """(f_n, f_t) (Pa) at polar angles phi (rad, vessel frame) about B's centre, by
    trigonometric interpolation of the node values in the curve parameter (spectral)."""
    phi = np.asarray(phi, dtype=float)
    t = polar_parameter(B, phi.ravel())
    vals = trig_interpolate(np.column_stack([fn, ft]), t)
    return vals[:, 0].reshape(phi.shape), vals[:, 1].reshape(phi.shape)
