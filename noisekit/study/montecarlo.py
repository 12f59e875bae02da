"""Monte Carlo of the navigation estimators on noisy readings: geometries x noise
realizations for one sensor array.

The estimator variants of :mod:`noisekit.study.variants` (the paper's snapshot and
rotation-aware estimators, the efficient family, the sequence fit) are run on the same
readings, each through its ``fit`` and ``estimate``; the sequence variant draws readings of
its own.

Truth. Directions are scored at the end of the first window, when the estimate becomes
available (orientation psi_0 + omega t when the robot turns during the average, psi_0 in the
paper's snapshot model). ``speed_scale`` multiplies the stored flow speeds (stresses, omega
and speed scale with it; the geometry does not).

Randomness: the standard normals come from ``SeedSequence(seed, spawn_key=(n,))``, common to
all designs with the same sensor count (common random numbers make error curves over time,
size and shape smooth); results depend on the seed alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..estimation.evaluation import errors, summary, truth
from ..sensor.snr import SNREstimate, snr_from_residuals, snr_single
from ..validation import require_count, require_physical, require_seed
from .flow import FlowSet
from .sensor_array import SensorArray
from .variants import (  # noqa: F401 - the fitted estimators, public here as before
    FLAG_MARGIN,
    SEQUENCE_MAX_WINDOWS,
    SEQUENCE_WINDOW,
    VARIANT_TYPES,
    VARIANTS,
    Draws,
    efficient_on_array,
    fit_on_array,
    sequence_windows,
    snapshot_estimator,
)

__all__ = ["MonteCarloResult", "monte_carlo", "monte_carlo_cost", "fit_on_array",
           "efficient_on_array", "VARIANTS", "sequence_windows",
           "analytic_snr", "design_metrics", "interval_names"]



def analytic_snr(array: SensorArray, stress: float = 1.0) -> float:
    """SNR_n = n p^2 s^3 t / (2 kB T g eta) (eqs. "signal to noise 2" and "... multiple")."""
    d = array.design
    return d.count * snr_single(stress, d.size, array.time, d.shape_normal,
                                d.fluid.temperature, d.fluid.viscosity)


def _window_means(flow: FlowSet, array: SensorArray, speed_scale: float, split: str,
                  max_samples: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free readings of both windows of ``array`` (a :meth:`SensorArray.mean_key`) on
    ``split`` (read-only; shared by a design's Monte Carlo, its SNR residual and its
    noise-free floor run, and for a frozen robot by every design of its sensor count)."""
    def compute():
        samples = flow.split(split)
        if max_samples is not None:
            samples = samples.iloc[:max_samples]
        means = array.window_means(flow.modes[flow.rows(samples.index)],
                                   samples["psi"].to_numpy(), samples["omega"].to_numpy(),
                                   speed_scale, check=False)
        for m in means:
            m.setflags(write=False)
        return means

    return flow.cached("window means", (array, speed_scale, split, max_samples), compute,
                       maxsize=4)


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
        from ..estimation.evaluation import error_columns

        variant = self.estimates["variant"].to_numpy()
        cols = error_columns(self.estimates)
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
    from ..estimation.evaluation import nan_mean

    rows = []
    for name, e in variant_columns:
        s = _flatten(summary(e))
        flagged = e["flagged"].astype(bool)
        ok = ~flagged
        s.update(design_metrics(e))
        s.update(variant=name, flagged_fraction=nan_mean(flagged),
                 rp_rms_unflagged=float(np.sqrt(nan_mean(e["rp_error"][ok] ** 2)))
                 if ok.any() else float("nan"),
                 wall_direction_error_deg_unflagged=nan_mean(
                     e["wall_direction_error_deg"][ok]) if ok.any() else float("nan"))
        rows.append(s)
    return rows


#: Groups of the design answer: every sample, and those at least this far from the axis.
DESIGN_GROUPS = {"": None, ":rp>=0.5": 0.5, ":rp>=0.2": 0.2}


def interval_names(metric: str) -> tuple[str, str]:
    """The columns of the 95 % interval of a design metric (``<metric><group>``, the group
    ":rp>=0.5", ":rp>=0.2" or none): ``<metric>_low<group>``, ``<metric>_high<group>``."""
    name, sep, group = metric.partition(":")
    return f"{name}_low{sep}{group}", f"{name}_high{sep}{group}"


def design_metrics(e) -> dict:
    """The design answer's metrics of one error frame (or a dict of its columns as arrays),
    for every sample and per group (keys suffixed ":rp>=0.5", ":rp>=0.2"): median and mean
    wall-direction error (deg), the wrong-side fraction (error > 90 deg), rp and diameter
    RMS, omega's mean absolute error and the speed's mean relative error; and each one's 95 %
    interval over geometries and noise realizations, ``<metric>_low<group>`` and
    ``<metric>_high<group>`` (:mod:`noisekit.estimation.intervals`, the geometries as
    clusters; the all-sample mean, RMS and speed values themselves are :func:`summary`'s)."""
    from ..estimation import intervals
    from ..estimation.evaluation import error_columns, nan_mean, nan_median

    c = error_columns(e)
    rp_true = c["relative_position_true"]
    out = {}

    def put(name, label, value, interval, x, cluster):
        if value is not None:
            out[f"{name}{label}"] = value
        low, high = interval_names(f"{name}{label}")
        out[low], out[high] = interval(x, cluster)

    for label, low in DESIGN_GROUPS.items():
        sel = slice(None) if low is None else rp_true >= low
        cluster = c["sample_id"][sel]
        wall = c["wall_direction_error_deg"][sel]
        wrong = wall > 90.0
        put("wall_direction_median_error_deg", label, nan_median(wall),
            intervals.median_interval, wall, cluster)
        put("wrong_side_fraction", label, nan_mean(wrong), intervals.fraction_interval,
            wrong, cluster)
        rp, d = c["rp_error"][sel], c["diameter_error"][sel]
        put("wall_direction_mean_error_deg", label, nan_mean(wall) if label else None,
            intervals.mean_interval, wall, cluster)
        put("rp_rms", label, float(np.sqrt(nan_mean(rp**2))) if label else None,
            intervals.rms_interval, rp, cluster)
        put("diameter_rms", label, float(np.sqrt(nan_mean(d**2))) if label else None,
            intervals.rms_interval, d, cluster)
        if "omega_error" in c:
            omega, speed = np.abs(c["omega_error"][sel]), c["speed_rel_error"][sel]
            put("omega_mean_abs_error", label, nan_mean(omega) if label else None,
                intervals.mean_interval, omega, cluster)
            put("speed_mean_rel_error", label, nan_mean(speed) if label else None,
                intervals.mean_interval, speed, cluster)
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
    means = (None if array.integrator == "em" else
             _window_means(flow, array.mean_key(), float(speed_scale), split, max_samples))
    f0, f1 = array.readings(modes_vessel, psi0, omega, realizations, rng, speed_scale, means,
                            check=False)

    if array.noise:
        m0 = (means[0] if means is not None else
              array.mean_readings(modes_vessel, psi0, omega, speed_scale, check=False))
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

    draws = Draws(array, f0, f1, modes_vessel, psi0, omega, realizations, int(seed),
                  float(speed_scale))
    frames = []
    for name in variants:
        variant = VARIANT_TYPES[name]
        if not variant.applies(array):
            continue
        e, flagged = variant.estimate(variant.fit(flow, array, modes, speed_scale), draws)
        columns = {"variant": np.full(len(t), name, dtype=object), **truth_columns,
                   **{k: np.asarray(v) for k, v in e.items()}, "flagged": flagged}
        frames.append((name, errors(columns)))
    return frames, snr


def design_records(flow: FlowSet, array: SensorArray, *, realizations: int, seed: int,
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


