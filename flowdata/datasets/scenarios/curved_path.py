"""The computing half of scenario (a) (paper, section "Curved Vessels"; the plan and its
texts are ``flowdata.datasets.scenarios.curved``): a free robot carried through the curved
vessel of ``flowdata.vessels.curved``, stored as ``flowdata/data/scenarios/curved.parquet``
by ``flowdata scenario curved``.

Motion. The robot (circle, r = 1 um) starts at (``X0``, ``Y0``) with its front along +x and is
moved quasi-statically: d(x_c, y_c, angle)/dt = (v_x, v_y, omega)(x_c, y_c), the free robot's
motion from ``vessels.curved.solve_curved`` (the circle's solve does not depend on its angle).
Integrated with scipy's adaptive RK45 (``RTOL``, ``ATOL``, at most ``MAX_STEP`` per step) from
t = 0 to ``T_END``; the states are stored every ``DT_STORE`` from the integrator's dense
output. The path is sequential (each RK45 stage needs the solve at the previous stages), so
the plan is made in two parts:

* ``curved_path``: the integration, each right-hand side solved in one spawned worker
  process (one BLAS thread) as a task of ``reprokit.tasks.run_tasks`` and kept as a
  checksummed entry keyed on the exact state,
  ``<cache dir>/.curved-<key16>/rhs_<hash>.json`` (cache dir: the per-user cache,
  ``reprokit.paths.user_cache_dir("flowdata")``, unless given), so a killed run resumes:
  the integrator replays the same states and reads them from the cache. A finished path
  replays in about a second (once per process). Key (``cache_key``): SHA-256 of every
  setting, the versions and the code fingerprint of the modules the solve imports.
* ``curved.plan_curved``: one task per stored state (``curved_state_task``: motion, f_n and f_t at
  720 polar angles by ``scene.pattern``, truth columns by ``CurvedVessel.truth``),
  independent, run, cached and assembled by the scenarios pipeline (spawned single-threaded
  workers, so the table does not depend on the worker count).
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

import numpy as np

from flowdata import __version__
from flowdata.vessels.curved import (
    EMPTY_PRODUCTION,
    PAPER_VESSEL,
    CurvedVessel,
    EmptyResolution,
    solve_curved,
)
from flowdata.vessels.straight import MU, PRODUCTION, RADIUS, Resolution
from reprokit.paths import user_cache_dir
from reprokit.signals import interrupted
from reprokit.tasks import TaskStore, run_tasks, task_key, worker_pool

from .tasks import TaskResult

__all__ = ["curved_path", "curved_state_task", "curved_settings", "cache_key", "X0", "Y0",
           "ANGLE0", "T_END", "DT_STORE", "RTOL", "ATOL", "MAX_STEP", "N_PHI"]

X0, Y0, ANGLE0 = 0.0, -1.5, 0.0  # um, um, rad
T_END = 0.1  # s
DT_STORE = 5e-4  # s
RTOL = 1e-6
ATOL = 1e-6  # um (positions) and rad (angle)
MAX_STEP = 5e-3  # s
N_PHI = 720
CACHE_FORMAT = "flowdata-curved-v2"
#: The module of a right-hand side's task: the key holds the code of every module it imports.
COMPUTE_ROOTS = ("flowdata.datasets.scenarios.curved_path",)
_PHI = 2.0 * np.pi * np.arange(N_PHI) / N_PHI


def curved_settings(vessel, resolution, empty_resolution, t_end, dt_store) -> dict:
    return {"vessel": asdict(vessel), "resolution": asdict(resolution),
            "empty_resolution": asdict(empty_resolution), "x0": X0, "y0": Y0,
            "angle0": ANGLE0, "t_end": float(t_end), "dt_store": float(dt_store),
            "rtol": RTOL, "atol": ATOL, "max_step": MAX_STEP, "method": "RK45",
            "n_phi": N_PHI, "radius": RADIUS, "mu": MU}


def cache_key(vessel=PAPER_VESSEL, resolution=PRODUCTION, empty_resolution=EMPTY_PRODUCTION,
              t_end=T_END, dt_store=DT_STORE) -> str:
    """SHA-256 of every setting that changes the output, the versions and the code of every
    module the solve imports (``reprokit.tasks.task_key``)."""
    s = curved_settings(vessel, resolution, empty_resolution, t_end, dt_store)
    return task_key(CACHE_FORMAT, s, COMPUTE_ROOTS, {"flowdata": __version__})


def _state_id(x: float, y: float) -> str:
    return hashlib.sha256(f"{x!r},{y!r}".encode()).hexdigest()[:12]


def rhs_task(x: float, y: float, vessel, resolution, empty_resolution) -> dict:
    """The motion {x, y, vx, vy, omega} (um, um/s, rad/s) of the free robot at one state."""
    s = solve_curved(x, y, vessel, resolution=resolution, empty_resolution=empty_resolution)
    return {"x": x, "y": y, "vx": s.vx, "vy": s.vy, "omega": s.omega}


@lru_cache(maxsize=4)
def curved_path(vessel: CurvedVessel = PAPER_VESSEL, resolution: Resolution = PRODUCTION,
                empty_resolution: EmptyResolution = EMPTY_PRODUCTION, t_end: float = T_END,
                dt_store: float = DT_STORE, cache_dir: str | None = None) -> tuple:
    """((k, t, x, y, angle), ...) at the stored times t_k = k ``dt_store`` (s, um, um, rad),
    and the integrator's statistics; right-hand sides cached in ``cache_dir`` (default: the
    per-user cache, ``reprokit.paths.user_cache_dir("flowdata")``)."""
    from scipy.integrate import RK45

    key = cache_key(vessel, resolution, empty_resolution, t_end, dt_store)
    folder = user_cache_dir("flowdata") if cache_dir is None else Path(cache_dir)
    store = TaskStore(folder / f".curved-{key[:16]}", CACHE_FORMAT, key, "rhs",
                      "flowdata scenario curved").open()
    times = np.round(np.arange(0.0, t_end + 0.5 * dt_store, dt_store), 12)
    stats = {"steps": 0}

    def fun(t, state):
        x, y = float(state[0]), float(state[1])
        sid = _state_id(x, y)
        rec = run_tasks(rhs_task, [(sid, (x, y, vessel, resolution, empty_resolution))],
                        store=store, pool=pool,
                        check=lambda r: r.get("x") == x and r.get("y") == y)[sid]
        return np.array([rec["vx"], rec["vy"], rec["omega"]])

    states = [(0, float(times[0]), X0, Y0, ANGLE0)]
    ode = None
    try:
        with worker_pool(1) as pool:  # one spawned worker, started at its first solve
            ode = RK45(fun, 0.0, np.array([X0, Y0, ANGLE0]), t_bound=t_end, rtol=RTOL,
                       atol=ATOL, max_step=MAX_STEP)
            nxt = 1
            while ode.status == "running":
                ode.step()
                if ode.status == "failed":
                    raise RuntimeError(f"RK45 failed at t = {ode.t} s")
                stats["steps"] += 1
                dense = ode.dense_output()
                while nxt < len(times) and times[nxt] <= ode.t + 1e-15:
                    x, y, a = (float(v) for v in dense(times[nxt]))
                    states.append((nxt, float(times[nxt]), x, y, a))
                    nxt += 1
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the solved states are kept
        kept = len(list(store.folder.glob("rhs_*.json")))
        reached = 0.0 if ode is None else float(ode.t)
        raise interrupted(exc, f"curved path at t = {reached:.4g} s of "
                               f"{t_end:g} s, {kept} right-hand sides kept in "
                               f"{store.folder}", resumable=True) from None
    stats["t_final"] = float(ode.t)
    return tuple(states), stats


def curved_state_task(k: int, t: float, x: float, y: float, angle: float, setup: dict):
    """TaskResult with the row of stored state k at time t (s): the robot at (x, y) (um) with
    front ``angle`` (rad), solved afresh (motion, f_n and f_t at ``N_PHI`` polar angles, truth
    columns); ``setup``: the vessel and the resolutions as dicts (``asdict``)."""
    vessel = CurvedVessel(**setup["vessel"])
    resolution = Resolution(**setup["resolution"])
    empty_resolution = EmptyResolution(**setup["empty_resolution"])
    s = solve_curved(x, y, vessel, resolution=resolution, empty_resolution=empty_resolution)
    fn, ft = s.pattern(_PHI)
    truth = vessel.truth((x, y), RADIUS)
    row = {"scenario": "curved", "case": "robot", "state": int(k), "time": t, "body": 0,
           "role": "robot", "shape": "circle", "free": True, "x_c": x, "y_c": y,
           "angle": angle, "vx": s.vx, "vy": s.vy, "omega": s.omega, "actuation": 0.0,
           "u": float(vessel.u), "d": float(vessel.d),
           "wall_direction": truth["wall_direction"], "wall_distance": truth["wall_distance"],
           "local_diameter": truth["local_diameter"],
           "contact_radius": truth["contact_radius"], "force_residual": s.force_residual,
           "torque_residual": s.torque_residual, "spectral_tail": s.spectral_tail,
           "fn": fn, "ft": ft}
    return TaskResult(rows=[row], info={})
