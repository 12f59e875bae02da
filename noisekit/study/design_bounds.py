"""What the sensors allow: information bounds of a design on the stored test geometries.

For each geometry the Fisher information of the readings of both windows (the Monte Carlo's
readings: n sensors, both components, the design's exact finite-time noise, the windows'
correlation) gives the Cramer-Rao standard deviations of the direction to the wall (deg), rp,
the diameter (um), the distance to the wall (um) and the flow speed (relative), every other
parameter unknown (:mod:`noisekit.estimation.fisher`); the ideal detector's wrong-side
probability (:mod:`noisekit.estimation.side_flip`); and, over the set, the Bayesian (Van
Trees) bound of rp and d under the stored set's sampling prior.

* Frozen robot (``rotation=False``): parameters (theta_wall, rp, d, u); the second window,
  ``interval`` later, sees the pattern turned by omega interval, so the angular velocity's
  bound is the direction's bound of the difference of two windows,
  sigma_omega = CRB_theta sqrt(2 (1 - rho)) / interval (rho: the windows' noise correlation).
* Turning robot: parameters (theta_wall at the end of the first window, where the Monte
  Carlo scores it, omega, rp, d, u), the two windows' readings averaged over the turn with
  the oscillators' susceptibility (:func:`~noisekit.sensor.forward.
  turning_derivatives`).

Pattern derivatives. The rotation derivative is exact (the angular derivative of the stored
modes) and so is the flow speed's (f / u, Stokes linearity). The derivatives with respect
to rp (at fixed d) and d (at fixed rp) are the solver's central differences of neighbouring
geometries, stored by ``flowdata sensitivities`` for the test split and the motion pairs
(``flowdata.load_sensitivities``, checksum verified). For other samples they come from the
surrogate of the stored vessel-frame modes (:mod:`noisekit.estimation.efficient.surrogate`,
``SENSITIVITY_MODES`` modes, fitted on the training split), differentiated analytically; on
the test split the surrogate's derivatives agree with the solver's to 0.08 % (rp) and 0.4 %
(d) median relative error (test). Modes above ``SENSITIVITY_MODES`` are below 5e-9 Pa in the
stored set and are left out.
"""

from __future__ import annotations

import cmath
import math
from functools import lru_cache

import numba
import numpy as np
import pandas as pd
from scipy.special import ndtr

from ..estimation.efficient.surrogate import PatternSurrogate, fit_surrogate
from ..estimation.evaluation import truth
from ..estimation.fisher import (
    axis_gram,
    correlation_of,
    cramer_rao,
    cramer_rao_covariance,
    fisher_information,
    noise_whitener,
    recipe_prior_information,
    recipe_prior_weights,
    van_trees_bound,
)
from ..estimation.side_flip import (
    turning_wrong_side_alternatives,
    wrong_side_alternatives,
    wrong_side_probability,
)
from ..sensor.constants import ROBOT_RADIUS_UM
from ..sensor.design import AXES
from ..sensor.forward import (
    _SERIES_LIMIT,
    _SERIES_TERMS,
    frozen_derivatives,
    mode_readings,
    oscillator_susceptibility,
    turning_derivatives,
    turning_readings,
)
from .flow import FlowSet
from .patterns import vessel_modes
from .sensor_array import SensorArray

__all__ = ["SENSITIVITY_MODES", "mode_sensitivities", "bounds_per_geometry", "bound_summary",
           "bound_rows"]

SENSITIVITY_MODES = 24


def _wall_frame_modes(modes: np.ndarray, phi_wall: np.ndarray) -> np.ndarray:
    """z_k = conj(D_k) exp(-i k phi_wall), k = 1..K: the readings' wall-frame coefficients
    (c_k = conj(D_k) exp(-i k psi) without aliasing, rotated by theta_wall = phi_wall - psi)."""
    k = np.arange(1, modes.shape[-1])
    return np.conj(modes[..., 1:]) * np.exp(-1j * k * phi_wall[:, None, None])


def _surrogate(flow: FlowSet) -> PatternSurrogate:
    return flow.cached("sensitivity surrogate", SENSITIVITY_MODES, lambda: _fit_surrogate(flow),
                       maxsize=1)


def _fit_surrogate(flow: FlowSet) -> PatternSurrogate:
    train = flow.split("train")
    modes = flow.modes[flow.rows(train.index)][..., : SENSITIVITY_MODES + 1]
    y = train["y_c"].to_numpy()
    z = _wall_frame_modes(modes, np.where(y > 0, 0.5, -0.5) * np.pi)
    sign = np.sign(train["u"].to_numpy() * y)
    q = np.stack([z[:, 0].imag, z[:, 1].real], axis=1) * sign[:, None, None]
    return fit_surrogate(q, train["u"].to_numpy(), train["relative_position"].to_numpy(),
                         train["d"].to_numpy())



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
    surrogate = _surrogate(flow)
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
    scale = 1.0 / np.sqrt(np.maximum(np.einsum("...pp->...p", j), 1e-300))
    js = j * scale[..., :, None] * scale[..., None, :]
    return (np.linalg.pinv(js, rcond=1e-12, hermitian=True) * scale[..., :, None]
            * scale[..., None, :])


def mixture_median(sd: np.ndarray) -> float:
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
        out[f"wall_direction_median_error_deg{label}"] = mixture_median(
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


# --------------------------------------------------------------------------- batched rows
#: Keys of :func:`bound_summary`'s groups: every sample, and those at least this far from
#: the axis.
_GROUPS = (("", None), (":rp>=0.5", 0.5), (":rp>=0.2", 0.2))


def bound_rows(flow: FlowSet, designs, samples: pd.DataFrame) -> list[dict]:
    """``bound_summary(bounds_per_geometry(flow, array, samples, speed_scale), samples)`` for
    every ``(array, speed_scale)`` of ``designs``, batched (the sweep's bound family).

    The same equations as the per-design path, arranged for many designs: the geometry (modes,
    their sensitivities, the prior) is prepared once and each (design, time)'s noise sd once;
    a frozen robot's reading derivatives and wrong-side differences depend on the sensor count
    and the flow-speed scale only, so their per-axis Gram matrices are formed once per
    (n, speed_scale) and each design only weights them by its sigma_s^-2; a turning robot's
    Gram matrices (which depend on the window and the oscillators' response) are formed
    design by design in mode space by a compiled kernel (:func:`_turning_batch`); the
    Cramer-Rao bounds and covariances (one eigendecomposition per J), the Van Trees bounds
    and the summaries are then computed for all designs at once. No operation mixes designs,
    so a row does not depend on the other designs of the batch (test).

    The rows agree with the per-design path and with the previous batched arithmetic
    (:func:`bound_rows_reference`) to 1e-10 relative where J is well conditioned (J itself to
    1e-13 of its diagonal, test). A turning robot's unit-diagonal J has condition numbers
    kappa up to ~1e11 (long windows, where the turn averages the pattern away), and there
    rounding in another order moves a bound by about eps kappa: on the default sweep at most
    2e-5 relative (distance_rms; 1e-6 on the other columns), the size by which a one-ulp
    change of the orientations psi moves the previous arithmetic's rows (benchmark).
    """
    return _bound_rows(flow, designs, samples, reference=False)


def bound_rows_reference(flow: FlowSet, designs, samples: pd.DataFrame) -> list[dict]:
    """:func:`bound_rows` by the previous arithmetic (the benchmark's baseline and the tests'
    reference): NumPy turning chunks evaluated at the sensors, the covariance by a separate
    ``numpy.linalg.pinv``, the mixture medians by bisection."""
    return _bound_rows(flow, designs, samples, reference=True)


def _bound_rows(flow: FlowSet, designs, samples: pd.DataFrame, reference: bool) -> list[dict]:
    designs = [(a, float(s)) for a, s in designs]
    geo = _Geometry(flow, samples)
    out: list[dict | None] = [None] * len(designs)
    groups: dict = {}
    for i, (array, s) in enumerate(designs):
        groups.setdefault((array.n, bool(array.rotation), s), []).append(i)
    noise: dict = {}  # (design, time, noise) -> sigma_s: a frozen and a turning design share it
    for (n, rotation, s), idx in groups.items():
        arrays = [designs[i][0] for i in idx]
        sd = _noise_sds(arrays, noise)
        per = (_turning_batch if rotation else _frozen_batch)(geo, arrays, n, s, sd, reference)
        for i, row in zip(idx, _summaries(geo, per, reference), strict=True):
            out[i] = row
    return out


class _Geometry:
    """The samples' modes, sensitivities, truth and prior, prepared once per batch."""

    def __init__(self, flow: FlowSet, samples: pd.DataFrame):
        self.modes = flow.modes[flow.rows(samples.index)][..., : SENSITIVITY_MODES + 1]
        self.psi = samples["psi"].to_numpy()
        self.omega = samples["omega"].to_numpy()
        self.u = samples["u"].to_numpy()
        self.d_rp, self.d_d = mode_sensitivities(flow, samples)
        self.d_true = samples["d"].to_numpy()
        self.rp_true = samples["relative_position"].to_numpy()
        t = truth(samples)
        self.prior_weights = recipe_prior_weights(t["relative_position_true"],
                                                  t["diameter_true"], self.u)
        self.prior = recipe_prior_information()
        self.masks = [np.ones(len(samples), bool) if low is None else self.rp_true >= low
                      for _, low in _GROUPS]

    def scaled(self, s: float):
        """(modes, omega, u, d_rp, d_d) at the flow-speed scale s (as the per-design path)."""
        return (self.modes * s, self.omega * s, self.u * s, self.d_rp * s, self.d_d * s)


def _by_interval(arrays) -> tuple[dict, list[int]]:
    """The arrays' indices grouped by window interval ({interval: [i, ...]}, in order of first
    appearance) and the order of the indices group by group (the turning batch's rows)."""
    by_interval: dict = {}
    for i, a in enumerate(arrays):
        by_interval.setdefault(a.window_interval, []).append(i)
    return by_interval, [i for idx in by_interval.values() for i in idx]


def _noise_sds(arrays, cache: dict) -> np.ndarray:
    """sigma_s (D, 2), Pa, of every array (``SensorArray.noise_sd``), each (design, time)
    computed once (the exact finite-time variance costs a matrix exponential per axis)."""
    out = []
    for a in arrays:
        key = (a.design, a.time, bool(a.noise))
        if key not in cache:
            cache[key] = a.noise_sd() if a.noise else np.full(2, 1e-300)
        out.append(cache[key])
    return np.stack(out)


def _frozen_batch(geo: _Geometry, arrays, n: int, s: float, sd: np.ndarray,
                  reference: bool) -> dict:
    modes, _, u, d_rp, d_d = geo.scaled(s)
    deriv = frozen_derivatives(modes, geo.psi, n, d_rp, d_d, u)
    mu = mode_readings(modes, geo.psi, n)
    alt = wrong_side_alternatives(modes, geo.psi, n)
    gram = axis_gram(deriv, False, None)  # (G, 2, P, P)
    delta = np.moveaxis(alt - mu, 0, -3)  # (G, A, 2, n)
    gram_side = axis_gram(delta, False, None)  # (G, 2, A, A)
    j = _weigh(gram[None], sd)
    d2 = _weigh(np.diagonal(gram_side, axis1=-2, axis2=-1)[None, ..., None], sd)[..., 0]
    rho = np.array([a.window_correlation for a in arrays])
    interval = np.array([a.window_interval for a in arrays])
    return _finish(geo, j, d2, u, ("theta", "rp", "d", "u"), reference,
                   omega_scale=np.sqrt(2.0 * (1.0 - rho)) / interval)


#: The windows of the turning robot's bound (the Monte Carlo's two).
_WINDOWS = 2


def _turning_batch(geo: _Geometry, arrays, n: int, s: float, sd: np.ndarray,
                   reference: bool) -> dict:
    """The turning robot's J and wrong-side distances of every design of ``arrays`` (one
    sensor count n and flow-speed scale s): the equations of
    :func:`~noisekit.sensor.forward.turning_derivatives`, ``turning_readings`` and
    ``side_flip.turning_wrong_side_alternatives`` (module docstring of
    :mod:`~noisekit.sensor.forward`), their window-whitened mode
    coefficients formed element by element and their sensor sums taken in mode space
    (:func:`_sensor_sum_pairs`), design by design in :func:`_turning_kernel`."""
    if reference:
        return _turning_batch_reference(geo, arrays, n, s, sd)
    modes, omega, u, d_rp, d_d = geo.scaled(s)
    k = np.arange(modes.shape[-1])
    pair_k, pair_l, pair_re, pair_im = _sensor_sum_pairs(n, modes.shape[-1])
    js, d2s = [], []
    by_interval, order = _by_interval(arrays)
    for interval, idx in by_interval.items():
        starts = interval * np.arange(_WINDOWS)
        # exp(i k (psi_0 +- omega t_w)): (G, W, K + 1), the true and the mirrored turn
        phase = np.exp(1j * k * (geo.psi[:, None, None] + omega[:, None, None]
                                 * starts[:, None]))
        phase_back = np.exp(1j * k * (geo.psi[:, None, None] - omega[:, None, None]
                                      * starts[:, None]))
        chunk = [arrays[i] for i in idx]
        osc = [[a.design.oscillator(x) for x in AXES] for a in chunk]
        om2 = np.array([[o.omega2 for o in pair] for pair in osc])
        gam = np.array([[o.gamma for o in pair] for pair in osc])
        whitener = np.zeros((len(chunk), _WINDOWS, _WINDOWS))  # M (R, W), M^T M = C^+
        for i, a in enumerate(chunk):
            m = noise_whitener(correlation_of(a.window_correlation, _WINDOWS))
            whitener[i, : len(m)] = m  # a dropped rank: a zero row, which adds nothing
        j, d2 = _turning_kernel(
            np.ascontiguousarray(modes), np.ascontiguousarray(d_rp),
            np.ascontiguousarray(d_d), u, omega, phase, phase_back, starts, om2, gam,
            np.array([a.time for a in chunk]), 1.0 / sd[idx] ** 2, whitener,
            pair_k, pair_l, pair_re, pair_im, _SERIES_LIMIT, _SERIES_TERMS)
        js.append(j)
        d2s.append(d2)
    back = np.argsort(order)
    return _finish(geo, np.concatenate(js)[back], np.concatenate(d2s)[back], u,
                   ("theta", "omega", "rp", "d", "u"), reference)


@lru_cache(maxsize=16)
def _sensor_sum_pairs(n: int, size: int):
    """The mode pairs (k, l) and weights (a_kl, b_kl) of the sums over n equally spaced
    sensors theta_j = 2 pi j / n of products of readings y = Re sum_k c_k exp(i k theta_j):

        sum_j y_j y'_j = sum_{k,l} a_kl Re c_k Re c'_l + b_kl Im c_k Im c'_l,
        a_kl = sum_j cos(k theta_j) cos(l theta_j) = (n/2) ([k = l] + [k + l = 0]),
        b_kl = sum_j sin(k theta_j) sin(l theta_j) = (n/2) ([k = l] - [k + l = 0]),

    both equalities modulo n (the aliasing of modes above n/2), since
    sum_j cos(k theta_j) sin(l theta_j) = 0. Only pairs with a weight are listed: the K + 1
    diagonal ones (k = l) and, for n <= 2K, the aliased ones (4 arrays, k and l int64)."""
    k = np.arange(size)
    diff = ((k[:, None] - k[None, :]) % n == 0).astype(float)
    total = ((k[:, None] + k[None, :]) % n == 0).astype(float)
    a, b = 0.5 * n * (diff + total), 0.5 * n * (diff - total)
    kk, ll = np.nonzero((a != 0.0) | (b != 0.0))
    return kk.astype(np.int64), ll.astype(np.int64), a[kk, ll], b[kk, ll]


@numba.njit(cache=True, nogil=True)
def _window_b_value(x, limit, terms):  # pragma: no cover - compiled
    """B(x) = int_0^1 s exp(i x s) ds of one x (the forward model's
    ``forward._window_b``: its series below |x| = ``limit``, the closed form above)."""
    if abs(x) < limit:
        series = 0.0 + 0.0j
        term = 1.0 + 0.0j  # (i x)^m / m!
        for m in range(terms):
            series += term / (m + 2)
            term = term * (1j * x) / (m + 1)
        return series
    e = cmath.exp(1j * x)
    return e / (1j * x) + (e - 1.0) / x**2


@numba.njit(cache=True, nogil=True)
def _turning_kernel(modes, d_rp, d_d, u, omega, phase, phase_back, starts, om2, gam, time,
                    inv_var, whitener, pair_k, pair_l, pair_re, pair_im, limit, terms
                    ):  # pragma: no cover - compiled
    """J (D, G, 5, 5) and the wrong-side distances d2 (D, G, 2) of a turning robot.

    Per design (om2, gam (D, 2): the oscillators' omega^2 in 1/s^2 and gamma in 1/s; time
    (D,) s; inv_var (D, 2) sigma_s^-2 in 1/Pa^2; whitener (D, R, W)) and geometry (modes,
    d_rp, d_d (G, 2, K + 1) Pa, Pa, Pa/um; u (G,) um/s; omega (G,) rad/s; phase,
    phase_back (G, W, K + 1) = exp(i k (psi_0 +- omega t_w)); starts (W,) s): the mode
    coefficients, with nu = k omega, chi = omega^2 / (omega^2 - nu^2 + i gamma nu),
    A = exp(i nu t / 2) sinc(nu t / 2), B(nu t), w_k = 1, 2, 2, ..., P_w = phase:

        theta:  -i k w_k chi A D_k P_w                  rp, d: w_k chi A dD_k P_w
        omega:  w_k k D_k P_w [i chi A (t_w - t) + i chi t B + chi' A]    u: w_k chi A D_k P_w / u
        wrong side, minus the mean w_k chi A D_k P_w: turned by pi, (-1)^k times the mean;
        mirrored, -(-1)^k w_k conj(chi A) D_k exp(i k (psi_0 - omega t_w)),

    each whitened over the windows (sum_w M_rw c_w) and summed over the sensors by the
    weights of :func:`_sensor_sum_pairs`; J = sum_s G_s / sigma_s^2 (equation (J) of
    :mod:`~noisekit.estimation.fisher`), d2_a = sum_s |delta_a|^2 / sigma_s^2. The direction
    is stated at the end of the first window (t_ref = t)."""
    n_designs = time.shape[0]
    n_geo = modes.shape[0]
    size = modes.shape[2]
    windows = starts.shape[0]
    ranks = whitener.shape[1]
    j_out = np.zeros((n_designs, n_geo, 5, 5))
    d2_out = np.zeros((n_designs, n_geo, 2))
    # the whitened coefficients, real and imaginary parts (axis, rank, k, row): rows 0-4
    # the derivatives (theta, omega, rp, d, u), 5-6 the wrong-side differences
    cr = np.zeros((2, ranks, size, 7))
    ci = np.zeros((2, ranks, size, 7))
    row = np.empty((windows, 7), dtype=np.complex128)
    gram = np.zeros((2, 7, 7))
    for di in range(n_designs):
        t = time[di]
        for g in range(n_geo):
            speed = u[g]
            for k in range(size):
                nu = k * omega[g]
                wk = 1.0 if k == 0 else 2.0
                half = 0.5 * nu * t
                # A = exp(i x / 2) sinc(x / 2), the sinc rounded as numpy.sinc rounds it:
                # sin(z) / z, z = pi (half / pi)
                z = math.pi * (half / math.pi)
                avg = cmath.exp(1j * half) * (math.sin(z) / z if z != 0.0 else 1.0)
                b = _window_b_value(nu * t, limit, terms)
                odd = k % 2 == 1
                for s in range(2):
                    o2, ga = om2[di, s], gam[di, s]
                    chi = o2 / (o2 - nu * nu + 1j * ga * nu)
                    dchi = chi * chi * (2.0 * nu - 1j * ga) / o2
                    ca = chi * avg
                    drift = 1j * chi * t * b + dchi * avg
                    dm = modes[g, s, k]
                    for w in range(windows):
                        ph = phase[g, w, k]
                        common = wk * ca * ph
                        base = dm * common
                        row[w, 0] = -1j * k * base
                        row[w, 1] = dm * wk * k * ph * (1j * ca * (starts[w] - t) + drift)
                        row[w, 2] = d_rp[g, s, k] * common
                        row[w, 3] = d_d[g, s, k] * common
                        row[w, 4] = complex(base.real / speed, base.imag / speed)
                        row[w, 5] = -2.0 * base if odd else 0.0j
                        mirror = dm * (wk * ca.conjugate()) * phase_back[g, w, k]
                        row[w, 6] = (mirror if odd else -mirror) - base
                    for r in range(ranks):
                        for a in range(7):
                            acc = 0.0j
                            for w in range(windows):
                                acc += whitener[di, r, w] * row[w, a]
                            cr[s, r, k, a] = acc.real
                            ci[s, r, k, a] = acc.imag
            gram[:] = 0.0
            for p in range(pair_k.shape[0]):
                kp, lp, wre, wim = pair_k[p], pair_l[p], pair_re[p], pair_im[p]
                for s in range(2):
                    for r in range(ranks):
                        for a in range(7):
                            xr = wre * cr[s, r, kp, a]
                            xi = wim * ci[s, r, kp, a]
                            top = 5 if a < 5 else a + 1  # J's upper triangle, d2's diagonal
                            for bb in range(a, top):
                                gram[s, a, bb] += xr * cr[s, r, lp, bb] + xi * ci[s, r, lp, bb]
            iv0, iv1 = inv_var[di, 0], inv_var[di, 1]
            for a in range(5):
                for bb in range(a, 5):
                    v = gram[0, a, bb] * iv0 + gram[1, a, bb] * iv1
                    j_out[di, g, a, bb] = v
                    j_out[di, g, bb, a] = v
            for a in range(2):
                d2_out[di, g, a] = gram[0, 5 + a, 5 + a] * iv0 + gram[1, 5 + a, 5 + a] * iv1
    return j_out, d2_out


def _weigh(gram: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """sum_s gram_s / sigma_s^2 for gram (D, G, 2, P, Q) and sd (D, 2): element by element,
    so that a design's result does not depend on the others in the batch."""
    inv_var = (1.0 / sd**2)[:, None, :, None, None]
    return gram[:, :, 0] * inv_var[:, :, 0] + gram[:, :, 1] * inv_var[:, :, 1]


def _finish(geo, j, d2, u, names, reference: bool, omega_scale=None) -> dict:
    """The per-geometry columns of :func:`bounds_per_geometry` for a stack of designs; the
    omega bound is omega's CRB, or the direction's times ``omega_scale`` (D,) (frozen)."""
    if reference:
        crb, cov = cramer_rao(j), _covariance(j)
    else:
        crb, cov = cramer_rao_covariance(j)
    i_rp, i_d = names.index("rp"), names.index("d")
    grad = np.zeros((len(geo.psi), len(names)))  # distance = d/2 - rp (d/2 - r)
    grad[:, i_rp] = -(geo.d_true / 2.0 - ROBOT_RADIUS_UM)
    grad[:, i_d] = 0.5 * (1.0 - geo.rp_true)
    quad = np.sum(np.sum(cov * grad[:, None, :], axis=-1) * grad, axis=-1)
    dist = np.sqrt(np.maximum(quad, 0.0))
    pairwise = ndtr(-0.5 * np.sqrt(np.maximum(d2, 0.0)))
    omega_bound = (crb[..., names.index("omega")] if omega_scale is None
                   else crb[..., 0] * omega_scale[:, None])
    return {"crb_direction_deg": np.degrees(crb[..., 0]), "crb_rp": crb[..., i_rp],
            "crb_diameter_um": crb[..., i_d], "crb_distance_um": dist,
            "crb_flow_speed_rel": crb[..., names.index("u")] / np.abs(u),
            "crb_omega": omega_bound,
            "wrong_side_union": np.minimum(1.0, pairwise.sum(axis=-1)), "J": j}


def _mixture_medians(sd: np.ndarray) -> np.ndarray:
    """:func:`mixture_median` of every row of ``sd`` (D, G), by Newton's method on

        F(m) = mean_g erf(m / (sqrt(2) sd_g)) - 1/2,
        F'(m) = mean_g sqrt(2 / pi) exp(-m^2 / (2 sd_g^2)) / sd_g,

    the means over the finite sd_g of the row (an unidentifiable geometry, sd = inf, is left
    out, as in :func:`mixture_median`), from m = 0.6745 min_g sd_g (the smallest
    component's median, where F <= 0): F is increasing and concave for m > 0, so every Newton
    step stays left of the root and the iterates increase to it; a row stops when its
    iterate no longer increases (the root of the computed F, as the bisection's, to
    rounding: about 10 steps instead of 55). Rows with a zero sd, or not settled in 100
    steps, take the bisection."""
    sd = np.asarray(sd, dtype=float)
    finite = np.isfinite(sd)
    count = finite.sum(axis=-1)
    easy = (count > 0) & np.all(sd > 0.0, axis=-1)
    out = np.full(len(sd), np.nan)  # a row without a finite sd: NaN, as mixture_median
    s = np.where(finite, sd, 1.0)[easy]
    weight = (finite / np.maximum(count, 1)[:, None])[easy]  # 1 / count on the finite sd
    m = 0.6744897501960817 * np.where(finite, sd, np.inf)[easy].min(axis=-1, initial=np.inf)
    live = np.arange(len(s))
    slope = np.sqrt(2.0 / np.pi)
    for _ in range(100):
        if not live.size:
            break
        x = m[live, None] / s[live]
        w = weight[live]
        f = np.sum(w * (2.0 * ndtr(x) - 1.0), axis=-1) - 0.5
        df = np.sum(w * (slope * np.exp(-0.5 * x * x) / s[live]), axis=-1)
        new = m[live] - f / df
        moving = new > m[live]
        m[live[moving]] = new[moving]
        live = live[moving]
    out[easy] = m
    rest = ~easy & (count > 0)
    if live.size:  # not settled: the bisection (never seen on the stored set)
        rest[np.flatnonzero(easy)[live]] = True
    if np.any(rest):
        out[rest] = _mixture_medians_reference(sd[rest])
    return out


def _mixture_medians_reference(sd: np.ndarray) -> np.ndarray:
    """:func:`mixture_median` of every row of ``sd`` (D, G), the bisections side by side."""
    finite = np.all(np.isfinite(sd), axis=-1)
    if not np.all(finite):  # rows with unidentifiable geometries: the per-row bisection
        out = np.empty(len(sd))
        out[~finite] = [mixture_median(row) for row in sd[~finite]]
        if np.any(finite):
            out[finite] = _mixture_medians_reference(sd[finite])
        return out
    lo = np.zeros(len(sd))
    hi = 10.0 * sd.max(axis=-1)
    live = np.arange(len(sd))
    for _ in range(100):
        mid = 0.5 * (lo[live] + hi[live])
        # a row whose midpoint is one of its ends has converged: its later steps change
        # nothing, so dropping it leaves the result of all 100 steps
        moving = (mid != lo[live]) & (mid != hi[live])
        live, mid = live[moving], mid[moving]
        if not live.size:
            break
        below = np.mean(2.0 * ndtr(mid[:, None] / sd[live]) - 1.0, axis=-1) < 0.5
        lo[live] = np.where(below, mid, lo[live])
        hi[live] = np.where(below, hi[live], mid)
    return 0.5 * (lo + hi)


def _summaries(geo: _Geometry, per: dict, reference: bool) -> list[dict]:
    """:func:`bound_summary` of each design of a stack of per-geometry columns (D, G)."""
    mean_abs = np.sqrt(2.0 / np.pi)
    cols: dict[str, np.ndarray] = {}
    for (label, _), sel in zip(_GROUPS, geo.masks, strict=True):
        # contiguous rows: a mean over a row is then numpy's pairwise sum of that row alone
        # (a boolean selection on the last axis is laid out column by column)
        if not np.any(sel):  # an empty group (a run on a few samples): no summary
            for name in ("wall_direction_median_error_deg", "wall_direction_mean_error_deg",
                         "wrong_side_fraction", "rp_rms", "diameter_rms"):
                cols[f"{name}{label}"] = np.full(len(per["J"]), np.nan)
            continue
        c = {k: np.ascontiguousarray(per[k][:, sel])
             for k in ("crb_direction_deg", "wrong_side_union", "crb_rp", "crb_diameter_um")}
        medians = _mixture_medians_reference if reference else _mixture_medians
        cols[f"wall_direction_median_error_deg{label}"] = medians(c["crb_direction_deg"])
        cols[f"wall_direction_mean_error_deg{label}"] = mean_abs * np.mean(
            c["crb_direction_deg"], axis=-1)
        cols[f"wrong_side_fraction{label}"] = np.mean(c["wrong_side_union"], axis=-1)
        cols[f"rp_rms{label}"] = np.sqrt(np.mean(c["crb_rp"] ** 2, axis=-1))
        cols[f"diameter_rms{label}"] = np.sqrt(np.mean(c["crb_diameter_um"] ** 2, axis=-1))
    cols["distance_rms"] = np.sqrt(np.mean(per["crb_distance_um"] ** 2, axis=-1))
    cols["omega_mean_abs_error"] = mean_abs * np.mean(per["crb_omega"], axis=-1)
    cols["speed_mean_rel_error"] = mean_abs * np.mean(per["crb_flow_speed_rel"], axis=-1)
    per = {k: np.ascontiguousarray(v) for k, v in per.items()}
    j = per["J"]
    if j.shape[-1] == 4:  # frozen robot: (theta, rp, d, u), the recipe's prior
        vt = van_trees_bound(j, geo.prior, geo.prior_weights)
        cols["rp_rms_van_trees"], cols["diameter_rms_van_trees"] = vt[:, 1], vt[:, 2]
    else:
        cols["rp_rms_van_trees"] = cols["diameter_rms_van_trees"] = np.full(len(j), np.nan)
    cols["direction_bound_quantile_0.9_deg"] = np.quantile(per["crb_direction_deg"], 0.9,
                                                           axis=-1)
    return [{k: float(v[i]) for k, v in cols.items()} for i in range(len(j))]


# --------------------------------------------------------------------------- reference
#: Designs of a turning batch evaluated together (bounds the memory to about 30 MB).
_TURNING_CHUNK = 8


def _turning_batch_reference(geo: _Geometry, arrays, n: int, s: float,
                             sd: np.ndarray) -> dict:
    """:func:`_turning_batch` by the previous arithmetic (:func:`bound_rows_reference`).

    The turning robot's J and wrong-side distances, a chunk of designs at a time: the
    equations of :func:`~noisekit.sensor.forward.turning_derivatives`,
    ``turning_readings`` and ``side_flip.turning_wrong_side_alternatives`` with the
    per-design window, oscillators and noise as leading arrays, every row (five derivatives,
    the mean readings, the two alternatives) evaluated at the sensors by one matrix product
    (the same complex product as the per-design path: a real one changes the last digits,
    which the near-singular J of the shortest windows amplifies to 1e-6)."""
    modes, omega, u, d_rp, d_d = geo.scaled(s)
    k = np.arange(modes.shape[-1])
    phases = np.exp(1j * np.outer(k, 2.0 * np.pi * np.arange(n) / n))
    js, d2s = [], []
    by_interval, order = _by_interval(arrays)
    for interval, idx in by_interval.items():
        shared = _TurningShared(geo, modes, omega, interval, k)
        for lo in range(0, len(idx), _TURNING_CHUNK):
            chunk = [arrays[i] for i in idx[lo: lo + _TURNING_CHUNK]]
            j, d2 = _turning_chunk(shared, chunk, n, modes, omega, u, d_rp, d_d, k, phases,
                                   sd[idx[lo: lo + _TURNING_CHUNK]])
            js.append(j)
            d2s.append(d2)
    back = np.argsort(order)
    return _finish(geo, np.concatenate(js)[back], np.concatenate(d2s)[back], u,
                   ("theta", "omega", "rp", "d", "u"), True)


class _TurningShared:
    """What the designs of a turning batch with one window interval share: the windows'
    phases exp(i k (psi_0 + omega t_j)) of the true and the two wrong-side orientations."""

    WINDOWS = 2

    def __init__(self, geo, modes, omega, interval, k):
        self.starts = interval * np.arange(self.WINDOWS)

        def phase(psi, om):  # (1, G, W, 1, K + 1)
            return np.exp(1j * k * (psi[:, None, None, None] + om[:, None, None, None]
                                    * self.starts[:, None, None]))[None]

        self.w = np.where(k == 0, 1.0, 2.0)
        self.phase = phase(geo.psi, omega)
        self.phase_turned = phase(geo.psi + np.pi, omega)
        self.phase_mirror = phase(geo.psi + np.pi, -omega)
        self.d_w = modes[None, :, None]
        self.omega_factor = self.d_w * self.w * k * self.phase  # (1, G, W, 2, K + 1)


def _window_b_subset(x: np.ndarray) -> np.ndarray:
    """:func:`~noisekit.sensor.forward._window_b`, its series evaluated only
    where it is used (the same operations element by element, so the same values)."""
    small = np.abs(x) < _SERIES_LIMIT
    out = np.empty(x.shape, dtype=complex)
    xs = x[small]
    series = np.zeros(xs.shape, dtype=complex)
    term = np.ones(xs.shape, dtype=complex)
    for m in range(_SERIES_TERMS):
        series += term / (m + 2)
        term = term * (1j * xs) / (m + 1)
    out[small] = series
    xl = x[~small]
    e = np.exp(1j * xl)
    out[~small] = e / (1j * xl) + (e - 1.0) / xl**2
    return out


def _turning_chunk(sh: _TurningShared, arrays, n, modes, omega, u, d_rp, d_d, k, phases,
                   sd):
    osc = [[a.design.oscillator(x) for x in AXES] for a in arrays]
    om2 = np.array([[o.omega2 for o in pair] for pair in osc])[:, None, :, None]  # (D,1,2,1)
    gam = np.array([[o.gamma for o in pair] for pair in osc])[:, None, :, None]
    t = np.array([a.time for a in arrays])[:, None, None, None]  # (D, 1, 1, 1)
    nu = (k * omega[:, None])[None, :, None, :]  # (1, G, 1, K + 1)
    w = sh.w

    def response(nu):  # chi and A (the window average): (D, G, 2 or 1, K + 1)
        chi = om2 / (om2 - nu**2 + 1j * gam * nu)
        half = 0.5 * nu * t
        return chi, np.exp(1j * half) * np.sinc(half / np.pi)

    chi, avg = response(nu)
    lag = (sh.starts - t[:, 0, 0])[:, None, :, None, None]  # (D, 1, W, 1, 1), t_ref = t
    chi_avg = chi * avg
    common = (w * chi * avg)[:, :, None] * sh.phase  # (D, G, W, 2, K + 1)
    dchi = chi**2 * (2.0 * nu - 1j * gam) / om2
    drift = (1j * chi * t * _window_b_subset(nu * t))[:, :, None]
    rows = np.empty(common.shape[:2] + (8,) + common.shape[2:], dtype=complex)
    base = np.multiply(sh.d_w, common, out=rows[:, :, 5])
    np.multiply(-1j * k, base, out=rows[:, :, 0])
    np.multiply(sh.omega_factor, 1j * chi_avg[:, :, None] * lag + drift
                + (dchi * avg)[:, :, None], out=rows[:, :, 1])
    np.multiply(d_rp[None, :, None], common, out=rows[:, :, 2])
    np.multiply(d_d[None, :, None], common, out=rows[:, :, 3])
    np.divide(base, u[None, :, None, None, None], out=rows[:, :, 4])
    # the wrong-side alternatives: turned by pi (same omega), and the mirror image (negated,
    # turning at -omega)
    np.multiply(sh.d_w, (chi_avg * w)[:, :, None] * sh.phase_turned, out=rows[:, :, 6])
    chi_m, avg_m = response(-nu)
    np.multiply(sh.d_w, (chi_m * avg_m * w)[:, :, None] * sh.phase_mirror, out=rows[:, :, 7])
    np.negative(rows[:, :, 7], out=rows[:, :, 7])
    # one product per design (a design's digits must not depend on the batch)
    x = np.stack([np.real(r.reshape(-1, r.shape[-1]) @ phases).reshape(r.shape[:-1] + (n,))
                  for r in rows])
    # window whitening M (R, W), M^T M = C^+, per design
    m = np.stack([noise_whitener(correlation_of(a.window_correlation, sh.WINDOWS)) for a in arrays])
    x = np.concatenate([x[:, :, :5], x[:, :, 6:] - x[:, :, 5:6]], axis=2)  # derivs, deltas
    m = m[:, None, None, :, :, None, None]  # (D, 1, 1, R, W, 1, 1)
    y = m[:, :, :, :, 0] * x[:, :, :, None, 0]
    for i in range(1, sh.WINDOWS):
        y = y + m[:, :, :, :, i] * x[:, :, :, None, i]  # (D, G, P + A, R, 2, n)
    y = np.swapaxes(y, -3, -2)
    y = np.swapaxes(y.reshape(*y.shape[:-2], -1), -3, -2)  # (D, G, 2, P + A, R n)
    deriv = y[..., :5, :]
    j = _weigh(deriv @ np.swapaxes(deriv, -1, -2), sd)
    d2 = _weigh(np.sum(y[..., 5:, :] ** 2, axis=-1)[..., None], sd)[..., 0]
    return j, d2
