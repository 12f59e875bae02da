"""Nyström single-layer solver for quasi-static 2D Stokes flow around rigid bodies.

Representation (direct single layer, disturbance form). With a background Stokes flow u_bg
(Poiseuille here) that extends smoothly into the bodies,

    u(x) = u_bg(x) + sum_B int_B G(x - y) q_B(y) ds_y / (4 pi mu),

where G is the Stokeslet of ``stokes.py`` and q_B the single-layer density on boundary B.
Boundary conditions: u = U_b + Omega_b e_z x (x - x_b) on body b, u = wall data on walls.
Inside a rigid body the field is the rigid motion (constant pressure p_in), so the density on
a body is minus the jump of traction: q = -(sigma . n_out) - p_in n_out. The physical
traction of the fluid on the body is therefore f = -q up to a constant normal stress, which
the rank-one completion (below) fixes so that the mean normal stress is zero.

A body with surface slip s(phi) (velocity s t relative to its rigid motion, t the
counterclockwise tangent; ``Body.slip``) has a non-rigid interior flow, so its traction is
f = sigma_in . n - q with sigma_in . n the interior Stokes traction of the slip alone
(``slip_traction``, closed form on a circle); force and torque balances are unchanged, since
the interior stress exerts no net force or torque on its own boundary.

Free bodies add unknowns (U_x, U_y, Omega) and the equations int f ds = 0 and
int (x - x_b) x f ds = 0. Each closed boundary carries the completion
n(x) int n . sigma ds / |B| that removes the single layer's null vector n (a pure pressure),
i.e. it selects the density with zero mean normal component.

Quadrature: bodies use the periodic trapezoidal rule with Kress's log-singular product
weights on themselves and band-limited upsampling for near targets; walls use
Gauss–Legendre panels with dyadically graded upsampling on the self panel and for targets
closer than one panel length. Dense LU solve. Units: um, um/s, Pa s, Pa.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg

from .geometry import Body, Segment, Wall
from .quadrature import (
    gauss_legendre,
    graded_rule,
    kress_weights,
    legendre_interpolation_matrix,
    trig_upsample_matrix,
)
from .stokes import stokeslet, stokeslet_pressure

__all__ = ["BoundarySolution", "solve_boundaries", "balance_residuals", "slip_traction",
           "near_body_factor", "NEAR_PANEL_RATIO"]

NEAR_PANEL_RATIO = 2.0  # targets closer than this many panel half-lengths get graded rules
near_body_factor = 6.0  # targets closer than this many node spacings get upsampled rules


@dataclass(frozen=True)
class BoundarySolution:
    """Result of ``solve_boundaries``.

    ``sigma``: list of (N_B, 2) scaled densities q / (4 pi mu) per boundary (bodies first);
    ``motion``: list of (vx, vy, omega) per body; ``traction``: list of (N_b, 2) tractions
    f = sigma . n_out of the fluid on each body (Pa), mean normal stress removed;
    ``force_residual``/``torque_residual``: |int f ds| / int |f| ds and
    |int r x f ds| / (R int |f| ds) for each free body.
    """

    bodies: tuple
    walls: tuple
    mu: float
    R0: float
    sigma: tuple
    motion: tuple
    traction: tuple
    force_residual: tuple
    torque_residual: tuple
    background: object
    n_unknowns: int

    @property
    def boundaries(self):
        return tuple(self.bodies) + tuple(self.walls)

    def velocity(self, points: np.ndarray) -> np.ndarray:
        """Fluid velocity (um/s) at points (m, 2) in the fluid, with near-boundary quadrature."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        u = np.array(self.background(points), dtype=float)
        for B, s in zip(self.boundaries, self.sigma, strict=True):
            A = _operator(points, B, self.R0, self_ids=None)
            u += (A.reshape(len(points) * 2, -1) @ s.ravel()).reshape(-1, 2)
        return u

    def pressure(self, points: np.ndarray, background_pressure=None) -> np.ndarray:
        """Pressure (Pa) at points (m, 2), up to the same constant as the traction.

        p = p_bg + sum_B (1 / (2 pi)) int r . q / r^2 ds, with q = 4 pi mu sigma; plain
        quadrature with bodies upsampled 8x (figure accuracy near boundaries).
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        p = np.zeros(len(points)) if background_pressure is None else background_pressure(points)
        for B, s in zip(self.boundaries, self.sigma, strict=True):
            if isinstance(B, Body):
                P = trig_upsample_matrix(B.N, 8 * B.N)
                xs, dxs = _upsampled_geometry(B, P, 8 * B.N)
                ss = P @ s
                w = np.hypot(*dxs.T) * 2.0 * np.pi / (8 * B.N)
            else:
                xs, ss, w = B.x, s, B.weights
            K = stokeslet_pressure(points, xs)
            p += 2.0 * self.mu * np.einsum("mnc,nc,n->m", K, ss, w)
        return p


@lru_cache(maxsize=64)
def _self_panel_rule(i: int, n_gl: int):
    xg, _ = gauss_legendre(n_gl)
    s, w = graded_rule(float(xg[i]), 0.0)
    return s, w, legendre_interpolation_matrix(s, n_gl)


def _closest_parameter(wall: Wall, p: int, x: np.ndarray) -> tuple[float, float]:
    """Reference parameter in [-1, 1] of the point of panel p closest to x, and the distance."""
    piece = wall.pieces[wall.panel_piece[p]]
    if isinstance(piece, Segment):  # exact projection onto a straight panel
        a, b = wall.panel_points(p, np.array([-1.0, 1.0]))[0]
        e = b - a
        t = float(np.clip(2.0 * np.dot(x - a, e) / np.dot(e, e) - 1.0, -1.0, 1.0))
        q = a + 0.5 * (t + 1.0) * e
        return t, float(np.hypot(*(q - x)))
    s = np.linspace(-1.0, 1.0, 33)
    pts, _ = wall.panel_points(p, s)
    k = int(np.argmin(np.hypot(*(pts - x).T)))
    t = s[k]
    for _ in range(8):  # Gauss–Newton on |x(s) - x|^2
        h = 1e-6
        pa, _ = wall.panel_points(p, np.array([t - h, t, t + h]))
        d1 = (pa[2] - pa[0]) / (2 * h)
        step = float(np.dot(pa[1] - x, d1) / max(np.dot(d1, d1), 1e-300))
        t = float(np.clip(t - step, -1.0, 1.0))
        if abs(step) < 1e-13:
            break
    pt, _ = wall.panel_points(p, np.array([t]))
    return t, float(np.hypot(*(pt[0] - x)))


def _panel_block(wall: Wall, p: int, x: np.ndarray, R0: float, self_node: int | None):
    """Weighted kernel block (2, n_gl, 2) of panel p at target x with graded quadrature."""
    n = wall.n_gl
    if self_node is not None:
        s, w, L = _self_panel_rule(self_node, n)
    else:
        t, dist = _closest_parameter(wall, p, x)
        half = 0.5 * wall.weights[wall.panel_of == p].sum()
        s, w = graded_rule(t, dist / half)
        L = legendre_interpolation_matrix(s, n)
    y, jac = wall.panel_points(p, s)
    G = stokeslet(x[None, :], y, R0)[0] * (w * jac)[None, :, None]  # (2, F, 2)
    if self_node is not None and not np.isfinite(G).all():
        # On a short panel far along a long piece, the innermost graded nodes (parameter
        # distance ~1e-12 of the panel) round onto the target itself: drop them. Their
        # weight is ~1e-12 of the panel, the dropped part O(floor log floor) (graded_rule).
        G = np.where(np.isfinite(G), G, 0.0)
    return (G.transpose(0, 2, 1) @ L).transpose(0, 2, 1)


def _body_self(body: Body, R0: float) -> np.ndarray:
    """Kress-corrected self block (N, 2, N, 2) of a smooth closed body (weights included)."""
    N = body.N
    t = 2.0 * np.pi * np.arange(N) / N
    R = kress_weights(N)
    idx = (np.arange(N)[:, None] - np.arange(N)[None, :]) % N
    rx = body.x[:, 0][:, None] - body.x[:, 0][None, :]
    ry = body.x[:, 1][:, None] - body.x[:, 1][None, :]
    r2 = rx * rx + ry * ry
    np.fill_diagonal(r2, 1.0)
    sin2 = 4.0 * np.sin(0.5 * (t[:, None] - t[None, :])) ** 2
    np.fill_diagonal(sin2, 1.0)
    Lsm = 0.5 * np.log(r2 / sin2)
    speed = body.speed
    np.fill_diagonal(Lsm, np.log(speed))
    h = 2.0 * np.pi / N
    logpart = (-0.5 * R[idx] + h * (np.log(R0) - Lsm)) * speed[None, :]
    tx, ty = body.dx[:, 0] / speed, body.dx[:, 1] / speed
    xx, yy, xy = rx * rx / r2, ry * ry / r2, rx * ry / r2
    np.fill_diagonal(xx, tx * tx)
    np.fill_diagonal(yy, ty * ty)
    np.fill_diagonal(xy, tx * ty)
    A = np.empty((N, 2, N, 2))
    ws = h * speed[None, :]
    A[:, 0, :, 0] = logpart + xx * ws
    A[:, 1, :, 1] = logpart + yy * ws
    A[:, 0, :, 1] = A[:, 1, :, 0] = xy * ws
    return A


def _upsampled_geometry(B: Body, P: np.ndarray, M: int):
    """Nodes and derivatives of body B at M equispaced parameters: exact if B has a
    parametrisation, else the trigonometric interpolant P of its nodes (exact for a circle
    sampled uniformly in its polar angle)."""
    if B.param is not None:
        return B.param(2.0 * np.pi * np.arange(M) / M)
    return P @ B.x, P @ B.dx


def _operator(targets: np.ndarray, B, R0: float, self_ids=None) -> np.ndarray:
    """Weighted single-layer blocks (m, 2, N_B, 2) of boundary B at targets.

    ``self_ids`` (m,) gives, for targets that are nodes of B, their node index (else -1).
    """
    m = len(targets)
    if self_ids is None:
        self_ids = np.full(m, -1)
    if isinstance(B, Body):
        A = np.empty((m, 2, B.N, 2))
        on = self_ids >= 0
        off = ~on
        if on.any():
            A[on] = _body_self(B, R0)[self_ids[on]]
        if off.any():
            tg = targets[off]
            A_off = stokeslet(tg, B.x, R0) * B.weights[None, None, :, None]
            spacing = B.weights.mean()
            dist = np.min(np.hypot(tg[:, 0][:, None] - B.x[:, 0][None, :],
                                   tg[:, 1][:, None] - B.x[:, 1][None, :]), axis=1)
            near = dist < near_body_factor * spacing
            if near.any():
                fac = np.minimum(32, 2 ** np.ceil(np.log2(near_body_factor * spacing
                                                          / np.maximum(dist[near], 1e-300))))
                near_idx = np.flatnonzero(near)
                for f in np.unique(fac):
                    sel = near_idx[fac == f]
                    M = int(f) * B.N
                    P = trig_upsample_matrix(B.N, M)
                    xf, dxf = _upsampled_geometry(B, P, M)
                    wf = np.hypot(dxf[:, 0], dxf[:, 1]) * 2.0 * np.pi / M
                    Gf = stokeslet(tg[sel], xf, R0) * wf[None, None, :, None]
                    # sum over the fine nodes f: (m, 2, F, 2) x (F, N) -> (m, 2, N, 2)
                    ms = len(sel)
                    Gt = Gf.transpose(0, 1, 3, 2).reshape(ms * 4, M)
                    A_off[sel] = (Gt @ P).reshape(ms, 2, 2, B.N).transpose(0, 1, 3, 2)
            A[off] = A_off
        return A
    # wall of Gauss–Legendre panels
    A = stokeslet(targets, B.x, R0) * B.weights[None, None, :, None]
    n = B.n_gl
    for p in range(B.n_panels):
        cols = slice(p * n, (p + 1) * n)
        nodes = B.x[cols]
        centre = nodes.mean(axis=0)
        half = 0.5 * B.weights[cols].sum()
        dist = np.hypot(targets[:, 0] - centre[0], targets[:, 1] - centre[1])
        for k in np.flatnonzero(dist < NEAR_PANEL_RATIO * half + 1e-12 * half):
            sid = self_ids[k]
            self_node = int(sid - p * n) if (sid >= p * n and sid < (p + 1) * n) else None
            A[k, :, cols, :] = _panel_block(B, p, targets[k], R0, self_node)
    return A


def slip_traction(body: Body, mu: float) -> np.ndarray:
    """Interior traction sigma_in . n (N, 2) (Pa) of the Stokes flow inside a circle of radius
    a whose boundary moves tangentially at the body's slip s(phi) (um/s), u_r = 0.

    Closed form per Fourier mode (stream function (A r^k + B r^(k+2)) e^(i k phi)): for
    s = cos(k phi) or sin(k phi), sigma_rphi = 2 mu k s / a and
    sigma_rr = (2 mu / (a k)) ds/dphi (k >= 1), up to a constant pressure; the k = 0 mode is
    a rigid rotation with no stress. Requires nodes uniform in the polar angle (N even).
    """
    rel = body.x - np.asarray(body.center)
    radius = np.hypot(rel[:, 0], rel[:, 1])
    a = float(radius.mean())
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    N = body.N
    uniform = np.angle(np.exp(1j * (phi - phi[0] - 2.0 * np.pi * np.arange(N) / N)))
    if np.ptp(radius) > 1e-9 * a or np.abs(uniform).max() > 1e-9 or N % 2:
        raise ValueError("surface slip is supported only on circles sampled uniformly in the "
                         "polar angle with an even node count (flowdata.bie.geometry.circle_body)")
    c = np.fft.rfft(body.slip)
    k = np.arange(len(c))
    c[0] = 0.0  # rigid rotation: no stress
    rr = np.fft.irfft(1j * c, N)  # sum_k (1/k) d s_k / d phi
    rphi = np.fft.irfft(k * c, N)  # sum_k k s_k
    s_rr = 2.0 * mu / a * rr
    s_rphi = 2.0 * mu / a * rphi
    nrm = body.normal
    tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    return s_rr[:, None] * nrm + s_rphi[:, None] * tan


def _closed(B) -> bool:
    return isinstance(B, Body) or bool(getattr(B, "closed", False))


def balance_residuals(body, f: np.ndarray) -> tuple[float, float]:
    """Force and torque balance of traction ``f`` ((N, 2), Pa) on ``body`` (accuracy proxies
    of a free body, whose exact net force and torque vanish): with the body's quadrature
    weights w (um) and r = x - x_b,

        force residual  = |sum_j f_j w_j| / S,
        torque residual = |sum_j (r_j x f_j) w_j| / (R_b S),

    S = sum_j |f_j| w_j (Pa um), R_b = max_j |r_j| (um); both 0 where S = 0."""
    w = body.weights
    rel = body.x - np.asarray(body.center)
    scale = np.sum(np.hypot(f[:, 0], f[:, 1]) * w)
    F = (f * w[:, None]).sum(axis=0)
    Tq = np.sum((rel[:, 0] * f[:, 1] - rel[:, 1] * f[:, 0]) * w)
    Rb = np.max(np.hypot(rel[:, 0], rel[:, 1]))
    if not scale > 0:
        return 0.0, 0.0
    return float(np.hypot(*F) / scale), float(abs(Tq) / (Rb * scale))


def solve_boundaries(bodies, walls, background, wall_velocity=None, mu: float = 1e-3,
                     R0: float | None = None) -> BoundarySolution:
    """Solve the single-layer system for rigid ``bodies`` among ``walls`` in flow ``background``.

    ``background(points) -> (m, 2)`` is a Stokes flow (um/s) defined everywhere;
    ``wall_velocity(points)`` the wall data (default: equal to the background, so the
    disturbance vanishes on the walls). Returns a ``BoundarySolution``.
    """
    bodies = tuple(bodies)
    walls = tuple(walls)
    boundaries = bodies + walls
    if not boundaries:
        raise ValueError("need at least one boundary")
    sizes = [B.N for B in boundaries]
    offs = np.concatenate([[0], np.cumsum(sizes)])
    M = int(offs[-1])
    X = np.vstack([B.x for B in boundaries])
    if R0 is None:
        span = np.ptp(X, axis=0)
        R0 = 2.0 * float(np.hypot(*span)) + 1.0
    free = [b for b in bodies if b.free]
    nf = len(free)
    n_unk = 2 * M + 3 * nf
    A = np.zeros((n_unk, n_unk))
    rhs = np.zeros(n_unk)
    for jb, B in enumerate(boundaries):
        cols = slice(2 * offs[jb], 2 * offs[jb + 1])
        for ib, T in enumerate(boundaries):
            ids = np.arange(T.N) if ib == jb else None
            blk = _operator(T.x, B, R0, self_ids=ids)
            A[2 * offs[ib]:2 * offs[ib + 1], cols] = blk.reshape(2 * T.N, 2 * B.N)
        if _closed(B):  # rank-one completion n (n . sigma) w / |B|
            nrm = B.normal
            w = B.weights
            v = nrm.ravel()
            A[cols, cols] += np.outer(v, (nrm * w[:, None]).ravel()) / w.sum()
    ub = np.asarray(background(X), dtype=float)
    wall_data = ub if wall_velocity is None else np.asarray(wall_velocity(X), dtype=float)
    data = wall_data - ub
    k = 0
    for ib, B in enumerate(bodies):
        rows = slice(2 * offs[ib], 2 * offs[ib + 1])
        xc, yc = B.center
        rel = B.x - np.array([xc, yc])
        if B.free:
            c0 = 2 * M + 3 * k
            A[rows.start:rows.stop:2, c0] = -1.0
            A[rows.start + 1:rows.stop:2, c0 + 1] = -1.0
            A[rows.start:rows.stop:2, c0 + 2] = rel[:, 1]
            A[rows.start + 1:rows.stop:2, c0 + 2] = -rel[:, 0]
            w = B.weights
            A[c0, rows.start:rows.stop:2] = w
            A[c0 + 1, rows.start + 1:rows.stop:2] = w
            A[c0 + 2, rows.start:rows.stop:2] = -rel[:, 1] * w
            A[c0 + 2, rows.start + 1:rows.stop:2] = rel[:, 0] * w
            k += 1
            data[offs[ib]:offs[ib + 1]] = 0.0
        else:
            vx, vy, om = B.velocity
            data[offs[ib]:offs[ib + 1]] = np.column_stack(
                [vx - om * rel[:, 1], vy + om * rel[:, 0]])
        if B.slip is not None:
            data[offs[ib]:offs[ib + 1]] += B.slip[:, None] * B.tangent
        data[offs[ib]:offs[ib + 1]] -= ub[offs[ib]:offs[ib + 1]]
    rhs[:2 * M] = data.ravel()
    sol = scipy.linalg.solve(A, rhs, overwrite_a=True, overwrite_b=True, check_finite=False)
    sig = tuple(sol[2 * offs[i]:2 * offs[i + 1]].reshape(-1, 2) for i in range(len(boundaries)))
    motion, traction, fres, tres = [], [], [], []
    k = 0
    for ib, B in enumerate(bodies):
        if B.free:
            c0 = 2 * M + 3 * k
            motion.append(tuple(float(v) for v in sol[c0:c0 + 3]))
            k += 1
        else:
            motion.append(tuple(B.velocity))
        f = -4.0 * np.pi * mu * sig[ib]
        if B.slip is not None:
            f = f + slip_traction(B, mu)
        nrm = B.normal
        w = B.weights
        fn_mean = np.sum(np.einsum("nc,nc->n", f, nrm) * w) / w.sum()
        f = f - fn_mean * nrm
        traction.append(f)
        fr, tr = balance_residuals(B, f)
        fres.append(fr)
        tres.append(tr)
    return BoundarySolution(bodies=bodies, walls=walls, mu=mu, R0=R0, sigma=sig,
                            motion=tuple(motion), traction=tuple(traction),
                            force_residual=tuple(fres), torque_residual=tuple(tres),
                            background=background, n_unknowns=n_unk)
