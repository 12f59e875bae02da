"""Validation of the flowdata Stokes solver against theory and itself (issue 3)."""

import numpy as np
import pytest

from flowdata import FINE, PRODUCTION, solve_vessel
from flowdata.bie.geometry import vessel_box
from flowdata.bie.quadrature import graded_rule, kress_weights, trig_interpolate
from flowdata.bie.solver import solve_boundaries
from flowdata.bie.stokes import poiseuille_velocity
from flowdata.fourier import relative_magnitudes
from flowdata.vessels.straight import MU, poiseuille_wall_shear

GAP_TOL = 1e-4


def faxen_channel_drag(k, mu=MU, U=1.0):
    """Faxén (1946) drag on a cylinder translating on the centreline, radius a = 1, k = a/h."""
    h = 1.0 / k
    den = np.log(h) - 0.9157 + 1.7244 * k**2 - 1.7302 * k**4 + 2.4056 * k**6 - 4.5913 * k**8
    return 4 * np.pi * mu * U / den


def drag(sol):
    body = sol.raw.bodies[0]
    return -np.sum(sol.raw.traction[0][:, 0] * body.weights)


# ---------------------------------------------------------------- quadrature


def test_kress_weights_integrate_log_kernel_exactly():
    N = 32
    R = kress_weights(N)
    t = 2 * np.pi * np.arange(N) / N
    for m in (1, 3, 7):
        # int_0^{2pi} log(4 sin^2((t0 - s)/2)) cos(m s) ds = -(2 pi / m) cos(m t0), t0 = 0
        assert np.isclose(np.dot(R, np.cos(m * t)), -2 * np.pi / m, atol=1e-13)


def test_graded_rule_log_singularity():
    s, w = graded_rule(0.3, 0.0)
    exact = (0.7 * np.log(0.7) - 0.7) + (1.3 * np.log(1.3) - 1.3)  # int_{-1}^{1} log|s - 0.3|
    assert abs(np.dot(w, np.log(np.abs(s - 0.3))) - exact) < 1e-10  # dropped O(1e-12) core


def test_trig_interpolation_is_spectral():
    phi = 2 * np.pi * np.arange(64) / 64
    f = np.exp(np.cos(phi))
    x = np.linspace(0, 2 * np.pi, 101)
    assert np.max(np.abs(trig_interpolate(f, x) - np.exp(np.cos(x)))) < 1e-13


# ---------------------------------------------------------------- empty vessel


def test_empty_vessel_wall_shear_and_interior_flow():
    d, u = 6.0, 1000.0
    assert np.isclose(poiseuille_wall_shear(d, u), 4 * MU * u / d, rtol=1e-14)
    # total-field solve of the empty box: data Poiseuille on the box, no background flow
    box = vessel_box(d, 0.0, 2.0 * d, lambda p: np.full(np.shape(p)[:-1], 10.0), 1e-3, d / 4,
                     0.5)
    sol = solve_boundaries([], [box], lambda p: np.zeros_like(p),
                           wall_velocity=lambda p: poiseuille_velocity(p, d, u))
    y = np.linspace(-d / 2 + 0.05, -d / 2 + 0.5, 8)
    pts = np.column_stack([np.zeros_like(y), y])
    v = sol.velocity(pts)
    ref = poiseuille_velocity(pts, d, u)
    assert np.max(np.abs(v - ref)) < 1e-7 * u
    # wall shear stress from the solved field: mu du/dy at the wall by polynomial fit
    coef = np.polyfit(y + d / 2, v[:, 0], 3)
    assert np.isclose(MU * coef[-2], 4 * MU * u / d, rtol=1e-7)


# ---------------------------------------------------------------- Faxén drag


@pytest.mark.parametrize("k", [0.1, 0.2, 0.3])
def test_faxen_channel_drag(k):
    sol = solve_vessel(2.0 / k, 0.0, 0.0, free=False, velocity=(1.0, 0.0, 0.0))
    assert drag(sol) > 0  # fluid resists the motion: sign convention of f
    assert abs(drag(sol) / faxen_channel_drag(k) - 1) < 1e-3


def test_faxen_series_error_grows_with_k():
    errs = []
    for k in (0.2, 0.3, 0.4):
        sol = solve_vessel(2.0 / k, 0.0, 0.0, free=False, velocity=(1.0, 0.0, 0.0))
        errs.append(abs(drag(sol) / faxen_channel_drag(k) - 1))
    print("Faxén relative differences k=0.2,0.3,0.4:", errs)
    assert errs[0] < errs[1] < errs[2] < 1e-2


# ---------------------------------------------------------------- symmetries


def test_mirror_and_reversal_symmetries():
    a = solve_vessel(7.0, 1.3, 800.0)
    b = solve_vessel(7.0, -1.3, 800.0)
    c = solve_vessel(7.0, 1.3, -800.0)
    assert np.isclose(a.vx, b.vx, rtol=1e-10)
    assert np.isclose(a.omega, -b.omega, rtol=1e-10)
    assert abs(a.vy) < 1e-9 * abs(a.vx) and abs(b.vy) < 1e-9 * abs(a.vx)
    phi = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    fa_n, fa_t = a.traction_at(phi)
    fb_n, fb_t = b.traction_at(-phi)  # mirror y -> -y maps phi -> -phi
    scale = np.max(np.hypot(fa_n, fa_t))
    assert np.max(np.abs(fa_n - fb_n)) < 1e-9 * scale
    assert np.max(np.abs(fa_t + fb_t)) < 1e-9 * scale
    fc_n, fc_t = c.traction_at(phi)
    assert np.isclose(c.vx, -a.vx, rtol=1e-12) and np.isclose(c.omega, -a.omega, rtol=1e-12)
    assert np.max(np.abs(fc_n + fa_n)) < 1e-12 * scale
    assert np.max(np.abs(fc_t + fa_t)) < 1e-12 * scale


def test_centred_robot_does_not_turn_and_residuals_vanish():
    s = solve_vessel(8.0, 0.0, 600.0)
    assert abs(s.omega) < 1e-9 * s.vx and abs(s.vy) < 1e-9 * s.vx
    for sol in (s, solve_vessel(5.0, -1.0, 1000.0)):
        assert sol.force_residual < 1e-8 and sol.torque_residual < 1e-8


def test_sign_note_robot_above_axis_turns_counterclockwise():
    assert solve_vessel(6.0, 1.7, 1000.0).omega > 0
    assert solve_vessel(6.0, 1.7, -1000.0).omega < 0


def test_answer_independent_of_log_scale_R0():
    a = solve_vessel(6.0, -1.7, 1000.0)
    b = solve_vessel(6.0, -1.7, 1000.0, R0=5.0 * a.raw.R0)
    assert np.isclose(a.vx, b.vx, rtol=1e-10) and np.isclose(a.omega, b.omega, rtol=1e-10)
    assert np.max(np.abs(a.fn - b.fn)) < 1e-9 * np.max(np.abs(a.fn))


# ---------------------------------------------------------------- self-convergence


@pytest.mark.parametrize("d,y_c", [(5.0, -1.0), (10.0, 3.5), (10.0, 1.0)])
def test_self_convergence_production_vs_twice_finer(d, y_c):
    a = solve_vessel(d, y_c, 1000.0, resolution=PRODUCTION)
    b = solve_vessel(d, y_c, 1000.0, resolution=FINE)
    rel = [abs(a.vx / b.vx - 1), abs(a.omega / b.omega - 1),
           abs(a.max_traction() / b.max_traction() - 1)]
    print(f"d={d} y_c={y_c}: relative changes v, omega, max|f| = {rel}")
    assert max(rel) < GAP_TOL


def test_wall_truncation_is_negligible():
    a = solve_vessel(10.0, 3.0, 1000.0)
    longer = PRODUCTION.__class__(**{**PRODUCTION.__dict__, "length_over_d": 8.0})
    b = solve_vessel(10.0, 3.0, 1000.0, resolution=longer)
    assert abs(a.vx / b.vx - 1) < 1e-8 and abs(a.omega / b.omega - 1) < 1e-8


# ---------------------------------------------------------------- small-robot limit


def test_small_robot_approaches_unbounded_faxen_like_k_squared():
    errs = []
    for d in (20.0, 40.0, 80.0):
        h = d / 2
        y, u = 0.3 * h, 1000.0
        s = solve_vessel(d, y, u)
        U = u * (1 - (y * y + 0.5) / h**2)
        Om = u * y / h**2
        errs.append((abs(s.vx - U) / u, abs(s.omega / Om - 1)))
    errs = np.array(errs)
    assert np.all(errs[:, 0] < 0.1 / 10**2 * 1.2) and np.all(errs[:, 1] < 1.0 / 10**2)
    ratios = errs[:-1] / errs[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5))  # halving a/h quarters the discrepancy


# ---------------------------------------------------------------- paper example


def test_paper_example():
    s = solve_vessel(6.0, -1.7, 1000.0)
    speed = np.hypot(s.vx, s.vy)
    assert 515 < speed < 545 and s.vx > 0
    assert -155 < s.omega < -145
    phi = 2 * np.pi * np.arange(30) / 30
    fn, ft = s.traction_at(phi)
    mag = np.hypot(fn, ft)
    assert 0.7 < mag.min() < 0.9 and 3.7 < mag.max() < 4.1
    m = relative_magnitudes(fn, ft, 6)
    assert np.argmax(m[:, 0]) == 1 and np.argmax(m[:, 1]) == 1  # k = 2
    print(f"paper example: v=({s.vx:.6f}, {s.vy:.1e}) um/s, omega={s.omega:.6f} rad/s, "
          f"|f| {mag.min():.4f}..{mag.max():.4f} Pa")


# ---------------------------------------------------------------- input validation


@pytest.mark.parametrize("kw,name", [
    ({"d": 6.0, "y_c": 2.0, "u": 1.0}, "y_c"),
    ({"d": 1.5, "y_c": 0.0, "u": 1.0}, "d"),
    ({"d": 6.0, "y_c": 0.0, "u": float("nan")}, "u"),
])
def test_bad_input_raises_value_error_naming_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        solve_vessel(**kw)
