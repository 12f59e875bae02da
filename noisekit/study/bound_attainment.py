"""How close the efficient estimators come to the information bound, geometry by geometry.

For one design and averaging time, robot frozen: the Monte Carlo of the efficient estimators
(:mod:`noisekit.study.montecarlo`) beside the bounds of the same readings
(:mod:`noisekit.study.design_bounds`). Per geometry: the RMS direction error over the noise
realizations, leaving out wrong-side estimates (> 90 deg off), divided by the Cramer-Rao
bound; the rp and diameter RMS divided by their local bounds, for the efficient family's
posterior means and for the joint maximum likelihood (:func:`ml_errors`). Over the set: the
wrong-side fraction against the ideal detector's, and the rp and diameter RMS against the
Van Trees bound. The issue's goals are stated where the ratios are used (report page).

Oracles (:func:`oracle_directions`): on the same readings (same seeds and draws, so every
comparison is paired), two estimators that know everything but the direction: the maximum
likelihood with the exact template, and the posterior mean under a uniform prior on the
direction. With the rest known, the direction's bound is 1 / sqrt(J_theta theta); for the
frozen robot theta is orthogonal to (rp, d, u) in J (the wall-frame shape is real, its
rotation derivative imaginary), so that is the Cramer-Rao bound above (to 1e-14 on the
stored set). Where the oracles' ratio to the bound exceeds the goal's 1.3 too, the local
bound is not attained at that SNR by estimators that know more than any real one (the
threshold effect: competing lobes of the likelihood in the direction).

Ambiguity (:func:`ambiguity_diagnosis`): where the efficient estimator fails the goal and
the oracles do not, whether its outlying draws are the data's (the joint likelihood with the
shape unknown is higher in the wrong mode: no maximum-likelihood search can avoid them) or
its search's (a better fit near the truth exists), and what a global joint ML would score.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import chi2

from ..estimation.evaluation import truth
from ..estimation.fisher import recipe_prior_information
from ..estimation.fourier import fourier_coefficients
from ..estimation.paper.orientation import angle_error
from ..sensor.design import SensorDesign
from ..sensor.forward import evaluate_modes
from ..validation import require_count, require_seed
from .design_bounds import SENSITIVITY_MODES, bound_summary, bounds_per_geometry
from .flow import FlowSet
from .montecarlo import efficient_on_array, monte_carlo
from .sensor_array import SensorArray
from .tracking import rms_right_side

__all__ = ["efficiency_study", "oracle_directions", "oracle_columns", "oracle_summary",
           "chance_exceedance", "ambiguity_diagnosis", "bayes_directions", "ml_errors",
           "local_outliers"]


#: Modes of the oracles' template: the bounds' truncation (modes above are below 5e-9 Pa in
#: the stored set, 1e-7 of the smallest noise s.d. here).
ORACLE_MODES = SENSITIVITY_MODES
#: Nodes of the oracles' global grid over the rotation (0.70 deg apart). The log-likelihood
#: is a trigonometric polynomial of degree max(K, n floor(2 K / n)) (30 for n = 30, K = 24):
#: the grid resolves it with 17 nodes per period of its highest harmonic.
ORACLE_GRID = 512
ORACLE_NEWTON = 3
#: A sharp posterior lobe (sigma = 1 / sqrt(-L''(delta_ML)) below the global step h) is
#: integrated on a local grid out to this many global steps from the ML (6 sigma or more:
#: the lobe's tail there is below exp(-18) of its peak).
ORACLE_LOBE_HALF_WIDTH = 6
#: The issue's goal: right-side RMS direction error at most this times the bound.
GOAL_RATIO = 1.3
#: The issue's goal for rp and the diameter where their local bounds are below 0.05 and
#: 0.5 um: RMS at most this times the bound.
LOCAL_GOAL_RATIO = 1.5
#: :func:`local_outliers`: an ML draw is an outlier when its error exceeds this many local
#: bounds (for an efficient estimator a 3-sigma draw has probability 2.7e-3, 0.08 in 30).
LOCAL_OUTLIER_SIGMAS = 3.0
#: :func:`local_outliers`: fits whose costs (-log L) differ by less than this are equally
#: good (a likelihood ratio of 1.001).
LOCAL_TIE = 1e-3
#: :func:`ambiguity_diagnosis`: a right-side draw (error <= 90 deg) is an outlier when its
#: direction error exceeds this, deg (the failures' outliers are 75-89 deg off; the right-side
#: errors of the geometries within the goal are below 3 x 1.3 x 3 = 12 deg at 3 sigma).
OUTLIER_DEG = 30.0
#: Nodes of :func:`bayes_directions`' grid over the direction, 1 deg apart. Where the bound
#: is below 3 deg the lobes' s.d. is 0.4-3 deg at the diagnosed times; the trapezoid rule's
#: relative error on a Gaussian lobe's mass is 2 exp(-2 pi^2 sd^2 / h^2): 5% at 0.43 deg,
#: 1e-8 at 1 deg, far below the factors that decide between a lobe and its look-alike.
BAYES_GRID = 360
#: :func:`bayes_directions` leaves out the nodes whose evidence is capped this far (in log)
#: below the best: together under 360 exp(-50) = 7e-20 of the posterior mass.
BAYES_NEGLIGIBLE = 50.0


def efficiency_study(flow: FlowSet, design: SensorDesign, times, *, realizations: int = 30,
                     seed: int = 0, oracle: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(summary, per-geometry frame) over ``times`` (s) for the frozen robot.

    With ``oracle`` (default) both frames also carry the oracles' columns on the same
    readings (:func:`oracle_columns`, :func:`oracle_summary`; 0.2 to 0.4 s of CPU per time
    for 200 geometries x 30 realizations).
    """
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
        ml = ml_errors(flow, array, samples, realizations=realizations, seed=seed)
        g["rp_ratio_ml"] = np.sqrt(np.mean(ml["rp"] ** 2, axis=1)) / g["crb_rp"]
        g["diameter_ratio_ml"] = (np.sqrt(np.mean(ml["diameter"] ** 2, axis=1))
                                  / g["crb_diameter_um"])
        if oracle:
            o = oracle_directions(flow, array, samples, realizations=realizations, seed=seed)
            for key, v in oracle_columns(o, g["crb_direction_deg"].to_numpy()).items():
                g[key] = v
            g["right_side_count"] = (~wrong).sum(axis=1)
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
            **_local_fractions(rp_tight, "rp"), **_local_fractions(d_tight, "diameter"),
            **local_outliers(ml, samples, g),
            "rp_rms": float(np.sqrt(np.mean(rp_err**2))),
            "rp_rms_ml": float(np.sqrt(np.mean(ml["rp"] ** 2))),
            "diameter_rms_ml": float(np.sqrt(np.mean(ml["diameter"] ** 2))),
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
        if oracle:
            summary[-1].update(oracle_summary(tight))
    return pd.DataFrame(summary), pd.concat(per_geometry, ignore_index=True)


def _local_fractions(tight: pd.DataFrame, name: str) -> dict:
    """Over the geometries ``tight`` (whose local bound of ``name``, rp or diameter, is below
    the goal's threshold): the fraction whose RMS is within ``LOCAL_GOAL_RATIO`` times the
    bound, and the largest ratio, for the posterior mean and the ML."""
    out = {}
    for suffix in ("", "_ml"):
        r = tight[f"{name}_ratio{suffix}"]
        out[f"{name}{suffix}_fraction_within_{LOCAL_GOAL_RATIO:g}"] = (
            float((r <= LOCAL_GOAL_RATIO).mean()) if len(r) else float("nan"))
        out[f"{name}{suffix}_ratio_max_there"] = float(r.max()) if len(r) else float("nan")
    return out


def oracle_columns(errors: dict[str, np.ndarray], crb_deg: np.ndarray) -> dict:
    """Per geometry, from :func:`oracle_directions`' errors (rad, (G, R)) and the bound
    (deg, (G,)): each oracle's right-side RMS over the bound (``oracle_ml_direction_ratio``,
    ``oracle_mmse_direction_ratio``; the efficient estimator's metric) and wrong-side
    fraction, and the posterior mean's RMS over every estimate, wrong-side ones included,
    over the bound (``oracle_mmse_direction_ratio_all``: its optimality is about all of
    them, the goal's metric leaves some out)."""
    out = {}
    for name in ("ml", "mmse"):
        err = np.degrees(np.abs(errors[name]))
        wrong = err > 90.0
        out[f"oracle_{name}_direction_ratio"] = rms_right_side(err, wrong) / crb_deg
        out[f"oracle_{name}_wrong_side"] = wrong.mean(axis=1)
        out[f"oracle_{name}_right_side_count"] = (~wrong).sum(axis=1)
    err = np.degrees(errors["mmse"])
    out["oracle_mmse_direction_ratio_all"] = np.sqrt(np.mean(err**2, axis=1)) / crb_deg
    return out


def chance_exceedance(count, ratio: float = GOAL_RATIO) -> np.ndarray:
    """P(RMS of N Gaussian errors > ``ratio`` x their s.d.) = P(chi2_N > ratio^2 N) for
    N = ``count``: the chance that an estimator at the bound misses the goal in the Monte
    Carlo (0.011 for N = 30); NaN where N = 0."""
    n = np.asarray(count, dtype=float)
    return np.where(n > 0, chi2.sf(ratio**2 * n, np.maximum(n, 1.0)), np.nan)


def oracle_summary(tight: pd.DataFrame, ratio: float = GOAL_RATIO) -> dict:
    """Over the geometries ``tight`` (rows of the per-geometry frame, those whose bound is
    below 3 deg): the fraction within ``ratio`` for the efficient estimator and the two
    oracles; the number of failures of each and how many of the efficient estimator's are
    the oracles' too; the oracles' median ratios; the failures expected by Monte Carlo
    chance alone for an estimator at the bound (:func:`chance_exceedance` summed over the
    geometries, N their efficient estimator's right-side counts, ``right_side_count``)."""
    fail = {"efficient": tight["direction_ratio"].to_numpy() > ratio,
            "oracle_ml": tight["oracle_ml_direction_ratio"].to_numpy() > ratio,
            "oracle_mmse": tight["oracle_mmse_direction_ratio"].to_numpy() > ratio}
    out = {}
    for name in ("oracle_ml", "oracle_mmse"):
        r = tight[f"{name}_direction_ratio"]
        out[f"{name}_direction_ratio_median"] = float(r.median())
        out[f"{name}_direction_ratio_max"] = float(r.max())
        out[f"{name}_fraction_within_{ratio:g}"] = float((r <= ratio).mean())
    out["oracle_mmse_direction_ratio_all_median"] = float(
        tight["oracle_mmse_direction_ratio_all"].median())
    for name, f in fail.items():
        out[f"{name}_failures"] = int(f.sum())
    out["efficient_failures_also_oracle_ml"] = int((fail["efficient"] & fail["oracle_ml"]).sum())
    out["efficient_failures_also_oracle_mmse"] = int((fail["efficient"]
                                                      & fail["oracle_mmse"]).sum())
    out["efficient_failures_also_either_oracle"] = int(
        (fail["efficient"] & (fail["oracle_ml"] | fail["oracle_mmse"])).sum())
    out["failures_expected_by_chance"] = float(np.nansum(chance_exceedance(
        tight["right_side_count"].to_numpy(), ratio)))
    return out


def oracle_directions(flow: FlowSet, array: SensorArray, samples: pd.DataFrame, *,
                      realizations: int = 30, seed: int = 0) -> dict[str, np.ndarray]:
    """The oracles' direction errors on the Monte Carlo's first-window readings.

    An oracle knows everything but the direction: the noise-free readings of the array for
    the geometry (pattern shape and amplitude, with its sign), up to a rotation delta of the
    robot. With mu(delta) the mean readings at orientation psi + delta (``mean_readings``,
    modes k <= ``ORACLE_MODES``) and w_s = 1 / sigma_s^2 the design's noise, the exact
    log-likelihood of the readings f (2, n) is, up to a constant,

        L(delta) = sum_s w_s [f_s . mu_s(delta) - |mu_s(delta)|^2 / 2]
                 = Re sum_k gamma_k exp(i k delta),                                (OL)

    with the linear part's gamma_k = sum_s w_s C_{s,k} conj(F_s[k mod n]) (C_{s,k} =
    c_k D_{s,k} exp(i k psi) the readings' mode coefficients, F_s the DFT of f_s over the
    sensors) and the quadratic part 2 pi / n periodic (rotating by one sensor spacing
    permutes the sensors), harmonics k = m n (m <= 2 K / n), read off its values at
    2 floor(2 K / n) + 1 nodes of one period. Two estimators of delta:

    * ``ml``: the maximum of (OL) (the matched filter with the exact template): the higher
      of the two highest peaks of a global grid of ``ORACLE_GRID`` nodes, each refined by
      ``ORACLE_NEWTON`` Newton steps from its parabola's vertex.
    * ``mmse``: the posterior mean on the circle under a uniform prior, arg int exp(L)
      exp(i delta) d delta: the trapezoid rule on the global grid where the lobe at the ML
      is at least a grid step wide (relative error below 2 exp(-2 pi^2) = 5e-9 for a
      Gaussian lobe); otherwise the lobe on a local grid of steps h / 2^j <= sigma out to
      +- ``ORACLE_LOBE_HALF_WIDTH`` h, the global nodes outside it for the rest. It
      minimises the mean of |exp(i theta_hat) - exp(i theta)|^2 = 4 sin^2(e / 2) (e^2 for
      small errors e) over the prior, i.e. over the robot's orientation, among all
      estimators with everything else known.

    The readings are the Monte Carlo's (:func:`~noisekit.study.montecarlo.monte_carlo`):
    the same generator (``SeedSequence(seed, spawn_key=(n,))``) and the same draws through
    ``SensorArray._readings`` for both windows, of which the first is used. ``samples``
    must be the test split or a prefix of it (a prefix's first-window draws are the
    split's). Frozen robot only (``rotation=False``).

    Returns the signed direction errors theta_hat - theta_true (rad, wrapped to [-pi, pi))
    of both oracles, (G, R) each (keys ``ml``, ``mmse``), and ``sharp`` (G, R): where the
    local grid was used.
    """
    if array.rotation:
        raise ValueError("oracle_directions needs a frozen robot (rotation=False)")
    if not array.noise:
        raise ValueError("oracle_directions needs noisy readings (noise=True)")
    realizations = require_count("realizations", realizations, 1)
    seed = require_seed("seed", seed)
    modes = flow.modes[flow.rows(samples.index)]
    psi = samples["psi"].to_numpy()
    f0 = _first_window_readings(flow, array, samples, realizations, seed)  # (G, R, 2, n)
    gamma = _likelihood_series(modes[..., : ORACLE_MODES + 1], psi, f0,
                               1.0 / array.noise_sd() ** 2)
    gamma = gamma.reshape(-1, gamma.shape[-1])
    delta_ml, delta_mmse, sharp = _oracles(gamma)
    shape = f0.shape[:2]
    # the readings look like the robot turned by delta: theta_hat = theta_true - delta
    return {"ml": angle_error(-delta_ml, 0.0).reshape(shape),
            "mmse": angle_error(-delta_mmse, 0.0).reshape(shape),
            "sharp": sharp.reshape(shape)}


def _first_window_readings(flow: FlowSet, array: SensorArray, samples: pd.DataFrame,
                           realizations: int, seed: int) -> np.ndarray:
    """The Monte Carlo's first-window readings (G, R, 2, n), Pa, of ``samples`` (the test
    split or a prefix of it): the same generator and draws as
    :func:`~noisekit.study.montecarlo.monte_carlo`."""
    modes = flow.modes[flow.rows(samples.index)]
    psi, omega = samples["psi"].to_numpy(), samples["omega"].to_numpy()
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(array.n,)))
    return array.readings(modes, psi, omega, realizations, rng, 1.0, check=False)[0]


def ml_errors(flow: FlowSet, array: SensorArray, samples: pd.DataFrame, *,
              realizations: int = 30, seed: int = 0) -> dict[str, np.ndarray]:
    """The joint maximum likelihood's (estimator b, ``method="ml"``) rp and diameter errors
    (estimate - truth; dimensionless and um, (G, R) each, keys ``rp``, ``diameter``) on the
    Monte Carlo's first-window readings (:func:`_first_window_readings`; frozen robot), with
    the fits (``fit``: :meth:`~noisekit.estimation.efficient.likelihood.PatternLikelihood.ml_fit`,
    flattened (G R,)) and the readings' coefficients
    and weights (``c``, ``w``) for :func:`local_outliers`.

    Beside the efficient family's posterior means: the ML is asymptotically unbiased and
    efficient, so it is the estimator to hold to the local bounds where they are small; the
    posterior mean minimises the mean-square error over the prior instead, and shrinks
    towards the prior's bulk where the likelihood's ridge in (rp, d) is curved."""
    est = efficient_on_array(flow, array)
    f = _first_window_readings(flow, array, samples, realizations, seed)
    shape = f.shape[:2]
    w = array.n / array.noise_sd() ** 2
    c = fourier_coefficients(f.reshape(-1, 2, array.n), est.modes, check=False)[..., 1:]
    fit = est.likelihood.ml_fit(c, w)  # the estimator's fit, with its cost (AC)
    return {"rp": fit["rp"].reshape(shape) - samples["relative_position"].to_numpy()[:, None],
            "diameter": fit["d"].reshape(shape) - samples["d"].to_numpy()[:, None],
            "fit": fit, "c": c, "w": w, "estimator": est}


def local_outliers(ml: dict, samples: pd.DataFrame, per_geometry: pd.DataFrame, *,
                   sigmas: float = LOCAL_OUTLIER_SIGMAS) -> dict:
    """Why the ML misses the local goal where it does: its outlying draws, the data's or
    the search's.

    For rp and for d: the geometries whose local bound is below the goal's threshold and
    whose ML ratio exceeds ``LOCAL_GOAL_RATIO`` (``per_geometry``: one time's rows of
    :func:`efficiency_study`); their draws with an ML error above ``sigmas`` bounds. On each,
    the joint fit (AC) from the truth (theta_true and its half-turn, the true rp and d) by
    the estimator's Gauss-Newton. A search failure is a draw where that fit is better than
    the ML (cost lower by more than ``LOCAL_TIE``) and within ``sigmas`` bounds of the
    truth: a better search would have removed the outlier. Every other draw is the
    likelihood's own: the maximum in the basin of the truth lies more than ``sigmas`` bounds
    from it, or fits no better than the ML's far point (the local bound, the curvature at
    the truth, does not describe the likelihood at this SNR: a threshold effect of the
    nonlinear (rp, d) model). ``ml``: :func:`ml_errors` of the same time. Returns, per
    parameter (prefix ``rp_ml_`` / ``diameter_ml_``): ``failing`` geometries,
    ``outliers``, ``likelihood_outliers`` (data) and ``search_failures``."""
    est, c, w, fit = ml["estimator"], ml["c"], ml["w"], ml["fit"]
    realizations = ml["rp"].shape[1]
    true = truth(samples)
    out = {}
    for name, bound, threshold in (("rp", "crb_rp", 0.05), ("diameter", "crb_diameter_um", 0.5)):
        crb = per_geometry[bound].to_numpy()
        failing = (crb < threshold) & (per_geometry[f"{name}_ratio_ml"].to_numpy()
                                       > LOCAL_GOAL_RATIO)
        z = np.abs(ml[name]) / crb[:, None]
        rows = np.flatnonzero((failing[:, None] & (z > sigmas)).ravel())
        g = rows // realizations
        theta = true["theta_wall_true"].to_numpy()[g]
        rp, d = samples["relative_position"].to_numpy()[g], samples["d"].to_numpy()[g]
        if rows.size:
            near = est.likelihood.best_fit(c[rows], w, [(theta, rp, d), (theta + np.pi, rp, d)])
            key, value = ("rp", rp) if name == "rp" else ("d", d)
            close = np.abs(near[key] - value) <= sigmas * crb[g]
            data = ~((near["cost"] < fit["cost"][rows] - LOCAL_TIE) & close)
        else:
            data = np.zeros(0, dtype=bool)
        out.update({f"{name}_ml_failing": int(failing.sum()),
                    f"{name}_ml_outliers": int(rows.size),
                    f"{name}_ml_likelihood_outliers": int(data.sum()),
                    f"{name}_ml_search_failures": int((~data).sum())})
    return out


def _likelihood_series(modes: np.ndarray, psi: np.ndarray, f: np.ndarray,
                       w: np.ndarray) -> np.ndarray:
    """gamma_k, k = 0..Kmax, of (OL) for readings ``f`` (G, R, 2, n) of geometries with
    vessel-frame ``modes`` (G, 2, K + 1) at orientations ``psi`` (G,), weights ``w`` (2,)
    = 1 / sigma_s^2 (Pa^-2). The constant term is dropped (gamma_0 = 0)."""
    n, kk = f.shape[-1], modes.shape[-1] - 1
    k = np.arange(kk + 1)
    c = modes * np.where(k == 0, 1.0, 2.0) * np.exp(1j * k * psi[:, None, None])  # C_{s,k}
    spectrum = np.fft.fft(f, axis=-1)[..., k % n]  # F_s[k mod n], (G, R, 2, K + 1)
    linear = np.einsum("s,gsk,grsk->grk", w, c, np.conj(spectrum))
    harmonics = 2 * kk // n  # the quadratic part's harmonics m n, m = 0..harmonics
    p = 2 * harmonics + 1
    nodes = 2.0 * np.pi * np.arange(p) / (n * p)
    mu = evaluate_modes(modes[:, None], psi[:, None] + nodes, n, check=False)  # (G, P, 2, n)
    energy = np.einsum("s,gpsj->gp", w, mu**2)
    e = np.fft.fft(energy, axis=-1) / p  # e_m, sum_m e_m exp(i m n delta)
    kmax = max(kk, n * harmonics)
    gamma = np.zeros(f.shape[:2] + (kmax + 1,), dtype=complex)
    gamma[..., : kk + 1] = linear
    for m in range(1, harmonics + 1):  # -|mu|^2 / 2 = -(e_0 + 2 Re sum_m e_m ...) / 2
        gamma[..., m * n] -= e[:, None, m]
    gamma[..., 0] = 0.0
    return gamma


def _series_at(gamma: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, ...]:
    """(L, L', L'') of L(delta) = Re sum_k gamma_k exp(i k delta) for ``gamma`` (B, K + 1)
    at ``delta`` (B, C)."""
    k = np.arange(gamma.shape[-1], dtype=float)
    e = np.exp(1j * delta[..., None] * k) * gamma[:, None, :]
    return e.real.sum(axis=-1), -(e.imag @ k), -(e.real @ k**2)


def _oracles(gamma: np.ndarray):
    """(delta_ML, delta_MMSE, sharp) for the series ``gamma`` (B, K + 1) of (OL)."""
    q = ORACLE_GRID
    h = 2.0 * np.pi / q
    spectrum = np.zeros((len(gamma), q // 2 + 1), dtype=complex)
    spectrum[:, : gamma.shape[-1]] = gamma
    grid = np.fft.irfft(spectrum, n=q, axis=-1) * (q / 2.0)  # L at delta_q = q h, (B, Q)
    rows = np.arange(len(grid))
    # The grid's two highest peaks, each refined by Newton on L' = 0 from the vertex of the
    # parabola through its three nodes; the higher maximum wins.
    padded = np.concatenate([grid[:, -1:], grid, grid[:, :1]], axis=-1)
    peak = (grid >= padded[:, :-2]) & (grid > padded[:, 2:])
    height = np.where(peak, grid, -np.inf)
    first = np.argmax(height, axis=-1)
    height[rows, first] = -np.inf
    top = np.stack([first, np.argmax(height, axis=-1)], axis=-1)  # (B, 2)
    up, down = padded[rows[:, None], top + 2], padded[rows[:, None], top]
    mid = grid[rows[:, None], top]
    drop = 2.0 * mid - up - down
    vertex = np.where(drop > 0, 0.5 * (up - down) / np.where(drop > 0, drop, 1.0), 0.0)
    delta = h * (top + np.clip(vertex, -0.5, 0.5))
    for _ in range(ORACLE_NEWTON):
        _, g1, g2 = _series_at(gamma, delta)
        step = np.where(g2 < 0, -g1 / np.where(g2 < 0, g2, -1.0), np.sign(g1) * h)
        delta = delta + np.clip(step, -h, h)
    value, _, curvature = _series_at(gamma, delta)  # (a start off a peak climbs to one)
    best = np.argmax(value, axis=-1)[:, None]
    ml = np.take_along_axis(delta, best, axis=-1)[:, 0]
    top_value = np.take_along_axis(value, best, axis=-1)[:, 0]
    curvature = np.take_along_axis(curvature, best, axis=-1)[:, 0]
    sigma = 1.0 / np.sqrt(np.maximum(-curvature, 1e-300))
    # the posterior, relative to its maximum (weights <= 1 up to the Newton's last digits)
    weight = np.exp(grid - top_value[:, None], out=grid)
    sharp = np.flatnonzero(sigma < h)
    half = ORACLE_LOBE_HALF_WIDTH
    if sharp.size:  # the lobe's global nodes, |delta_q - ML| <= half h, give way to a local grid
        centre = ml[sharp] / h
        near = np.round(centre)[:, None] + np.arange(-half - 1, half + 2)
        inside = np.abs(near - centre[:, None]) <= half
        weight[sharp[:, None], np.mod(near, q).astype(int)] *= ~inside
    nodes = h * np.arange(q)
    mean = (weight @ np.cos(nodes) + 1j * (weight @ np.sin(nodes))) * h
    if sharp.size:
        # shared local nodes ML + offsets, spaced at most the narrowest lobe's sigma (trapezoid
        # error below 2 exp(-2 pi^2) relative for a Gaussian lobe) by halvings of h
        step = h / 2.0 ** np.ceil(np.log2(h / np.min(sigma[sharp])))
        offsets = step * np.arange(-round(half * h / step), round(half * h / step) + 1)
        k = np.arange(gamma.shape[-1])
        shifted = gamma[sharp] * np.exp(1j * k * ml[sharp, None])  # (S, K + 1)
        local = np.real(shifted @ np.exp(1j * np.outer(k, offsets)))  # L(ML + offsets)
        lw = np.exp(local - top_value[sharp, None], out=local)
        mean[sharp] += (lw @ np.exp(1j * offsets)) * np.exp(1j * ml[sharp]) * step
    sharp_mask = np.zeros(len(grid), dtype=bool)
    sharp_mask[sharp] = True
    return np.mod(ml, 2.0 * np.pi), np.mod(np.angle(mean), 2.0 * np.pi), sharp_mask


def ambiguity_diagnosis(flow: FlowSet, design: SensorDesign, times, *, realizations: int = 30,
                        seed: int = 0, threshold_deg: float = OUTLIER_DEG,
                        geometries=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Why the efficient estimator misses the goal where it does: (summary, per-draw frame).

    On the efficiency study's own draws (the Monte Carlo's first-window readings, as
    :func:`oracle_directions`; the efficient estimator's direction depends on them alone),
    for every geometry whose bound is below 3 deg and whose ratio (:func:`efficiency_study`'s
    ``direction_ratio``) exceeds ``GOAL_RATIO``, every draw with a right-side error above
    ``threshold_deg`` (deg; right side: at most 90 deg) is an outlier. On each outlier the
    joint model (ML) of :mod:`noisekit.estimation.efficient.estimator` is fitted by the
    estimator's own Gauss-Newton (surrogate, weights w_s = n / sigma_s^2, bounds on rp and d)
    from two groups of starts (:func:`_mode_fits`): near the truth (theta_true, theta_true + pi;
    the true (rp, d) and the estimator's coarse-grid start) and near the estimate (theta_hat,
    theta_hat + pi; the estimate's (rp, d) and the grid start). Each group's fit is its
    lowest cost

        C = sum_{k=1..M, s} w_s |c_{k,s} - a exp(i k theta) j_s R_{k,s}(rp, d)|^2
          = -log L + const                                                       (AC)

    (the readings' log-likelihood restricted to the modeled modes 1..M: c_k has complex
    Gaussian noise of variance sigma_s^2 / n). The draw is ``data_favoured`` (the data
    favour the wrong mode: every maximum-likelihood estimator, however global its search,
    errs there) where the fit near the estimate has the lower cost, else a search failure
    (a better fit near the truth exists and the estimator missed it).

    A group's best may be its half-turn (at 20 ms one draw's fit near the truth ends 174 deg
    off: the right-side fit there is worse still). The global-ML variant takes, on every
    outlier, the direction of the better of the two fits (every other draw keeps the
    efficient estimator's); its per-geometry ratio is recomputed with the same metric
    (right-side RMS over the bound).

    The Bayes rule (:func:`bayes_directions`: the mode of the direction's marginal posterior
    with rp, d and the amplitude unknown) runs on every draw of the tight geometries. It
    minimises the expected number of outliers over the prior, so its outliers are the ones
    the readings do not resolve; the estimator's that it shares are not the estimator's to
    remove, and its posterior's own expected count says how many to expect.

    ``geometries``: positions in the test split to examine (default all); their readings are
    the split's. Frozen robot. Returns, per time, the summary (``tight`` geometries with
    bound < 3 deg, ``failing`` of them above the goal, ``outliers``, ``data_favoured``,
    ``search_failures``, ``global_ml_failing``; over all draws of the tight geometries:
    ``efficient_outliers`` and ``bayes_outliers`` (right-side errors above ``threshold_deg``)
    with the geometries holding at least one (``efficient_outlier_geometries``,
    ``bayes_outlier_geometries``: each fails the goal, since one 30 deg error among 30 draws
    is an RMS above 1.3 x 3 deg), ``bayes_expected_outliers`` (the posterior's sum of p) and
    ``shared_outlier_draws``) and one row per outlier of a failing geometry (sample,
    realization, the estimate's error, both fits' direction errors (deg), d (um) and costs,
    ``cost_gap`` = C_truth - C_estimate = the log-likelihood ratio in favour of the wrong
    mode, ``bayes_error_deg``).
    """
    realizations = require_count("realizations", realizations, 1)
    seed = require_seed("seed", seed)
    samples = flow.split("test")
    pick = np.arange(len(samples)) if geometries is None else np.asarray(geometries, int)
    sub = samples.iloc[pick]
    true = truth(sub)
    theta_true = np.repeat(true["theta_wall_true"].to_numpy(), realizations)
    rp_true = np.repeat(sub["relative_position"].to_numpy(), realizations)
    d_true = np.repeat(sub["d"].to_numpy(), realizations)
    summary, draws = [], []
    for t in times:
        array = SensorArray(design, float(t), rotation=False)
        est = efficient_on_array(flow, array)
        f0 = _first_window_readings(flow, array, samples, realizations, seed)
        f = f0[pick].reshape(-1, 2, array.n)
        w = array.n / array.noise_sd() ** 2
        e = est.estimate(f, weights=w, check=False)
        err = np.degrees(np.abs(angle_error(e["theta_wall"], theta_true)))
        crb = bounds_per_geometry(flow, array, sub)["crb_direction_deg"].to_numpy()
        shape = (len(sub), realizations)
        ratio = rms_right_side(err.reshape(shape), err.reshape(shape) > 90.0) / crb
        tight = crb < 3.0
        failing = tight & (ratio > GOAL_RATIO)
        # the Bayes rule on every draw of the tight geometries
        rows = np.flatnonzero(np.repeat(tight, realizations))
        c = fourier_coefficients(f[rows], est.modes, check=False)[..., 1:]
        mode, p_out, _ = bayes_directions(est, c, w, threshold_deg=threshold_deg)
        bayes_err = np.full(err.shape, np.nan)
        bayes_err[rows] = np.degrees(np.abs(angle_error(mode, theta_true[rows])))
        bayes_out = (bayes_err > threshold_deg) & (bayes_err <= 90.0)
        eff_out = np.repeat(tight, realizations) & (err > threshold_deg) & (err <= 90.0)
        out = np.flatnonzero(np.repeat(failing, realizations) & (err > threshold_deg)
                             & (err <= 90.0))
        c = fourier_coefficients(f[out], est.modes, check=False)[..., 1:]
        near_truth, near_estimate = _mode_fits(
            est, c, w, (theta_true[out], rp_true[out], d_true[out]),
            (e["theta_wall"][out], e["relative_position"][out], e["diameter"][out]))
        favoured = near_estimate["cost"] < near_truth["cost"]
        best = np.where(favoured, near_estimate["theta"], near_truth["theta"])
        glob = err.copy()
        glob[out] = np.degrees(np.abs(angle_error(best, theta_true[out])))
        g = glob.reshape(shape)
        global_ratio = rms_right_side(g, g > 90.0) / crb
        summary.append({
            "time": float(t), "tight": int(tight.sum()), "failing": int(failing.sum()),
            "outliers": int(out.size), "data_favoured": int(favoured.sum()),
            "search_failures": int((~favoured).sum()),
            "global_ml_failing": int((tight & (global_ratio > GOAL_RATIO)).sum()),
            "efficient_outliers": int(eff_out.sum()),
            "efficient_outlier_geometries": int(eff_out.reshape(shape).any(axis=1).sum()),
            "bayes_outliers": int(bayes_out.sum()),
            "bayes_expected_outliers": float(p_out.sum()),
            "bayes_outlier_geometries": int(bayes_out.reshape(shape).any(axis=1).sum()),
            "shared_outlier_draws": int((bayes_out & eff_out).sum())})
        fit_error = {name: np.degrees(np.abs(angle_error(fit["theta"], theta_true[out])))
                     for name, fit in (("truth", near_truth), ("estimate", near_estimate))}
        draws.append(pd.DataFrame({
            "time": float(t),
            "sample_id": np.repeat(sub["sample_id"].to_numpy(), realizations)[out],
            "realization": out % realizations,
            "crb_direction_deg": np.repeat(crb, realizations)[out],
            "efficient_error_deg": err[out],
            "truth_fit_error_deg": fit_error["truth"],
            "estimate_fit_error_deg": fit_error["estimate"],
            "truth_fit_d_um": near_truth["d"], "estimate_fit_d_um": near_estimate["d"],
            "truth_fit_cost": near_truth["cost"], "estimate_fit_cost": near_estimate["cost"],
            "cost_gap": near_truth["cost"] - near_estimate["cost"],
            "bayes_error_deg": bayes_err[out],
            "data_favoured": favoured}))
    return pd.DataFrame(summary), pd.concat(draws, ignore_index=True)


def _mode_fits(est, c: np.ndarray, w: np.ndarray, near_truth: tuple, near_estimate: tuple
               ) -> tuple[dict, dict]:
    """The best joint fits of (AC) near the truth and near the estimate for the readings'
    coefficients ``c`` (B, 2, M), k = 1..M, weights ``w`` = n / sigma_s^2 (Pa^-2): each of
    ``near_truth`` and ``near_estimate`` is (theta (rad), rp, d (um)), (B,) each; the group's
    starts are theta and theta + pi, each from that (rp, d) (rp clipped to [0, rp_max(d)])
    and from the estimator's coarse-grid (rp, d) at that theta, run through the estimator's
    Gauss-Newton (:func:`~noisekit.estimation.efficient.likelihood.gauss_newton`). Returns the
    lowest-cost fit of each group (keys theta, amplitude, rp, d, cost, settled)."""
    fits = []
    for theta, rp, d in (near_truth, near_estimate):
        starts = []
        for side in (0.0, np.pi):
            start = theta + side
            grid = est.likelihood.grid_start(c, start, w) if len(c) else (rp, d)
            starts += [(start, rp0, d0)
                       for rp0, d0 in ((np.clip(rp, 0.0, est.likelihood.rp_limit(d)), d), grid)]
        best = est.likelihood.best_fit(c, w, starts)
        best["theta"] = np.mod(best["theta"], 2.0 * np.pi)
        fits.append(best)
    return fits[0], fits[1]


def bayes_directions(est, c: np.ndarray, w: np.ndarray, *, nodes: int = BAYES_GRID,
                     threshold_deg: float = OUTLIER_DEG) -> tuple[np.ndarray, ...]:
    """The Bayes rule for the direction with the shape unknown: (theta_B, rad; p; p_near),
    each (B,).

    Under the efficient estimator's model and prior (``est``: an
    :class:`~noisekit.estimation.efficient.estimator.EfficientEstimator`; d uniform on [5, 10]
    um, rp uniform on [0, rp_max(d)], a flat amplitude prior, a uniform direction), the marginal
    posterior of the direction is p(theta | c) ~ Z(theta) = sum_g exp(log p_g(theta)), the
    evidence of :meth:`~noisekit.estimation.efficient.likelihood.PatternLikelihood.log_posterior`,
    here on ``nodes`` equally spaced directions. theta_B is its mode; p = P(threshold_deg <
    |theta - theta_B| <= 90 deg | c), the posterior's own probability that theta_B is an
    outlier; p_near = P(|theta - theta_B| <= threshold_deg | c). Among rules that see only
    the readings, the mode of the posterior mass within ``threshold_deg`` minimises the
    expected number of outliers averaged over the prior; the grid's mode is that rule
    wherever one lobe holds the mass, and sum p predicts the count. ``c``: the readings'
    Fourier coefficients (B, 2, M), k = 1..M; ``w`` = n / sigma_s^2 (Pa^-2)."""
    theta = 2.0 * np.pi * np.arange(nodes) / nodes
    # log Z where it can matter: est._evidence_bound caps it at every node; nodes capped
    # more than BAYES_NEGLIGIBLE below log Z at the node of the highest cap (itself at most
    # the largest log Z) hold under nodes x exp(-BAYES_NEGLIGIBLE) of the mass: left out
    full = np.full(len(c), 1.0)
    bound = np.stack([est.likelihood.evidence_bound(c, a * full, w) for a in theta], axis=-1)
    rows = np.arange(len(c))
    top = np.argmax(bound, axis=-1)
    logz = np.full(bound.shape, -np.inf)  # (B, nodes)
    logz[rows, top] = est.likelihood.log_posterior(c, theta[top], w)[1]
    keep = (bound >= (logz[rows, top] - BAYES_NEGLIGIBLE)[:, None])
    keep[rows, top] = False
    for j, a in enumerate(theta):
        r = np.flatnonzero(keep[:, j])
        if r.size:
            logz[r, j] = est.likelihood.log_posterior(c[r], a * full[r], w)[1]
    logz -= logz.max(axis=-1, keepdims=True)
    post = np.exp(logz)
    post /= post.sum(axis=-1, keepdims=True)
    mode = theta[np.argmax(post, axis=-1)]
    off = np.degrees(np.abs(angle_error(theta[None, :], mode[:, None])))
    outlier = (off > threshold_deg) & (off <= 90.0)
    near = off <= threshold_deg
    return mode, np.sum(post * outlier, axis=-1), np.sum(post * near, axis=-1)
