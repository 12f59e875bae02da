"""Known answers of general scenes in a straight vessel (flowdata.vessels.scene,
flowdata.bie.solver slip).

Every expected value comes from theory, a limit or a second method:
Jeffery's 2D rotation rate, the 2D squirmer's swimming speed and traction, exponential decay
of disturbances along the vessel, mirror symmetry, Stokes linearity, the single-robot solver
``solve_vessel``, an independent method-of-fundamental-solutions interior solve, and
self-convergence under refinement.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from flowdata.bie.geometry import circle_body
from flowdata.bie.shapes import cell_shape, ellipse_body
from flowdata.bie.solver import slip_traction
from flowdata.bie.stokes import stokeslet
from flowdata.vessels.scene import StraightVessel, solve_scene
from flowdata.vessels.straight import FINE, MU, PRODUCTION, solve_vessel

A_ELL, B_ELL = 1.3, 1.0 / math.sqrt(1.3)  # the paper's ellipse, b = r^1.5 / sqrt(a)


def _jeffery(shear, a, b, phi):
    """Jeffery's 2D rate dphi/dt of an ellipse in simple shear u = shear * y."""
    return -shear * (a * a * math.sin(phi) ** 2 + b * b * math.cos(phi) ** 2) / (a * a + b * b)


def test_ellipse_turns_at_jeffery_rate_with_wall_error_like_a_over_h_squared():
    """An ellipse at y = d/4 in Poiseuille flow: local shear du/dy = -8 u y / d^2. The
    quadratic part of the flow exerts no torque on a centrally symmetric body, so in
    unbounded flow the rate is Jeffery's for the local shear; walls add O((a/h)^2). The
    relative discrepancy must fall by (d2/d1)^2 = 4 per doubling (within 5 %)."""
    u, phi = 1000.0, math.radians(30.0)
    rel = []
    for d in (20.0, 40.0, 80.0):
        y = d / 4
        sol = solve_scene([ellipse_body((0.0, y), A_ELL, B_ELL, phi, 128)],
                          StraightVessel(d, u))
        expect = _jeffery(-8.0 * u * y / d**2, A_ELL, B_ELL, phi)
        rel.append(sol.motion[0][2] / expect - 1.0)
    assert abs(rel[-1]) < 3e-3  # d = 80: (a/h)^2 = 1e-3
    for r1, r2 in zip(rel[:-1], rel[1:], strict=True):
        assert r1 / r2 == pytest.approx(4.0, rel=0.05)


def _squirmer(d, b1=100.0, angle=0.0, u=0.0, y=0.0):
    body = circle_body((0.0, y), 1.0, 128, slip=lambda p: b1 * np.sin(p - angle))
    return solve_scene([body], StraightVessel(d, u))


def test_squirmer_swims_at_half_b1_toward_its_front():
    """2D squirmer with slip B1 sin(theta) (theta from the front): U = B1/2 along the front
    in unbounded fluid, approached in a wide vessel with error ~ (a/h)^2."""
    b1 = 100.0
    err = []
    for d in (10.0, 20.0, 40.0):
        vx, vy, om = _squirmer(d, b1).motion[0]
        assert abs(vy) < 1e-9 * b1 and abs(om) < 1e-9 * b1
        err.append(0.5 * b1 - vx)
    assert 0 < err[-1] < 0.01 * b1
    for e1, e2 in zip(err[:-1], err[1:], strict=True):
        assert e1 / e2 == pytest.approx(4.0, rel=0.05)
    # turned front: the same speed along it
    ang = 2.0
    vx, vy, _ = _squirmer(40.0, b1, angle=ang).motion[0]
    assert np.hypot(vx, vy) == pytest.approx(0.5 * b1 - err[-1], rel=0.05)
    assert math.atan2(vy, vx) == pytest.approx(ang, abs=2e-3)  # walls along x only


def test_squirmer_traction_matches_unbounded_closed_form():
    """Unbounded 2D squirmer: f_n = -2 mu B1 cos(phi)/a, f_t = -2 mu B1 sin(phi)/a (mean
    normal stress removed); the vessel's error decays like (a/h)^4."""
    b1 = 100.0
    phi = 2 * np.pi * np.arange(128) / 128
    scale = 2 * MU * b1
    errs = []
    for d in (20.0, 40.0):
        s = _squirmer(d, b1)
        errs.append(max(np.abs(s.fn[0] + scale * np.cos(phi)).max(),
                        np.abs(s.ft[0] + scale * np.sin(phi)).max()) / scale)
    assert errs[-1] < 5e-5
    assert errs[0] / errs[1] == pytest.approx(16.0, rel=0.15)


def test_far_body_changes_robot_motion_below_1e6():
    """A second body 60 um (10 d) away: disturbances decay like exp(-4.21 x / d) along the
    vessel (e^-42), so the robot's motion changes by < 1e-6 relative."""
    d, u = 6.0, 1000.0
    robot = circle_body((0.0, 1.2), 1.0, 128)
    alone = solve_scene([robot], StraightVessel(d, u)).motion[0]
    far = ellipse_body((60.0, -1.0), A_ELL, B_ELL, 0.3, 128)
    both = solve_scene([robot, far], StraightVessel(d, u)).motion[0]
    scale = np.hypot(alone[0], alone[1])
    assert max(abs(alone[0] - both[0]), abs(alone[1] - both[1])) < 1e-6 * scale
    assert abs(alone[2] - both[2]) < 1e-6 * abs(alone[2])


def test_mirror_symmetric_pair_moves_mirror_symmetrically():
    """Circles at (x, y) and (x, -y): (vx, vy, omega) -> (vx, -vy, -omega)."""
    d, u = 8.0, 1000.0
    bodies = [circle_body((0.3, 1.25), 1.0, 128), circle_body((0.3, -1.25), 1.0, 128)]
    (v1, v2) = solve_scene(bodies, StraightVessel(d, u)).motion
    scale = np.hypot(v1[0], v1[1])
    assert abs(v1[0] - v2[0]) < 1e-9 * scale
    assert abs(v1[1] + v2[1]) < 1e-9 * scale
    assert abs(v1[2] + v2[2]) < 1e-9 * abs(v1[2])
    # and it is a real interaction: each differs from a robot alone
    alone = solve_vessel(d, 1.25, u)
    assert abs(v1[0] - alone.vx) > 1e-3 * scale


def test_one_circle_scene_equals_solve_vessel():
    d, y, u = 6.0, -1.7, 1000.0
    ref = solve_vessel(d, y, u)
    sol = solve_scene([circle_body((0.0, y), 1.0, PRODUCTION.n_robot)], StraightVessel(d, u))
    np.testing.assert_allclose(sol.motion[0], (ref.vx, ref.vy, ref.omega), rtol=1e-10,
                               atol=1e-10 * abs(ref.vx))
    scale = np.abs(np.hypot(ref.fn, ref.ft)).max()
    assert np.abs(sol.fn[0] - ref.fn).max() < 1e-10 * scale
    assert np.abs(sol.ft[0] - ref.ft).max() < 1e-10 * scale
    phi = np.linspace(0.0, 2 * np.pi, 37)
    fn, ft = sol.pattern(0, phi)
    fn_ref, ft_ref = ref.traction_at(phi)
    assert np.abs(fn - fn_ref).max() < 1e-10 * scale
    assert np.abs(ft - ft_ref).max() < 1e-10 * scale


def _stokeslet_stress(x, y):
    """Stress (m, n, 2, 2, 2) of the 2D Stokeslet u_i = G_ij(x - y) F_j / (4 pi mu):
    sigma_ik = -(1/pi) r_i r_k r_j F_j / r^4."""
    r = x[:, None, :] - y[None, :, :]
    r2 = np.sum(r * r, axis=-1)
    return -np.einsum("mni,mnk,mnj->mnikj", r, r, r) / (np.pi * r2[..., None, None, None]
                                                          ** 2)


def test_slip_traction_matches_fundamental_solution_interior_solve():
    """Interior Stokes flow inside the circle with u_r = 0 and u_phi = s(phi), solved
    independently by the method of fundamental solutions (Stokeslets on a circle of radius
    1.6 a outside, least squares on 4x as many boundary points); its traction sigma . n on
    the boundary equals ``slip_traction`` up to a constant pressure."""
    a, N, M = 1.3, 64, 96
    c = np.array([0.4, -0.2])

    def slip(p):  # modes 0..3 (mode 0: a rigid rotation, no stress)
        return 80.0 * np.sin(p - 0.3) + 25.0 * np.cos(2 * p) - 10.0 * np.sin(3 * p + 1.0) + 7.0

    body = circle_body(c, a, N, slip=slip)
    closed = slip_traction(body, MU)
    src_phi = 2 * np.pi * (np.arange(M) + 0.5) / M
    src = c + 1.6 * a * np.column_stack([np.cos(src_phi), np.sin(src_phi)])
    ph = 2 * np.pi * np.arange(4 * N) / (4 * N)
    pts = c + a * np.column_stack([np.cos(ph), np.sin(ph)])
    tan = np.column_stack([-np.sin(ph), np.cos(ph)])
    A = stokeslet(pts, src, 10.0).reshape(8 * N, 2 * M) / (4 * np.pi * MU)
    rhs = (slip(ph)[:, None] * tan).ravel()
    F, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    assert np.abs(A @ F - rhs).max() < 1e-8 * 80.0
    sigma = np.einsum("nmikj,mj->nik", _stokeslet_stress(body.x, src), F.reshape(M, 2))
    diff = np.einsum("nik,nk->ni", sigma, body.normal) - closed
    p0 = -np.sum(diff * body.normal) / N  # a constant pressure p0 adds -p0 n
    diff = diff + p0 * body.normal
    assert np.abs(diff).max() < 1e-7 * np.abs(closed).max()
    assert np.abs(closed).max() > 0.1  # Pa: a real check (2 mu B k / a ~ 0.1-0.2 Pa)


def test_scene_is_linear_in_slip_amplitude():
    """Stokes linearity: motion and traction are affine in the slip amplitude at fixed
    geometry and flow."""
    d, u = 6.0, 1000.0

    def solve(b1):
        body = circle_body((0.2, -0.9), 1.0, 128, slip=lambda p: b1 * np.sin(p - 0.7))
        s = solve_scene([body], StraightVessel(d, u))
        return np.array(s.motion[0]), s.fn[0], s.ft[0]

    m0, fn0, ft0 = solve(0.0)
    m1, fn1, ft1 = solve(150.0)
    m2, fn2, ft2 = solve(300.0)
    np.testing.assert_allclose(m2 - m0, 2 * (m1 - m0), rtol=1e-9, atol=1e-9 * abs(m0[0]))
    scale = np.abs(fn0).max()
    assert np.abs((fn2 - fn0) - 2 * (fn1 - fn0)).max() < 1e-9 * scale
    assert np.abs((ft2 - ft0) - 2 * (ft1 - ft0)).max() < 1e-9 * scale
    assert np.abs(fn1 - fn0).max() > 1e-2 * scale  # the slip does change the stresses


def _curve_distance(param, c):
    """Distance (um) from point c to the closed curve param(t): dense sampling, then a
    bounded scalar minimisation around the nearest sample (independent of any node count)."""
    M = 8192
    ts = 2 * np.pi * np.arange(M) / M
    dist = np.hypot(*(param(ts)[0] - c).T)
    j = int(np.argmin(dist))
    h = 2 * np.pi / M

    def f(t):
        return float(np.hypot(*(param(np.array([t]))[0][0] - c)))

    return minimize_scalar(f, bounds=(ts[j] - h, ts[j] + h), method="bounded",
                           options={"xatol": 1e-14}).fun


def _robot_near_cell(gap, robot_nodes, cell_nodes):
    """A prescribed cell at the origin (nose to +x, moving at 1000 um/s) and a free robot
    behind it at height 1.2 um, placed by root finding at surface gap ``gap`` (um) from the
    exact cell curve (the same position for every node count)."""
    cell = cell_shape()
    cb = cell.body((0.0, 0.0), 0.0, cell_nodes, free=False, velocity=(1000.0, 0.0, 0.0))
    x = brentq(lambda x: _curve_distance(cb.param, np.array([x, 1.2])) - 1.0 - gap,
               -6.0, -3.0, xtol=1e-13)
    return [cb, circle_body((x, 1.2), 1.0, robot_nodes)]


@pytest.mark.slow
def test_robot_near_cell_self_converges_to_1e4():
    """Robot 0.2 um from a cell's concave rear (curvature radii down to 0.11 um at the rear
    corners): production (robot 128, cell 256 nodes, PRODUCTION walls) vs twice finer
    (256, 512, FINE walls): velocity, angular velocity and surface stress change by
    < 1e-4 (relative to |v|, |omega| and max |f|)."""
    d, u = 6.0, 1400.0
    phi = 2 * np.pi * np.arange(720) / 720
    out = []
    for res, nr, nc in ((PRODUCTION, 128, 256), (FINE, 256, 512)):
        bodies = _robot_near_cell(0.2, nr, nc)
        s = solve_scene(bodies, StraightVessel(d, u), resolution=res)
        out.append((np.array(s.motion[1]), *s.pattern(1, phi)))
    (m0, fn0, ft0), (m1, fn1, ft1) = out
    v = np.hypot(m1[0], m1[1])
    assert np.abs(m0[:2] - m1[:2]).max() < 1e-4 * v
    assert abs(m0[2] - m1[2]) < 1e-4 * abs(m1[2])
    fmax = np.hypot(fn1, ft1).max()
    assert max(np.abs(fn0 - fn1).max(), np.abs(ft0 - ft1).max()) < 1e-4 * fmax
