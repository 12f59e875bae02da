"""The paper's sample recipe (section "samples") and the per-sample computation.

Recipe (uniform draws): u in [200, 1000] um/s with a random sign (flow to +x or -x);
d in [5, 10] um; segment length in [18, 20] um (recorded only: the solver models the
infinite vessel, so the segment and x_c do not change the flow); x_c = segment/2 + U(-2, 2);
|y_c| in [0, d/2 - r - 0.5] (axis to a 0.5 um robot–wall gap) with a random sign, i.e. the
robot is equally likely above or below the axis; psi in [0, 2 pi).

Streams: sample i uses ``numpy.random.default_rng(SeedSequence(seed).spawn(n_total)[i])``,
so every sample depends on (seed, i) only, never on worker count or order.
Motion pairs: state (x_c, y_c, psi) at t = 0 and after ``MOTION_DT`` = 5 ms of quasi-static
motion, d/dt (x_c, y_c, psi) = (v_x, v_y, omega), integrated with scipy's solve_ivp (RK45).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from flowdata.vessels.straight import PRODUCTION, RADIUS, Resolution, SolveError, solve_vessel

__all__ = ["Geometry", "draw_geometry", "sample_streams", "compute_sample", "compute_motion_pair",
           "MOTION_DT", "N_PHI", "MIN_GAP"]

MOTION_DT = 5e-3  # s
N_PHI = 720  # stored angles phi_j = 2 pi j / N_PHI (vessel frame)
MIN_GAP = 0.5  # um


@dataclass(frozen=True)
class Geometry:
    """One drawn geometry (um, um/s, rad)."""

    u: float
    d: float
    segment_length: float
    x_c: float
    y_c: float
    psi: float


def draw_geometry(rng: np.random.Generator, radius: float = RADIUS) -> Geometry:
    """Draw one geometry by the paper's recipe (see module docstring)."""
    u = rng.uniform(200.0, 1000.0) * (1.0 if rng.random() < 0.5 else -1.0)
    d = rng.uniform(5.0, 10.0)
    seg = rng.uniform(18.0, 20.0)
    x_c = 0.5 * seg + rng.uniform(-2.0, 2.0)
    y_c = rng.uniform(0.0, d / 2 - radius - MIN_GAP) * (1.0 if rng.random() < 0.5 else -1.0)
    psi = rng.uniform(0.0, 2.0 * math.pi)
    return Geometry(u=u, d=d, segment_length=seg, x_c=x_c, y_c=y_c, psi=psi)


def sample_streams(seed: int, n_total: int) -> list[np.random.SeedSequence]:
    """Independent child seed sequences, one per sample (SeedSequence.spawn)."""
    return np.random.SeedSequence(seed).spawn(n_total)


def _record(g: Geometry, res: Resolution, t: float = 0.0) -> dict:
    sol = solve_vessel(g.d, g.y_c, g.u, g.x_c, resolution=res)
    phi = 2.0 * np.pi * np.arange(N_PHI) / N_PHI
    fn, ft = sol.traction_at(phi)
    rp = abs(g.y_c) / (g.d / 2 - RADIUS)
    return {
        "u": g.u, "d": g.d, "segment_length": g.segment_length, "x_c": g.x_c, "y_c": g.y_c,
        "psi": g.psi % (2.0 * math.pi), "time": t,
        "vx": sol.vx, "vy": sol.vy, "omega": sol.omega,
        "relative_position": rp, "distance_to_wall": g.d / 2 - abs(g.y_c),
        "force_residual": sol.force_residual, "torque_residual": sol.torque_residual,
        "spectral_tail": sol.spectral_tail, "solve_seconds": sol.seconds,
        "fn": fn, "ft": ft,
    }


def compute_sample(seq: np.random.SeedSequence, res: Resolution = PRODUCTION) -> dict:
    """Draw and solve one geometry; returns the stored record (dict)."""
    return _record(draw_geometry(np.random.default_rng(seq)), res)


def compute_motion_pair(seq: np.random.SeedSequence, res: Resolution = PRODUCTION,
                        dt: float = MOTION_DT) -> tuple[dict, dict]:
    """Draw a geometry, move it quasi-statically for dt seconds; records at t = 0 and t = dt."""
    g0 = draw_geometry(np.random.default_rng(seq))
    cache: dict[float, tuple[float, float, float]] = {}

    def rhs(_t, state):
        x_c, y_c, _psi = state
        key = float(y_c)
        if key not in cache:
            s = solve_vessel(g0.d, y_c, g0.u, x_c, resolution=res)
            cache[key] = (s.vx, s.vy, s.omega)
        return np.array(cache[key])

    out = solve_ivp(rhs, (0.0, dt), [g0.x_c, g0.y_c, g0.psi], method="RK45", rtol=1e-10,
                    atol=1e-12, first_step=dt)
    if not out.success:
        raise SolveError(f"motion integration failed: {out.message}")
    x1, y1, p1 = out.y[:, -1]
    g1 = Geometry(u=g0.u, d=g0.d, segment_length=g0.segment_length, x_c=float(x1),
                  y_c=float(y1), psi=float(p1))
    return _record(g0, res, 0.0), _record(g1, res, dt)
