r"""The Monte Carlo's estimator variants, one protocol: ``fit`` then ``estimate``.

Each variant (:data:`VARIANT_TYPES`) says whether it ``applies`` to a sensor array, ``fit``\s
its estimator on the stored training split (cached on the flow set,
:meth:`~noisekit.study.flow.FlowSet.cached`) and ``estimate``\s from the Monte Carlo's
:class:`Draws`, returning (estimates, plausibility flags) with one row per draw:

* ``snapshot``: the paper's estimators, fitted on noise-free snapshot patterns (the
  reproduction); directions are read off the averaged pattern as they are;
* ``rotation-aware`` (only when the array models the turn): fitted on the noise-free readings
  of the same array (window-averaged training patterns), and the directions advanced from the
  middle of the window to its end by -omega_hat t / 2 with the estimated angular velocity;
* ``efficient``: :class:`~noisekit.estimation.efficient.estimator.EfficientEstimator`,
  weighted by the design's noise and fitted on the noise-free readings of the same array;
  with the turn, its directions are advanced like the rotation-aware ones; flagged where the
  readings' chi-square misfit against the fitted pattern has a p-value below 1 %
  (``EfficientEstimator.implausible``);
* ``sequence`` (the turn modelled, the time 2 to ``SEQUENCE_MAX_WINDOWS`` windows of
  ``SEQUENCE_WINDOW``): the same observation split into back-to-back windows, fused by
  :func:`~noisekit.estimation.efficient.sequence.sequence_estimate`, from readings of its own
  (stream ``SeedSequence(seed, spawn_key=(n, W, 1))``).

The efficient family has no principal components or maximal correlations: its rows carry
those columns as NaN, so that every variant's rows share the error table's columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..estimation.efficient.estimator import NOISE_FREE_SD, EfficientEstimator
from ..estimation.efficient.sequence import sequence_estimate
from ..estimation.fitting import fit_efficient_on_readings, fit_on_readings
from ..estimation.fourier import fourier_coefficients
from ..estimation.paper.navigation import NavigationEstimator, readings_part
from ..sensor.design import AXES
from ..sensor.forward import oscillator_susceptibility, turning_readings
from .flow import FlowSet
from .reproduce import fit_on_train
from .sensor_array import SensorArray

__all__ = ["VARIANTS", "VARIANT_TYPES", "Draws", "Snapshot", "RotationAware", "Efficient",
           "Sequence", "fit_on_array", "efficient_on_array", "snapshot_estimator",
           "sequence_windows", "SEQUENCE_WINDOW", "SEQUENCE_MAX_WINDOWS", "FLAG_MARGIN"]

#: The sequence variant's window (s) and the most windows it fuses (its cost grows with W).
SEQUENCE_WINDOW = 5e-3
SEQUENCE_MAX_WINDOWS = 10
FLAG_MARGIN = 0.25  # plausibility: p beyond the training range widened by 25 % of its width


@dataclass(frozen=True)
class Draws:
    """What the variants estimate from: the ``array``, the noisy readings of both windows
    ``f0``, ``f1`` (G, R, 2, n), Pa, and how they were drawn (the geometries' vessel-frame
    ``modes`` (G, 2, K + 1) at the stored speed, ``psi`` rad and ``omega`` rad/s (G,), the
    ``realizations`` R per geometry, the ``seed``, the ``speed_scale``).

    What several variants compute alike from the readings is computed once, on first use:
    :meth:`coefficients` and :meth:`part` (the same arithmetic on the same inputs, so the
    same bits as each variant computing it itself)."""

    array: SensorArray
    f0: np.ndarray
    f1: np.ndarray
    modes: np.ndarray
    psi: np.ndarray
    omega: np.ndarray
    realizations: int
    seed: int
    speed_scale: float
    memo: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def rows(self) -> int:
        return self.f0.shape[0] * self.f0.shape[1]

    def windows(self) -> tuple[np.ndarray, np.ndarray]:
        """Both windows' readings flattened to (G R, 2, n)."""
        n = self.array.n
        return self.f0.reshape(-1, 2, n), self.f1.reshape(-1, 2, n)

    def coefficients(self, modes: int) -> tuple[np.ndarray, np.ndarray]:
        """The Fourier coefficients k = 0..M of both windows' readings, (G R, 2, M + 1)."""
        key = ("coefficients", modes)
        if key not in self.memo:
            self.memo[key] = tuple(fourier_coefficients(f, modes, check=False)
                                   for f in self.windows())
        return self.memo[key]

    def part(self, modes: int) -> dict:
        """:func:`~noisekit.estimation.paper.navigation.readings_part` of both windows: what
        the paper's two families (snapshot, rotation-aware) compute alike."""
        key = ("part", modes)
        if key not in self.memo:
            self.memo[key] = readings_part(*self.windows(), self.array.window_interval, modes,
                                           self.coefficients(modes))
        return self.memo[key]


def _advance(e: dict, array: SensorArray) -> dict:
    """Directions moved from the middle of the window to its end, by -omega_hat t / 2."""
    if array.rotation:
        lead = -0.5 * e["omega"] * array.time
        e["theta_wall"] = np.mod(e["theta_wall"] + lead, 2 * np.pi)
        e["theta_motion"] = np.mod(e["theta_motion"] + lead, 2 * np.pi)
    return e


class Snapshot:
    """The paper's estimators fitted on noise-free snapshots."""

    def applies(self, array: SensorArray) -> bool:
        return True

    def fit(self, flow: FlowSet, array: SensorArray, modes: int, speed_scale: float):
        return snapshot_estimator(flow, array.n, modes)

    def estimate(self, est: NavigationEstimator, draws: Draws):
        e = est.estimate(*draws.windows(), draws.array.window_interval, check=False,
                         part=draws.part(est.modes))
        return e, est.outside_training_range(np.column_stack([e["p1"], e["p2"]]), FLAG_MARGIN)


class RotationAware(Snapshot):
    """The paper's estimators fitted on the array's own window-averaged training readings."""

    def applies(self, array: SensorArray) -> bool:
        return array.rotation

    def fit(self, flow: FlowSet, array: SensorArray, modes: int, speed_scale: float):
        return fit_on_array(flow, array, modes, speed_scale)

    def estimate(self, est: NavigationEstimator, draws: Draws):
        e, flagged = super().estimate(est, draws)  # the flag reads p, which the lead keeps
        return _advance(e, draws.array), flagged


class Efficient:
    """The efficient estimators, weighted by the design's noise."""

    def applies(self, array: SensorArray) -> bool:
        return True

    def fit(self, flow: FlowSet, array: SensorArray, modes: int, speed_scale: float):
        return efficient_on_array(flow, array, modes, speed_scale)

    def estimate(self, est: EfficientEstimator, draws: Draws):
        array = draws.array
        weights = array.n / array.noise_sd() ** 2 if array.noise else None
        coefficients = draws.coefficients(est.modes)
        e = est.estimate(*draws.windows(), array.window_interval, weights=weights,
                         check=False, coefficients=coefficients)
        if weights is None:
            weights = est.weights()
        flagged = est.implausible(coefficients[0], e, weights)
        return _advance(_complete(e, est.radius), array), flagged


class Sequence:
    """Back-to-back 5 ms windows fused by one fit (readings of its own)."""

    def applies(self, array: SensorArray) -> bool:
        return sequence_windows(array) is not None and array.integrator == "exact"

    def fit(self, flow: FlowSet, array: SensorArray, modes: int, speed_scale: float):
        return efficient_on_array(flow, SensorArray(array.design, SEQUENCE_WINDOW,
                                                    rotation=False), modes, speed_scale)

    def estimate(self, est: EfficientEstimator, draws: Draws):
        e = _sequence_estimates(est, draws.array, draws.modes, draws.psi, draws.omega,
                                sequence_windows(draws.array), draws.realizations,
                                draws.seed, draws.speed_scale)
        # scored at the end of the observation already: no plausibility rule of its own
        return _complete(e, est.radius), np.zeros(draws.rows, dtype=bool)


#: The variants by name, in the Monte Carlo's order.
VARIANT_TYPES = {"snapshot": Snapshot(), "rotation-aware": RotationAware(),
                 "efficient": Efficient(), "sequence": Sequence()}
VARIANTS = tuple(VARIANT_TYPES)


def fit_on_array(flow: FlowSet, array: SensorArray, modes: int = 6,
                 speed_scale: float = 1.0) -> NavigationEstimator:
    """Estimators fitted on the noise-free readings of ``array`` on the training split at
    the flow speeds times ``speed_scale`` (the turn rate, hence the window average, scales
    with it). Cached on the flow set per array response, M and speed: noise settings do not
    enter."""
    key = (replace(array, noise=True, integrator="exact", em_dt=None), modes, float(speed_scale))
    return flow.cached("paper fit", key, lambda: fit_on_readings(
        flow.split("train"), _train_readings(flow, key[0], key[2]), modes))


def _train_readings(flow: FlowSet, array: SensorArray, speed_scale: float) -> np.ndarray:
    """Noise-free readings of ``array`` on the training split (read-only; shared by the
    paper's and the efficient estimators' fits of one turning design)."""
    def compute():
        train = flow.split("train")
        f = array.mean_readings(flow.modes[flow.rows(train.index)], train["psi"].to_numpy(),
                                train["omega"].to_numpy(), speed_scale, check=False)
        f.setflags(write=False)
        return f

    return flow.cached("training readings", (array, speed_scale), compute, maxsize=4)


def efficient_on_array(flow: FlowSet, array: SensorArray, modes: int = 6,
                       speed_scale: float = 1.0) -> EfficientEstimator:
    """The efficient estimators fitted on the noise-free readings of ``array`` on the training
    split (cached like :func:`fit_on_array`); with the turn, the training directions are those
    at the middle of the window, where the averaged pattern is centred. The prior's support
    is the sampling recipe's (``FlowSet.min_gap``); the surrogate's error on the test split's
    noise-free readings of the same array is recorded (``est.surrogate.test_error``)."""
    key = array.mean_key()
    if not array.rotation:
        # a frozen robot's training readings depend on the sensor count alone: one fit
        # serves every size, shape, averaging time and interval
        key = replace(key, interval=None)
    speed_scale = float(speed_scale)

    def turn(samples):  # to the middle of the window, where the average is centred
        omega = samples["omega"].to_numpy()
        return 0.5 * speed_scale * omega * key.time if key.rotation else 0.0

    def compute():
        train, test = flow.split("train"), flow.split("test")
        f_test = key.mean_readings(flow.modes[flow.rows(test.index)], test["psi"].to_numpy(),
                                   test["omega"].to_numpy(), speed_scale, check=False)
        return fit_efficient_on_readings(train, _train_readings(flow, key, speed_scale), modes,
                                         turn=turn(train), min_gap=flow.min_gap,
                                         test=(test, f_test, turn(test)))

    return flow.cached("efficient fit", (key, modes, speed_scale), compute)


def snapshot_estimator(flow: FlowSet, n: int, modes: int = 6) -> NavigationEstimator:
    """The paper's estimators for n sensors (cached on the flow set per n and M)."""
    return flow.cached("snapshot fit", (n, modes),
                       lambda: fit_on_train(flow, n, modes, bootstrap=0), maxsize=16)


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
    noise-free, fused by :func:`~noisekit.estimation.efficient.sequence.sequence_estimate` at
    the end of the observation. The robot's speed from the fitted (rp, d) and flow speed, as the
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
