"""Finite curved vessel with a bump (paper, section "Curved Vessels"): geometry and solver.

Geometry (``CurvedVessel``, um). Centreline: a straight inlet section along +x from the inlet
cross-section x = ``x_in`` to x = ``x_bend``, a circular bend of centreline radius
``bend_radius`` turning counterclockwise (towards +y) by ``bend_angle``, and a straight outlet
section of length ``outlet_length``. The walls are the centreline offset by -+ d/2 (nominal
diameter d); the lower wall carries a bump of height h_b and half-width w_b at x = x_b in the
inlet section, y = -d/2 + h_b exp(1 - 1/(1 - xi^2)), xi = (x - x_b) / w_b, |xi| < 1 (compact
support, C-infinity; tip radius of curvature w_b^2 / (2 h_b)). The closed contour runs
counterclockwise: lower wall (inlet to outlet), outlet cross-section, upper wall (outlet to
inlet), inlet cross-section; its normals point out of the fluid. Every piece junction (bump
ends, start and end of the bend, corners) is a panel break, so no panel straddles a jump of
curvature.

Flow. Data: no slip on both walls, plane Poiseuille of maximum speed u on the inlet
cross-section and Poiseuille of the same flux on the outlet cross-section in the outlet's frame
(the paper's zero-pressure outlet is not modelled; README "Curved vessel" measures the
difference that the outlet condition makes). Solved in two stages:

1. ``empty_solution``: the vessel without robot, full data, background 0, walls refined
   geometrically towards the four corners (where the single-layer density has the exterior
   corner singularity) and uniformly fine elsewhere. Done once per vessel.
2. ``solve_curved``: the free robot, in disturbance form about the empty flow: the background
   is the empty solution (a Stokes flow throughout the vessel, smooth inside the robot), so
   the disturbance vanishes on every wall and cross-section and decays away from the robot;
   wall panels are graded by the distance to the robot as in ``flowdata.vessels.straight``.
   With zero curvature and no bump this is the straight box of ``flowdata.vessels.straight`` (test).

Conventions as ``flowdata.vessels.scene``: phi from +x counterclockwise (vessel frame), traction
f = sigma . n_out on the robot, mean normal stress removed, omega > 0 counterclockwise.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from flowdata.bie.geometry import (
    Curve,
    Segment,
    Wall,
    check_radius,
    circle_body,
    graded_breakpoints,
)
from flowdata.bie.quadrature import gauss_legendre
from flowdata.bie.solver import BoundarySolution, solve_boundaries

from .scene import pattern
from .straight import (
    MIN_SOLVE_GAP,
    MU,
    NEAR_CONTACT_GAP,
    PRODUCTION,
    RADIUS,
    Resolution,
    SolveError,
    check_viscosity,
    spectral_tail,
    validate_resolution,
)

__all__ = ["CurvedVessel", "CurvedSolution", "EmptyResolution", "EMPTY_PRODUCTION",
           "empty_solution", "solve_curved", "section_flux", "PAPER_VESSEL"]

def _bump_profile(xi):
    """exp(1 - 1/(1 - xi^2)) for |xi| < 1, else 0, and its derivative in xi."""
    xi = np.asarray(xi, dtype=float)
    inside = np.abs(xi) < 1.0
    q = np.where(inside, 1.0 - xi * xi, 1.0)
    f = np.where(inside, np.exp(1.0 - 1.0 / q), 0.0)
    df = np.where(inside, f * (-2.0 * xi / (q * q)), 0.0)
    return f, df

@dataclass(frozen=True)
class _Piece:
    """One smooth wall piece: ``geom`` (Segment or Curve with placeholder breaks), arc
    ``length`` (um), ``kind`` ("segment", "arc", "bump", "cap"), ``wall`` ("lower", "upper",
    "outlet", "inlet") and whether its start/end is a corner of the contour."""

    position: object
    derivative: object
    length: float
    kind: str
    wall: str
    corner_start: bool
    corner_end: bool
    a: tuple | None = None
    b: tuple | None = None

    def build(self, breaks):
        breaks = np.asarray(breaks, dtype=float)
        if self.kind in ("segment", "cap"):
            return Segment(self.a, self.b, breaks)
        return Curve(self.position, self.derivative, breaks)

def _segment(a, b, kind, wall, c0, c1):
    a = (float(a[0]), float(a[1]))
    b = (float(b[0]), float(b[1]))
    A, B = np.asarray(a), np.asarray(b)

    def pos(tau):
        return A + np.multiply.outer(np.asarray(tau, dtype=float), B - A)

    def der(tau):
        return np.broadcast_to(B - A, np.shape(tau) + (2,)).copy()

    return _Piece(pos, der, float(np.hypot(*(B - A))), kind, wall, c0, c1, a, b)

def _arc(center, radius, th0, th1, wall):
    cx, cy = float(center[0]), float(center[1])

    def pos(tau):
        th = th0 + (th1 - th0) * np.asarray(tau, dtype=float)
        return np.stack([cx + radius * np.cos(th), cy + radius * np.sin(th)], axis=-1)

    def der(tau):
        th = th0 + (th1 - th0) * np.asarray(tau, dtype=float)
        k = radius * (th1 - th0)
        return np.stack([-k * np.sin(th), k * np.cos(th)], axis=-1)

    return _Piece(pos, der, abs(radius * (th1 - th0)), "arc", wall, False, False)

def _bump(x_b, w_b, h_b, y0):
    def pos(tau):
        x = x_b - w_b + 2.0 * w_b * np.asarray(tau, dtype=float)
        f, _ = _bump_profile((x - x_b) / w_b)
        return np.stack([x, y0 + h_b * f], axis=-1)

    def der(tau):
        x = x_b - w_b + 2.0 * w_b * np.asarray(tau, dtype=float)
        _, df = _bump_profile((x - x_b) / w_b)
        return np.stack([np.full_like(x, 2.0 * w_b), 2.0 * h_b * df], axis=-1)

    t = np.linspace(0.0, 1.0, 4001)
    d = der(t)
    length = float(np.trapezoid(np.hypot(d[:, 0], d[:, 1]), t))
    return _Piece(pos, der, length, "bump", "lower", False, False)

@dataclass(frozen=True)
class CurvedVessel:
    """The finite curved vessel (um, um/s); see the module docstring for the layout."""

    d: float = 8.0
    u: float = 1000.0
    x_in: float = -40.0
    x_bump: float = 35.0
    bump_height: float = 1.0
    bump_width: float = 1.41
    x_bend: float = 47.0
    bend_radius: float = 30.0
    bend_angle: float = math.radians(70.0)
    outlet_length: float = 40.0

    def __post_init__(self):
        for name in ("d", "u", "x_in", "x_bump", "bump_height", "bump_width", "x_bend",
                     "bend_radius", "bend_angle", "outlet_length"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        if self.d <= 0:
            raise ValueError(f"d must be > 0 um, got {self.d}")
        if self.bend_angle < 0 or self.bend_angle > math.pi / 2:
            raise ValueError(f"bend_angle must be in [0, pi/2] rad, got {self.bend_angle}")
        if self.bend_angle > 0 and self.bend_radius <= self.d:
            raise ValueError(f"bend_radius must exceed d = {self.d} um, got {self.bend_radius}")
        if self.bump_height < 0 or self.bump_height >= 0.5 * self.d:
            raise ValueError(f"bump_height must be in [0, d/2) um, got {self.bump_height}")
        if self.bump_height > 0 and not (self.x_in < self.x_bump - self.bump_width
                                         and self.x_bump + self.bump_width < self.x_bend):
            raise ValueError("the bump must lie inside the straight inlet section "
                             f"({self.x_in}, {self.x_bend}) um")
        if self.outlet_length <= 0 or self.x_bend <= self.x_in:
            raise ValueError("the inlet and outlet sections must have positive lengths")

    # -- frames -----------------------------------------------------------------------
    @property
    def bend_center(self) -> np.ndarray:
        return np.array([self.x_bend, self.bend_radius])

    @property
    def outlet_direction(self) -> np.ndarray:
        return np.array([math.cos(self.bend_angle), math.sin(self.bend_angle)])

    @property
    def outlet_normal(self) -> np.ndarray:
        return np.array([-math.sin(self.bend_angle), math.cos(self.bend_angle)])

    def _arc_end(self, offset: float) -> np.ndarray:
        """Point at the end of the bend, offset by ``offset`` along the outlet normal."""
        th = self.bend_angle
        c = self.bend_center
        R = self.bend_radius - offset
        return c + R * np.array([math.sin(th), -math.cos(th)])

    @property
    def outlet_center(self) -> np.ndarray:
        return self._arc_end(0.0) + self.outlet_length * self.outlet_direction

    # -- pieces -------------------------------------------------------------------------
    def pieces(self) -> list[_Piece]:
        """Smooth pieces of the closed contour, counterclockwise."""
        h = 0.5 * self.d
        th = self.bend_angle
        out = []
        lo_end = self._arc_end(-h)
        hi_end = self._arc_end(h)
        e = self.outlet_direction
        lo_out = lo_end + self.outlet_length * e
        hi_out = hi_end + self.outlet_length * e
        # lower wall, inlet to outlet
        if self.bump_height > 0:
            xb0, xb1 = self.x_bump - self.bump_width, self.x_bump + self.bump_width
            out.append(_segment((self.x_in, -h), (xb0, -h), "segment", "lower", True, False))
            out.append(_bump(self.x_bump, self.bump_width, self.bump_height, -h))
            out.append(_segment((xb1, -h), (self.x_bend, -h), "segment", "lower", False,
                                False))
        else:
            out.append(_segment((self.x_in, -h), (self.x_bend, -h), "segment", "lower", True,
                                False))
        if th > 0:
            out.append(_arc(self.bend_center, self.bend_radius + h, -0.5 * math.pi,
                            -0.5 * math.pi + th, "lower"))
        out.append(_segment(lo_end, lo_out, "segment", "lower", False, True))
        out.append(_segment(lo_out, hi_out, "cap", "outlet", True, True))
        # upper wall, outlet to inlet
        out.append(_segment(hi_out, hi_end, "segment", "upper", True, False))
        if th > 0:
            out.append(_arc(self.bend_center, self.bend_radius - h, -0.5 * math.pi + th,
                            -0.5 * math.pi, "upper"))
        out.append(_segment((self.x_bend, h), (self.x_in, h), "segment", "upper", False, True))
        out.append(_segment((self.x_in, h), (self.x_in, -h), "cap", "inlet", True, True))
        return out

    def wall_pieces(self) -> list[_Piece]:
        return [p for p in self.pieces() if p.wall in ("lower", "upper")]

    # -- flow data -----------------------------------------------------------------------
    def inlet_velocity(self, points) -> np.ndarray:
        """Plane Poiseuille of the inlet, u (1 - 4 y^2 / d^2) e_x (defined everywhere)."""
        p = np.asarray(points, dtype=float)
        out = np.zeros_like(p)
        out[..., 0] = self.u * (1.0 - 4.0 * p[..., 1] ** 2 / self.d ** 2)
        return out

    def outlet_velocity(self, points) -> np.ndarray:
        """Poiseuille of the inlet's flux in the outlet's frame."""
        p = np.asarray(points, dtype=float)
        eta = (p - self.outlet_center) @ self.outlet_normal
        return np.multiply.outer(self.u * (1.0 - 4.0 * eta ** 2 / self.d ** 2),
                                 self.outlet_direction)

    def boundary_data(self, points) -> np.ndarray:
        """Velocity data (um/s) at contour points: inlet Poiseuille on the inlet
        cross-section, outlet Poiseuille on the outlet cross-section, 0 on the walls."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.zeros_like(p)
        tol = 1e-9 * max(1.0, self.d)
        on_in = np.abs(p[:, 0] - self.x_in) < tol
        on_out = np.abs((p - self.outlet_center) @ self.outlet_direction) < tol
        out[on_in] = self.inlet_velocity(p[on_in])
        out[on_out] = self.outlet_velocity(p[on_out])
        return out

    def flux(self) -> float:
        """Inlet flux 2 u d / 3 (um^2/s)."""
        return 2.0 * self.u * self.d / 3.0

    # -- walls as curves --------------------------------------------------------------
    def polylines(self, n: int = 1500) -> dict:
        """Lower and upper wall as (n, 2) polylines, inlet to outlet, points spaced evenly
        in each piece's parameter in proportion to its length."""
        out = {}
        for wall in ("lower", "upper"):
            ps = [p for p in self.wall_pieces() if p.wall == wall]
            if wall == "upper":
                ps = ps[::-1]
            L = sum(p.length for p in ps)
            pts = []
            for i, p in enumerate(ps):
                m = max(2, int(round(n * p.length / L)))
                tau = np.linspace(0.0, 1.0, m, endpoint=(i == len(ps) - 1))
                if wall == "upper":
                    tau = 1.0 - np.linspace(0.0, 1.0, m, endpoint=(i == len(ps) - 1))
                pts.append(p.position(tau))
            arr = np.vstack(pts)
            idx = np.round(np.linspace(0, len(arr) - 1, n)).astype(int)
            out[wall] = arr[idx]
        return out

    def nearest_wall_point(self, point) -> tuple[np.ndarray, float]:
        """Nearest point of either wall (caps excluded) to ``point`` and its distance (um)."""
        x = np.asarray(point, dtype=float)
        best = (None, math.inf)
        for p in self.wall_pieces():
            tau = np.linspace(0.0, 1.0, max(65, int(8 * p.length) + 1))
            pts = p.position(tau)
            r = np.hypot(*(pts - x).T)
            k = int(np.argmin(r))
            lo, hi = tau[max(k - 1, 0)], tau[min(k + 1, len(tau) - 1)]
            t = float(tau[k])
            for _ in range(60):  # golden-free ternary refinement, robust on any piece
                m1, m2 = lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0
                f1 = np.hypot(*(p.position(m1) - x))
                f2 = np.hypot(*(p.position(m2) - x))
                if f1 < f2:
                    hi = m2
                else:
                    lo = m1
                if hi - lo < 1e-15:
                    break
            t = 0.5 * (lo + hi)
            q = p.position(t)
            dist = float(np.hypot(*(q - x)))
            if dist < best[1]:
                best = (np.asarray(q, dtype=float), dist)
        return best

    def ray_hit(self, point, direction) -> float:
        """Distance (um) from ``point`` along unit ``direction`` to the first wall crossing
        (caps included: a ray leaving through a cross-section ends there)."""
        x = np.asarray(point, dtype=float)
        e = np.asarray(direction, dtype=float)
        best = math.inf
        for p in self.pieces():
            tau = np.linspace(0.0, 1.0, max(65, int(8 * p.length) + 1))
            rel = p.position(tau) - x
            g = rel[:, 0] * e[1] - rel[:, 1] * e[0]  # signed distance from the line
            for k in np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) <= 0):
                def gf(t, p=p):
                    r = p.position(t) - x
                    return float(r[0] * e[1] - r[1] * e[0])
                a, b = float(tau[k]), float(tau[k + 1])
                if gf(a) == 0.0:
                    t = a
                elif gf(b) == 0.0:
                    t = b
                else:
                    t = brentq(gf, a, b, xtol=1e-15)
                s = float((p.position(t) - x) @ e)
                if 1e-12 < s < best:
                    best = s
        return best

    def truth(self, center, radius: float = RADIUS) -> dict:
        """Truth columns for a circle at ``center``: wall_direction (rad, vessel frame, to
        the nearest wall point of either wall), wall_distance (um, centre to that point),
        local_diameter (um, chord through the centre along wall_direction, wall to wall),
        contact_radius (um, the circle's radius)."""
        c = np.asarray(center, dtype=float)
        q, dist = self.nearest_wall_point(c)
        e = (q - c) / dist
        chord = self.ray_hit(c, e) + self.ray_hit(c, -e)
        return {"wall_direction": float(math.atan2(e[1], e[0])), "wall_distance": dist,
                "local_diameter": float(chord), "contact_radius": float(radius)}

    def contains(self, point) -> bool:
        """True if ``point`` lies inside the closed contour (winding number)."""
        x = np.asarray(point, dtype=float)
        pts = np.vstack([p.position(np.linspace(0.0, 1.0, max(65, int(8 * p.length) + 1))[:-1])
                         for p in self.pieces()])
        a = np.arctan2(pts[:, 1] - x[1], pts[:, 0] - x[0])
        w = np.sum(np.angle(np.exp(1j * np.diff(np.concatenate([a, a[:1]])))))
        return abs(w) > math.pi

    def sections(self, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """n cross-sections (start on the lower wall, end on the upper wall) evenly spread
        along the centreline from 0.5 d after the inlet to 0.5 d before the outlet: vertical
        lines in the inlet section, radial lines in the bend, normal lines in the outlet."""
        h = 0.5 * self.d
        L1 = self.x_bend - self.x_in
        L2 = self.bend_radius * self.bend_angle
        L3 = self.outlet_length
        out = []
        for s in np.linspace(0.5 * self.d, L1 + L2 + L3 - 0.5 * self.d, n):
            if s <= L1:
                x = self.x_in + s
                lo = -h
                if self.bump_height > 0:
                    f, _ = _bump_profile((x - self.x_bump) / self.bump_width)
                    lo = -h + self.bump_height * float(f)
                out.append((np.array([x, lo]), np.array([x, h])))
            elif s <= L1 + L2:
                th = (s - L1) / self.bend_radius
                rad = np.array([math.sin(th), -math.cos(th)])
                c = self.bend_center
                out.append((c + (self.bend_radius + h) * rad, c + (self.bend_radius - h) * rad))
            else:
                t = s - L1 - L2
                base = self._arc_end(0.0) + t * self.outlet_direction
                nrm = self.outlet_normal
                out.append((base - h * nrm, base + h * nrm))
        return out

    def centerline_length(self) -> float:
        return (self.x_bend - self.x_in) + self.bend_radius * self.bend_angle \
            + self.outlet_length

PAPER_VESSEL = CurvedVessel()

# ----------------------------------------------------------------------------------------
# stage 1: the empty vessel
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EmptyResolution:
    """Discretisation of the empty vessel: panel length ``h_over_d`` * d on walls and caps,
    at most ``h_bump`` (um) on the bump, ``corner_levels`` dyadic refinements towards each
    corner (smallest panel h 2^-levels), ``n_gl`` nodes per panel."""

    h_over_d: float = 0.5
    h_bump: float = 0.2
    corner_levels: int = 8
    n_gl: int = 16

    def refined(self, factor: int = 2) -> EmptyResolution:
        return EmptyResolution(h_over_d=self.h_over_d / factor, h_bump=self.h_bump / factor,
                               corner_levels=self.corner_levels + int(math.log2(factor)) * 2,
                               n_gl=self.n_gl)

EMPTY_PRODUCTION = EmptyResolution()

def _uniform_breaks(length: float, h: float) -> np.ndarray:
    return np.linspace(0.0, 1.0, max(1, int(math.ceil(length / h - 1e-9))) + 1)

def _corner_breaks(piece: _Piece, h: float, levels: int) -> np.ndarray:
    """Uniform breaks of size <= h plus dyadic refinement towards corner ends."""
    br = set(_uniform_breaks(piece.length, h).tolist())
    first = h / piece.length
    for k in range(1, levels + 1):
        f = min(first, 1.0 / 3.0) * 2.0 ** -k
        if piece.corner_start:
            br.add(f)
        if piece.corner_end:
            br.add(1.0 - f)
    if piece.corner_start:
        br.add(min(first, 1.0 / 3.0))
    if piece.corner_end:
        br.add(1.0 - min(first, 1.0 / 3.0))
    pts = np.array(sorted(br))
    keep = np.concatenate([[True], np.diff(pts) > 1e-9])  # drop rounding duplicates
    keep[-1] = True
    pts = pts[keep]
    if len(pts) > 2 and pts[-1] - pts[-2] <= 1e-9:
        pts = np.delete(pts, -2)
    return pts

def empty_wall(vessel: CurvedVessel, res: EmptyResolution = EMPTY_PRODUCTION) -> Wall:
    h = res.h_over_d * vessel.d
    pieces = []
    for p in vessel.pieces():
        hp = res.h_bump if p.kind == "bump" else h
        pieces.append(p.build(_corner_breaks(p, hp, res.corner_levels)))
    return Wall(pieces=tuple(pieces), n_gl=res.n_gl, closed=True)

def _zero(points):
    return np.zeros_like(np.atleast_2d(np.asarray(points, dtype=float)))

@lru_cache(maxsize=4)
def empty_solution(vessel: CurvedVessel = PAPER_VESSEL,
                   res: EmptyResolution = EMPTY_PRODUCTION, mu: float = MU) -> BoundarySolution:
    """The vessel without robot: no slip on the walls, Poiseuille on both cross-sections
    (``CurvedVessel.boundary_data``), background 0. Cached per process."""
    wall = empty_wall(vessel, res)
    return solve_boundaries([], [wall], _zero, wall_velocity=vessel.boundary_data, mu=mu)

class _EmptyBackground:
    """Background of the robot solve: the empty vessel's flow. At the nodes of the robot
    solve's own wall (``known``) it returns the boundary data, which equals the empty flow
    there and cancels from the solve (wall data = background, disturbance 0)."""

    def __init__(self, vessel: CurvedVessel, empty: BoundarySolution, known: np.ndarray):
        self.vessel = vessel
        self.empty = empty
        self.known = {row.tobytes() for row in np.ascontiguousarray(known)}

    def __call__(self, points):
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        on = np.array([row.tobytes() in self.known for row in p], dtype=bool)
        out = np.empty_like(p)
        if on.any():
            out[on] = self.vessel.boundary_data(p[on])
        if (~on).any():
            out[~on] = self.empty.velocity(p[~on])
        return out

# ----------------------------------------------------------------------------------------
# stage 2: the robot
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CurvedSolution:
    """A free circular robot in the curved vessel: motion (um/s, rad/s), traction components
    at the robot's nodes (Pa), residuals, wall-clock seconds and the raw solution."""

    x_c: float
    y_c: float
    radius: float
    vx: float
    vy: float
    omega: float
    fn: np.ndarray
    ft: np.ndarray
    force_residual: float
    torque_residual: float
    spectral_tail: float
    gap: float
    seconds: float
    n_unknowns: int
    body: object
    raw: BoundarySolution

    def pattern(self, phi) -> tuple[np.ndarray, np.ndarray]:
        """(f_n, f_t) (Pa) at polar angles phi (rad, vessel frame) about the centre."""
        return pattern(self.body, self.fn, self.ft, phi)

def robot_wall(vessel: CurvedVessel, center, radius: float, res: Resolution,
               h_bump: float) -> Wall:
    """The contour panelled for a robot at ``center``: panels graded by the distance to the
    robot (h = grading x distance, at most h_max_over_d x d, at most ``h_bump`` on the bump),
    ceil(d / h_max) uniform panels on each cross-section."""
    c = np.asarray(center, dtype=float)
    h_max = res.h_max_over_d * vessel.d
    pieces = []
    for p in vessel.pieces():
        if p.kind == "cap":
            n_end = max(2, int(math.ceil(vessel.d / h_max)))
            pieces.append(p.build(np.linspace(0.0, 1.0, n_end + 1)))
            continue

        def dist(s, p=p):
            pts = p.position(np.clip(np.asarray(s) / p.length, 0.0, 1.0))
            return np.hypot(pts[..., 0] - c[0], pts[..., 1] - c[1]) - radius

        hm = min(h_max, h_bump) if p.kind == "bump" else h_max
        br = graded_breakpoints(p.length, dist, h_min=1e-3, h_max=hm, c=res.grading)
        pieces.append(p.build(br))
    return Wall(pieces=tuple(pieces), n_gl=res.n_gl, closed=True)

H_BUMP = 0.35  # um: largest robot-solve panel on the bump (tip radius of curvature ~1 um)

def solve_curved(x_c: float, y_c: float, vessel: CurvedVessel = PAPER_VESSEL, *,
                 resolution: Resolution = PRODUCTION,
                 empty_resolution: EmptyResolution = EMPTY_PRODUCTION,
                 radius: float = RADIUS, mu: float = MU, h_bump: float = H_BUMP,
                 empty: BoundarySolution | None = None) -> CurvedSolution:
    """Solve the free circular robot of ``radius`` at (x_c, y_c) (um) in ``vessel``.

    Raises ValueError if the robot is outside the vessel or closer than MIN_SOLVE_GAP to a
    wall, or closer than NEAR_CONTACT_GAP (the near-contact layout of
    ``flowdata.vessels.straight`` is not implemented here), and SolveError for a non-finite result.
    """
    for name, v in (("x_c", x_c), ("y_c", y_c), ("radius", radius)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) \
                or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    check_radius("radius", radius)
    if not isinstance(vessel, CurvedVessel):
        raise ValueError(f"vessel must be a CurvedVessel (e.g. PAPER_VESSEL); got {vessel!r}")
    validate_resolution(resolution)
    if not isinstance(empty_resolution, EmptyResolution):
        raise ValueError(f"empty_resolution must be an EmptyResolution (e.g. EMPTY_PRODUCTION); "
                         f"got {empty_resolution!r}")
    mu = check_viscosity(mu)
    check_radius("h_bump", h_bump)
    c = np.array([float(x_c), float(y_c)])
    if not vessel.contains(c):
        raise ValueError(f"the robot centre ({x_c}, {y_c}) um is outside the vessel")
    _, dist = vessel.nearest_wall_point(c)
    gap = dist - radius
    cap_gap = min(abs(c[0] - vessel.x_in),
                  abs(float((c - vessel.outlet_center) @ vessel.outlet_direction))) - radius
    if min(gap, cap_gap) < max(NEAR_CONTACT_GAP, MIN_SOLVE_GAP) * radius / RADIUS:
        raise ValueError(f"the robot at ({x_c}, {y_c}) um leaves a gap of "
                         f"{min(gap, cap_gap):.3g} um to the boundary; at least "
                         f"{NEAR_CONTACT_GAP * radius / RADIUS:g} um is needed")
    t0 = time.perf_counter()
    if empty is None:
        empty = empty_solution(vessel, empty_resolution, mu)
    body = circle_body((float(x_c), float(y_c)), radius, resolution.n_robot, free=True)
    wall = robot_wall(vessel, c, radius, resolution, h_bump)
    bg = _EmptyBackground(vessel, empty, wall.x)
    sol = solve_boundaries([body], [wall], bg, mu=mu)
    f = sol.traction[0]
    fn = np.einsum("nc,nc->n", f, body.normal)
    ft = np.einsum("nc,nc->n", f, body.tangent)
    vx, vy, om = sol.motion[0]
    if not (np.isfinite([vx, vy, om]).all() and np.isfinite(fn).all()
            and np.isfinite(ft).all()):
        raise SolveError(f"the curved-vessel solve at ({x_c}, {y_c}) um gave a non-finite "
                         "result")
    return CurvedSolution(x_c=float(x_c), y_c=float(y_c), radius=float(radius), vx=vx, vy=vy,
                          omega=om, fn=fn, ft=ft, force_residual=sol.force_residual[0],
                          torque_residual=sol.torque_residual[0],
                          spectral_tail=spectral_tail(np.column_stack([fn, ft])), gap=gap,
                          seconds=time.perf_counter() - t0, n_unknowns=sol.n_unknowns,
                          body=body, raw=sol)

def section_flux(velocity, a, b, n: int = 48) -> float:
    """Flux (um^2/s) of ``velocity(points)`` through the segment from a to b (n-point
    Gauss–Legendre), counted positive to the right of a -> b (downstream for a section
    from the lower to the upper wall)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    xg, wg = gauss_legendre(n)
    pts = a + np.multiply.outer(0.5 * (xg + 1.0), b - a)
    t = b - a
    nrm = np.array([t[1], -t[0]])  # |nrm| = length; right-hand normal
    v = velocity(pts)
    return float(0.5 * np.sum(wg * (v @ nrm)))

def describe(vessel: CurvedVessel) -> dict:
    """The vessel's parameters as a plain dict."""
    return asdict(vessel)

