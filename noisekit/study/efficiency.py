"""How close the efficient estimators come to the information bound, geometry by geometry.

For one design and averaging time, robot frozen: the Monte Carlo of the efficient estimators
(:mod:`noisekit.study.montecarlo`) beside the bounds of the same readings
(:mod:`noisekit.study.information`). Per geometry: the RMS direction error over the noise
realizations, leaving out wrong-side estimates (> 90 deg off), divided by the Cramer-Rao
bound; the rp and diameter RMS divided by their local bounds. Over the set: the wrong-side
fraction against the ideal detector's, and the rp and diameter RMS against the Van Trees
bound. The issue's goals are stated where the ratios are used (report page).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..estimation.bounds import recipe_prior_information
from ..sensor.design import SensorDesign
from .flow import FlowSet
from .information import bound_summary, bounds_per_geometry
from .montecarlo import monte_carlo
from .sensor_array import SensorArray
from .tracking import rms_right_side

__all__ = ["efficiency_study"]


def efficiency_study(flow: FlowSet, design: SensorDesign, times, *, realizations: int = 30,
                     seed: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(summary, per-geometry frame) over ``times`` (s) for the frozen robot."""
    summary, per_geometry = [], []
    samples = flow.split("test")
    for t in times:
        array = SensorArray(design, float(t), rotation=False)
        mc = monte_carlo(flow, array, realizations=realizations, seed=seed,
                         variants=("efficient",))
        e = mc.estimates
        bounds = bounds_per_geometry(flow, array, samples)
        wall = e["wall_direction_error_deg"].to_numpy().reshape(len(samples), realizations)
        wrong = wall > 90.0
        rp_err = e["rp_error"].to_numpy().reshape(len(samples), realizations)
        d_err = e["diameter_error"].to_numpy().reshape(len(samples), realizations)
        g = pd.DataFrame({
            "time": float(t), "sample_id": samples["sample_id"].to_numpy(),
            "relative_position_true": samples["relative_position"].to_numpy(),
            "crb_direction_deg": bounds["crb_direction_deg"].to_numpy(),
            "direction_ratio": rms_right_side(wall, wrong)
            / bounds["crb_direction_deg"].to_numpy(),
            "wrong_side": wrong.mean(axis=1),
            "ideal_wrong_side": bounds["wrong_side_union"].to_numpy(),
            "crb_rp": bounds["crb_rp"].to_numpy(),
            "rp_ratio": np.sqrt(np.mean(rp_err**2, axis=1)) / bounds["crb_rp"].to_numpy(),
            "crb_diameter_um": bounds["crb_diameter_um"].to_numpy(),
            "diameter_ratio": np.sqrt(np.mean(d_err**2, axis=1))
            / bounds["crb_diameter_um"].to_numpy(),
        })
        per_geometry.append(g)
        tight = g[g["crb_direction_deg"] < 3.0]
        b = bound_summary(bounds, samples)
        # the expected per-geometry Bayesian information inverse, E[(J + J_P)^-1]: not a
        # bound, but the Van Trees bound's comparator when the information varies over
        # orders of magnitude between geometries (Van Trees inverts the average instead)
        j = np.stack(bounds["J"].to_numpy()) + recipe_prior_information()
        local = np.linalg.inv(j)
        expected = np.sqrt(np.mean(local[:, [1, 2], [1, 2]], axis=0))
        rp_tight, d_tight = g[g["crb_rp"] < 0.05], g[g["crb_diameter_um"] < 0.5]
        summary.append({
            "time": float(t),
            "geometries_direction_bound_below_3deg": len(tight),
            "direction_ratio_median": float(tight["direction_ratio"].median()),
            "direction_ratio_max": float(tight["direction_ratio"].max()),
            "direction_ratio_fraction_within_1.3": float((tight["direction_ratio"]
                                                          <= 1.3).mean()),
            "wrong_side_fraction": float(wrong.mean()),
            "ideal_wrong_side_fraction": float(g["ideal_wrong_side"].mean()),
            "wrong_side_ratio": float(wrong.mean() / g["ideal_wrong_side"].mean()),
            "geometries_rp_bound_below_0.05": len(rp_tight),
            "rp_ratio_median_there": float(rp_tight["rp_ratio"].median())
            if len(rp_tight) else float("nan"),
            "geometries_diameter_bound_below_0.5um": len(d_tight),
            "diameter_ratio_median_there": float(d_tight["diameter_ratio"].median())
            if len(d_tight) else float("nan"),
            "rp_rms": float(np.sqrt(np.mean(rp_err**2))),
            "rp_van_trees": b["rp_rms_van_trees"],
            "rp_ratio_to_van_trees": float(np.sqrt(np.mean(rp_err**2)) / b["rp_rms_van_trees"]),
            "rp_expected_bayesian_crb": float(expected[0]),
            # a calibrated posterior's RMS error equals its RMS spread: then it is the
            # minimum-mean-square-error estimator under its prior, which none can beat
            "rp_posterior_sd_rms": float(np.sqrt(np.mean(e["relative_position_sd"] ** 2))),
            "diameter_posterior_sd_rms": float(np.sqrt(np.mean(e["diameter_sd"] ** 2))),
            "diameter_expected_bayesian_crb": float(expected[1]),
            "diameter_rms": float(np.sqrt(np.mean(d_err**2))),
            "diameter_van_trees": b["diameter_rms_van_trees"],
            "diameter_ratio_to_van_trees": float(np.sqrt(np.mean(d_err**2))
                                                 / b["diameter_rms_van_trees"]),
        })
    return pd.DataFrame(summary), pd.concat(per_geometry, ignore_index=True)
