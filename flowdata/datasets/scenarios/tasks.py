"""What the straight-vessel scenarios compute: bodies, solved scenes, rows of the stored
table, trajectories, and the task functions of the plans (``motion_pair_task``,
``static_task``, ``protocol_task``). A plan (``ellipse``, ``cells``, ``group``,
``locomotion``; ``curved``) is a ``ScenarioPlan``: tasks, each a picklable module-level
function with JSON-able arguments returning a ``TaskResult`` (rows of the stored table,
``flowdata.datasets.scenarios.store``, and a JSON-able ``info`` dict for the sidecar's
``cases``), and the sidecar ``meta`` (``description``, ``choices``: every geometry choice
with its reason). This module is the code a stored row depends on: the scenario cache key
fingerprints it and what it imports, never the plans' texts.

Common conventions (all scenarios but "curved"): straight vessel of diameter d (walls
y = +-d/2), Poiseuille flow of maximum speed u (um/s) to +x, viscosity 1e-3 Pa s
(``flowdata.vessels.scene``). Robots are circles of radius 1 um (128 nodes, the stored set's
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
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from flowdata.bie.geometry import circle_body
from flowdata.bie.quadrature import trig_interpolate
from flowdata.bie.shapes import cell_shape, contact_distance, ellipse_body
from flowdata.bie.solver import balance_residuals
from flowdata.datasets.sampling import MOTION_DT, N_PHI
from flowdata.vessels.scene import StraightVessel, pattern, solve_scene
from flowdata.vessels.straight import MU, RADIUS, SolveError, spectral_tail

__all__ = ["ScenarioPlan", "Task", "TaskResult", "specs_to_json", "red_cell", "numerics",
           "BodySpec", "solve_specs", "rows_for", "trajectory",
           "motion_pair_task", "static_task", "protocol_task", "ROBOT_NODES",
           "ELLIPSE_NODES", "CELL_NODES",
           "CELL_PATTERN_NOTE", "cell_flux_solve"]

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


def numerics() -> dict:
    """The numerical settings every scenario task runs with, as its sidecar records them:
    the cell rows' angle note, the viscosity (Pa s), the boundary nodes per body shape and the
    path integrator's tolerances (um and rad)."""
    return {"cell_pattern_note": CELL_PATTERN_NOTE, "mu_pa_s": MU,
            "nodes": {"circle": ROBOT_NODES, "ellipse": ELLIPSE_NODES, "cell": CELL_NODES},
            "ode": {"method": "RK45", "rtol": ODE_RTOL, "atol_um_rad": ODE_ATOL}}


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
            return red_cell().body(c, self.angle, CELL_NODES, free=self.free,
                                velocity=self.velocity)
        raise ValueError(f"unknown shape {self.shape!r}")

    def to_dict(self) -> dict:
        return {"shape": self.shape, "x": self.x, "y": self.y, "angle": self.angle,
                "role": self.role, "free": self.free, "velocity": list(self.velocity),
                "actuation": self.actuation, "size": list(self.size)}


@lru_cache(maxsize=1)
def red_cell():
    """The red-cell cross-section of every cell body (``shapes.cell_shape()``), built once."""
    return cell_shape()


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


def specs_to_json(specs) -> list:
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
