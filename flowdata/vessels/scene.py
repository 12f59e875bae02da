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

from flowdata.bie.geometry import Body, vessel_box
from flowdata.bie.quadrature import trig_interpolate
from flowdata.bie.shapes import body_distance
from flowdata.bie.solver import BoundarySolution, solve_boundaries
from flowdata.bie.stokes import poiseuille_velocity

from .straight import MU, PRODUCTION, Resolution, SolveError, spectral_tail

__all__ = ["StraightVessel", "SceneSolution", "solve_scene", "pattern", "polar_parameter",
           "min_gap"]


@dataclass(frozen=True)
class StraightVessel:
    """Straight vessel of diameter d (um), walls y = +-d/2, Poiseuille of max speed u (um/s)."""

    d: float
    u: float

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
    each body to the straight walls y = +-d/2, from the bodies' upsampled curves."""
    gaps = []
    for i, B in enumerate(bodies):
        pts = _dense(B)
        if d is not None:
            gaps.append(float(np.min(0.5 * d - np.abs(pts[:, 1]))))
        for C in bodies[i + 1:]:
            gaps.append(float(body_distance(pts, [C]).min()))
    return min(gaps) if gaps else math.inf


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

    Raises ValueError if a body crosses a wall or another body (gap below 0.001 um), and
    SolveError for a non-finite result.
    """
    bodies = tuple(bodies)
    if not bodies:
        raise ValueError("need at least one body")
    if not isinstance(vessel, StraightVessel):
        raise ValueError("vessel must be a StraightVessel (curved vessels: "
                         "flowdata.vessels.curved)")
    gap = min_gap(bodies, vessel.d)
    if gap < 1e-3:
        raise ValueError(f"bodies overlap each other or a wall (smallest gap {gap:.3g} um; "
                         "at least 0.001 um is needed)")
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
