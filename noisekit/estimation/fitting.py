"""Fitting the navigation estimator from readings and the stored truth.

One function for every training set: the paper's estimators (noise-free snapshot readings of
the training split, :func:`noisekit.study.reproduce.fit_on_train`) and the rotation-aware
ones (window-averaged readings of a sensor array, :mod:`noisekit.study.montecarlo`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .efficient.estimator import EfficientEstimator
from .evaluation import truth
from .fourier import DEFAULT_MODES
from .paper.navigation import NavigationEstimator

__all__ = ["fit_on_readings", "fit_efficient_on_readings"]


def fit_on_readings(samples: pd.DataFrame, f, modes: int = DEFAULT_MODES, *,
                    bootstrap: int = 0, seed: int = 0) -> NavigationEstimator:
    """Estimators fitted on readings ``f`` (N, 2, n), Pa, of the stored ``samples``.

    ``samples``: flowdata's scalar columns (psi, y_c, vx, vy, omega, relative_position, d,
    ...) from which :func:`~noisekit.estimation.evaluation.truth` forms the true relative
    position, diameter (um) and speed ratio; ``bootstrap`` replicates give the bootstrap
    standard errors of the speed-ratio fit.
    """
    t = truth(samples)
    return NavigationEstimator.fit(
        f,
        t["relative_position_true"].to_numpy(),
        t["diameter_true"].to_numpy(),
        t["speed_ratio_true"].to_numpy(),
        modes=modes,
        bootstrap=bootstrap,
        seed=seed,
    )


def fit_efficient_on_readings(samples: pd.DataFrame, f, modes: int = DEFAULT_MODES, *,
                              turn=0.0, min_gap: float | None = None,
                              test=None) -> EfficientEstimator:
    """The efficient estimators fitted on readings ``f`` (N, 2, n), Pa, of the stored
    ``samples``; ``turn`` (rad, scalar or (N,)) is added to each sample's orientation psi to
    give the orientation at which the readings' pattern is centred (half the turn of a
    window average; 0 for snapshots); ``min_gap``: the prior's smallest robot-wall gap, um
    (``EfficientEstimator.fit``). ``test``: (samples, readings, turn) of a held-out split, as
    the training ones: the estimator then records its surrogate's relative error there
    (``surrogate.test_error``: largest, median; NaN without ``test``)."""
    args = _efficient_truth(samples, turn)
    est = EfficientEstimator.fit(f, *args, modes=modes, min_gap=min_gap)
    if test is None:
        return est
    held_out, f_test, turn_test = test
    theta, sign, u, rp, d, _ = _efficient_truth(held_out, turn_test)
    return est.with_test_error(f_test, theta, sign, u, rp, d)


def _efficient_truth(samples: pd.DataFrame, turn) -> tuple[np.ndarray, ...]:
    """(theta_wall at the orientation psi + ``turn``, sign(u y_c), u, rp, d, speed) of
    stored ``samples``: what the efficient estimator is fitted and tested against."""
    scored = samples.assign(psi=samples["psi"].to_numpy() + np.asarray(turn, dtype=float))
    t = truth(scored)
    sign = np.sign(samples["u"].to_numpy() * samples["y_c"].to_numpy())
    return (t["theta_wall_true"].to_numpy(), sign, samples["u"].to_numpy(),
            t["relative_position_true"].to_numpy(), t["diameter_true"].to_numpy(),
            t["speed_true"].to_numpy())
