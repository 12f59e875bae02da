"""Fitting the navigation estimator from readings and the stored truth.

One function for every training set: the paper's estimators (noise-free snapshot readings of
the training split, :func:`noisekit.study.reproduce.fit_on_train`) and the rotation-aware
ones (window-averaged readings of a sensor array, :mod:`noisekit.study.montecarlo`).
"""

from __future__ import annotations

import pandas as pd

from .evaluation import truth
from .fourier import DEFAULT_MODES
from .navigation import NavigationEstimator

__all__ = ["fit_on_readings"]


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
