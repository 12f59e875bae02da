"""Scenario (a), "curved", as a plan of ``flowdata.scenarios`` (``flowdata scenario curved``).

The robot's path is sequential (each RK45 stage needs the solve at the previous stages), so
the plan is made in two parts:

* ``curved_path``: the quasi-static RK45 integration of ``flowdata.curved`` (same settings,
  same right-hand-side cache ``<scenario dir>/.curved-<key16>/rhs_*.json`` keyed by
  ``curved.cache_key``), its solves in one spawned single-threaded worker; it returns the
  states at the stored times, bit-identical to those of ``curved.curved_scenario``. A
  finished path replays from the cache in about a second (once per process).
* ``plan_curved``: one task per stored state (``curved_state_task``: solve, patterns at 720
  polar angles, truth columns), independent, run by the scenarios pipeline in parallel; a
  state already in the ``curved`` cache (``state_<k>.json``) is read from it.

So ``flowdata scenario curved`` and ``curved.generate_curved`` produce the same rows.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import curved as cv
from .channel import EMPTY_PRODUCTION, PAPER_VESSEL
from .scenario_store import SCENARIO_DIR
from .vessel import PRODUCTION

__all__ = ["curved_path", "plan_curved", "curved_state_task"]


def _cache() -> tuple[Path, str]:
    key = cv.cache_key()
    return SCENARIO_DIR / f".curved-{key[:16]}", key


@lru_cache(maxsize=1)
def curved_path() -> tuple:
    """((k, t, x, y, angle), ...) at the stored times, and the integrator's statistics."""
    from scipy.integrate import RK45

    cache, key = _cache()
    cache.mkdir(parents=True, exist_ok=True)
    times = np.round(np.arange(0.0, cv.T_END + 0.5 * cv.DT_STORE, cv.DT_STORE), 12)
    pool = None
    saved = {v: os.environ.get(v) for v in cv._THREAD_VARS}
    stats = {"steps": 0}

    def fun(t, state):
        nonlocal pool
        x, y = float(state[0]), float(state[1])
        sid = cv._state_id(x, y)
        rec = cv._read(cache / f"rhs_{sid:012x}.json", key, sid, x, y)
        if rec is None:
            if pool is None:
                for v in cv._THREAD_VARS:
                    os.environ[v] = "1"
                pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"))
            rec = pool.submit(cv._rhs_task, (x, y, PAPER_VESSEL, PRODUCTION, EMPTY_PRODUCTION,
                                             str(cache), key)).result()
        return np.array([rec["vx"], rec["vy"], rec["omega"]])

    states = [(0, float(times[0]), cv.X0, cv.Y0, cv.ANGLE0)]
    try:
        ode = RK45(fun, 0.0, np.array([cv.X0, cv.Y0, cv.ANGLE0]), t_bound=cv.T_END,
                   rtol=cv.RTOL, atol=cv.ATOL, max_step=cv.MAX_STEP)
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
        stats["t_final"] = float(ode.t)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val
    return tuple(states), stats


def curved_state_task(k: int, t: float, x: float, y: float, angle: float):
    """TaskResult with the row of stored state k (from the ``curved`` cache if present)."""
    from .scenarios import TaskResult

    cache, key = _cache()
    rec = cv._read(cache / f"state_{k:04d}.json", key, k, x, y)
    if rec is None:
        cache.mkdir(parents=True, exist_ok=True)
        rec = cv._state_task((k, t, x, y, angle, PAPER_VESSEL, PRODUCTION, EMPTY_PRODUCTION,
                              str(cache), key))
    row = cv._table({k: rec}, PAPER_VESSEL).iloc[0].to_dict()
    row["fn"] = np.asarray(rec["fn"], dtype=float)
    row["ft"] = np.asarray(rec["ft"], dtype=float)
    row.pop("gap", None)
    return TaskResult(rows=[row], info={})


def plan_curved():
    """The ``flowdata.scenarios`` plan of scenario (a)."""
    from .scenarios import ScenarioPlan, Task

    states, stats = curved_path()
    tasks = tuple(Task("robot", curved_state_task, s) for s in states)
    vessel = PAPER_VESSEL
    walls = vessel.polylines(1500)
    meta = {"description": cv.DESCRIPTION,
            "choices": cv.CHOICES,
            "settings": cv._settings(vessel, PRODUCTION, EMPTY_PRODUCTION, cv.T_END,
                                     cv.DT_STORE),
            "integrator": {"method": "RK45", "rtol": cv.RTOL, "atol": cv.ATOL,
                           "max_step": cv.MAX_STEP, "steps": stats["steps"],
                           "t_final": stats["t_final"]},
            "walls": {k: np.round(v, 10).tolist() for k, v in walls.items()},
            "caps": {"inlet": [[vessel.x_in, -0.5 * vessel.d], [vessel.x_in, 0.5 * vessel.d]],
                     "outlet": [(vessel.outlet_center - 0.5 * vessel.d
                                 * vessel.outlet_normal).tolist(),
                                (vessel.outlet_center + 0.5 * vessel.d
                                 * vessel.outlet_normal).tolist()]}}
    # the rows depend on flowdata.channel and flowdata.curved too: their settings and sources
    # are in curved.cache_key
    return ScenarioPlan("curved", tasks, meta, key_extra=cv.cache_key())
