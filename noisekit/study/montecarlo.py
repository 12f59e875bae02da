"""Monte Carlo of the navigation estimators on noisy readings: geometries x noise
realizations for one sensor array.

Four estimator variants are run on the same readings (the fourth on readings of its own):

* ``snapshot``: the paper's estimators, fitted on noise-free snapshot patterns (the
  reproduction); directions are read off the averaged pattern as they are;
* ``rotation-aware`` (only when the array models the turn): fitted on the noise-free readings
  of the same array (window-averaged training patterns), and the directions advanced from the
  middle of the window to its end by -omega_hat t / 2 with the estimated angular velocity.
* ``efficient``: :class:`~noisekit.estimation.efficient.EfficientEstimator` (every mode of
  both components with the symmetry-fixed phases, weighted by the design's noise; rp and d
  as posterior means under the stored set's prior), fitted on the noise-free readings of the
  same array; with the turn, its directions are advanced like the rotation-aware ones.
* ``sequence`` (only when the array models the turn and its averaging time is 2 to
  ``SEQUENCE_MAX_WINDOWS`` back-to-back windows of ``SEQUENCE_WINDOW`` = 5 ms): the same
  observation time split into short windows and fused by the batch fit of
  :func:`~noisekit.estimation.sequence.sequence_estimate` (direction, omega, rp, d, u), with
  the efficient estimator of a 5 ms frozen window; directions at the end of the observation.
  Its readings are W windows of the array's sensors (exact mean reading with the
  oscillators' susceptibility, independent noise per window) from their own stream,
  ``SeedSequence(seed, spawn_key=(n, W, 1))``.

Truth. Directions are scored at the end of the first window, when the estimate becomes
available (orientation psi_0 + omega t when the robot turns during the average, psi_0 in the
paper's snapshot model). ``speed_scale`` multiplies the stored flow speeds (stresses, omega
and speed scale with it; the geometry does not).

Randomness: the standard normals come from ``SeedSequence(seed, spawn_key=(n,))``, common to
all designs with the same sensor count (common random numbers make error curves over time,
size and shape smooth); results depend on the seed alone.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import pandas as pd

from ..estimation.efficient import NOISE_FREE_SD, EfficientEstimator
from ..estimation.evaluation import errors, summary, truth
from ..estimation.fitting import fit_efficient_on_readings, fit_on_readings
from ..estimation.navigation import NavigationEstimator
from ..estimation.reading_derivatives import oscillator_susceptibility, turning_readings
from ..estimation.sequence import sequence_estimate
from ..sensor.design import AXES
from ..sensor.snr import SNREstimate, snr_from_residuals, snr_single
from ..validation import require_count, require_physical, require_seed
from .flow import FlowSet
from .reproduce import fit_on_train
from .sensor_array import SensorArray

__all__ = ["MonteCarloResult", "monte_carlo", "monte_carlo_cost", "fit_on_array",
           "efficient_on_array", "VARIANTS", "sequence_windows",
           "analytic_snr"]

VARIANTS = ("snapshot", "rotation-aware", "efficient", "sequence")
#: The sequence variant's window (s) and the most windows it fuses (its cost grows with W).
SEQUENCE_WINDOW = 5e-3
SEQUENCE_MAX_WINDOWS = 10
FLAG_MARGIN = 0.25  # plausibility: p beyond the training range widened by 25 % of its width


def analytic_snr(array: SensorArray, stress: float = 1.0) -> float:
    """SNR_n = n p^2 s^3 t / (2 kB T g eta) (eqs. "signal to noise 2" and "... multiple")."""
    d = array.design
    return d.count * snr_single(stress, d.size, array.time, d.shape_normal,
                                d.fluid.temperature, d.fluid.viscosity)


def fit_on_array(flow: FlowSet, array: SensorArray, modes: int = 6,
                 speed_scale: float = 1.0) -> NavigationEstimator:
    """Estimators fitted on the noise-free readings of ``array`` on the training split at
    the flow speeds times ``speed_scale`` (the turn rate, hence the window average, scales
    with it). Cached per flow set, array response, M and speed: noise settings do not enter."""
    _FLOWS[id(flow)] = flow
    key = replace(array, noise=True, integrator="exact", em_dt=None)
    return _fit_on_array(id(flow), key, modes, float(speed_scale))


@lru_cache(maxsize=64)
def _fit_on_array(flow_id: int, array: SensorArray, modes: int,
                  speed_scale: float) -> NavigationEstimator:
    train = _FLOWS[flow_id].split("train")
    return fit_on_readings(train, _train_readings(flow_id, array, speed_scale), modes)


@lru_cache(maxsize=4)
def _train_readings(flow_id: int, array: SensorArray, speed_scale: float) -> np.ndarray:
    """Noise-free readings of ``array`` on the training split (read-only; shared by the
    paper's and the efficient estimators' fits of one turning design)."""
    flow = _FLOWS[flow_id]
    train = flow.split("train")
    f = array._mean_readings(flow.modes[flow.rows(train.index)], train["psi"].to_numpy(),
                             train["omega"].to_numpy(), speed_scale)
    f.setflags(write=False)
    return f


def efficient_on_array(flow: FlowSet, array: SensorArray, modes: int = 6,
                       speed_scale: float = 1.0) -> EfficientEstimator:
    """The efficient estimators fitted on the noise-free readings of ``array`` on the training
    split (cached like :func:`fit_on_array`); with the turn, the training directions are those
    at the middle of the window, where the averaged pattern is centred."""
    _FLOWS[id(flow)] = flow
    key = replace(array, noise=True, integrator="exact", em_dt=None)
    if not array.rotation:
        # a frozen robot's noise-free readings depend on the sensor count alone: one fit
        # serves every size, shape and averaging time
        key = replace(key, design=_count_design(array.n), time=1.0, interval=None)
    return _efficient_on_array(id(flow), key, modes, float(speed_scale))


@lru_cache(maxsize=16)
def _count_design(n: int):
    from ..sensor.design import SensorDesign

    return SensorDesign.from_coverage(n)  # the reference coverage and robot radius


@lru_cache(maxsize=64)
def _efficient_on_array(flow_id: int, array: SensorArray, modes: int,
                        speed_scale: float) -> EfficientEstimator:
    train = _FLOWS[flow_id].split("train")
    omega = train["omega"].to_numpy()
    f = _train_readings(flow_id, array, speed_scale)
    turn = 0.5 * speed_scale * omega * array.time if array.rotation else 0.0
    return fit_efficient_on_readings(train, f, modes, turn=turn)


@lru_cache(maxsize=2)
def _window_means(flow_id: int, array: SensorArray, speed_scale: float, split: str,
                  max_samples: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free readings of both windows of ``array`` on ``split`` (read-only; shared by
    a design's Monte Carlo, its SNR residual and its noise-free floor run, whose arrays
    differ only in ``noise``)."""
    flow = _FLOWS[flow_id]
    samples = flow.split(split)
    if max_samples is not None:
        samples = samples.iloc[:max_samples]
    means = array._window_means(flow.modes[flow.rows(samples.index)],
                                samples["psi"].to_numpy(), samples["omega"].to_numpy(),
                                speed_scale)
    for m in means:
        m.setflags(write=False)
    return means


@lru_cache(maxsize=16)
def _snapshot_estimator(flow_id: int, n: int, modes: int) -> NavigationEstimator:
    return fit_on_train(_FLOWS[flow_id], n, modes, bootstrap=0)


_FLOWS: dict[int, FlowSet] = {}


def snapshot_estimator(flow: FlowSet, n: int, modes: int = 6) -> NavigationEstimator:
    """The paper's estimators for n sensors (cached per flow set, n and M)."""
    _FLOWS[id(flow)] = flow
    return _snapshot_estimator(id(flow), n, modes)


#: Conservative speed of the Monte Carlo, estimates (readings -> estimates -> errors) per
#: second on one core (measured 4.7e4, reports/benchmarks.md); used only for cost estimates.
ESTIMATES_PER_SECOND = 3.0e4


def monte_carlo_cost(n: int, samples: int, realizations: int, variants: int = 2
                     ) -> tuple[float, float]:
    """(seconds on one core, peak bytes) of one :func:`monte_carlo` call, estimated.

    Memory: the two windows' readings (samples x realizations x 2 axes x n doubles) exist
    about eight times over at the peak (draws, means, reshaped copies, per-variant features).
    """
    estimates = samples * realizations * variants
    return estimates / ESTIMATES_PER_SECOND, 8.0 * 2 * samples * realizations * 2 * n * 8


@dataclass(frozen=True)
class MonteCarloResult:
    array: SensorArray
    speed_scale: float
    estimates: pd.DataFrame  # one row per (variant, sample, realization)
    snr: SNREstimate  # Monte Carlo SNR_n at 1 Pa from the normal-axis residuals

    def summary(self) -> pd.DataFrame:
        """One row per variant: the paper's metrics (``evaluation.summary``) flattened, the
        plausibility flag rate and the errors of unflagged estimates."""
        return pd.DataFrame(self._summary_rows())

    def summary_records(self) -> list[dict]:
        """``summary().to_dict("records")`` without the frame (what a sweep stores): the same
        keys and values, numpy scalars as Python numbers. Falls back to the frame where the
        rows' keys or a key's types differ (the frame would align or convert them)."""
        return _records(self._summary_rows())

    def _summary_rows(self) -> list[dict]:
        from ..estimation.evaluation import _columns

        variant = self.estimates["variant"].to_numpy()
        cols = _columns(self.estimates)
        return _summary_rows([(name, {k: v[variant == name] for k, v in cols.items()})
                              for name in dict.fromkeys(variant)])  # in order of appearance


def _records(rows: list[dict]) -> list[dict]:
    """``pd.DataFrame(rows).to_dict("records")`` without the frame where that is the identity
    up to types: numpy scalars as Python numbers (the frame otherwise, where the rows' keys
    or a key's types differ: it would align or convert them)."""
    keys = list(rows[0])
    if any(list(r) != keys for r in rows) or any(
            len({type(r[k]) for r in rows}) > 1 for k in keys):
        return pd.DataFrame(rows).to_dict("records")
    return [{k: v.item() if isinstance(v, np.generic) else v for k, v in r.items()}
            for r in rows]


def _summary_rows(variant_columns) -> list[dict]:
    """One summary row per (variant name, its error columns as arrays)."""
    from ..estimation.evaluation import _mean

    rows = []
    for name, e in variant_columns:
        s = _flatten(summary(e))
        flagged = e["flagged"].astype(bool)
        ok = ~flagged
        s.update(design_metrics(e))
        s.update(variant=name, flagged_fraction=_mean(flagged),
                 rp_rms_unflagged=float(np.sqrt(_mean(e["rp_error"][ok] ** 2)))
                 if ok.any() else float("nan"),
                 wall_direction_error_deg_unflagged=_mean(
                     e["wall_direction_error_deg"][ok]) if ok.any() else float("nan"))
        rows.append(s)
    return rows


#: Groups of the design answer: every sample, and those at least this far from the axis.
DESIGN_GROUPS = {"": None, ":rp>=0.5": 0.5, ":rp>=0.2": 0.2}


def design_metrics(e) -> dict:
    """The design answer's metrics of one error frame (or a dict of its columns as arrays),
    for every sample and per group (keys suffixed ":rp>=0.5", ":rp>=0.2"): median and mean
    wall-direction error (deg), the wrong-side fraction (error > 90 deg), rp and diameter
    RMS, omega's mean absolute error and the speed's mean relative error."""
    from ..estimation.evaluation import _columns, _mean, _median

    c = _columns(e)
    rp_true = c["relative_position_true"]
    out = {}
    for label, low in DESIGN_GROUPS.items():
        sel = slice(None) if low is None else rp_true >= low
        wall = c["wall_direction_error_deg"][sel]
        out[f"wall_direction_median_error_deg{label}"] = _median(wall)
        out[f"wrong_side_fraction{label}"] = _mean(wall > 90.0)
        if label:
            out[f"wall_direction_mean_error_deg{label}"] = _mean(wall)
            out[f"rp_rms{label}"] = float(np.sqrt(_mean(c["rp_error"][sel] ** 2)))
            out[f"diameter_rms{label}"] = float(np.sqrt(_mean(c["diameter_error"][sel] ** 2)))
            if "omega_error" in c:
                out[f"omega_mean_abs_error{label}"] = _mean(np.abs(c["omega_error"][sel]))
                out[f"speed_mean_rel_error{label}"] = _mean(c["speed_rel_error"][sel])
    return out


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + ":"))
        else:
            out[key] = v
    return out


def monte_carlo(flow: FlowSet, array: SensorArray, *, realizations: int = 50, seed: int = 0,
                speed_scale: float = 1.0, split: str = "test", modes: int = 6,
                variants=VARIANTS, max_samples: int | None = None) -> MonteCarloResult:
    """Estimates and errors for every sample of ``split`` x ``realizations`` noise draws."""
    columns, snr = _simulate(flow, array, realizations=realizations, seed=seed,
                             speed_scale=speed_scale, split=split, modes=modes,
                             variants=variants, max_samples=max_samples)
    frames = [pd.DataFrame(c) for _, c in columns]
    return MonteCarloResult(array, speed_scale, pd.concat(frames, ignore_index=True), snr)


def _simulate(flow: FlowSet, array: SensorArray, *, realizations: int, seed: int,
              speed_scale: float, split: str, modes: int, variants, max_samples
              ) -> tuple[list[tuple[str, dict]], SNREstimate]:
    """:func:`monte_carlo` without the frame: ([(variant, its columns as arrays)], SNR), the
    columns those of the variant's rows of ``MonteCarloResult.estimates`` (the sweep
    summarises them directly)."""
    if not isinstance(flow, FlowSet):
        raise ValueError(f"flow must be a FlowSet (load_flow()); got {type(flow).__name__}")
    if not isinstance(array, SensorArray):
        raise ValueError(f"array must be a SensorArray; got {type(array).__name__}")
    realizations = require_count("realizations", realizations, 1)
    speed_scale = require_physical("speed_scale", speed_scale)
    seed = require_seed("seed", seed)
    modes = require_count("modes", modes, 1)
    if 2 * modes + 1 > array.n:
        raise ValueError(f"modes must satisfy 2 M + 1 <= n = {array.n}; got M = {modes}")
    if isinstance(variants, str):
        raise ValueError(f"variants must be a sequence of names from {VARIANTS}; "
                         f"got the string {variants!r}")
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"variants must be a subset of {VARIANTS}; got {v!r}")
    samples = flow.split(split)
    if max_samples is not None:
        samples = samples.iloc[: require_count("max_samples", max_samples, 1)]
    g = len(samples)
    modes_vessel = flow.modes[flow.rows(samples.index)]
    psi0, omega = samples["psi"].to_numpy(), samples["omega"].to_numpy()
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(array.n,)))
    # The stored set is validated on load and the arguments above: the array's trusted
    # internals skip the checks of its public methods.
    _FLOWS[id(flow)] = flow
    means = (None if array.integrator == "em" else
             _window_means(id(flow), replace(array, noise=True), float(speed_scale), split,
                           max_samples))
    f0, f1 = array._readings(modes_vessel, psi0, omega, realizations, rng, speed_scale, means)

    if array.noise:
        m0 = (means[0] if means is not None else
              array._mean_readings(modes_vessel, psi0, omega, speed_scale))
        residual = f0[:, :, 0, :] - m0[:, None, 0, :]
        snr = snr_from_residuals(residual, 1.0, array.n)
    else:  # noise-free readings: no residual to measure (its size is the record's)
        snr = SNREstimate(np.inf, np.inf, np.inf, 0.95, int(np.prod(f0[:, :, 0, :].shape)))

    scored = samples.copy()
    for col in ("vx", "vy", "omega"):
        scored[col] = scored[col] * speed_scale
    if array.rotation:
        scored["psi"] = psi0 + speed_scale * omega * array.time
    t = truth(scored)
    t = t.loc[t.index.repeat(realizations)].reset_index(drop=True)
    t.insert(1, "realization", np.tile(np.arange(realizations), g))
    # the truth columns as arrays: each variant's frame is built once from one dict (the
    # error columns by ``errors`` on the dict, the same operations as on a frame)
    truth_columns = {c: t[c].to_numpy() for c in t.columns}

    frames = []
    for variant in variants:
        if variant == "rotation-aware" and not array.rotation:
            continue
        if variant == "sequence":
            windows = sequence_windows(array)
            if windows is None or array.integrator != "exact":
                continue
            est = efficient_on_array(flow, SensorArray(array.design, SEQUENCE_WINDOW,
                                                       rotation=False), modes, speed_scale)
            e = _complete(_sequence_estimates(est, array, modes_vessel, psi0, omega, windows,
                                              realizations, seed, speed_scale), est.radius)
            flagged = np.zeros(len(t), dtype=bool)  # at the end of the observation already
        else:
            e, flagged = _two_window_estimates(variant, flow, array, f0, f1, modes,
                                               speed_scale, len(t))
        columns = {"variant": np.full(len(t), variant, dtype=object), **truth_columns,
                   **{k: np.asarray(v) for k, v in e.items()}, "flagged": flagged}
        frames.append((variant, errors(columns)))
    return frames, snr


def _two_window_estimates(variant: str, flow: FlowSet, array: SensorArray, f0, f1,
                          modes: int, speed_scale: float, rows: int):
    """(estimates, plausibility flags) of a two-window variant (snapshot, rotation-aware,
    efficient) on the readings ``f0``, ``f1``; with the turn, every variant but the snapshot
    has its directions advanced from the middle of the window to its end."""
    readings = f0.reshape(-1, 2, array.n), f1.reshape(-1, 2, array.n)
    if variant == "efficient":
        est = efficient_on_array(flow, array, modes, speed_scale)
        weights = array.n / array.noise_sd() ** 2 if array.noise else None
        e = _complete(est._estimate(*readings, array.window_interval, weights), est.radius)
    else:
        est = (snapshot_estimator(flow, array.n, modes) if variant == "snapshot"
               else fit_on_array(flow, array, modes, speed_scale))
        e = est._estimate(*readings, array.window_interval)
    if variant != "snapshot" and array.rotation:
        lead = -0.5 * e["omega"] * array.time
        e["theta_wall"] = np.mod(e["theta_wall"] + lead, 2 * np.pi)
        e["theta_motion"] = np.mod(e["theta_motion"] + lead, 2 * np.pi)
    flagged = (np.zeros(rows, dtype=bool) if variant == "efficient"
               else est.outside_training_range(np.column_stack([e["p1"], e["p2"]]),
                                               FLAG_MARGIN))
    return e, flagged


def _summary_records(flow: FlowSet, array: SensorArray, *, realizations: int, seed: int,
                     speed_scale: float, modes: int, max_samples: int | None
                     ) -> tuple[list[dict], SNREstimate, dict]:
    """What a sweep keeps of :func:`monte_carlo` on the test split with every variant: the
    records of ``summary()`` (as ``summary_records``), the SNR, and the columns of the first
    variant's rows once per sample (each sample's truth, in order), without the frames."""
    columns, snr = _simulate(flow, array, realizations=realizations, seed=seed,
                             speed_scale=speed_scale, split="test", modes=modes,
                             variants=VARIANTS, max_samples=max_samples)
    per_sample = {k: v[::realizations] for k, v in columns[0][1].items()}
    return _records(_summary_rows(columns)), snr, per_sample


def sequence_windows(array: SensorArray) -> int | None:
    """The number W of back-to-back ``SEQUENCE_WINDOW`` windows that make up ``array``'s
    averaging time when the sequence variant applies (the turn modelled, 2 <= W <=
    ``SEQUENCE_MAX_WINDOWS``, the time a whole number of windows), else None."""
    if not array.rotation:
        return None
    count = array.time / SEQUENCE_WINDOW
    windows = round(count)
    if abs(count - windows) > 1e-9 * count or not 2 <= windows <= SEQUENCE_MAX_WINDOWS:
        return None
    return windows


def _sequence_estimates(est: EfficientEstimator, array: SensorArray, modes, psi, omega,
                        windows: int, realizations: int, seed: int, speed_scale: float
                        ) -> dict:
    """The sequence variant's estimates, flattened sample by sample (as the truth rows):
    ``windows`` readings of ``SEQUENCE_WINDOW`` each, back to back from orientation ``psi``
    (the flow at ``speed_scale``: modes and omega scale with it), noisy unless the array is
    noise-free, fused by :func:`~noisekit.estimation.sequence.sequence_estimate` at the end
    of the observation. The robot's speed from the fitted (rp, d) and flow speed, as the
    efficient estimator's."""
    design = array.design
    chi = oscillator_susceptibility(*(design.oscillator(a) for a in AXES))
    mean = turning_readings(modes * speed_scale, psi, omega * speed_scale, array.n,
                            windows=windows, interval=SEQUENCE_WINDOW, time=SEQUENCE_WINDOW,
                            susceptibility=chi)  # (G, W, 2, n)
    shape = (len(psi), realizations, windows, 2, array.n)
    if array.noise:
        sd = SensorArray(design, SEQUENCE_WINDOW, rotation=False).noise_sd()
        rng = np.random.default_rng(np.random.SeedSequence(int(seed),
                                                           spawn_key=(array.n, windows, 1)))
        f = rng.standard_normal(shape)
        f *= sd[:, None]
        f += mean[:, None]
    else:  # the floor: noise-free readings, weighted as the efficient estimator's default
        sd = np.full(2, NOISE_FREE_SD)
        f = np.broadcast_to(mean[:, None], shape)
    e = {k: v.reshape(-1) for k, v in sequence_estimate(est, f, SEQUENCE_WINDOW, sd,
                                                        "end").items()}
    ratio = est.speed.evaluate(e["relative_position"], e["diameter"])[..., 0]
    e["speed"] = e["flow_speed"] * ratio
    return e


def _complete(e: dict, radius: float) -> dict:
    """The columns of the paper's estimates that the efficient family has no use for (the
    principal components, the maximal correlations) as NaN, and its speed ratio."""
    nan = np.full(np.shape(e["theta_wall"]), np.nan)
    ratio = e["speed"] / (np.abs(e["omega"]) * radius)
    return {**e, "p1": nan, "p2": nan, "correlation_n": nan, "correlation_t": nan,
            "speed_ratio": ratio}
