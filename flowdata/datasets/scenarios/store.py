"""Stored scenarios of the paper's section "Generalizations": one parquet table and one JSON
sidecar per scenario in ``flowdata/data/scenarios/`` (``SCENARIO_DIR``), written atomically
with a SHA-256 checksum and validated on load, like the sample set (``store.py``; both
through :mod:`reprokit.tables`).

Schema (one row per body per solved state, ``SCENARIO_SCHEMA_VERSION`` = 1):

=====================  ========================================================================
scenario               str; the scenario's name ("curved", "ellipse", "cells", "group",
                       "locomotion")
case                   str; a configuration within it (e.g. "ellipse_90", "circle", "alone_3")
state                  int; 0, 1, ... in time order within the case
time                   s; the state's time (e.g. -0.005 and 0 for a 5 ms motion pair)
body                   int; the body's index within the case's solve
role                   "robot" | "cell"
shape                  "circle" | "ellipse" | "cell"
free                   bool; force- and torque-free (else prescribed motion)
x_c, y_c, angle        body centre (um) and the direction of its front (rad, vessel frame)
vx, vy, omega          body velocity (um/s) and angular velocity (rad/s, counterclockwise > 0)
actuation              slip amplitude B_1 (um/s) of s = B_1 sin(theta - angle) (0: passive)
u, d                   signed max Poiseuille speed at the inlet (um/s), nominal diameter (um)
wall_direction         rad, vessel frame: from the body's centre to the nearest wall point
wall_distance          um: centre to the nearest wall point
local_diameter         um: chord through the centre along wall_direction, wall to wall
contact_radius         um: centre to the body's surface along wall_direction
force_residual, ...    solver force/torque residuals and spectral tail (accuracy proxies)
fn, ft                 list<float64> of length n_phi: f_n, f_t (Pa) at the polar angles
                       phi_j = 2 pi j / n_phi about the centre, vessel frame
                       (``flowdata.vessels.scene.pattern``; mean normal stress removed)
=====================  ========================================================================

Sidecar: ``schema_version``, ``scenario``, ``sha256``, ``n_rows``, ``n_phi``, ``bytes``,
``file``, ``description`` and ``choices`` (every geometry choice, with the reason), plus
whatever the scenario adds (for the curved vessel: the wall polylines), and ``meta_sha256``,
the SHA-256 of all these fields (:mod:`reprokit.tables`).

A scenario is read under its own name only: ``read_scenario(name)`` refuses a sidecar whose
``scenario`` is another one (say the cells files copied over ``ellipse.parquet``), and a
table whose ``scenario`` column names another. Nothing is written into the package's
``SCENARIO_DIR`` unless asked (``replace_stored=True``, ``flowdata scenario NAME --out
flowdata/data/scenarios --replace-stored``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from flowdata.datasets.store import DATA_DIR, stored_path, write_table
from reprokit import tables
from reprokit.files import path_argument

__all__ = ["SCENARIO_SCHEMA_VERSION", "SCENARIO_DIR", "SCENARIO_COLUMNS", "ScenarioError",
           "write_scenario", "read_scenario", "scenario_path"]

SCENARIO_SCHEMA_VERSION = 1
SCENARIO_DIR = DATA_DIR / "scenarios"
SCENARIO_COLUMNS = ["scenario", "case", "state", "time", "body", "role", "shape", "free",
                    "x_c", "y_c", "angle", "vx", "vy", "omega", "actuation", "u", "d",
                    "wall_direction", "wall_distance", "local_diameter", "contact_radius",
                    "force_residual", "torque_residual", "spectral_tail"]


class ScenarioError(ValueError):
    """A stored scenario is missing, truncated, altered or of the wrong version."""


def scenario_path(name: str, folder: Path | None = None) -> Path:
    """The parquet path of scenario ``name`` (letters, digits, '_' and '-')."""
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ValueError(f"scenario name must be letters, digits, '_' or '-', got {name!r}")
    return path_argument(folder, "folder", SCENARIO_DIR) / f"{name}.parquet"


def write_scenario(df: pd.DataFrame, meta: dict, name: str, folder: Path | None = None, *,
                   replace_stored: bool = False) -> dict:
    """Validate the table's columns, then write table and sidecar atomically into ``folder``
    (required: the package's ``SCENARIO_DIR``, or ``folder=None`` for it, only with
    ``replace_stored=True``); returns the sidecar's content."""
    if folder is None and replace_stored is not True:
        raise ValueError("folder must be the output folder of the scenario (None, the "
                         "package's stored scenarios, is written only with "
                         "replace_stored=True)")
    folder = stored_path("scenarios") if folder is None else folder
    missing = [c for c in SCENARIO_COLUMNS + ["fn", "ft"] if c not in df.columns]
    if missing:
        raise ValueError(f"scenario table lacks columns {missing}")
    n_phi = {len(v) for v in df["fn"]} | {len(v) for v in df["ft"]}
    if len(n_phi) != 1:
        raise ValueError(f"stress arrays of unequal lengths {sorted(n_phi)}")
    return write_table(df, {**meta, "scenario": name, "n_phi": int(n_phi.pop())},
                       scenario_path(name, folder), SCENARIO_SCHEMA_VERSION, allow_nan=False,
                       replace_stored=replace_stored)


def read_scenario(name: str, folder: Path | None = None,
                  verify: bool = True) -> tuple[pd.DataFrame, dict]:
    """Read and validate scenario ``name``: sidecar present, of this schema version and of
    this scenario (``scenario`` = ``name``), checksums of the data and of the sidecar's
    fields, row count, columns, the table's ``scenario`` column and stress-array lengths.
    Raises ScenarioError."""
    path = scenario_path(name, folder)
    if not path.exists() and path.parent.is_dir():
        known = sorted(p.stem for p in path.parent.glob("*.parquet"))
        raise ScenarioError(f"scenario {name!r} is not stored in {path.parent} (stored there: "
                            f"{', '.join(known) or 'none'}); `flowdata scenario --help` lists "
                            "the scenarios it computes")
    stored = tables.load_table(path, tables.DATASET, SCENARIO_SCHEMA_VERSION, ScenarioError,
                               columns=SCENARIO_COLUMNS + ["fn", "ft"], verify=verify,
                               require={"scenario": name}, what="scenario file",
                               hint=f"; run `flowdata scenario {name}`")
    df, meta = stored.table, stored.meta
    others = sorted(set(df["scenario"].astype(str)) - {name})
    if others:
        raise ScenarioError(f"{path}: rows of scenario {others[0]!r} in the table of "
                            f"scenario {name!r}")
    lens = np.concatenate([df["fn"].map(len).to_numpy(), df["ft"].map(len).to_numpy()])
    if not np.all(lens == meta.get("n_phi")):
        raise ScenarioError(f"{path}: stress arrays do not all have n_phi = {meta.get('n_phi')}")
    return df, meta
