"""The design table in long format: one row per (design, variant, group, noise).

The sweep's table (:func:`noisekit.study.sweep.run_sweep`) has one row per (design, variant)
and spells the sample group and the noise-free floor into its column names
(``rp_rms:rp>=0.2``, ``rp_rms_low:rp>=0.2``, ``rp_rms_floor``). :func:`tidy` turns it into
rows a consumer selects instead of parsing names: the design keys and ``variant``, ``group``
("all", "rp>=0.2", "rp>=0.5": the samples at least that far from the axis) and ``noise``
("noisy": the Monte Carlo; "floor": the same estimators on noise-free readings, stored for
every sample only), then one column per metric (:data:`METRICS`) with its 95 % interval
(``<metric>_low``, ``<metric>_high``; NaN where the table has none: the floors, the bound
family). The values are the wide table's, unchanged.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .montecarlo import interval_names
from .sweep import DESIGN_KEYS

__all__ = ["tidy", "METRICS", "GROUPS", "KEYS", "TIDY_SCHEMA_VERSION"]

TIDY_SCHEMA_VERSION = 1
#: Columns that name a row's design and estimator family.
KEYS = ("n", "time", "coverage", "size", "shape", "speed_scale", "rotation", "variant")
#: The design answer's metrics (units as in the wide table: deg, fractions, um, rad/s).
METRICS = ("wall_direction_median_error_deg", "wall_direction_mean_error_deg",
           "wrong_side_fraction", "rp_rms", "diameter_rms", "omega_mean_abs_error",
           "speed_mean_rel_error")
#: Group label -> the wide table's column suffix.
GROUPS = {"all": "", "rp>=0.2": ":rp>=0.2", "rp>=0.5": ":rp>=0.5"}


def tidy(table: pd.DataFrame) -> pd.DataFrame:
    """The long-format design table of a sweep table (module docstring)."""
    if not isinstance(table, pd.DataFrame) or any(k not in table for k in KEYS):
        raise ValueError(f"table must be a sweep table with the columns {list(KEYS)}")
    design = [c for c in DESIGN_KEYS if c in table]
    nan = np.full(len(table), np.nan)
    frames = []
    for group, suffix in GROUPS.items():
        for noise in ("noisy", "floor"):
            if noise == "floor" and suffix:
                continue  # floors are stored for every sample only
            cols = {}
            for m in METRICS:
                name = f"{m}_floor" if noise == "floor" else f"{m}{suffix}"
                cols[m] = table[name].to_numpy(dtype=float) if name in table else nan
                low, high = interval_names(f"{m}{suffix}")
                for end, col in (("low", low), ("high", high)):
                    cols[f"{m}_{end}"] = (table[col].to_numpy(dtype=float)
                                          if noise == "noisy" and col in table else nan)
            frame = table[[*KEYS, *design]].reset_index(drop=True).assign(
                group=group, noise=noise, **cols)
            frames.append(frame)
    return pd.concat(frames, ignore_index=True)
