"""Boundary geometry: smooth closed bodies and panelled walls, discretised for Nyström.

Units: micrometres. Two kinds of boundary:

* ``Body``: a smooth closed curve x(t), t in [0, 2 pi), traversed counterclockwise, sampled at
  N equispaced parameters (periodic trapezoidal rule, Kress log correction on itself). The
  normal ``n`` points out of the body into the fluid; the tangent ``t = (-n_y, n_x)`` is
  counterclockwise. For the circular robot the parameter is the polar angle phi itself.
* ``Wall``: a chain of smooth pieces (straight segments here; any parametrised piece with
  position and derivative works), each split into Gauss–Legendre panels. A closed wall (the
  vessel box) carries a rank-one completion in the solver.

Motion of a body is either free (force- and torque-free, velocity solved for) or prescribed.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from .quadrature import gauss_legendre

__all__ = ["Body", "Segment", "Curve", "Wall", "circle_body", "clustered_circle_body",
           "cluster_angle", "cluster_parameter", "vessel_box", "graded_breakpoints",
           "MIN_NODES", "MAX_NODES", "check_nodes", "check_radius", "finite_number",
           "finite_numbers",
           "require_flag"]


@dataclass(frozen=True)
class Body:
    """A rigid body bounded by a smooth closed curve, sampled at N equispaced parameters.

    ``x`` (N, 2) nodes, ``dx`` (N, 2) derivative dx/dt, ``center`` reference point for the
    torque and rotation; ``free`` True for a force- and torque-free body, otherwise
    ``velocity`` (vx, vy, omega) is prescribed (um/s, rad/s). ``param``, if given, is the
    exact parametrisation t -> (x(t), x'(t)) on arrays of t; the solver then evaluates
    upsampled geometry exactly instead of interpolating the nodes (used for reparametrised
    curves, whose coordinates are not band-limited). ``slip``, if given, is the (N,)
    tangential surface velocity (um/s, along the counterclockwise tangent) that the body
    imposes on the fluid at its nodes relative to its rigid motion (a treadmill or
    squirmer); only circles sampled uniformly in the polar angle may carry slip
    (``circle_body``), see ``solver.slip_traction``.
    """

    x: np.ndarray
    dx: np.ndarray
    center: tuple[float, float]
    free: bool = True
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    param: object = None
    slip: np.ndarray | None = None

    def __post_init__(self):
        # the public boundary of every body constructor: a flag, not a truthy string; finite
        # numbers of the right count (ValueError naming the field)
        object.__setattr__(self, "free", require_flag("free", self.free))
        object.__setattr__(self, "velocity", finite_numbers("velocity", self.velocity, 3))
        object.__setattr__(self, "center", finite_numbers("center", self.center, 2))

    @property
    def N(self) -> int:
        return self.x.shape[0]

    @property
    def tangent(self) -> np.ndarray:
        """Unit counterclockwise tangent (N, 2), t = (-n_y, n_x)."""
        s = self.speed
        return self.dx / s[:, None]

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.dx[:, 0], self.dx[:, 1])

    @property
    def normal(self) -> np.ndarray:
        s = self.speed
        return np.column_stack([self.dx[:, 1] / s, -self.dx[:, 0] / s])

    @property
    def weights(self) -> np.ndarray:
        """Trapezoidal arc-length weights (2 pi / N) |x'(t_j)|."""
        return (2.0 * np.pi / self.N) * self.speed


#: Fewest nodes of a body (the shapes' rule): the periodic trapezoidal rule with the Kress
#: log correction needs an even count, and fewer than 8 nodes do not resolve a closed curve.
MIN_NODES = 8
#: Most nodes of a body (the dense system grows as N^2: 2^15 nodes alone take 34 GB).
MAX_NODES = 2**15


def require_flag(name: str, value) -> bool:
    """``value`` as a bool if it is one (numpy bools too); "no", 0 and None are refused."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name} must be True or False; got {value!r}")


def finite_numbers(name: str, value, count: int) -> tuple[float, ...]:
    """``value`` as a tuple of ``count`` finite floats (ValueError naming ``name``)."""
    try:
        items = None if isinstance(value, (str, bytes)) else list(value)
    except TypeError:
        items = None
    if items is None or len(items) != count or not all(
            isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in items):
        raise ValueError(f"{name} must be {count} finite numbers; got {value!r}")
    if not all(math.isfinite(v) for v in items):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return tuple(float(v) for v in items)


def finite_number(name: str, value) -> float:
    """``value`` as a float if it is a finite real number (bools and strings refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number; got {value!r}")
    return float(value)


def check_nodes(name: str, N) -> int:
    """``N`` as an int if it is an even node count in [MIN_NODES, MAX_NODES]."""
    if isinstance(N, (bool, np.bool_)) or not isinstance(N, (int, np.integer)) \
            or not MIN_NODES <= N <= MAX_NODES or N % 2:
        raise ValueError(f"{name} must be an even node count in [{MIN_NODES}, {MAX_NODES}]; "
                         f"got {N!r}")
    return int(N)


def check_radius(name: str, radius) -> float:
    """``radius`` as a float if it is a finite number > 0 (um)."""
    if isinstance(radius, (bool, np.bool_)) or not isinstance(radius, numbers.Real) \
            or not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"{name} must be a finite number > 0 (um); got {radius!r}")
    return float(radius)


def circle_body(center, radius: float, N: int, free: bool = True, velocity=(0.0, 0.0, 0.0),
                slip=None):
    """Circle of given radius sampled at phi_j = 2 pi j / N (phi from +x, counterclockwise).

    ``radius`` > 0 (um); ``N``: an even node count in [``MIN_NODES``, ``MAX_NODES``];
    ``slip``: optional tangential surface velocity (um/s) at the nodes, an (N,) array or a
    function of phi (rad, vessel frame). Bad input: ValueError naming the parameter.
    """
    center = finite_numbers("center", center, 2)
    radius = check_radius("radius", radius)
    N = check_nodes("N", N)
    phi = 2.0 * np.pi * np.arange(N) / N
    c = np.asarray(center, dtype=float)
    x = c + radius * np.column_stack([np.cos(phi), np.sin(phi)])
    dx = radius * np.column_stack([-np.sin(phi), np.cos(phi)])
    if slip is not None:
        slip = np.asarray(slip(phi) if callable(slip) else slip, dtype=float)
        if slip.shape != (N,) or not np.isfinite(slip).all():
            raise ValueError(f"slip must be {N} finite tangential speeds (um/s), "
                             f"got shape {slip.shape}")
    return Body(x=x, dx=dx, center=(float(c[0]), float(c[1])), free=free,
                velocity=tuple(float(v) for v in velocity), slip=slip)


def _cluster_shift(theta: np.ndarray, k: float) -> np.ndarray:
    """atan2(k sin theta, cos theta) - theta, a smooth periodic function in (-pi/2, pi/2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.arctan2((k - 1.0) * s * c, c * c + k * s * s)


def cluster_angle(t, k: float, m: int = 1):
    """Node-clustering map of the circle: angle offset Delta(t) and dDelta/dt.

    tan(m Delta / 2) = k tan(m t / 2) (a Möbius map of the circle onto itself, analytic in the
    strip |Im t| < 2 atanh(k) / m for k < 1): equispaced t put nodes k times denser than
    uniform at Delta = 0, 2 pi / m, ... and 1/k times sparser half-way between. k = 1 is the
    identity. Delta(t) = t + (2/m) s(m t / 2) with s(theta) = atan2(k sin, cos) - theta.
    """
    t = np.asarray(t, dtype=float)
    th = 0.5 * m * t
    delta = t + (2.0 / m) * _cluster_shift(th, k)
    ddelta = k / (np.cos(th) ** 2 + (k * np.sin(th)) ** 2)
    return delta, ddelta


def cluster_parameter(delta, k: float, m: int = 1) -> np.ndarray:
    """Inverse of ``cluster_angle``: the parameter t of angle offset delta (the map with 1/k)."""
    delta = np.asarray(delta, dtype=float)
    return delta + (2.0 / m) * _cluster_shift(0.5 * m * delta, 1.0 / k)


def clustered_circle_body(center, radius: float, N: int, phi0: float, k: float, m: int = 1,
                          free: bool = True, velocity=(0.0, 0.0, 0.0)) -> Body:
    """Circle sampled at phi_j = phi0 + Delta(t_j), t_j = 2 pi j / N (``cluster_angle``).

    Nodes are k times denser than uniform around phi0 (and phi0 + pi for m = 2), the
    direction(s) of the nearest wall. The curve stays analytic in t, so the periodic
    trapezoidal rule with Kress weights keeps its spectral accuracy.
    """
    c = np.asarray(finite_numbers("center", center, 2))
    radius = check_radius("radius", radius)
    N = check_nodes("N", N)

    def param(t):
        dl, ddl = cluster_angle(t, k, m)
        phi = phi0 + dl
        cs, sn = np.cos(phi), np.sin(phi)
        x = c + radius * np.column_stack([cs, sn])
        dx = (radius * ddl)[:, None] * np.column_stack([-sn, cs])
        return x, dx

    x, dx = param(2.0 * np.pi * np.arange(N) / N)
    return Body(x=x, dx=dx, center=(float(c[0]), float(c[1])), free=free,
                velocity=tuple(float(v) for v in velocity), param=param)


@dataclass(frozen=True)
class Segment:
    """Straight piece from ``a`` to ``b`` with panel breakpoints ``breaks`` in [0, 1]."""

    a: tuple[float, float]
    b: tuple[float, float]
    breaks: np.ndarray

    def position(self, tau: np.ndarray) -> np.ndarray:
        a = np.asarray(self.a)
        b = np.asarray(self.b)
        return a + np.multiply.outer(tau, b - a)

    def derivative(self, tau: np.ndarray) -> np.ndarray:
        a = np.asarray(self.a)
        b = np.asarray(self.b)
        return np.broadcast_to(b - a, np.shape(tau) + (2,)).copy()


@dataclass(frozen=True)
class Curve:
    """Smooth parametrised piece: ``position(tau)`` (..., 2) and ``derivative(tau)`` on
    tau in [0, 1] (um), cut into panels at ``breaks`` (fractions of tau)."""

    position: object
    derivative: object
    breaks: np.ndarray


@dataclass(frozen=True)
class Wall:
    """A wall made of pieces (each with position/derivative on tau in [0, 1]) cut into panels.

    Panel p covers tau in [lo_p, hi_p] of piece ``piece_of[p]``; its ``n_gl`` nodes follow in
    order. ``closed`` marks a closed contour (normals of a closed contour point out of the
    region it encloses). Arrays are built by ``__post_init__``.
    """

    pieces: tuple
    n_gl: int = 16
    closed: bool = False
    x: np.ndarray = field(init=False, repr=False)
    dx: np.ndarray = field(init=False, repr=False)
    weights: np.ndarray = field(init=False, repr=False)
    panel_of: np.ndarray = field(init=False, repr=False)
    panel_piece: np.ndarray = field(init=False, repr=False)
    panel_lo: np.ndarray = field(init=False, repr=False)
    panel_hi: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        xg, wg = gauss_legendre(self.n_gl)
        xs, dxs, ws, pof, ppc, plo, phi = [], [], [], [], [], [], []
        p = 0
        for k, piece in enumerate(self.pieces):
            br = np.asarray(piece.breaks, dtype=float)
            for lo, hi in zip(br[:-1], br[1:], strict=True):
                half = 0.5 * (hi - lo)
                tau = 0.5 * (hi + lo) + half * xg
                d = piece.derivative(tau)
                xs.append(piece.position(tau))
                dxs.append(d * half)  # derivative with respect to the panel's reference s
                ws.append(wg * half * np.hypot(d[:, 0], d[:, 1]))
                pof.append(np.full(self.n_gl, p))
                ppc.append(k)
                plo.append(lo)
                phi.append(hi)
                p += 1
        object.__setattr__(self, "x", np.vstack(xs))
        object.__setattr__(self, "dx", np.vstack(dxs))
        object.__setattr__(self, "weights", np.concatenate(ws))
        object.__setattr__(self, "panel_of", np.concatenate(pof))
        object.__setattr__(self, "panel_piece", np.asarray(ppc))
        object.__setattr__(self, "panel_lo", np.asarray(plo))
        object.__setattr__(self, "panel_hi", np.asarray(phi))

    @property
    def N(self) -> int:
        return self.x.shape[0]

    @property
    def n_panels(self) -> int:
        return len(self.panel_lo)

    @property
    def normal(self) -> np.ndarray:
        s = np.hypot(self.dx[:, 0], self.dx[:, 1])
        return np.column_stack([self.dx[:, 1] / s, -self.dx[:, 0] / s])

    def panel_points(self, p: int, s: np.ndarray):
        """Positions and arc-length Jacobians |dx/ds| at reference parameters s of panel p."""
        piece = self.pieces[self.panel_piece[p]]
        lo, hi = self.panel_lo[p], self.panel_hi[p]
        half = 0.5 * (hi - lo)
        tau = 0.5 * (hi + lo) + half * np.asarray(s)
        d = piece.derivative(tau)
        return piece.position(tau), half * np.hypot(d[:, 0], d[:, 1])


def graded_breakpoints(length: float, distance, h_min: float, h_max: float, c: float):
    """Panel breakpoints on [0, length] graded by local distance to the nearest body.

    ``distance(s)`` gives the distance (um) from the wall point at arc length s to the nearest
    body surface. Panels start at the closest point and grow outward with
    h(s) = min(h_max, max(h_min, c * distance(s))); a final sliver shorter than a third of its
    neighbour is merged. Returns breakpoints in [0, 1] (fractions of length).
    """
    s_grid = np.linspace(0.0, length, 2001)
    s0 = float(s_grid[np.argmin(distance(s_grid))])
    right = [s0]
    while right[-1] < length:
        s = right[-1]
        right.append(s + min(h_max, max(h_min, c * float(distance(np.array([s]))[0]))))
    left = [s0]
    while left[-1] > 0.0:
        s = left[-1]
        left.append(s - min(h_max, max(h_min, c * float(distance(np.array([s]))[0]))))
    right[-1] = length
    left[-1] = 0.0
    for seq in (right, left):
        if len(seq) > 2 and abs(seq[-1] - seq[-2]) < abs(seq[-2] - seq[-3]) / 3.0:
            del seq[-2]
    pts = np.array(sorted(set(left + right)))
    pts = pts[np.concatenate([[True], np.diff(pts) > 1e-12 * length])]
    return pts / length


def vessel_box(d: float, x_center: float, half_length: float, distance, h_min: float,
               h_max: float, c: float, n_gl: int = 16) -> Wall:
    """Closed rectangular contour: walls y = -d/2, +d/2 on |x - x_center| <= half_length,
    closed by the two cross-sections x = x_center -/+ half_length (counterclockwise).

    ``distance(points)`` is the distance (um) from points (m, 2) to the nearest body surface.
    Wall panels are graded by ``graded_breakpoints``; each cross-section gets
    ceil(d / h_max) uniform panels (the disturbance there is below solver tolerance).
    """
    L = 2.0 * half_length
    x0, x1 = x_center - half_length, x_center + half_length
    lo_y, hi_y = -0.5 * d, 0.5 * d

    def along(a, b):
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        return lambda s: distance(a + np.multiply.outer(s / L, b - a))

    bottom_br = graded_breakpoints(L, along((x0, lo_y), (x1, lo_y)), h_min, h_max, c)
    top_br = graded_breakpoints(L, along((x1, hi_y), (x0, hi_y)), h_min, h_max, c)
    n_end = max(2, int(np.ceil(d / h_max)))
    end_br = np.linspace(0.0, 1.0, n_end + 1)
    pieces = (
        Segment((x0, lo_y), (x1, lo_y), bottom_br),
        Segment((x1, lo_y), (x1, hi_y), end_br),
        Segment((x1, hi_y), (x0, hi_y), top_br),
        Segment((x0, hi_y), (x0, lo_y), end_br),
    )
    return Wall(pieces=pieces, n_gl=n_gl, closed=True)
