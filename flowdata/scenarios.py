"""The paper's scenarios of section "Generalizations", computed and stored: a registry of named
scenarios and the generation pipeline behind ``flowdata scenario NAME``.

Registry. ``SCENARIOS[name]`` is a function of no arguments that returns a ``ScenarioPlan``:
its tasks (each a picklable module-level function with JSON-able arguments, returning a
``TaskResult``: rows of the stored table, ``flowdata.scenario_store``, and a JSON-able
``info`` dict that goes into the sidecar under ``cases``) and its sidecar ``meta``
(``description``, ``choices``: every geometry choice with its reason). Scenarios here:
"ellipse" (b), "cells" (c), "group" (d), "locomotion" (e); "curved" (a) is added from
``flowdata.curved_plan``.

Pipeline (``generate_scenario``). The tasks run through ``reprokit.tasks.run_tasks``: each
finished task is a checksummed entry ``<out>/.scenario-<name>-<key16>/task_<k>.json``, keyed
(``scenario_cache_key``) on the plan's tasks (functions and arguments), the code fingerprint
of every module the task functions import and the versions, so an interrupted run resumes
and a damaged entry is recomputed with a warning. Every task computes with one BLAS thread
(tqdm progress bar); the table is assembled in task order, so the output is identical for
any number of workers and after any resume, and is written by
``scenario_store.write_scenario``.

Common conventions (all scenarios but "curved"): straight vessel of diameter d (walls
y = +-d/2), Poiseuille flow of maximum speed u (um/s) to +x, viscosity 1e-3 Pa s
(``flowdata.scene``). Robots are circles of radius 1 um (128 nodes, the stored set's
resolution) or ellipses (128 nodes); cells are ``shapes.cell_shape()`` (256 nodes; 512 change
motions and tractions by < 1e-8). Body "angle" is the direction of the front (rad): the
ellipse's semi-major axis, a cell's nose (+x), a circle's tracked orientation (0 at t = 0,
integrated with its angular velocity). Where a case has two states, the second is the chosen
configuration at t = 0 and the first is t = -5 ms, obtained by integrating every body's
quasi-static motion backward with ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6,
atol 1e-7 um, rad): the paper's angular velocity is estimated "from motion over 5 ms leading to
the positions". Truth columns: wall_direction = +pi/2 (y_c >= 0) or -pi/2, toward the
nearest straight wall; wall_distance = d/2 - |y_c|; local_diameter = d; contact_radius =
``shapes.contact_distance`` along wall_direction. Patterns: f_n, f_t at the N_PHI = 720 polar
angles about each body's centre (``scene.pattern``); a cell is not star-shaped about its
centre (deep concave rear), so a cell's row holds f_n, f_t at its curve parameter
t_j = 2 pi j / 720 instead (``CELL_PATTERN_NOTE``; cells are not estimated).
"""

from __future__ import annotations

import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from reprokit.tasks import TaskStore, plain, run_tasks, task_key

from . import __version__
from .geometry import circle_body
from .quadrature import trig_interpolate
from .sampling import MOTION_DT, N_PHI
from .scenario_store import SCENARIO_COLUMNS, scenario_path, write_scenario
from .scene import StraightVessel, pattern, solve_scene
from .shapes import cell_shape, contact_distance, ellipse_body
from .solver import balance_residuals
from .store import check_output_files
from .vessel import MU, RADIUS, SolveError, spectral_tail

__all__ = ["SCENARIOS", "ScenarioPlan", "Task", "TaskResult", "generate_scenario",
           "compute_scenario", "compute_plan", "plan_scenario", "scenario_cache_key",
           "validate_scenario_options", "BodySpec", "solve_specs", "rows_for", "trajectory",
           "motion_pair_task", "static_task", "protocol_task", "ROBOT_NODES",
           "ELLIPSE_NODES", "CELL_NODES", "CACHE_FORMAT", "MAX_WORKERS",
           "CELL_PATTERN_NOTE", "cell_flux_solve"]

CACHE_FORMAT = "flowdata-scenario-task-v2"
MAX_WORKERS = 64
ROBOT_NODES = 128
ELLIPSE_NODES = 128
CELL_NODES = 256
ODE_RTOL = 1e-6
ODE_ATOL = 1e-7
U_REF = 1000.0  # um/s: the flow of the cells' second (fixed-cell) solve
CELL_PATTERN_NOTE = ("cell rows: f_n, f_t at the cell's curve parameter t_j = 2 pi j / n_phi "
                     "(shapes.CellShape; the cell is not star-shaped about its centre), not at "
                     "polar angles")
PHI = 2.0 * np.pi * np.arange(N_PHI) / N_PHI


# --- bodies ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class BodySpec:
    """One body of a scene, JSON-able: ``shape`` "circle" | "ellipse" | "cell", ``role``
    "robot" | "cell", centre (um), front ``angle`` (rad), ``free``, prescribed ``velocity``
    (vx, vy, omega) if not free, ``actuation`` B_1 (um/s) of the slip
    s = B_1 sin(theta - angle) (circles only), ``size``: radius (circle) or semi-axes (a, b)
    (ellipse); a cell is ``cell_shape()``."""

    shape: str
    x: float
    y: float
    angle: float = 0.0
    role: str = "robot"
    free: bool = True
    velocity: tuple = (0.0, 0.0, 0.0)
    actuation: float = 0.0
    size: tuple = (RADIUS,)

    def moved(self, x, y, angle, actuation=None) -> BodySpec:
        return BodySpec(self.shape, float(x), float(y), float(angle), self.role, self.free,
                        tuple(self.velocity), self.actuation if actuation is None
                        else float(actuation), tuple(self.size))

    def body(self):
        c = (self.x, self.y)
        if self.shape == "circle":
            slip = None
            if self.actuation:
                b1, ang = float(self.actuation), self.angle
                slip = (lambda phi: b1 * np.sin(phi - ang))  # noqa: E731
            return circle_body(c, self.size[0], ROBOT_NODES, free=self.free,
                               velocity=self.velocity, slip=slip)
        if self.actuation:
            raise ValueError("surface slip is supported on circles only")
        if self.shape == "ellipse":
            return ellipse_body(c, self.size[0], self.size[1], self.angle, ELLIPSE_NODES,
                                free=self.free, velocity=self.velocity)
        if self.shape == "cell":
            return _cell().body(c, self.angle, CELL_NODES, free=self.free,
                                velocity=self.velocity)
        raise ValueError(f"unknown shape {self.shape!r}")

    def to_dict(self) -> dict:
        return {"shape": self.shape, "x": self.x, "y": self.y, "angle": self.angle,
                "role": self.role, "free": self.free, "velocity": list(self.velocity),
                "actuation": self.actuation, "size": list(self.size)}


_CELL = None


def _cell():
    global _CELL
    if _CELL is None:
        _CELL = cell_shape()
    return _CELL


@dataclass(frozen=True)
class Solved:
    """A solved scene: motion (vx, vy, omega), node tractions (f_n, f_t) per body, the flow
    u actually used (um/s), residual proxies, and the solves' seconds."""

    specs: tuple
    bodies: tuple
    d: float
    u: float
    motion: tuple
    fn: tuple
    ft: tuple
    force_residual: tuple
    torque_residual: tuple
    spectral_tail: tuple
    seconds: float
    info: dict = field(default_factory=dict)


def _solved(specs, bodies, d, u, sols, weights):
    """Linear combination sum_k w_k sols[k] (every solve has the same bodies)."""
    motion = tuple(tuple(float(sum(w * np.asarray(s.motion[i])[j] for s, w in
                                   zip(sols, weights, strict=True))) for j in range(3))
                   for i in range(len(bodies)))
    fn = tuple(sum(w * s.fn[i] for s, w in zip(sols, weights, strict=True))
               for i in range(len(bodies)))
    ft = tuple(sum(w * s.ft[i] for s, w in zip(sols, weights, strict=True))
               for i in range(len(bodies)))
    res = [balance_residuals(B, fn[i][:, None] * B.normal + ft[i][:, None] * B.tangent)
           for i, B in enumerate(bodies)]
    tails = tuple(spectral_tail(np.column_stack([a, b])) for a, b in zip(fn, ft, strict=True))
    return Solved(specs=tuple(specs), bodies=tuple(bodies), d=float(d), u=float(u),
                  motion=motion, fn=fn, ft=ft, force_residual=tuple(r[0] for r in res),
                  torque_residual=tuple(r[1] for r in res), spectral_tail=tails,
                  seconds=float(sum(s.seconds for s in sols)))


def cell_flux_solve(specs, d: float) -> Solved:
    """Scene with prescribed cells whose Poiseuille flux makes the cells' total axial force
    zero. Stokes flow is linear in (u, cell velocity): solve A (u = 0, cells at their
    prescribed velocity, robots free) and B (u = U_REF, cells held fixed); the scene at
    u* = -U_REF F_A / F_B is A + (u* / U_REF) B exactly (F: the cells' total axial force)."""
    bodies = [s.body() for s in specs]
    fixed = [s.moved(s.x, s.y, s.angle) if s.free else
             BodySpec(s.shape, s.x, s.y, s.angle, s.role, False, (0.0, 0.0, 0.0),
                      s.actuation, s.size) for s in specs]
    a = solve_scene(bodies, StraightVessel(d, 0.0))
    b = solve_scene([s.body() for s in fixed], StraightVessel(d, U_REF))

    def axial(sol):
        return sum(float(np.sum(sol.traction[i][:, 0] * B.weights))
                   for i, (B, s) in enumerate(zip(bodies, specs, strict=True))
                   if s.role == "cell")

    fa, fb = axial(a), axial(b)
    if not (math.isfinite(fa) and math.isfinite(fb)) or fb == 0.0:
        raise SolveError("the cells' axial force does not depend on the flux")
    ustar = -U_REF * fa / fb
    out = _solved(specs, bodies, d, ustar, [a, b], [1.0, ustar / U_REF])
    cells = [i for i, s in enumerate(specs) if s.role == "cell"]
    force = sum(float(np.sum((out.fn[i] * B.normal[:, 0] + out.ft[i] * B.tangent[:, 0])
                             * B.weights)) for i, B in enumerate(bodies) if i in cells)
    scale = sum(float(np.sum(np.hypot(out.fn[i], out.ft[i]) * bodies[i].weights))
                for i in cells)
    info = {"cell_axial_force_relative": abs(force) / scale,
            "cell_axial_force_fixed_cells_per_um_s": fb / U_REF,
            "cell_axial_force_moving_cells_still_fluid": fa}
    return Solved(**{**out.__dict__, "info": info})


def solve_specs(specs, d: float, u: float | None) -> Solved:
    """Solve the scene of ``specs`` in the straight vessel of diameter d (um) at flow u
    (um/s); u = None: prescribed cells, flux set by ``cell_flux_solve``."""
    specs = tuple(specs)
    if u is None:
        return cell_flux_solve(specs, d)
    bodies = [s.body() for s in specs]
    sol = solve_scene(bodies, StraightVessel(d, u))
    return Solved(specs=specs, bodies=tuple(bodies), d=float(d), u=float(u),
                  motion=tuple(tuple(m) for m in sol.motion), fn=sol.fn, ft=sol.ft,
                  force_residual=sol.force_residual, torque_residual=sol.torque_residual,
                  spectral_tail=sol.spectral_tail, seconds=sol.seconds)


# --- rows and trajectories ------------------------------------------------------------------

def rows_for(sol: Solved, scenario: str, case: str, state: int, t: float) -> list[dict]:
    """The stored rows (one per body) of a solved state."""
    rows = []
    for i, (s, B) in enumerate(zip(sol.specs, sol.bodies, strict=True)):
        wall_dir = 0.5 * math.pi if s.y >= 0 else -0.5 * math.pi
        if s.shape == "cell":
            vals = trig_interpolate(np.column_stack([sol.fn[i], sol.ft[i]]), PHI)
            fn, ft = vals[:, 0], vals[:, 1]
        else:
            fn, ft = pattern(B, sol.fn[i], sol.ft[i], PHI)
        vx, vy, om = sol.motion[i]
        rows.append({
            "scenario": scenario, "case": case, "state": int(state), "time": float(t),
            "body": i, "role": s.role, "shape": s.shape, "free": bool(s.free),
            "x_c": s.x, "y_c": s.y, "angle": s.angle, "vx": vx, "vy": vy, "omega": om,
            "actuation": float(s.actuation), "u": sol.u, "d": sol.d,
            "wall_direction": wall_dir, "wall_distance": 0.5 * sol.d - abs(s.y),
            "local_diameter": sol.d, "contact_radius": contact_distance(B, wall_dir),
            "force_residual": float(sol.force_residual[i]),
            "torque_residual": float(sol.torque_residual[i]),
            "spectral_tail": float(sol.spectral_tail[i]),
            "fn": [float(v) for v in fn], "ft": [float(v) for v in ft]})
    return rows


def trajectory(specs, d: float, u: float | None, t1: float, t_eval=None,
               actuation_scale: float | None = None, first_step: float | None = None):
    """Quasi-static motion of every body from t = 0 to t1 (s; negative: backward).

    Free bodies move with their solved (vx, vy, omega); prescribed ones with their velocity.
    ``actuation_scale`` multiplies every body's actuation during the motion; ``first_step``
    (s, default |t1|) is RK45's first trial step (long trajectories pass a shorter one, so
    that no trial state pushes a body through a wall). Returns the
    list of spec tuples at ``t_eval`` (default: [t1]) and the number of scene solves.
    """
    specs = tuple(specs)
    if actuation_scale is not None:
        specs = tuple(s.moved(s.x, s.y, s.angle, s.actuation * actuation_scale)
                      for s in specs)
    y0 = np.array([v for s in specs for v in (s.x, s.y, s.angle)], dtype=float)
    cache: dict[tuple, np.ndarray] = {}

    def at(state):
        return tuple(s.moved(*state[3 * i:3 * i + 3]) for i, s in enumerate(specs))

    def rhs(_t, state):
        key = tuple(float(v) for v in state)
        if key not in cache:
            sol = solve_specs(at(state), d, u)
            cache[key] = np.array([v for m in sol.motion for v in m], dtype=float)
        return cache[key]

    t_eval = [t1] if t_eval is None else list(t_eval)
    out = solve_ivp(rhs, (0.0, t1), y0, method="RK45", rtol=ODE_RTOL, atol=ODE_ATOL,
                    t_eval=t_eval, first_step=abs(t1) if first_step is None else first_step)
    if not out.success:
        raise SolveError(f"motion integration failed: {out.message}")
    return [at(out.y[:, j]) for j in range(out.y.shape[1])], len(cache)


# --- tasks ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """One cache unit: ``func(*args)`` -> TaskResult; ``case`` names it in progress output."""

    case: str
    func: object
    args: tuple = ()


@dataclass(frozen=True)
class TaskResult:
    rows: list
    info: dict


@dataclass(frozen=True)
class ScenarioPlan:
    """A scenario's tasks, its sidecar meta, and ``key_extra``: a digest of any code its
    tasks use beyond ``source_digest``'s modules (e.g. a curved vessel's)."""

    name: str
    tasks: tuple
    meta: dict
    key_extra: str = ""


def _specs_json(specs) -> list:
    return [s.to_dict() for s in specs]


def _from_json(items) -> tuple:
    return tuple(BodySpec(shape=i["shape"], x=i["x"], y=i["y"], angle=i["angle"],
                          role=i["role"], free=i["free"], velocity=tuple(i["velocity"]),
                          actuation=i["actuation"], size=tuple(i["size"])) for i in items)


def motion_pair_task(scenario: str, case: str, specs_json: list, d: float,
                     u: float | None) -> TaskResult:
    """The configuration at t = 0 and its state 5 ms earlier (integrated backward)."""
    specs = _from_json(specs_json)
    t0 = time.perf_counter()
    (back,), n_solves = trajectory(specs, d, u, -MOTION_DT)
    s_back = solve_specs(back, d, u)
    s_now = solve_specs(specs, d, u)
    rows = rows_for(s_back, scenario, case, 0, -MOTION_DT) + rows_for(s_now, scenario, case,
                                                                      1, 0.0)
    info = {"ode_scene_solves": n_solves, "seconds": time.perf_counter() - t0,
            "u_used": [s_back.u, s_now.u], **{k: v for k, v in s_now.info.items()}}
    return TaskResult(rows, info)


def static_task(scenario: str, case: str, specs_json: list, d: float, u: float) -> TaskResult:
    """One state at t = 0."""
    sol = solve_specs(_from_json(specs_json), d, u)
    return TaskResult(rows_for(sol, scenario, case, 0, 0.0), {})


def _times(t0: float, t1: float, step: float) -> list:
    n = int(round((t1 - t0) / step))
    return [t0 + (t1 - t0) * j / n for j in range(n + 1)]


def protocol_task(scenario: str, case: str, robot_json: list, d: float, u: float,
                  T: float, schedule: list, step: float) -> TaskResult:
    """Trajectory of a slip robot through windows of length T at actuation scales
    ``schedule`` (multiples of its B_1), states every ``step`` s; each window's states
    (its start and end included, so the boundary instant appears in both) are solved at the
    window's actuation (case) and passively at the same geometry (case + "_passive")."""
    (robot,) = _from_json(robot_json)
    t_start, state, rows, prow, n_ode = 0.0, robot, [], [], 0
    k = 0
    for scale in schedule:
        times = _times(t_start, t_start + T, step)
        moving = state.moved(state.x, state.y, state.angle, robot.actuation * scale)
        traj, n = trajectory([moving], d, u, T, [t - t_start for t in times],
                             first_step=min(T, 1e-3))
        n_ode += n
        for t, (sp,) in zip(times, traj, strict=True):
            rows += rows_for(solve_specs([sp], d, u), scenario, case, k, t)
            if sp.actuation:
                prow += rows_for(solve_specs([sp.moved(sp.x, sp.y, sp.angle, 0.0)], d, u),
                                 scenario, case + "_passive", k, t)
            k += 1
        state = traj[-1][0]
        t_start += T
    return TaskResult(rows + prow, {"ode_scene_solves": n_ode, "window_s": T,
                                    "actuation_scales": list(schedule)})


# --- plans -----------------------------------------------------------------------------------
# ellipse (b)
ELLIPSE_D = 8.0
ELLIPSE_Y = 1.86
ELLIPSE_U = 1000.0
ELLIPSE_A = 1.3
ELLIPSE_B = RADIUS ** 1.5 / math.sqrt(ELLIPSE_A)


def plan_ellipse() -> ScenarioPlan:
    cases = []
    for deg in (90, 45, 0):
        cases.append((f"ellipse_{deg}", [BodySpec("ellipse", 0.0, ELLIPSE_Y, math.radians(deg),
                                                  size=(ELLIPSE_A, ELLIPSE_B))]))
    cases.append(("circle", [BodySpec("circle", 0.0, ELLIPSE_Y, 0.0)]))
    tasks = tuple(Task(c, motion_pair_task, ("ellipse", c, _specs_json(s), ELLIPSE_D,
                                             ELLIPSE_U)) for c, s in cases)
    meta = {"description": "Elongated robot (paper, section 'Elongated Robots'): a free "
                           "ellipse a = 1.3 um, b = r^1.5 / sqrt(a) at orientations 90, 45 "
                           "and 0 deg, and a free circle r = 1 um at the same position; "
                           "states at t = -5 ms and t = 0.",
            "choices": {
                "ellipse": f"a = {ELLIPSE_A} um, b = r^(3/2)/sqrt(a) = {ELLIPSE_B:.6f} um "
                           "(paper: the cross-section of the prolate spheroid with the "
                           "sphere's volume); 128 nodes; front = the semi-major axis; "
                           "orientation = angle of the front from +x at t = 0",
                "vessel": f"d = {ELLIPSE_D} um, u = {ELLIPSE_U} um/s (the paper gives no "
                          "coordinates)",
                "position": f"x_c = 0, y_c = {ELLIPSE_Y} um (rp = "
                            f"{ELLIPSE_Y / (ELLIPSE_D / 2 - RADIUS):.3f}): placed so that the "
                            "circle's speed error with the paper's estimators is near the "
                            "paper's -2.0 % (scan over d = 6, 8, 10 and rp; d = 8, rp 0.6-0.65 "
                            "gives -3 .. 0 %). A circle in a straight vessel rotates rigidly "
                            "with its pattern, so its 5 ms pattern-shift angular velocity is "
                            "exact to the noise-free pattern (error ~0, not the paper's "
                            "-3.0 %) at every position",
                "states": "t = -5 ms from backward quasi-static integration (RK45), t = 0 the "
                          "chosen configuration"},
            "geometry": {"ellipse_a": ELLIPSE_A, "ellipse_b": ELLIPSE_B, "circle_radius": RADIUS,
                         "d": ELLIPSE_D, "u": ELLIPSE_U, "x_c": 0.0, "y_c": ELLIPSE_Y,
                         "orientations_deg": [90, 45, 0]}}
    return ScenarioPlan("ellipse", tasks, meta)


# cells (c)
CELLS_D = 6.0
CELL_SPEED = 1000.0
HEMATOCRIT = 0.25
CELL_VOLUME = 90.0
CELL_SPACING = CELL_VOLUME / (HEMATOCRIT * math.pi * (CELLS_D / 2) ** 2)  # 12.732 um
CELLS_ROBOT = (1.2, 0.93)
CELLS_U_ALONE = 1000.0


def _cells_specs(x_r: float, y_r: float, with_cells: bool = True) -> list:
    robot = BodySpec("circle", x_r, y_r, 0.0)
    if not with_cells:
        return [robot]
    v = (CELL_SPEED, 0.0, 0.0)
    return [BodySpec("cell", -0.5 * CELL_SPACING, 0.0, 0.0, role="cell", free=False,
                     velocity=v, size=()),
            BodySpec("cell", 0.5 * CELL_SPACING, 0.0, 0.0, role="cell", free=False,
                     velocity=v, size=()),
            robot]


def plan_cells() -> ScenarioPlan:
    x_r, y_r = CELLS_ROBOT
    tasks = (Task("with_cells", motion_pair_task,
                  ("cells", "with_cells", _specs_json(_cells_specs(x_r, y_r)), CELLS_D, None)),
             Task("no_cells", motion_pair_task,
                  ("cells", "no_cells", _specs_json(_cells_specs(x_r, y_r, False)), CELLS_D,
                   CELLS_U_ALONE)))
    cell = _cell()
    V, A = cell.volume_area()
    xs = cell.points(np.linspace(0.0, 2.0 * np.pi, 4001))[0][:, 0]
    length = float(xs.max() - xs.min())
    meta = {"description": "Robot between two bullet-shaped red cells (paper, section 'Vessels "
                           "With Cells Near the Robot'), and the same robot position without "
                           "the cells; states at t = -5 ms and t = 0.",
            "choices": {
                "vessel": f"d = {CELLS_D} um (paper)",
                "cells": f"shapes.cell_shape(): volume {V:.2f} um^3, area {A:.2f} um^2 "
                         f"(paper), largest radius {cell.max_radius():.2f} um (ours: 0.4 um "
                         "gap to each wall, the lubricating layer of a cell in a 6 um "
                         f"capillary), length {length:.2f} um; nose (convex front) "
                         "downstream, concave rear upstream; 256 nodes; rigid (paper)",
                "spacing": f"centre spacing {CELL_SPACING:.4f} um = V / (H pi (d/2)^2), the "
                           "3D tube hematocrit H = 25 % of cells of volume 90 um^3 in the "
                           "cylinder of diameter 6 um (paper: 25 % hematocrit)",
                "cell_motion": f"prescribed (vx, vy, omega) = ({CELL_SPEED:g}, 0, 0) (paper: "
                               "cells move at 1000 um/s); the Poiseuille flux (max speed u "
                               "of the undisturbed flow far away) is set so that the two "
                               "cells' total axial force is zero, by linearity: one solve "
                               "with cells moving in still fluid, one with fixed cells in "
                               "flow, combined exactly (cell_flux_solve); their lateral "
                               "force and torque (from the off-axis robot) are not zeroed",
                "robot": f"free circle r = 1 um at (x, y) = ({x_r}, {y_r}) um between the "
                         "cells (cell centres at -/+ spacing/2): y = 0.93 gives the paper's "
                         "+15 % speed error of the robot without cells (scan y = 0.90, 0.93, "
                         "0.96: +16.3, +15.1, +13.9 %); x: with cells the speed error is "
                         "+22, +27, +33, +36, +36.5, +27, -23 % at x = -1, 0, 0.7, 1.0, 1.2, "
                         "1.5, 1.9 um (static estimate with the true omega): largest near "
                         "x = 1.2, which is nearest the paper's +42 % (no x reaches it at "
                         "this height)",
                "no_cells": f"the same robot position, u = {CELLS_U_ALONE:g} um/s (every "
                            "relative error is independent of u by Stokes linearity)",
                "states": "t = -5 ms from backward quasi-static integration of the robot "
                          "and the cells (which move at 1000 um/s; the flux is re-solved "
                          "at every step), t = 0 the chosen configuration"},
            "geometry": {"d": CELLS_D, "cell_spacing": CELL_SPACING, "cell_speed": CELL_SPEED,
                         "hematocrit": HEMATOCRIT, "cell_volume": V, "cell_area": A,
                         "cell_max_radius": cell.max_radius(), "robot": list(CELLS_ROBOT),
                         "u_no_cells": CELLS_U_ALONE,
                         "cell_shape": {"kappa": float(cell.kappa), "lam": float(cell.lam),
                                        "rim": float(cell.rim), "tau": float(cell.tau)},
                         "cell_length": length}}
    return ScenarioPlan("cells", tasks, meta)


# group (d)
GROUP_D = 9.0
GROUP_U = 1000.0
GROUP_ROBOTS = ((1.75, -2.498), (0.0, -0.98), (-2.0, 0.17), (-1.45, 2.42))


def plan_group() -> ScenarioPlan:
    specs = [BodySpec("circle", x, y, 0.0) for x, y in GROUP_ROBOTS]
    tasks = [Task("group", motion_pair_task, ("group", "group", _specs_json(specs), GROUP_D,
                                              GROUP_U))]
    for k, sp in enumerate(specs, start=1):
        tasks.append(Task(f"alone_{k}", motion_pair_task,
                          ("group", f"alone_{k}", _specs_json([sp]), GROUP_D, GROUP_U)))
    rp = [abs(y) / (GROUP_D / 2 - RADIUS) for _, y in GROUP_ROBOTS]
    meta = {"description": "Four free robots close together in a small vessel (paper, "
                           "section 'Vessels With Multiple Robots'), numbered 1-4 from bottom "
                           "to top (body index k - 1 in case 'group'), and each alone at the "
                           "same position (cases 'alone_k'); states at t = -5 ms and t = 0.",
            "choices": {
                "vessel": f"d = {GROUP_D} um, u = {GROUP_U:g} um/s: of the scanned diameters "
                          "(6, 7, 8, 9, 10 um, rp from 0.05 or 0.1 to 0.9) the smallest where "
                          "a robot alone reaches the paper's -40 % speed error (near the "
                          "axis: -39 % at rp 0.05; the lowest at d = 7 is -25 %, at d = 8 "
                          "-11 %, d = 6 is positive) and four robots fit across",
                "robots": "centres (x, y) um = " + ", ".join(f"({x}, {y})" for x, y in
                                                            GROUP_ROBOTS)
                          + " (rp = " + ", ".join(f"{r:.3f}" for r in rp) + "); heights "
                          "from a scan of the robot alone at d = 9 (speed error vs rp: -39 % "
                          "at 0.05, -24 % near 0.28, -1.2 % at 0.70, +3.0 % at 0.75) to land "
                          "near the paper's alone values -0.04, -24, -40, -2.0 %; axial "
                          "offsets give surface gaps of about 0.3 um between neighbours "
                          "(2-3, 3-4, 1-2), and each faster robot is placed ahead of its "
                          "slower neighbour so that the 5 ms backward motion separates "
                          "them",
                "states": "t = -5 ms from backward quasi-static integration of all four "
                          "(group) or of the robot alone, t = 0 the chosen configuration"},
            "geometry": {"d": GROUP_D, "u": GROUP_U, "robots": [list(p) for p in GROUP_ROBOTS],
                         "radius": RADIUS}}
    return ScenarioPlan("group", tuple(tasks), meta)


# locomotion (e)
LOCO_D = 6.0
LOCO_U = 1000.0
LOCO_Y = -1.0
LOCO_ANGLE = 0.5 * math.pi
LOCO_B1 = 100.0
LOCO_SCALES = (0.0, 0.5, 1.0, 2.0)
LOCO_WINDOWS = (5e-3, 20e-3)
LOCO_STEP = 0.5e-3


def _loco_robot(actuation: float = LOCO_B1) -> BodySpec:
    return BodySpec("circle", 0.0, LOCO_Y, LOCO_ANGLE, actuation=actuation)


def plan_locomotion() -> ScenarioPlan:
    robot = _loco_robot()
    tasks = []
    for sc in LOCO_SCALES:
        case = f"static_x{sc:g}"
        tasks.append(Task(case, static_task, ("locomotion", case,
                                              _specs_json([_loco_robot(LOCO_B1 * sc)]),
                                              LOCO_D, LOCO_U)))
    for T in LOCO_WINDOWS:
        ms = f"{T * 1e3:g}ms"
        tasks.append(Task(f"two_step_{ms}", protocol_task,
                          ("locomotion", f"two_step_{ms}", _specs_json([robot]), LOCO_D,
                           LOCO_U, T, [2.0, 0.5], LOCO_STEP)))
        tasks.append(Task(f"switch_off_{ms}", protocol_task,
                          ("locomotion", f"switch_off_{ms}", _specs_json([robot]), LOCO_D,
                           LOCO_U, T, [0.0, 0.0], LOCO_STEP)))
    meta = {"description": "Locomoting robot (paper, section 'Locomotion'): a circle with "
                           "treadmill slip s = B_1 sin(theta - angle) (theta polar angle, "
                           "angle its front; a 2D squirmer swimming toward its front at "
                           "B_1/2 in free space). Cases static_x<k>: the t = 0 geometry at "
                           "k x the intended B_1 (0: passive). two_step_<T>: 2x for T, then "
                           "0.5x for T (the extrapolation protocol), states every 0.5 ms; "
                           "switch_off_<T>: locomotion off for 2T from the same start; every "
                           "actuated trajectory case has a companion <case>_passive with "
                           "the passive solve at each state's geometry (the truth the "
                           "extrapolated or switched-off stresses are compared with).",
            "choices": {
                "vessel": f"d = {LOCO_D} um, u = {LOCO_U:g} um/s (the paper's example "
                          "vessel)",
                "start": f"robot centre (0, {LOCO_Y}) um (rp = "
                         f"{abs(LOCO_Y) / (LOCO_D / 2 - RADIUS):.2f}), front angle "
                         f"{LOCO_ANGLE:.6f} rad (pi/2: swimming across the flow toward "
                         "the axis) at t = 0: midway between axis and wall, so that "
                         "both the passive rotation (clockwise, about 100 rad/s) and the "
                         "swimming move the geometry; with the front first pointing at "
                         "the axis the robot stays clear of the walls over the 40 ms of "
                         "the longest protocol (front angle 0 turned it into the wall)",
                "actuation": f"intended B_1 = {LOCO_B1:g} um/s: free-space swimming speed "
                             f"B_1/2 = {LOCO_B1 / 2:g} um/s (5 % of the flow; tens of um/s "
                             "is typical of propelled micro-robots), slip traction "
                             f"2 mu B_1 / a = {2e-3 * LOCO_B1:.2g} Pa; at the start geometry the "
                             "1x slip changes the pattern by 28 % of its RMS (0.8-3.9 Pa in "
                             "the paper's example), so locomotion visibly changes it",
                "protocol": "the paper's: measure at 2x and 0.5x the intended actuation and "
                            "extrapolate linearly to zero, f_0 = (4 f_0.5 - f_2) / 3; windows "
                            "T = 5 and 20 ms; states every 0.5 ms; the boundary instant T "
                            "is stored in both windows (two states with the same time)",
                "switch_off": "passive for 2T (the same total time as the two windows; its "
                              "first T is one window of the same length)",
                "motion": "quasi-static RK45 integration (rtol 1e-6) of (x, y, angle); the "
                          "slip turns with the robot"},
            "geometry": {"d": LOCO_D, "u": LOCO_U, "start": [0.0, LOCO_Y, LOCO_ANGLE],
                         "b1_intended": LOCO_B1, "scales": list(LOCO_SCALES),
                         "windows_s": list(LOCO_WINDOWS), "step_s": LOCO_STEP,
                         "radius": RADIUS}}
    return ScenarioPlan("locomotion", tuple(tasks), meta)


SCENARIOS: dict = {"ellipse": plan_ellipse, "cells": plan_cells, "group": plan_group,
                   "locomotion": plan_locomotion}
SCENARIOS["curved"] = __import__("flowdata.curved_plan", fromlist=["_"]).plan_curved  # (a)


def plan_scenario(name: str) -> ScenarioPlan:
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(sorted(SCENARIOS))}")
    plan = SCENARIOS[name]()
    if not isinstance(plan, ScenarioPlan):
        raise TypeError(f"SCENARIOS[{name!r}] must return a ScenarioPlan")
    return plan


# --- pipeline -------------------------------------------------------------------------------

def _describe(obj):
    """JSON-able description of a task argument (functions by their qualified name)."""
    if callable(obj):
        return f"{obj.__module__}.{obj.__qualname__}"
    return plain(obj)


def scenario_cache_key(plan: ScenarioPlan) -> str:
    """SHA-256 of the plan's tasks (functions and arguments), its ``key_extra``, the code
    fingerprint of every module the task functions' modules import, and the flowdata,
    numpy and scipy versions (``reprokit.tasks.task_key``). The descriptive meta is not
    part of it (it is taken from the plan when the table is assembled)."""
    settings = {"name": plan.name, "key_extra": plan.key_extra,
                "tasks": [[t.case, _describe(t.func), _describe(list(t.args))]
                          for t in plan.tasks]}
    roots = sorted({t.func.__module__ for t in plan.tasks})
    return task_key(CACHE_FORMAT, settings, roots, {"flowdata": __version__})


def run_task(task: Task) -> dict:
    """One task's JSON-able result {"rows", "info"}: the runner's task function."""
    res = task.func(*task.args)
    return {"rows": plain(res.rows), "info": plain(res.info)}


def _is_result(payload) -> bool:
    return isinstance(payload, dict) and "rows" in payload


def validate_scenario_options(name, workers, out, names: dict | None = None) -> Path:
    """Check every option before anything is written; returns the output folder."""
    nm = {"name": "name", "workers": "workers", "out": "out", **(names or {})}
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ValueError(f"{nm['name']} must be one of {', '.join(sorted(SCENARIOS))}, "
                         f"got {name!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) \
            or not 1 <= workers <= MAX_WORKERS:
        raise ValueError(f"{nm['workers']} must be an integer in [1, {MAX_WORKERS}], "
                         f"got {workers!r}")
    if out is None or not str(out).strip():
        raise ValueError(f"{nm['out']} must be the output directory (nothing is written "
                         f"inside the installed package), got {out!r}")
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{nm['out']} {str(folder)!r} exists and is not a directory")
    target = scenario_path(name, folder)
    check_output_files((target, target.with_suffix(".json")), folder, nm["out"])
    return folder


def compute_scenario(name: str, workers: int = 2, cache: Path | None = None,
                     progress: bool = True) -> tuple[pd.DataFrame, dict]:
    """The scenario's table and sidecar meta (resumable through ``cache`` if given)."""
    return compute_plan(plan_scenario(name), workers, cache, progress)


def compute_plan(plan: ScenarioPlan, workers: int = 2, cache: Path | None = None,
                 progress: bool = True) -> tuple[pd.DataFrame, dict]:
    """Run a plan's tasks (``reprokit.tasks.run_tasks``: ``workers`` processes, one BLAS
    thread each; entries in the folder ``cache`` if given, reused when valid) and assemble
    its table and sidecar meta."""
    name = plan.name
    store = None if cache is None else TaskStore(cache, CACHE_FORMAT, scenario_cache_key(plan),
                                                 "task", "flowdata scenario")
    t0 = time.perf_counter()
    results = run_tasks(run_task, [(k, (t,)) for k, t in enumerate(plan.tasks)], store=store,
                        workers=workers, progress=progress, desc=f"scenario {name}",
                        unit="case", check=_is_result)
    elapsed = time.perf_counter() - t0
    rows = [r for k in range(len(plan.tasks)) for r in results[k]["rows"]]
    df = pd.DataFrame(rows)
    df["fn"] = df["fn"].map(lambda a: np.asarray(a, dtype=np.float64))
    df["ft"] = df["ft"].map(lambda a: np.asarray(a, dtype=np.float64))
    df = df[SCENARIO_COLUMNS + ["fn", "ft"]]
    meta = dict(plan.meta)
    meta.update({
        "generator": "flowdata.scenarios", "package_version": __version__,
        "n_phi_angles": "phi_j = 2 pi j / n_phi, vessel frame, about each body's centre",
        "cell_pattern_note": CELL_PATTERN_NOTE, "mu_pa_s": MU,
        "nodes": {"circle": ROBOT_NODES, "ellipse": ELLIPSE_NODES, "cell": CELL_NODES},
        "ode": {"method": "RK45", "rtol": ODE_RTOL, "atol_um_rad": ODE_ATOL},
        "cases": {plan.tasks[k].case: results[k]["info"] for k in range(len(plan.tasks))},
        "cache_key": scenario_cache_key(plan), "python": platform.python_version(),
        "accuracy": {"max_force_residual": float(df["force_residual"][df["free"]].max())
                     if df["free"].any() else 0.0,
                     "max_torque_residual": float(df["torque_residual"][df["free"]].max())
                     if df["free"].any() else 0.0,
                     "max_spectral_tail": float(df["spectral_tail"].max())},
        "wall_seconds_this_run": elapsed, "workers_this_run": int(workers)})
    # run-dependent numbers (solve seconds) are kept apart from the reproducible content
    meta["case_seconds_this_run"] = {c: info.pop("seconds", None)
                                     for c, info in meta["cases"].items()}
    return df, meta


def generate_scenario(name: str, out: Path | None = None, workers: int = 2,
                      progress: bool = True) -> dict:
    """Compute (or resume) scenario ``name`` and write it to the folder ``out`` (required:
    nothing is written inside the installed package); returns the sidecar's content."""
    folder = validate_scenario_options(name, workers, out)
    folder.mkdir(parents=True, exist_ok=True)
    plan = plan_scenario(name)
    key = scenario_cache_key(plan)
    cache = folder / f".scenario-{name}-{key[:16]}"
    df, meta = compute_plan(plan, workers, cache, progress)
    return write_scenario(df, meta, name, folder)
