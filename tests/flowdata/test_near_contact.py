"""Near-contact robot: refinement, convergence, lubrication limit and refusal below the
smallest solved gap (flowdata/README.md, "Near contact").

Geometry: d = 6 um, robot near the upper wall, y_c = d/2 - r - gap. Fast tests run by
default; the convergence study against twice the resolution and the production-resolution
lubrication study are marked slow (``pytest -m slow tests/flowdata``).
"""

import math
import time

import numpy as np
import pytest

import flowdata.vessels.straight as V
from flowdata import FINE, PRODUCTION, Resolution, solve_vessel
from flowdata.bie.geometry import cluster_angle, cluster_parameter
from flowdata.vessels.straight import MIN_SOLVE_GAP, NEAR_CONTACT_GAP, SolveError, robot_nodes

D = 6.0
MU = 1e-3
TOL = 1e-4  # required self-convergence (relative) against twice the resolution
# cheap resolution for the fast lubrication check (agrees with production to ~1e-11 at
# gaps 0.02 and 0.01, measured)
CHEAP = Resolution(n_robot=64, grading=1.2, h_max_over_d=1.5, n_gl=12, length_over_d=3.0)


def _yc(gap, d=D):
    return d / 2 - 1.0 - gap


def _changes(a, b):
    """Relative changes of v, omega, max|f| (omega scaled by max(|omega|, 1e-3 u / r))."""
    om = max(abs(b.omega), 1e-3 * abs(b.u))
    return [abs(a.vx / b.vx - 1), abs(a.omega - b.omega) / om,
            abs(a.max_traction() / b.max_traction() - 1)]


# ------------------------------------------------------------------ layout and refusal


def test_layout_is_production_at_and_above_the_switch_gap():
    for gap in (0.5, 0.1, 0.05, NEAR_CONTACT_GAP):
        lay = robot_nodes(D, _yc(gap) if gap != NEAR_CONTACT_GAP else 1.97)
        assert lay["m"] == 0 and lay["n"] == PRODUCTION.n_robot
    lay = robot_nodes(D, _yc(0.02))
    assert lay["m"] == 1 and lay["n"] == 2 * PRODUCTION.n_robot
    assert math.isclose(lay["phi0"], math.pi / 2) and math.isclose(lay["k"], math.sqrt(2 / 3))
    assert math.isclose(robot_nodes(D, -_yc(0.02))["phi0"], -math.pi / 2)
    assert robot_nodes(2.05, 0.0)["m"] == 2  # both walls near: two clusters
    assert robot_nodes(D, _yc(0.02), resolution=FINE)["n"] == 2 * FINE.n_robot


def test_cluster_map_is_invertible_and_clusters_toward_the_wall():
    t = np.linspace(0.0, 2 * np.pi, 401)
    for m in (1, 2):
        for k in (0.3, 0.8):
            delta, ddelta = cluster_angle(t, k, m)
            assert np.max(np.abs(cluster_parameter(delta, k, m) - t)) < 1e-13
            assert np.isclose(ddelta[0], k) and np.all(np.diff(delta) > 0)
            assert np.isclose(delta[-1], 2 * np.pi)


def test_production_path_is_untouched_above_the_switch():
    s = solve_vessel(5.0, -1.0, 1000.0)  # gap 0.5 um, the stored set's smallest
    assert s.nodes is None and s.raw.bodies[0].param is None
    assert np.array_equal(s.phi, 2 * np.pi * np.arange(128) / 128)


@pytest.mark.parametrize("kw,gap", [({"d": 6.0, "y_c": 1.999}, "0.001"),
                                    ({"d": 6.0, "y_c": -1.995}, "0.005"),
                                    ({"d": 2.01, "y_c": 0.0}, None),
                                    ({"d": 2.0001, "y_c": 0.0}, None)])
def test_gaps_below_the_smallest_solved_are_refused_at_once(kw, gap):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=f"{MIN_SOLVE_GAP:g} um") as exc:
        solve_vessel(u=1000.0, **kw)
    assert time.perf_counter() - t0 < 0.5
    if gap is not None:
        assert f"gap d/2 - |y_c| - r = {gap} um" in str(exc.value)


def test_non_finite_result_is_an_error(monkeypatch):
    import dataclasses

    real = V.solve_boundaries

    def broken(*a, **k):
        sol = real(*a, **k)
        return dataclasses.replace(sol, motion=((float("nan"), 0.0, 0.0),))

    monkeypatch.setattr(V, "solve_boundaries", broken)
    with pytest.raises(SolveError, match="non-finite"):
        solve_vessel(D, 1.0, 1000.0)


# ------------------------------------------------------------------ near-contact solves


def test_clustered_nodes_agree_with_uniform_nodes_where_both_converge(monkeypatch):
    """Gap 0.1 um: the production (uniform) answer, and the clustered layout forced by
    raising the switch gap, agree to 1e-9 (both converged to ~1e-11 there)."""
    a = solve_vessel(D, _yc(0.1), 1000.0)
    monkeypatch.setattr(V, "NEAR_CONTACT_GAP", 0.2)
    b = solve_vessel(D, _yc(0.1), 1000.0)
    assert a.nodes is None and b.nodes["m"] == 1
    assert max(_changes(b, a)) < 1e-9
    phi = np.random.default_rng(1).uniform(0, 2 * np.pi, 50)
    fa, fb = np.array(a.traction_at(phi)), np.array(b.traction_at(phi))
    assert np.max(np.abs(fa - fb)) < 1e-9 * np.max(np.abs(fa))


@pytest.mark.parametrize("gap", [0.02, MIN_SOLVE_GAP])
def test_near_contact_free_robot_is_finite_and_resolved(gap):
    """The issue's failing cases (y_c = 1.98 and 1.99 at d = 6) give finite answers with
    force/torque balance and a spectral tail at round-off (robot nodes resolve the
    lubrication region); the 2x convergence is the slow test below."""
    s = solve_vessel(D, _yc(gap), 1000.0)
    assert s.nodes is not None and s.nodes["m"] == 1
    assert np.isfinite([s.vx, s.vy, s.omega]).all() and np.isfinite(s.fn).all()
    assert s.force_residual < 1e-10 and s.torque_residual < 1e-10
    assert s.spectral_tail < 1e-8
    assert 0 < s.vx < 250 and s.omega > 0  # slowed by the wall, turning counterclockwise


# ------------------------------------------------------------------ lubrication limit


def _resistance(gap, res, rotate=False):
    """Drag F (N/um per um/s) of the robot translating along x at 1 um/s, or the torque T of
    the robot turning at 1 rad/s, in a quiescent vessel (prescribed motion)."""
    vel = (0.0, 0.0, 1.0) if rotate else (1.0, 0.0, 0.0)
    s = solve_vessel(D, _yc(gap), 0.0, free=False, velocity=vel, resolution=res)
    b, f = s.raw.bodies[0], s.raw.traction[0]
    if rotate:
        rel = b.x - np.array(b.center)
        return -np.sum((rel[:, 0] * f[:, 1] - rel[:, 1] * f[:, 0]) * b.weights)
    return -np.sum(f[:, 0] * b.weights)


def lubrication(gap, a=1.0, U=1.0):
    """Leading 2D lubrication law (README "Near contact"): a cylinder of radius a sliding
    at U parallel to a wall at gap h << a feels F = 2 pi mu U sqrt(2 a / h); turning at
    Omega it feels the torque T = 2 pi mu Omega a^2 sqrt(2 a / h)."""
    return 2 * np.pi * MU * U * np.sqrt(2 * a / np.asarray(gap))


def check_lubrication_slopes(gaps, values):
    """Local slopes s = dlog F / dlog h against the two-term law F = A h^-1/2 (1 + b h^1/2).

    A is fixed by theory (``lubrication``), b (the O(1) outer-flow term over A) is measured
    at the smallest gap. The two-term law predicts s = -1/2 + log((1 + b sqrt h2) /
    (1 + b sqrt h1)) / log(h2 / h1); the neglected next term is O(h / a) relative, which
    moves s by at most ~h2 / a: that is the tolerance. A wrong A (e.g. 4 pi) makes b, and
    the predicted slopes, disagree far beyond it."""
    gaps, values = np.asarray(gaps, float), np.asarray(values, float)
    b = (values[-1] / lubrication(gaps[-1]) - 1) / np.sqrt(gaps[-1])
    rows = []
    for h2, h1, F2, F1 in zip(gaps[:-1], gaps[1:], values[:-1], values[1:], strict=True):
        s = np.log(F2 / F1) / np.log(h2 / h1)
        pred = -0.5 + np.log((1 + b * np.sqrt(h2)) / (1 + b * np.sqrt(h1))) / np.log(h2 / h1)
        rows.append((h1, h2, s, pred))
        assert abs(s - pred) <= h2, (h1, h2, s, pred)
    dev = [abs(s + 0.5) for _, _, s, _ in rows]
    assert all(x > y for x, y in zip(dev, dev[1:], strict=False))  # slope -> -1/2
    return b, rows


def test_lubrication_drag_slope_fast():
    """Cheap resolution (see CHEAP): drag at gaps 0.05, 0.02, 0.01 um."""
    gaps = [0.05, 0.02, 0.01]
    F = [_resistance(g, CHEAP) for g in gaps]
    b, rows = check_lubrication_slopes(gaps, F)
    print("drag: b =", b, "slopes (h1, h2, measured, two-term):", rows)
    assert 0 < b < 3  # outer flow adds O(1) drag
    assert abs(F[-1] / lubrication(gaps[-1]) - 1) < 0.15


@pytest.mark.slow
def test_lubrication_drag_and_torque_slopes_production():
    gaps = [0.1, 0.05, 0.02, 0.01]
    for rotate in (False, True):
        vals = [_resistance(g, PRODUCTION, rotate) for g in gaps]
        b, rows = check_lubrication_slopes(gaps, vals)
        print("torque" if rotate else "drag", "b =", b, "ratios to the law:",
              [v / lubrication(g) for v, g in zip(vals, gaps, strict=True)], rows)


# ------------------------------------------------------------------ convergence study


@pytest.mark.slow
@pytest.mark.parametrize("gap", [0.5, 0.1, 0.05, 0.02, MIN_SOLVE_GAP])
def test_self_convergence_near_contact(gap):
    a = solve_vessel(D, _yc(gap), 1000.0, resolution=PRODUCTION)
    b = solve_vessel(D, _yc(gap), 1000.0, resolution=FINE)
    rel = _changes(a, b)
    print(f"gap {gap}: {a.n_unknowns} unknowns, {a.seconds:.2f} s; 2x {b.n_unknowns}, "
          f"{b.seconds:.2f} s; relative changes v, omega, max|f| = {rel}")
    assert np.isfinite(rel).all() and max(rel) < TOL


@pytest.mark.slow
@pytest.mark.parametrize("d,y_c", [(2.05, 0.0), (2.03, -0.005)])
def test_self_convergence_both_walls_near(d, y_c):
    a = solve_vessel(d, y_c, 1000.0)
    b = solve_vessel(d, y_c, 1000.0, resolution=FINE)
    assert a.nodes["m"] == 2 and max(_changes(a, b)) < TOL
