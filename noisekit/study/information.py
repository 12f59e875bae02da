"""What the sensors allow: information bounds of a design on the stored test geometries.

For each geometry the Fisher information of the readings of both windows (the Monte Carlo's
readings: n sensors, both components, the design's exact finite-time noise, the windows'
correlation) gives the Cramer-Rao standard deviations of the direction to the wall (deg), rp,
the diameter (um), the distance to the wall (um) and the flow speed (relative), every other
parameter unknown (:mod:`noisekit.estimation.bounds`); the ideal detector's wrong-side
probability (:mod:`noisekit.estimation.side_flip`); and, over the set, the Bayesian (Van
Trees) bound of rp and d under the stored set's sampling prior.

* Frozen robot (``rotation=False``): parameters (theta_wall, rp, d, u); the second window,
  ``interval`` later, sees the pattern turned by omega interval, so the angular velocity's
  bound is the direction's bound of the difference of two windows,
  sigma_omega = CRB_theta sqrt(2 (1 - rho)) / interval (rho: the windows' noise correlation).
* Turning robot: parameters (theta_wall at the end of the first window, where the Monte
  Carlo scores it, omega, rp, d, u), the two windows' readings averaged over the turn with
  the oscillators' susceptibility (:func:`~noisekit.estimation.reading_derivatives.
  turning_derivatives`).

Pattern derivatives. The rotation derivative is exact (the angular derivative of the stored
modes) and so is the flow speed's (f / u, Stokes linearity). The derivatives with respect
to rp (at fixed d) and d (at fixed rp) are the solver's central differences of neighbouring
geometries, stored by ``flowdata sensitivities`` for the test split and the motion pairs
(``flowdata.load_sensitivities``, checksum verified). For other samples they come from the
surrogate of the stored vessel-frame modes (:mod:`noisekit.estimation.surrogate`,
``SENSITIVITY_MODES`` modes, fitted on the training split), differentiated analytically; on
the test split the surrogate's derivatives agree with the solver's to 0.08 % (rp) and 0.4 %
(d) median relative error (test). Modes above ``SENSITIVITY_MODES`` are below 5e-9 Pa in the
stored set and are left out.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd
from scipy.special import ndtr

from ..estimation.bounds import (
    cramer_rao,
    fisher_information,
    recipe_prior_information,
    recipe_prior_weights,
    van_trees_bound,
)
from ..estimation.evaluation import truth
from ..estimation.reading_derivatives import (
    frozen_derivatives,
    mode_readings,
    oscillator_susceptibility,
    turning_derivatives,
    turning_readings,
)
from ..estimation.side_flip import (
    turning_wrong_side_alternatives,
    wrong_side_alternatives,
    wrong_side_probability,
)
from ..estimation.surrogate import PatternSurrogate, fit_surrogate
from ..sensor.design import AXES
from .flow import FlowSet
from .patterns import vessel_modes
from .sensor_array import SensorArray

__all__ = ["SENSITIVITY_MODES", "mode_sensitivities", "bounds_per_geometry", "bound_summary"]

SENSITIVITY_MODES = 24
ROBOT_RADIUS_UM = 1.0


def _wall_frame_modes(modes: np.ndarray, phi_wall: np.ndarray) -> np.ndarray:
    """z_k = conj(D_k) exp(-i k phi_wall), k = 1..K: the readings' wall-frame coefficients
    (c_k = conj(D_k) exp(-i k psi) without aliasing, rotated by theta_wall = phi_wall - psi)."""
    k = np.arange(1, modes.shape[-1])
    return np.conj(modes[..., 1:]) * np.exp(-1j * k * phi_wall[:, None, None])


@lru_cache(maxsize=4)
def _surrogate(flow_id: int) -> PatternSurrogate:
    flow = _FLOWS[flow_id]
    train = flow.split("train")
    modes = flow.modes[flow.rows(train.index)][..., : SENSITIVITY_MODES + 1]
    y = train["y_c"].to_numpy()
    z = _wall_frame_modes(modes, np.where(y > 0, 0.5, -0.5) * np.pi)
    sign = np.sign(train["u"].to_numpy() * y)
    q = np.stack([z[:, 0].imag, z[:, 1].real], axis=1) * sign[:, None, None]
    return fit_surrogate(q, train["u"].to_numpy(), train["relative_position"].to_numpy(),
                         train["d"].to_numpy())


_FLOWS: dict[int, FlowSet] = {}


@lru_cache(maxsize=2)
def _solver_table(flow_sha256: str | None) -> pd.DataFrame | None:
    """The stored sensitivity table indexed by sample id, or None when there is none (it is
    verified against the stored sample set on load)."""
    import flowdata

    try:
        return flowdata.load_sensitivities().table.set_index("sample_id")
    except (ValueError, OSError):
        return None


def mode_sensitivities(flow: FlowSet, samples: pd.DataFrame, source: str = "auto"
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(dD/drp in Pa, dD/dd in Pa/um) of the vessel-frame modes k = 0..``SENSITIVITY_MODES``
    of ``samples`` (len(samples), 2, SENSITIVITY_MODES + 1), at the samples' flow speeds.

    ``source``: "solver" (the stored central differences; every sample must be in the
    table), "surrogate", or "auto" (default: the solver's where the table holds every sample,
    else the surrogate's)."""
    if source not in ("auto", "solver", "surrogate"):
        raise ValueError(f"source must be 'auto', 'solver' or 'surrogate'; got {source!r}")
    _FLOWS[id(flow)] = flow
    if source != "surrogate":
        table = _solver_table(flow.meta.get("sha256"))
        ids = samples["sample_id"].to_numpy()
        if table is not None and np.all(np.isin(ids, table.index)):
            return tuple(vessel_modes(np.stack(table.loc[ids, f"d_fn_{x}"].to_numpy()),
                                      np.stack(table.loc[ids, f"d_ft_{x}"].to_numpy()),
                                      SENSITIVITY_MODES) for x in ("drp", "dd"))
        if source == "solver":
            raise ValueError("source='solver' needs the stored sensitivity table of every "
                             "sample (flowdata sensitivities covers the test split and the "
                             "motion pairs)")
    surrogate = _surrogate(id(flow))
    y = samples["y_c"].to_numpy()
    u = samples["u"].to_numpy()
    phi_wall = np.where(y > 0, 0.5, -0.5) * np.pi
    _, d_rp, d_d = surrogate.derivatives(samples["relative_position"].to_numpy(),
                                         samples["d"].to_numpy())
    scale = (np.sign(u * y) * np.abs(u))[:, None, None]
    out = []
    k = np.arange(1, SENSITIVITY_MODES + 1)
    for q in (d_rp, d_d):  # q = (Im z_n, Re z_t) per unit |u|  ->  z  ->  D = conj(z) e^{-ik phi}
        z = scale * np.stack([1j * q[:, 0], q[:, 1]], axis=1)
        dmodes = np.zeros((len(samples), 2, SENSITIVITY_MODES + 1), dtype=complex)
        dmodes[..., 1: SENSITIVITY_MODES + 1] = np.conj(z) * np.exp(
            -1j * k * phi_wall[:, None, None])
        out.append(dmodes)
    return out[0], out[1]


def bounds_per_geometry(flow: FlowSet, array: SensorArray, samples: pd.DataFrame,
                        speed_scale: float = 1.0) -> pd.DataFrame:
    """One row per sample: CRB of direction (deg), rp, d (um), distance (um), flow speed
    (relative), omega (rad/s), and the ideal detector's wrong-side probability (the union
    bound over the two wrong-side hypotheses, and the larger single one, a lower bound)."""
    # modes above SENSITIVITY_MODES are below 5e-9 Pa in the stored set: truncating there
    # changes no bound visibly and makes every derivative four times cheaper
    modes = flow.modes[flow.rows(samples.index)][..., : SENSITIVITY_MODES + 1] * speed_scale
    psi = samples["psi"].to_numpy()
    omega = samples["omega"].to_numpy() * speed_scale
    u = samples["u"].to_numpy() * speed_scale
    d_rp, d_d = (m * speed_scale for m in mode_sensitivities(flow, samples))
    sd = array.noise_sd() if array.noise else np.full(2, 1e-300)
    rho = array.window_correlation
    interval, t, n = array.window_interval, array.time, array.n
    if array.rotation:
        chi = oscillator_susceptibility(*(array.design.oscillator(a) for a in AXES))
        kw = dict(windows=2, interval=interval, time=t, susceptibility=chi)
        deriv = turning_derivatives(modes, psi, omega, n, d_rp, d_d, u, reference=t, **kw)
        mu = turning_readings(modes, psi, omega, n, **kw)
        alt = turning_wrong_side_alternatives(modes, psi, omega, n, **kw)
        names = ("theta", "omega", "rp", "d", "u")
        corr = rho
    else:  # the first window, where the Monte Carlo scores the estimates
        deriv = frozen_derivatives(modes, psi, n, d_rp, d_d, u)
        mu = mode_readings(modes, psi, n)
        alt = wrong_side_alternatives(modes, psi, n)
        names = ("theta", "rp", "d", "u")
        corr = None
    j = fisher_information(deriv, sd, window_correlation=corr)
    crb = cramer_rao(j)
    cov = _covariance(j)
    i_rp, i_d = names.index("rp"), names.index("d")
    d_true = samples["d"].to_numpy()
    rp_true = samples["relative_position"].to_numpy()
    grad = np.zeros((len(samples), len(names)))  # distance = d/2 - rp (d/2 - r)
    grad[:, i_rp] = -(d_true / 2.0 - ROBOT_RADIUS_UM)
    grad[:, i_d] = 0.5 * (1.0 - rp_true)
    dist = np.sqrt(np.maximum(np.einsum("gp,gpq,gq->g", grad, cov, grad), 0.0))
    side = wrong_side_probability(mu, alt, sd, window_correlation=corr)
    if array.rotation:
        omega_bound = crb[:, names.index("omega")]
    else:
        omega_bound = crb[:, 0] * np.sqrt(2.0 * (1.0 - rho)) / interval
    return pd.DataFrame({
        "sample_id": samples["sample_id"].to_numpy(),
        "relative_position_true": rp_true,
        "crb_direction_deg": np.degrees(crb[:, 0]),
        "crb_rp": crb[:, i_rp],
        "crb_diameter_um": crb[:, i_d],
        "crb_distance_um": dist,
        "crb_flow_speed_rel": crb[:, names.index("u")] / np.abs(u),
        "crb_omega": omega_bound,
        "wrong_side_union": side.union,
        "wrong_side_largest": side.largest,
        "J": list(j),
    })


def _covariance(j: np.ndarray) -> np.ndarray:
    """J^-1 by the pseudo-inverse of the unit-diagonal scaling (stable for near-singular J)."""
    scale = 1.0 / np.sqrt(np.maximum(np.einsum("gpp->gp", j), 1e-300))
    js = j * scale[:, :, None] * scale[:, None, :]
    return np.linalg.pinv(js, rcond=1e-12, hermitian=True) * scale[:, :, None] * scale[:, None, :]


def _mixture_median(sd: np.ndarray) -> float:
    """Median of |e| for e drawn from the equal mixture of N(0, sd_g^2) (bisection)."""
    sd = sd[np.isfinite(sd)]
    if not sd.size:
        return float("nan")
    lo, hi = 0.0, 10.0 * float(sd.max())
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if np.mean(2.0 * ndtr(mid / sd) - 1.0) < 0.5:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def bound_summary(per_geometry: pd.DataFrame, samples: pd.DataFrame) -> dict:
    """The bound family's metrics in the Monte Carlo summary's keys (``evaluation.summary``):
    direction median (the median |error| of the Gaussian mixture of the local bounds) and mean
    (E|e| = sqrt(2/pi) sd, averaged), the wrong-side fraction (the ideal detector's union
    bound, averaged), rp, diameter and distance RMS (root mean square of the local bounds),
    their Van Trees bounds over the set, omega's mean absolute bound and the flow speed's."""
    g = per_geometry
    mean_abs = np.sqrt(2.0 / np.pi)
    out = {}
    for label, sel in (("", np.ones(len(g), bool)),
                       (":rp>=0.5", g["relative_position_true"].to_numpy() >= 0.5),
                       (":rp>=0.2", g["relative_position_true"].to_numpy() >= 0.2)):
        s = g[sel]
        out[f"wall_direction_median_error_deg{label}"] = _mixture_median(
            s["crb_direction_deg"].to_numpy())
        out[f"wall_direction_mean_error_deg{label}"] = float(mean_abs * np.mean(
            s["crb_direction_deg"]))
        out[f"wrong_side_fraction{label}"] = float(np.mean(s["wrong_side_union"]))
        out[f"rp_rms{label}"] = float(np.sqrt(np.mean(s["crb_rp"] ** 2)))
        out[f"diameter_rms{label}"] = float(np.sqrt(np.mean(s["crb_diameter_um"] ** 2)))
    out["distance_rms"] = float(np.sqrt(np.mean(g["crb_distance_um"] ** 2)))
    out["omega_mean_abs_error"] = float(mean_abs * np.mean(g["crb_omega"]))
    out["speed_mean_rel_error"] = float(mean_abs * np.mean(g["crb_flow_speed_rel"]))
    j = np.stack(g["J"].to_numpy())
    t = truth(samples)
    if j.shape[-1] == 4:  # frozen robot: (theta, rp, d, u), the recipe's prior
        weights = recipe_prior_weights(t["relative_position_true"], t["diameter_true"],
                                       samples["u"].to_numpy())
        vt = van_trees_bound(j, recipe_prior_information(), weights)
        out["rp_rms_van_trees"], out["diameter_rms_van_trees"] = float(vt[1]), float(vt[2])
    else:
        out["rp_rms_van_trees"] = out["diameter_rms_van_trees"] = float("nan")
    out["direction_bound_quantile_0.9_deg"] = float(np.quantile(g["crb_direction_deg"], 0.9))
    return out
