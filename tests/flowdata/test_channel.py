"""Known answers for the curved vessel (flowdata.vessels.curved) and its scenario
(flowdata.datasets.scenarios.curved_path).

Default tests use a compact vessel (a few seconds per solve); the paper's vessel and the
pipeline runs are marked slow.
"""

import math

import numpy as np
import pytest

from flowdata.vessels.curved import (
    PAPER_VESSEL,
    CurvedVessel,
    EmptyResolution,
    _bump_profile,
    empty_solution,
    empty_wall,
    robot_wall,
    section_flux,
    solve_curved,
)
from flowdata.vessels.straight import PRODUCTION, solve_vessel

# compact vessel: same bump and diameter as the paper's, shorter sections, 45 deg bend
SMALL = CurvedVessel(x_in=-16.0, x_bump=6.0, x_bend=14.0, bend_radius=20.0,
                     bend_angle=math.radians(45.0), outlet_length=16.0)
PHI = 2.0 * np.pi * np.arange(720) / 720


def _signed_area(pts):
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.fixture(scope="module")
def small_empty():
    return empty_solution(SMALL)


# -- geometry ------------------------------------------------------------------------------

@pytest.mark.parametrize("vessel", [SMALL, PAPER_VESSEL])
def test_contour_closed_continuous_counterclockwise(vessel):
    pieces = vessel.pieces()
    for p, q in zip(pieces, pieces[1:] + pieces[:1], strict=True):
        np.testing.assert_allclose(p.position(1.0), q.position(0.0), atol=1e-12)
        if not (p.corner_end or q.corner_start):  # smooth junction: tangent continuous
            t0 = p.derivative(np.array([1.0]))[0]
            t1 = q.derivative(np.array([0.0]))[0]
            assert abs(t0[0] * t1[1] - t0[1] * t1[0]) / (np.hypot(*t0) * np.hypot(*t1)) < 1e-12
    w = empty_wall(vessel)
    assert _signed_area(w.x) > 0  # counterclockwise
    # area: straight sections d L, the bend d R theta; the bump removes h_b * integral f
    xi = np.linspace(-1, 1, 20001)
    bump_area = vessel.bump_height * vessel.bump_width * np.trapezoid(_bump_profile(xi)[0], xi)
    exact = vessel.d * vessel.centerline_length() - bump_area
    assert abs(_signed_area(w.x) - exact) / exact < 1e-3  # polygon through the nodes


def test_panel_breaks_at_every_junction():
    w = robot_wall(PAPER_VESSEL, (35.0, -1.6), 1.0, PRODUCTION, 0.35)
    for piece in w.pieces:
        br = np.asarray(piece.breaks)
        assert br[0] == 0.0 and br[-1] == 1.0 and np.all(np.diff(br) > 0)
    assert set(w.panel_piece.tolist()) == set(range(len(w.pieces)))
    # bump panels no longer than 0.35 um in its parameter (x) direction
    k = [i for i, p in enumerate(PAPER_VESSEL.pieces()) if p.kind == "bump"][0]
    assert np.diff(w.pieces[k].breaks).max() * 2 * PAPER_VESSEL.bump_width <= 0.35 + 1e-12


def test_normals_point_out_of_the_fluid():
    w = empty_wall(SMALL)
    idx = np.arange(0, w.N, 37)
    for i in idx:
        x, n = w.x[i], w.normal[i]
        assert SMALL.contains(x - 0.05 * n) and not SMALL.contains(x + 0.05 * n)


def test_bump_tip_radius_of_curvature():
    # y = h exp(1 - 1/(1 - xi^2)) = h (1 - xi^2 + O(xi^4)): radius w^2 / (2 h) at the tip
    p = [q for q in PAPER_VESSEL.pieces() if q.kind == "bump"][0]
    tau = 0.5 + np.array([-1e-4, 0.0, 1e-4])
    y = p.position(tau)[:, 1]
    dx = 2.0 * PAPER_VESSEL.bump_width * 1e-4
    curv = (y[0] - 2 * y[1] + y[2]) / dx ** 2
    assert abs(-1.0 / curv - PAPER_VESSEL.bump_width ** 2
               / (2 * PAPER_VESSEL.bump_height)) < 1e-6
    assert abs(PAPER_VESSEL.bump_width ** 2 / (2 * PAPER_VESSEL.bump_height) - 1.0) < 0.01


@pytest.mark.parametrize("vessel", [SMALL, PAPER_VESSEL])
def test_boundary_data_balanced(vessel):
    w = empty_wall(vessel)
    data = vessel.boundary_data(w.x)
    net = np.sum(np.einsum("nc,nc->n", data, w.normal) * w.weights)
    assert abs(net) < 1e-10 * vessel.flux()
    inflow = -np.sum(np.minimum(np.einsum("nc,nc->n", data, w.normal), 0) * w.weights)
    assert abs(inflow - 2 * vessel.u * vessel.d / 3) < 1e-10 * vessel.flux()
    kinds = np.array([p.wall for p in vessel.pieces()])[w.panel_piece[w.panel_of]]
    on_walls = np.isin(kinds, ["lower", "upper"])
    assert np.all(data[on_walls] == 0) and np.all(np.abs(data[~on_walls]).max(axis=1) > 0)


def test_truth_columns_analytic():
    # the nearest point is found by ternary search on a quadratic minimum: the distance to
    # ~1e-15 um, the direction to ~1e-8 rad (far below any estimator's error)
    v = PAPER_VESSEL
    t = v.truth((0.0, -1.5))  # straight inlet section
    assert abs(t["wall_direction"] + math.pi / 2) < 1e-7
    assert abs(t["wall_distance"] - 2.5) < 1e-10
    assert abs(t["local_diameter"] - 8.0) < 1e-10
    # in the bend: radial line at angle th from the bend centre, radius R + 2.5 (outer side)
    th = math.radians(30.0)
    rad = np.array([math.sin(th), -math.cos(th)])
    c = v.bend_center + (v.bend_radius + 1.5) * rad
    t = v.truth(c)
    assert abs(t["wall_distance"] - 2.5) < 1e-9
    assert abs(t["local_diameter"] - 8.0) < 1e-9
    assert abs(np.angle(np.exp(1j * (t["wall_direction"] - math.atan2(rad[1], rad[0]))))) \
        < 1e-7
    # above the bump tip: nearest point is the tip, chord d - h_b
    t = v.truth((v.x_bump, -1.0))
    assert abs(t["wall_distance"] - (-1.0 - (-4.0 + v.bump_height))) < 1e-9
    assert abs(t["local_diameter"] - (v.d - v.bump_height)) < 1e-9


def test_parameters_refused():
    with pytest.raises(ValueError, match="bump_height"):
        CurvedVessel(bump_height=5.0)
    with pytest.raises(ValueError, match="bend_radius"):
        CurvedVessel(bend_radius=4.0)
    with pytest.raises(ValueError, match="gap"):
        solve_curved(0.0, -2.99, SMALL)
    with pytest.raises(ValueError, match="outside"):
        solve_curved(0.0, -5.0, SMALL)


# -- flux ----------------------------------------------------------------------------------

def test_flux_through_every_cross_section_empty(small_empty):
    Q = SMALL.flux()
    for a, b in SMALL.sections(15):
        assert abs(section_flux(small_empty.velocity, a, b) - Q) < 1e-8 * Q


def test_flux_through_every_cross_section_with_robot(small_empty):
    s = solve_curved(6.0, -1.6, SMALL, empty=small_empty)  # robot over the bump
    Q = SMALL.flux()
    checked = 0
    for a, b in SMALL.sections(15):
        # skip the sections that cut the robot
        e = (b - a) / np.hypot(*(b - a))
        rel = np.array([6.0, -1.6]) - a
        if abs(rel[0] * e[1] - rel[1] * e[0]) < 1.05:
            continue
        assert abs(section_flux(s.raw.velocity, a, b) - Q) < 1e-8 * Q
        checked += 1
    assert checked >= 12


# -- limits and convergence ----------------------------------------------------------------

def test_straight_limit_is_the_straight_vessel():
    # zero curvature, no bump: the box of flowdata.vessels.straight (|x - x_c| <= 5 d, same data)
    v = CurvedVessel(bump_height=0.0, bend_angle=0.0, x_in=-40.0, x_bend=20.0,
                     outlet_length=20.0)
    s = solve_curved(0.0, -1.5, v)
    r = solve_vessel(8.0, -1.5, 1000.0, 0.0)
    assert abs(s.vx - r.vx) < 1e-8 * abs(r.vx)
    assert abs(s.vy) < 1e-8 * abs(r.vx)
    assert abs(s.omega - r.omega) < 1e-8 * abs(r.omega)
    fmax = np.hypot(r.fn, r.ft).max()
    assert np.abs(s.fn - r.fn).max() < 1e-8 * fmax
    assert np.abs(s.ft - r.ft).max() < 1e-8 * fmax


def _rel_changes(a, b):
    V = math.hypot(a.vx, a.vy)
    fa = np.column_stack(a.pattern(PHI))
    fb = np.column_stack(b.pattern(PHI))
    return (math.hypot(b.vx - a.vx, b.vy - a.vy) / V, abs(b.omega - a.omega) / abs(a.omega),
            np.abs(fb - fa).max() / np.hypot(fa[:, 0], fa[:, 1]).max())


def test_self_convergence_near_bump_robot_panels(small_empty):
    a = solve_curved(6.0, -1.6, SMALL, empty=small_empty)
    b = solve_curved(6.0, -1.6, SMALL, empty=small_empty, resolution=PRODUCTION.refined(2),
                     h_bump=0.35 / 2)
    assert a.gap < 0.45
    assert max(_rel_changes(a, b)) < 1e-4


@pytest.mark.slow
def test_self_convergence_near_bump_paper_vessel():
    """Production vs twice finer everywhere (robot nodes, wall grading, panel sizes, the
    empty vessel's panels and corner refinement), robot at a 0.4 um gap over the bump."""
    a = solve_curved(35.0, -1.6)
    b = solve_curved(35.0, -1.6, resolution=PRODUCTION.refined(2), h_bump=0.35 / 2,
                     empty_resolution=EmptyResolution(h_over_d=0.25, h_bump=0.1,
                                                      corner_levels=10))
    assert max(_rel_changes(a, b)) < 1e-4


@pytest.mark.slow
def test_outlet_condition_far_from_robot():
    """The outlet condition acts through modes that decay like exp(-4.2 s / d) (Stokes flow
    in a channel): moving the outlet 5 d farther changes the robot's motion and stresses at
    the path's end (in the bend, more than 5 d from the outlet) by far less than 1e-6."""
    a = solve_curved(72.8, 11.9)  # 55 deg into the 70 deg bend, outer side
    far = CurvedVessel(outlet_length=PAPER_VESSEL.outlet_length + 5 * PAPER_VESSEL.d)
    b = solve_curved(72.8, 11.9, far)
    assert max(_rel_changes(a, b)) < 1e-6


# -- the scenario pipeline and the stored scenario ----------------------------------------

@pytest.mark.slow
def test_pipeline_resumes_and_ignores_worker_count(tmp_path):
    """A short path (1 ms) in the compact vessel: 1 and 2 workers give identical tables; a
    rerun reads every solve from the cache (same table); a damaged entry is recomputed."""
    from flowdata.datasets.scenarios import compute_plan
    from flowdata.datasets.scenarios.curved_path import curved_path, plan_curved

    def curved_scenario(out, workers):
        curved_path.cache_clear()  # replay the path from the cache on disk, not from memory
        plan = plan_curved(SMALL, t_end=1e-3, dt_store=5e-4, cache_dir=out)
        return compute_plan(plan, workers, out / "tasks", progress=False)

    a, _ = curved_scenario(tmp_path / "one", workers=1)
    b, _ = curved_scenario(tmp_path / "two", workers=2)
    assert len(a) == 3
    for col in a.columns:
        assert all(np.array_equal(np.asarray(x), np.asarray(y))
                   for x, y in zip(a[col], b[col], strict=True)), col
    entry = sorted((tmp_path / "two" / "tasks").glob("task_*.json"))[1]
    entry.write_bytes(entry.read_bytes()[:-5])
    with pytest.warns(UserWarning, match="recomputing"):
        c, _ = curved_scenario(tmp_path / "two", workers=2)
    for col in a.columns:
        assert all(np.array_equal(np.asarray(x), np.asarray(y))
                   for x, y in zip(a[col], c[col], strict=True)), col


def test_curved_is_registered():
    from flowdata.datasets.scenarios import SCENARIOS

    assert "curved" in SCENARIOS


@pytest.fixture(scope="module")
def stored():
    from flowdata.datasets.scenarios.store import read_scenario

    return read_scenario("curved")


def test_stored_scenario_layout(stored):
    df, meta = stored
    assert meta["n_phi"] == 720 and len(df) == 201
    np.testing.assert_allclose(df["time"], np.arange(201) * 5e-4, atol=1e-12)
    assert (df["scenario"] == "curved").all() and (df["role"] == "robot").all()
    assert set(meta["walls"]) == {"lower", "upper"}
    assert all(len(v) == 1500 for v in meta["walls"].values())
    assert "bump" in meta["choices"] and "outlet" in meta["choices"]
    assert df["force_residual"].max() < 1e-8 and df["torque_residual"].max() < 1e-8


def test_stored_path_integrates_stored_velocities(stored):
    """Positions (RK45 dense output, rtol 1e-6: global error ~1e-4 um over a 60 um path)
    against Simpson's cumulative integral of the solved velocities on the 0.5 ms grid
    (error ~ dt^4 |x^(5)| T, far smaller): they agree to 1e-3 um (rad for the angle)."""
    from scipy.integrate import cumulative_simpson

    df, _ = stored
    t = df["time"].to_numpy()
    for pos, vel in (("x_c", "vx"), ("y_c", "vy"), ("angle", "omega")):
        integral = cumulative_simpson(df[vel].to_numpy(), x=t, initial=0.0)
        err = np.abs(df[pos].to_numpy() - df[pos].iloc[0] - integral).max()
        assert err < 1e-3, (pos, err)


def test_stored_truth_and_timeline(stored):
    df, _ = stored
    for k in (0, 90, 200):
        row = df.iloc[k]
        t = PAPER_VESSEL.truth((row["x_c"], row["y_c"]))
        for c in ("wall_direction", "wall_distance", "local_diameter", "contact_radius"):
            assert abs(t[c] - row[c]) < 1e-9
    # the paper's timeline: straight part first, bump around 35-55 ms, bend after ~60 ms
    at = df.set_index("state")
    x_bump_time = np.interp(PAPER_VESSEL.x_bump, at["x_c"], at["time"])
    x_bend_time = np.interp(PAPER_VESSEL.x_bend, at["x_c"], at["time"])
    assert 0.035 <= x_bump_time <= 0.055
    assert 0.05 <= x_bend_time <= 0.07
    assert (df["wall_distance"] - df["contact_radius"]).min() > 0.03


@pytest.mark.slow
def test_stored_states_resolve(stored):
    """Three stored states re-solved from their positions reproduce motion and patterns."""
    df, _ = stored
    for k in (0, 88, 170):
        row = df.iloc[k]
        s = solve_curved(float(row["x_c"]), float(row["y_c"]))
        fn, ft = s.pattern(PHI)
        assert abs(s.vx - row["vx"]) < 1e-9 * 1000 and abs(s.omega - row["omega"]) < 1e-9 * 100
        assert np.abs(fn - row["fn"]).max() < 1e-9 and np.abs(ft - row["ft"]).max() < 1e-9
