"""The paper reproduction (noise-free): fit every estimator on the training split, evaluate
on the test split and on the motion pairs.

The second reading for the angular velocity: on the motion pairs it is the stored state
after 5 ms of quasi-static motion (a separate flow solution); on the test split it is the
same pattern seen at psi + omega dt, which is what the motion pairs show to 6e-14 Pa in a
straight vessel (see :mod:`noisekit.study.patterns`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..estimation.evaluation import errors, summary, truth
from ..estimation.fitting import fit_on_readings
from ..estimation.fourier import DEFAULT_MODES, DEFAULT_SENSORS
from ..estimation.paper.navigation import NavigationEstimator, features
from ..validation import require_count
from .flow import FlowSet, load_flow
from .sensor_array import MOTION_INTERVAL

__all__ = ["Reproduction", "fit_on_train", "evaluate", "reproduce", "MOTION_DT"]

MOTION_DT = MOTION_INTERVAL  # s, the paper's interval for the pattern shift


@dataclass(frozen=True)
class Reproduction:
    estimator: NavigationEstimator
    test: pd.DataFrame  # estimates, truth and errors per test sample
    motion: pd.DataFrame  # the same for the motion pairs
    train_p: np.ndarray  # (N_train, 2) principal components of the training set
    metrics: dict


def fit_on_train(flow: FlowSet, n: int = DEFAULT_SENSORS, modes: int = DEFAULT_MODES,
                 *, bootstrap: int = 1000, seed: int = 0) -> NavigationEstimator:
    """The paper's estimators: fitted on noise-free snapshot readings of the training split."""
    train = flow.split("train")
    return fit_on_readings(train, flow.stresses(train.index, n), modes, bootstrap=bootstrap,
                           seed=seed)


def evaluate(est: NavigationEstimator, samples: pd.DataFrame, f0, f1, dt: float) -> pd.DataFrame:
    """Estimates from readings f0 (and f1 dt later) joined with the truth and the errors."""
    e = pd.DataFrame(est.estimate(f0, f1, dt))
    return errors(pd.concat([truth(samples).reset_index(drop=True), e], axis=1))


def reproduce(flow: FlowSet | None = None, n: int = DEFAULT_SENSORS,
              modes: int = DEFAULT_MODES, *, bootstrap: int = 1000, seed: int = 0
              ) -> Reproduction:
    """Fit on train, evaluate on test and motion pairs; ``metrics`` has the report's keys."""
    n = require_count("n", n, 3)
    flow = flow if flow is not None else load_flow()
    train = flow.split("train")
    f_train = flow.stresses(train.index, n)
    est = fit_on_readings(train, f_train, modes, bootstrap=bootstrap, seed=seed)
    test = flow.split("test")
    f0 = flow.stresses(test.index, n)
    f1 = flow.stresses(test.index, n, test["psi"] + test["omega"] * MOTION_DT)
    test_e = evaluate(est, test, f0, f1, MOTION_DT)
    pairs = flow.motion_pairs()
    dt = float(np.median(pairs["time_t1"] - pairs["time"]))
    m0 = flow.stresses(pairs["sample_id"], n)
    m1 = flow.stresses(pairs["sample_id_t1"], n)
    motion_e = evaluate(est, pairs, m0, m1, dt)
    train_p = est.pca.transform(features(f_train, est.modes)[1])
    metrics = summary(test_e)
    # The paper's "median relative error of the speed ratio" is the fit's own accuracy, at
    # the true relative position; the value at the estimated one is reported beside it.
    metrics["speed_ratio_median_rel_error_estimated_rp"] = metrics.pop(
        "speed_ratio_median_rel_error")
    metrics["motion_pairs"] = summary(motion_e)
    metrics.update(_fit_metrics(est, test_e))
    metrics["speed_ratio_uniform"] = _uniform_speed_ratio(truth(train), test_e)
    metrics["omega_mean_abs_error"] = metrics["motion_pairs"]["omega_mean_abs_error"]
    metrics["omega_min_correlation"] = metrics["motion_pairs"]["omega_min_correlation"]
    metrics["n_sensors"], metrics["modes"], metrics["motion_dt_s"] = n, modes, dt
    return Reproduction(est, test_e, motion_e, train_p, metrics)


def _fit_metrics(est: NavigationEstimator, test_e: pd.DataFrame) -> dict:
    sr = est.speed_ratio
    true_rp = test_e["relative_position_true"].to_numpy()
    ratio_true_rp = sr.predict(true_rp)
    return {
        "pca_explained_2": float(est.pca.explained_variance_ratio.sum()),
        "pca_explained": est.pca.explained_variance_ratio.tolist(),
        "pca_weights": est.pca.weights.reshape(2, 2, est.modes).tolist(),
        "logit_coefficients": est.relative_position.table(),
        "gamma_coefficients": est.diameter.table(),
        "gamma_dispersion": est.diameter.scale,
        "speed_ratio_a": sr.a,
        "speed_ratio_b": sr.b,
        "speed_ratio_se": {"ols": list(sr.se), "hc3": list(sr.se_robust),
                           "bootstrap": list(sr.se_bootstrap)},
        "speed_ratio_weighting": sr.weighting,
        "speed_ratio_median_rel_error": float(np.median(
            np.abs(ratio_true_rp / test_e["speed_ratio_true"].to_numpy() - 1.0))),
    }


def _uniform_speed_ratio(t: pd.DataFrame, test_e: pd.DataFrame) -> dict:
    """The unweighted (OLS) speed-ratio fit on the training truth ``t``, for the
    sensitivity note of the report."""
    from ..estimation.paper.speed import fit_speed_ratio

    fit = fit_speed_ratio(t["relative_position_true"], t["speed_ratio_true"], weighting="uniform")
    true = test_e["speed_ratio_true"].to_numpy()

    def med(rp):
        return float(np.median(np.abs(fit.predict(rp) / true - 1.0)))

    return {"a": fit.a, "b": fit.b, "se": list(fit.se),
            "median_rel_error": med(test_e["relative_position_true"].to_numpy()),
            "median_rel_error_estimated_rp": med(test_e["relative_position"].to_numpy())}
