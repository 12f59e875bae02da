"""True geometry of stored samples and the error metrics of the paper's evaluation.

Truth (DESIGN.md conventions): the nearest wall is at phi = +pi/2 for y_c > 0, -pi/2 for
y_c < 0; the robot moves along phi = 0 (v_x > 0) or pi (v_x < 0), since v_y = 0 in a
straight vessel; theta = phi - psi. Relative-position groups are the paper's: rp < 0.2,
0.2 <= rp < 0.5, rp >= 0.5 (41, 81 and 78 of the paper's test samples).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .paper.orientation import angle_error
from .paper.speed import speed_ratio

__all__ = ["GROUPS", "rp_group", "truth", "errors", "rms", "summary", "error_columns", "nan_mean",
           "nan_median"]

GROUPS = ("rp<0.2", "0.2<=rp<0.5", "rp>=0.5")


def rp_group(rp) -> np.ndarray:
    """The paper's relative-position group label of each rp."""
    rp = np.asarray(rp, dtype=float)
    return np.where(rp < 0.2, GROUPS[0], np.where(rp < 0.5, GROUPS[1], GROUPS[2]))


def truth(samples: pd.DataFrame, radius: float = 1.0) -> pd.DataFrame:
    """True values, in the estimator's units, of stored samples (flowdata columns)."""
    psi = samples["psi"].to_numpy()
    y_c = samples["y_c"].to_numpy()
    vx = samples["vx"].to_numpy()
    omega = samples["omega"].to_numpy()
    rp = samples["relative_position"].to_numpy()
    return pd.DataFrame(
        {
            "sample_id": samples["sample_id"].to_numpy(),
            "theta_wall_true": np.mod(np.where(y_c > 0, 0.5, -0.5) * np.pi - psi, 2 * np.pi),
            "theta_motion_true": np.mod(np.where(vx > 0, 0.0, np.pi) - psi, 2 * np.pi),
            "relative_position_true": rp,
            "group": rp_group(rp),
            "diameter_true": samples["d"].to_numpy(),
            "distance_to_wall_true": samples["distance_to_wall"].to_numpy(),
            "omega_true": omega,
            "speed_true": np.hypot(vx, samples["vy"].to_numpy()),
            "speed_ratio_true": speed_ratio(np.hypot(vx, samples["vy"].to_numpy()), omega,
                                            radius),
        }
    )


def errors(estimates: pd.DataFrame) -> pd.DataFrame:
    """Add error columns to a frame holding both the estimates and ``truth`` columns.

    Angles in degrees (absolute, wrapped), lengths in um, omega in rad/s, relative errors as
    fractions.
    """
    e = estimates.copy()
    e["wall_direction_error_deg"] = np.degrees(
        np.abs(angle_error(e["theta_wall"], e["theta_wall_true"])))
    e["motion_direction_error_deg"] = np.degrees(
        np.abs(angle_error(e["theta_motion"], e["theta_motion_true"])))
    e["motion_direction_correct"] = e["motion_direction_error_deg"] < 90.0
    e["rp_error"] = e["relative_position"] - e["relative_position_true"]
    e["diameter_error"] = e["diameter"] - e["diameter_true"]
    e["distance_error"] = e["distance_to_wall"] - e["distance_to_wall_true"]
    if "omega" in e:
        e["omega_error"] = e["omega"] - e["omega_true"]
        e["speed_ratio_rel_error"] = np.abs(e["speed_ratio"] / e["speed_ratio_true"] - 1.0)
        e["speed_rel_error"] = np.abs(e["speed"] / e["speed_true"] - 1.0)
    return e


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def error_columns(e) -> dict[str, np.ndarray]:
    """The columns of an error frame (or a dict of arrays) as numpy arrays (the labels
    ``group`` and ``variant`` left out; ``sample_id`` kept: the intervals' clusters)."""
    if isinstance(e, dict):
        return e
    return {c: e[c].to_numpy() for c in e.columns if c not in ("group", "variant")}


def nan_mean(x: np.ndarray) -> float:
    """pandas' Series.mean: the mean of the non-NaN values (NaN when there are none)."""
    x = np.asarray(x, dtype=float)
    if x.size and not np.isnan(x).any():
        return float(np.mean(x))
    with np.errstate(invalid="ignore", divide="ignore"):
        keep = x[~np.isnan(x)]
        return float(np.mean(keep)) if keep.size else float("nan")


def nan_median(x: np.ndarray) -> float:
    """The median of the non-NaN values (NaN when there are none)."""
    x = np.asarray(x, dtype=float)
    keep = x[~np.isnan(x)]
    return float(np.median(keep)) if keep.size else float("nan")


def group_masks(rp_true: np.ndarray) -> dict[str, np.ndarray]:
    """The paper's relative-position groups (:func:`rp_group`) as boolean masks."""
    return {GROUPS[0]: rp_true < 0.2, GROUPS[1]: (rp_true >= 0.2) & (rp_true < 0.5),
            GROUPS[2]: rp_true >= 0.5}


def summary(e) -> dict:
    """The paper's metrics of one error frame (see ``errors``; or a dict of its columns as
    arrays), stable keys."""
    c = error_columns(e)
    groups = group_masks(np.asarray(c["relative_position_true"], dtype=float))
    rp_true = c["relative_position_true"]

    def by_group(column, stat):
        return {g: stat(c[column][m]) for g, m in groups.items()}

    out = {
        "n_samples": int(len(rp_true)),
        "group_counts": {g: int(m.sum()) for g, m in groups.items()},
        "wall_direction_mean_error_deg": nan_mean(c["wall_direction_error_deg"]),
        "wall_direction_mean_error_deg_by_group": by_group("wall_direction_error_deg", nan_mean),
        "motion_direction_mean_error_deg": nan_mean(c["motion_direction_error_deg"]),
        "motion_direction_correct_fraction": nan_mean(c["motion_direction_correct"]),
        "rp_rms": rms(c["rp_error"]),
        "diameter_rms": rms(c["diameter_error"]),
        "diameter_rms_by_group": {
            "rp<0.2": rms(c["diameter_error"][rp_true < 0.2]),
            "rp>=0.2": rms(c["diameter_error"][rp_true >= 0.2]),
        },
        "distance_rms": rms(c["distance_error"]),
        "distance_rms_by_group": by_group("distance_error", rms),
    }
    if "omega_error" in c:
        out.update(
            omega_mean_abs_error=nan_mean(np.abs(c["omega_error"])),
            omega_min_correlation=float(np.nanmin(
                np.minimum(c["correlation_n"], c["correlation_t"])))
            if not np.all(np.isnan(c["correlation_n"])) else float("nan"),
            speed_ratio_median_rel_error=nan_median(c["speed_ratio_rel_error"]),
            speed_mean_rel_error=nan_mean(c["speed_rel_error"]),
            speed_mean_rel_error_by_group=by_group("speed_rel_error", nan_mean),
        )
    return out
