"""The scenario pipeline behind ``flowdata scenario NAME`` (``generate_scenario``).

The tasks of a scenario's plan (``registry.plan_scenario``) run through
``reprokit.tasks.run_tasks``: each finished task is a checksummed entry
``<out>/.scenario-<name>-<key16>/task_<k>.json``, keyed (``scenario_cache_key``) on the
plan's tasks (functions and arguments), the code fingerprint of every module the task
functions import (the plans' modules, whose texts go into the sidecar, are not among them)
and the versions, so an interrupted run resumes and a damaged entry is recomputed with a
warning. Every task computes in a spawned worker with one BLAS thread (tqdm progress bar);
the table is assembled in task order, so the output is identical for any number of workers
and after any resume, and is written by ``store.write_scenario``.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from flowdata import __version__
from flowdata.datasets.store import check_output_files, check_stored_target, run_cache, stored_path
from reprokit.tasks import TaskStore, plain, run_tasks, task_key

from .registry import SCENARIOS, plan_scenario
from .store import SCENARIO_COLUMNS, scenario_path, write_scenario
from .tasks import ScenarioPlan, Task, numerics

__all__ = ["generate_scenario", "compute_scenario", "compute_plan", "scenario_cache_key",
           "validate_scenario_options", "run_task", "CACHE_FORMAT", "MAX_WORKERS"]

CACHE_FORMAT = "flowdata-scenario-task-v2"
MAX_WORKERS = 64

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


def validate_scenario_options(name, workers, out, names: dict | None = None, *,
                              replace_stored: bool = False) -> Path:
    """Check every option before anything is written; returns the output folder. A folder
    inside the installed package is refused unless ``replace_stored``, and with it the
    folder must be the package's stored scenarios, ``flowdata/data/scenarios``."""
    nm = {"name": "name", "workers": "workers", "out": "out",
          "replace_stored": "replace_stored", **(names or {})}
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
    check_stored_target(folder, stored_path("scenarios"), replace_stored, option=nm["out"],
                        flag=nm["replace_stored"], what="the folder of the stored scenarios")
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
        "generator": "flowdata.scenarios",  # the format's name, not a module path
        "package_version": __version__,
        "n_phi_angles": "phi_j = 2 pi j / n_phi, vessel frame, about each body's centre",
        **numerics(),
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
                      progress: bool = True, *, replace_stored: bool = False) -> dict:
    """Compute (or resume) scenario ``name`` and write it to the folder ``out`` (required:
    nothing is written inside the installed package; its stored scenarios,
    ``flowdata/data/scenarios``, only with ``replace_stored=True``); returns the sidecar's
    content."""
    folder = validate_scenario_options(name, workers, out, replace_stored=replace_stored)
    folder.mkdir(parents=True, exist_ok=True)
    plan = plan_scenario(name)
    key = scenario_cache_key(plan)
    cache = run_cache(folder, f".scenario-{name}-{key[:16]}")
    df, meta = compute_plan(plan, workers, cache, progress)
    return write_scenario(df, meta, name, folder, replace_stored=replace_stored)
