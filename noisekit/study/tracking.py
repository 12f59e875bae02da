"""Tracking a turning robot over a sequence of short windows, against the turning bound.

For each number of windows W (each ``window`` s long, back to back, so the observation lasts
T = W window): noisy readings of the 200 stored test geometries on the turning robot (the
exact mean reading of each window with the oscillators' susceptibility, independent thermal
noise per window), the batch fit of :mod:`noisekit.estimation.efficient.sequence`, and the
Cramer-Rao bound of the same W windows with (theta_wall at the reference time, omega, rp, d, u)
unknown (:func:`~noisekit.sensor.forward.turning_derivatives`). Beside it,
the frozen robot's bound for one window of length T (what the same time would give if the
robot did not turn), whose ratio to the turning bound is the price of the turn.

Randomness: normals from ``SeedSequence(seed, spawn_key=(n, W))``: results depend on the seed
alone.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..estimation.efficient.sequence import REFERENCES, sequence_estimate
from ..estimation.evaluation import truth
from ..estimation.fisher import cramer_rao, fisher_information
from ..estimation.paper.orientation import angle_error
from ..sensor.design import AXES, SensorDesign
from ..sensor.forward import (
    frozen_derivatives,
    oscillator_susceptibility,
    turning_derivatives,
    turning_readings,
)
from ..validation import require_count, require_physical, require_seed
from .design_bounds import SENSITIVITY_MODES, mixture_median, mode_sensitivities
from .flow import FlowSet
from .montecarlo import efficient_on_array
from .sensor_array import SensorArray

__all__ = ["tracking_study", "DEFAULT_WINDOWS"]

DEFAULT_WINDOWS = (2, 4, 8, 16, 40)


def tracking_study(flow: FlowSet, design: SensorDesign, *, window: float = 5e-3,
                   windows=DEFAULT_WINDOWS, realizations: int = 20, seed: int = 0,
                   reference: str = "end", max_samples: int | None = None
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(summary with one row per W, per-geometry frame) of the sequence estimator and the
    bounds. Directions are scored at ``reference`` ("end": when the estimate is available;
    "middle"; "start") of the observation."""
    if not isinstance(flow, FlowSet):
        raise ValueError(f"flow must be a FlowSet; got {type(flow).__name__}")
    if not isinstance(design, SensorDesign):
        raise ValueError(f"design must be a SensorDesign; got {type(design).__name__}")
    window = require_physical("window", window, "time")
    realizations = require_count("realizations", realizations, 1)
    seed = require_seed("seed", seed)
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}; got {reference!r}")
    windows = [require_count("windows", w, 1) for w in windows]
    samples = flow.split("test")
    if max_samples is not None:
        samples = samples.iloc[: require_count("max_samples", max_samples, 1)]
    modes = flow.modes[flow.rows(samples.index)]
    psi, omega = samples["psi"].to_numpy(), samples["omega"].to_numpy()
    u = samples["u"].to_numpy()
    d_rp, d_d = mode_sensitivities(flow, samples)
    low = modes[..., : SENSITIVITY_MODES + 1]  # the bounds' modes (as in study.design_bounds)
    chi = oscillator_susceptibility(*(design.oscillator(a) for a in AXES))
    short = SensorArray(design, window, rotation=False)
    est = efficient_on_array(flow, short)
    sd = short.noise_sd()
    n = design.count
    frozen_deriv = frozen_derivatives(low, psi, n, d_rp, d_d, u)  # the same for every W
    rows, per_geometry = [], []
    for nw in windows:
        span = nw * window
        t_ref = {"start": 0.0, "middle": 0.5 * span, "end": span}[reference]
        kw = dict(windows=nw, interval=window, time=window, susceptibility=chi)
        mean = turning_readings(modes, psi, omega, n, **kw)  # (G, W, 2, n)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(n, nw)))
        noisy = rng.standard_normal((len(samples), realizations, nw, 2, n))
        noisy *= sd[:, None]  # in place: the readings mean + sd z without more copies
        noisy += mean[:, None]
        e = sequence_estimate(est, noisy, window, sd, reference)
        t = truth(samples.assign(psi=psi + omega * t_ref))
        wall = np.abs(np.degrees(angle_error(e["theta_wall"],
                                             t["theta_wall_true"].to_numpy()[:, None])))
        wrong = wall > 90.0
        deriv = turning_derivatives(low, psi, omega, n, d_rp, d_d, u, reference=t_ref, **kw)
        crb = cramer_rao(fisher_information(deriv, sd, window_correlation=0.0))
        crb_deg = np.degrees(crb[:, 0])
        frozen_sd = SensorArray(design, span, rotation=False).noise_sd()
        frozen = np.degrees(cramer_rao(fisher_information(frozen_deriv, frozen_sd))[:, 0])
        kept = np.where(wrong, np.nan, wall)
        rms_g = rms_right_side(wall, wrong)
        omega_err = np.abs(e["omega"] - omega[:, None])
        per_geometry.append(pd.DataFrame({
            "windows": nw, "time": span, "sample_id": samples["sample_id"].to_numpy(),
            "relative_position_true": samples["relative_position"].to_numpy(),
            "crb_direction_deg": crb_deg, "crb_omega": crb[:, 1],
            "frozen_crb_direction_deg": frozen, "rms_error_deg": rms_g,
            "wrong_side_fraction": wrong.mean(axis=1),
            "omega_rms_error": np.sqrt(np.mean(omega_err**2, axis=1))}))
        rows.append({
            "windows": nw, "window": window, "time": span, "reference": reference,
            "wall_direction_median_error_deg": float(np.median(wall)),
            "wall_direction_mean_error_deg": float(wall.mean()),
            "wall_direction_rms_error_deg_right_side": float(np.sqrt(np.nanmean(kept**2))),
            "wrong_side_fraction": float(wrong.mean()),
            "omega_mean_abs_error": float(omega_err.mean()),
            "omega_median_abs_error": float(np.median(omega_err)),
            "rp_rms": float(np.sqrt(np.mean((e["relative_position"]
                                             - t["relative_position_true"].to_numpy()[:, None])
                                            ** 2))),
            "diameter_rms": float(np.sqrt(np.mean((e["diameter"]
                                                   - t["diameter_true"].to_numpy()[:, None])
                                                  ** 2))),
            "bound_direction_median_deg": mixture_median(crb_deg),
            "bound_direction_rms_deg": float(np.sqrt(np.mean(crb_deg**2))),
            "bound_omega_rms": float(np.sqrt(np.mean(crb[:, 1] ** 2))),
            "frozen_bound_direction_median_deg": mixture_median(frozen),
            "turning_over_frozen_bound": float(np.median(crb_deg / frozen)),
        })
    return pd.DataFrame(rows), pd.concat(per_geometry, ignore_index=True)


def slope(times, values) -> float:
    """Least-squares slope of log(values) against log(times)."""
    x, y = np.log(np.asarray(times, float)), np.log(np.asarray(values, float))
    if np.unique(x).size < 2:
        return float("nan")  # a slope needs two distinct times
    return float(np.polyfit(x, y, 1)[0])


def rms_right_side(wall: np.ndarray, wrong: np.ndarray) -> np.ndarray:
    """Per row, the RMS of the errors (deg) that are on the right side; NaN where none is."""
    count = (~wrong).sum(axis=1)
    total = np.where(wrong, 0.0, wall**2).sum(axis=1)
    return np.sqrt(np.where(count > 0, total / np.maximum(count, 1), np.nan))
