"""The paper's straight-vessel estimators applied, unchanged, to the stored scenarios of its
section "Generalizations" (issue 12, item 3): curved vessel, elongated robot, robot between
cells, a group of four robots, locomotion.

Estimators. The paper's (:class:`~noisekit.estimation.paper.navigation.NavigationEstimator`) are
fitted exactly as the reproduction fits them (:func:`noisekit.study.reproduce.fit_on_train`:
noise-free snapshot readings of the 800 training geometries, n = 30 sensors, M = 6 modes);
the efficient ones (:class:`~noisekit.estimation.efficient.estimator.EfficientEstimator`) by
:func:`~noisekit.estimation.fitting.fit_efficient_on_readings` on the same readings.

Readings. A stored state (``flowdata.datasets.scenarios.store``) holds f_n, f_t at 720 polar angles
phi_j = 2 pi j / 720 about the body's centre, vessel frame. Sensor j of a robot with
orientation ``angle`` sits at the polar angle angle + 2 pi j / n; its reading is the stored
pattern there by trigonometric interpolation of all 720 samples (359 modes; exact for a
band-limited pattern, spectrally accurate otherwise). A noise-free reading is a snapshot.

Pairs for the angular velocity. Every robot state at time t is paired with the same body's
pattern at t - dt (dt = 5 ms, the paper's): the stored state there if one lies within 1e-9 s,
else the sensor readings linearly interpolated in time between the bracketing states (the
curved trajectory, states <= 0.5 ms apart; for a turning body the readings move with it, so
interpolating readings rather than vessel-frame patterns keeps the rotation); states without
a pattern dt earlier get no angular velocity. Direction, position and diameter estimates are
those of the state at t; omega from the shift between t - dt and t; the speed is the speed
ratio at the estimated rp(t) times |omega| r with r = 1 um (the estimator unchanged).

Truth (from the stored columns, DESIGN.md "Scenarios"):

* theta_wall = wall_direction - angle (the direction to the *nearest wall point*, robot
  frame); theta_motion = atan2(vy, vx) - angle;
* distance to the wall = wall_distance; diameter = local_diameter (the chord through the
  centre along the wall direction);
* relative position rp = (D/2 - wall_distance) / (D/2 - R) with D = local_diameter and R =
  contact_radius (for a circle in a straight vessel |y_c| / (d/2 - 1), the paper's);
* speed |v|; omega (counterclockwise > 0); the 5 ms mean turn (angle(t) - angle(t - dt)) / dt;
  -d theta_wall / dt (paper, eq. "changing direction to wall") as the central difference of
  the stored states and as the 5 ms mean -(theta_wall(t) - theta_wall(t - dt)) / dt.

Generalised radius (paper, section "Elongated Robots"; DESIGN.md "Scenarios"). The distance
to the wall is d/2 - rp (d/2 - R(theta_hat)) with R(theta_hat) the distance from the robot's
centre to its surface along the *estimated* wall direction: 1 um for the circle; for an
ellipse of semi-axes a (along its front) and b, R = a b / sqrt(b^2 cos^2 + a^2 sin^2) of
theta_hat (the polar radius in its frame); y_c = sign(sin(angle + theta_hat)) rp (d/2 - R).
(The paper's words "the distance at which the robot would just touch the wall" describe the
support function h = sqrt(a^2 cos^2 + b^2 sin^2) for a wall perpendicular to the direction;
the two agree at 0 and 90 deg; the scenario table reports the support-function variant too.)

Plausibility (paper, section "Vessels With Multiple Robots"), two tests on every estimate:

* *magnitude*: the measured pattern magnitude C = sqrt(sum_{k=1}^M sum_s |c_{k,s}|^2) (the
  normalisation of the relative magnitudes; Pa) against the magnitude that the stored set
  predicts for the estimated (rp, d, speed): C_pred = |v_hat| g(rp_hat, d_hat), where
  g = C / |v| (Pa s / um; Stokes flow is linear, so C / |v| depends on the geometry alone) is
  fitted on the 800 noise-free training readings as exp of a cubic polynomial in (rp, d)
  (:class:`MagnitudeModel`, its relative RMS residual recorded). ratio = C / C_pred; flagged
  outside [1 / ``MAGNITUDE_FACTOR``, ``MAGNITUDE_FACTOR``] (the paper's robot 3: about 1/40);
* *principal components*: (p1, p2) outside the training range widened by ``FLAG_MARGIN`` of
  its width on each side (``NavigationEstimator.outside_training_range``, the design sweep's
  margin);
* and, beside them, the pattern correlation over the 5 ms below ``CORRELATION_THRESHOLD``
  = 0.999, the paper's smallest over its straight-vessel motion samples ("above 99.9 %";
  ours is 1 - 4e-16 in the infinite vessel, too strict a threshold for a finite one: the
  curved vessel's straight part reaches 1 - 2e-6) — the paper's "drop in correlation" at the
  bump.

Units: um, um/s, rad, rad/s, Pa, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..estimation.efficient.estimator import EfficientEstimator
from ..estimation.fitting import fit_efficient_on_readings
from ..estimation.fourier import DEFAULT_MODES, DEFAULT_SENSORS, fourier_coefficients
from ..estimation.paper.angular_velocity import angular_velocity
from ..estimation.paper.navigation import NavigationEstimator
from ..estimation.paper.orientation import angle_error
from ..estimation.paper.speed import speed as speed_from_ratio
from ..sensor.constants import ROBOT_RADIUS_UM
from ..sensor.design import SensorDesign
from ..sensor.forward import evaluate_modes
from ..validation import require_count, require_physical, require_seed
from .flow import FlowSet, load_flow
from .montecarlo import FLAG_MARGIN
from .patterns import vessel_modes
from .reproduce import MOTION_DT, fit_on_train
from .sensor_array import SensorArray

__all__ = ["SCENARIOS", "STATIC_SCENARIOS", "MAGNITUDE_FACTOR", "CORRELATION_THRESHOLD",
           "PAPER_ELLIPSE_AXES",
           "ScenarioEstimators", "MagnitudeModel", "fit_scenario_estimators",
           "scenario_readings", "ellipse_radius", "ellipse_support", "body_axes",
           "estimate_scenario", "curved_series", "extrapolation_weights",
           "noise_amplification", "locomotion_analysis", "noise_spread", "run_scenarios",
           "ScenarioResult", "load_scenario", "scenario_files_present",
           "check_stored_scenarios"]

SCENARIOS = ("ellipse", "cells", "group", "locomotion", "curved")
STATIC_SCENARIOS = ("ellipse", "cells", "group")
MAGNITUDE_FACTOR = 2.0
CORRELATION_THRESHOLD = 0.999  # the paper's: "above 99.9 % for all the samples"
PATTERN_MODES = 359  # all modes of the 720 stored angles but the Nyquist one
PAIR_TOLERANCE = 1e-9  # s: a stored state this close to t - dt is used as it is
#: The paper's ellipse (section "Elongated Robots"): a = 1.3 um, b = r^(3/2) / sqrt(a), r = 1.
PAPER_ELLIPSE_AXES = (1.3, 1.0 / math.sqrt(1.3))
NOISE_TIMES = (5e-3, 2e-2)  # s, the averaging times of the noise spreads
NOISE_REALIZATIONS = 30
#: s: the curved vessel's states with noise spreads: straight part, bump, bend
CURVED_NOISE_TIMES = (0.020, 0.045, 0.080)


# -- estimators -----------------------------------------------------------------------------
@dataclass(frozen=True)
class MagnitudeModel:
    """log(C / |v|) as a cubic polynomial in (rp, d) (least squares on the training set);
    ``residual``: relative RMS residual of C / |v| on the training set."""

    coefficients: np.ndarray
    powers: tuple
    residual: float

    def predict(self, rp, d) -> np.ndarray:
        """Predicted C / |v| (Pa s / um) at relative position rp and diameter d (um)."""
        return np.exp(_design_matrix(np.asarray(rp, float), np.asarray(d, float),
                                     self.powers) @ self.coefficients)


def _powers(degree: int = 3) -> tuple:
    return tuple((i, j) for i in range(degree + 1) for j in range(degree + 1 - i))


def _design_matrix(rp, d, powers) -> np.ndarray:
    x, y = rp, (d - 7.5) / 2.5  # d in [5, 10] um mapped to [-1, 1]
    return np.stack([x**i * y**j for i, j in powers], axis=-1)


def pattern_magnitude(f, modes: int = DEFAULT_MODES) -> np.ndarray:
    """C = sqrt(sum_{k=1}^M sum_s |c_{k,s}|^2) of readings (..., 2, n), Pa."""
    c = fourier_coefficients(np.asarray(f, dtype=float), modes, check=False)[..., 1:]
    return np.sqrt(np.sum(np.abs(c) ** 2, axis=(-2, -1)))


def fit_magnitude_model(f, rp, d, speed, modes: int = DEFAULT_MODES) -> MagnitudeModel:
    """:class:`MagnitudeModel` from noise-free readings f (N, 2, n) with true rp, d and |v|."""
    g = pattern_magnitude(f, modes) / np.asarray(speed, dtype=float)
    powers = _powers()
    a = _design_matrix(np.asarray(rp, float), np.asarray(d, float), powers)
    coef, *_ = np.linalg.lstsq(a, np.log(g), rcond=None)
    rel = np.exp(a @ coef) / g - 1.0
    return MagnitudeModel(coef, powers, float(np.sqrt(np.mean(rel**2))))


@dataclass(frozen=True)
class ScenarioEstimators:
    """Everything fitted on the stored set that the scenarios need."""

    paper: NavigationEstimator
    efficient: EfficientEstimator
    magnitude: MagnitudeModel
    min_pair_correlation: float  # smallest correlation on the stored 5 ms motion pairs
    test_magnitude_ratio: tuple  # (min, 5 %, median, 95 %, max) of the ratio on the test split
    test_magnitude_flagged: float  # fraction of the test split the magnitude test flags
    n: int
    modes: int


def fit_scenario_estimators(flow: FlowSet | None = None, n: int = DEFAULT_SENSORS,
                            modes: int = DEFAULT_MODES) -> ScenarioEstimators:
    """The paper's estimators as the reproduction fits them, the efficient ones, the magnitude
    model, and the plausibility thresholds' calibration on the stored test split and pairs."""
    n = require_count("n", n, 3)
    modes = require_count("modes", modes, 1)
    flow = flow if flow is not None else load_flow()
    train = flow.split("train")
    f_train = flow.stresses(train.index, n)
    paper = fit_on_train(flow, n, modes, bootstrap=0)
    test = flow.split("test")
    efficient = fit_efficient_on_readings(train, f_train, modes, min_gap=flow.min_gap,
                                          test=(test, flow.stresses(test.index, n), 0.0))
    speed_true = np.hypot(train["vx"].to_numpy(), train["vy"].to_numpy())
    magnitude = fit_magnitude_model(f_train, train["relative_position"].to_numpy(),
                                    train["d"].to_numpy(), speed_true, modes)
    pairs = flow.motion_pairs()
    m0 = flow.stresses(pairs["sample_id"], n)
    m1 = flow.stresses(pairs["sample_id_t1"], n)
    dt = float(np.median(pairs["time_t1"] - pairs["time"]))
    e = paper.estimate(m0, m1, dt, check=False)
    min_corr = float(np.minimum(e["correlation_n"], e["correlation_t"]).min())
    test = flow.split("test")
    t0 = flow.stresses(test.index, n)
    t1 = flow.stresses(test.index, n, test["psi"] + test["omega"] * MOTION_DT)
    et = paper.estimate(t0, t1, MOTION_DT, check=False)
    ratio = pattern_magnitude(t0, modes) / (
        np.abs(et["speed"]) * magnitude.predict(et["relative_position"], et["diameter"]))
    q = np.quantile(ratio, [0.0, 0.05, 0.5, 0.95, 1.0])
    flagged = float(np.mean(np.abs(np.log(ratio)) > math.log(MAGNITUDE_FACTOR)))
    return ScenarioEstimators(paper, efficient, magnitude, min_corr,
                              tuple(float(v) for v in q), flagged, n, modes)


# -- readings and geometry ------------------------------------------------------------------
def scenario_readings(fn, ft, angle, n: int = DEFAULT_SENSORS) -> np.ndarray:
    """Noise-free readings (B, 2, n), Pa, of sensors at polar angles angle + 2 pi j / n from
    stored patterns ``fn``, ``ft`` (B, P) at phi_j = 2 pi j / P (trigonometric interpolation
    with all modes below P / 2)."""
    fn = np.atleast_2d(np.asarray(fn, dtype=float))
    ft = np.atleast_2d(np.asarray(ft, dtype=float))
    modes = vessel_modes(fn, ft, (fn.shape[-1] - 1) // 2)
    return evaluate_modes(modes, np.atleast_1d(np.asarray(angle, dtype=float)), n, check=False)


def ellipse_radius(theta, a: float, b: float) -> np.ndarray:
    """Centre-to-surface distance of an ellipse (semi-axis a along theta = 0) along theta:
    a b / sqrt(b^2 cos^2 theta + a^2 sin^2 theta) (um)."""
    theta = np.asarray(theta, dtype=float)
    return a * b / np.sqrt((b * np.cos(theta)) ** 2 + (a * np.sin(theta)) ** 2)


def ellipse_support(theta, a: float, b: float) -> np.ndarray:
    """Support function of the ellipse along theta, sqrt(a^2 cos^2 + b^2 sin^2) (um): the
    centre's distance to a wall perpendicular to theta that the ellipse just touches."""
    theta = np.asarray(theta, dtype=float)
    return np.sqrt((a * np.cos(theta)) ** 2 + (b * np.sin(theta)) ** 2)


def body_axes(meta: dict) -> tuple[float, float, str]:
    """Semi-axes (a, b) of the scenario's elliptical robot from its sidecar (keys "a", "b",
    "ellipse_a"/"ellipse_b" or "semi_axes", at the top level or under "choices"/"geometry"),
    else the paper's (``PAPER_ELLIPSE_AXES``); the third element names the source."""
    for where in (meta, meta.get("choices"), meta.get("geometry"), meta.get("ellipse")):
        if not isinstance(where, dict):
            continue
        for ka, kb in (("a", "b"), ("ellipse_a", "ellipse_b"), ("semi_major", "semi_minor")):
            if _number(where.get(ka)) and _number(where.get(kb)):
                return float(where[ka]), float(where[kb]), f"sidecar {ka}, {kb}"
        axes = where.get("semi_axes")
        if isinstance(axes, (list, tuple)) and len(axes) == 2 and all(map(_number, axes)):
            return float(axes[0]), float(axes[1]), "sidecar semi_axes"
    return (*PAPER_ELLIPSE_AXES, "the paper's a = 1.3, b = 1/sqrt(1.3)")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


def _radius(shape: np.ndarray, theta: np.ndarray, axes, support: bool = False) -> np.ndarray:
    """Generalised robot radius along robot-frame direction theta for each row's shape."""
    a, b = axes
    ell = (ellipse_support if support else ellipse_radius)(theta, a, b)
    return np.where(shape == "ellipse", ell, ROBOT_RADIUS_UM)


# -- estimation of one scenario -------------------------------------------------------------
def _truth(rows: pd.DataFrame) -> pd.DataFrame:
    angle = rows["angle"].to_numpy()
    half = 0.5 * rows["local_diameter"].to_numpy()
    return pd.DataFrame({
        "theta_wall_true": np.mod(rows["wall_direction"].to_numpy() - angle, 2 * np.pi),
        "theta_motion_true": np.mod(np.arctan2(rows["vy"], rows["vx"]) - angle, 2 * np.pi),
        "distance_true": rows["wall_distance"].to_numpy(),
        "diameter_true": rows["local_diameter"].to_numpy(),
        "relative_position_true": (half - rows["wall_distance"].to_numpy())
        / (half - rows["contact_radius"].to_numpy()),
        "speed_true": np.hypot(rows["vx"], rows["vy"]).to_numpy(),
        "omega_true": rows["omega"].to_numpy(),
    }, index=rows.index)


def _pairs(rows: pd.DataFrame, f: np.ndarray, dt: float):
    """For every row, the readings of its body dt earlier (NaN where none) and the angle and
    wall direction then; rows must be one body's states in time order."""
    t = rows["time"].to_numpy()
    ang = np.unwrap(rows["angle"].to_numpy())
    wall = np.unwrap(rows["wall_direction"].to_numpy() - rows["angle"].to_numpy())
    om = rows["omega"].to_numpy()
    prev = np.full_like(f, np.nan)
    ang0 = np.full(len(t), np.nan)
    wall0 = np.full(len(t), np.nan)
    om0 = np.full(len(t), np.nan)
    for i, ti in enumerate(t):
        target = ti - dt
        exact = np.flatnonzero(np.abs(t - target) <= PAIR_TOLERANCE)
        if exact.size:
            j = exact[0]
            prev[i], ang0[i], wall0[i], om0[i] = f[j], ang[j], wall[j], om[j]
            continue
        if target < t[0] or target > t[-1] or len(t) < 3:
            continue  # a two-state case pairs only exactly
        j = int(np.searchsorted(t, target)) - 1
        w = (target - t[j]) / (t[j + 1] - t[j])
        prev[i] = (1 - w) * f[j] + w * f[j + 1]
        ang0[i] = (1 - w) * ang[j] + w * ang[j + 1]
        wall0[i] = (1 - w) * wall[j] + w * wall[j + 1]
        om0[i] = (1 - w) * om[j] + w * om[j + 1]
    rate = np.full(len(t), np.nan)
    if len(t) >= 3:
        rate = -np.gradient(wall, t)
    return prev, (ang - ang0) / dt, -(wall - wall0) / dt, rate, om0


def estimate_scenario(df: pd.DataFrame, meta: dict, est: ScenarioEstimators,
                      dt: float = MOTION_DT) -> pd.DataFrame:
    """Noise-free estimates of the paper's and the efficient estimators, truth and errors for
    every robot state of a stored scenario table ``df`` (one row per robot per state).

    Angles errors are signed, wrapped, in degrees; relative errors signed fractions.
    """
    robots = df[df["role"] == "robot"].sort_values(["case", "body", "state"], kind="stable")
    axes = body_axes(meta)[:2]
    frames = []
    for (_, _), rows in robots.groupby(["case", "body"], sort=False):
        f = scenario_readings(np.stack(rows["fn"].to_numpy()), np.stack(rows["ft"].to_numpy()),
                              rows["angle"].to_numpy(), est.n)
        prev, turn_mean, wall_mean, wall_rate, omega_prev = _pairs(rows, f, dt)
        out = rows.drop(columns=["fn", "ft"]).reset_index(drop=True)
        out = pd.concat([out, _truth(rows).reset_index(drop=True)], axis=1)
        out["omega_turn_5ms_true"] = turn_mean
        out["wall_rate_5ms_true"] = wall_mean
        out["wall_rate_true"] = wall_rate
        out["omega_prev_true"] = omega_prev  # actual omega dt earlier
        out = pd.concat([out, _apply(est, f, prev, dt, out, axes)], axis=1)
        frames.append(out)
    if not frames:
        return pd.DataFrame()
    return _errors(pd.concat(frames, ignore_index=True))


def _apply(est: ScenarioEstimators, f: np.ndarray, prev: np.ndarray, dt: float,
           rows: pd.DataFrame, axes, weights=None) -> pd.DataFrame:
    """Both families on readings f (B, 2, n) with f dt earlier (rows with NaN: no pair);
    ``weights`` n / sd^2 (normal, tangential) of the efficient family (None: noise-free)."""
    shape = rows["shape"].to_numpy()
    angle = rows["angle"].to_numpy()
    paper = est.paper.estimate(f, check=False)
    has = np.all(np.isfinite(prev), axis=(-2, -1))
    out = {f"paper_{k}": v for k, v in paper.items()}
    omega = np.full(len(f), np.nan)
    corr = np.full((len(f), 2), np.nan)
    if has.any():
        c0 = fourier_coefficients(prev[has], est.modes, check=False)
        c1 = fourier_coefficients(f[has], est.modes, check=False)
        omega[has], corr[has] = angular_velocity(c0, c1, dt, check=False)
    ratio = est.paper.speed_ratio.predict(paper["relative_position"])
    out.update(paper_omega=omega, paper_correlation_n=corr[:, 0],
               paper_correlation_t=corr[:, 1], paper_speed_ratio=ratio,
               paper_speed=speed_from_ratio(ratio, omega, est.paper.radius))
    eff = est.efficient.estimate(f, weights=weights, check=False)
    for k in ("theta_wall", "theta_motion", "relative_position", "diameter", "flow_speed"):
        out[f"efficient_{k}"] = eff[k]
    # the efficient family's calibrated test: the readings' chi-square misfit (1 % level)
    out["efficient_misfit_flag"] = est.efficient.implausible(
        fourier_coefficients(f, est.modes, check=False), eff,
        est.efficient.weights() if weights is None else weights)
    e_omega = np.full(len(f), np.nan)
    if has.any():
        e_omega[has] = est.efficient.estimate(prev[has], f[has], dt, weights=weights,
                                                 check=False)["omega"]
    out["efficient_omega"] = e_omega
    out["efficient_speed"] = eff["flow_speed"] * est.efficient.speed.evaluate(
        eff["relative_position"], eff["diameter"])[..., 0]
    for fam in ("paper", "efficient"):
        theta = out[f"{fam}_theta_wall"]
        rp, d = out[f"{fam}_relative_position"], out[f"{fam}_diameter"]
        r = _radius(shape, theta, axes)
        out[f"{fam}_radius"] = r
        out[f"{fam}_distance_to_wall"] = d / 2.0 - rp * (d / 2.0 - r)
        out[f"{fam}_distance_to_wall_support"] = d / 2.0 - rp * (
            d / 2.0 - _radius(shape, theta, axes, support=True))
        out[f"{fam}_y_c"] = np.sign(np.sin(angle + theta)) * rp * (d / 2.0 - r)
    out["paper_distance_to_wall_unit_radius"] = paper["distance_to_wall"]
    magnitude = pattern_magnitude(f, est.modes)
    for fam in ("paper", "efficient"):
        pred = np.abs(out[f"{fam}_speed"]) * est.magnitude.predict(
            out[f"{fam}_relative_position"], out[f"{fam}_diameter"])
        with np.errstate(divide="ignore", invalid="ignore"):  # a zero speed: ratio inf
            ratio = magnitude / pred
            out[f"{fam}_magnitude_ratio"] = ratio
            out[f"{fam}_magnitude_flag"] = np.isfinite(pred) & (
                ~np.isfinite(ratio) | (np.abs(np.log(ratio)) > math.log(MAGNITUDE_FACTOR)))
    out["magnitude"] = magnitude
    p = np.column_stack([paper["p1"], paper["p2"]])
    out["pc_flag"] = est.paper.outside_training_range(p, FLAG_MARGIN)
    out["correlation_flag"] = np.minimum(corr[:, 0], corr[:, 1]) < CORRELATION_THRESHOLD
    return pd.DataFrame(out)


def _errors(e: pd.DataFrame) -> pd.DataFrame:
    e = e.copy()
    for fam in ("paper", "efficient"):
        e[f"{fam}_wall_direction_error_deg"] = np.degrees(
            angle_error(e[f"{fam}_theta_wall"], e["theta_wall_true"]))
        e[f"{fam}_motion_direction_error_deg"] = np.degrees(
            angle_error(e[f"{fam}_theta_motion"], e["theta_motion_true"]))
        e[f"{fam}_distance_error"] = e[f"{fam}_distance_to_wall"] - e["distance_true"]
        e[f"{fam}_diameter_error"] = e[f"{fam}_diameter"] - e["diameter_true"]
        e[f"{fam}_rp_error"] = e[f"{fam}_relative_position"] - e["relative_position_true"]
        e[f"{fam}_speed_rel_error"] = e[f"{fam}_speed"] / e["speed_true"] - 1.0
        e[f"{fam}_omega_rel_error"] = e[f"{fam}_omega"] / e["omega_true"] - 1.0
        e[f"{fam}_y_c_error"] = e[f"{fam}_y_c"] - e["y_c"]
    return e


# -- curved vessel --------------------------------------------------------------------------
def curved_series(e: pd.DataFrame) -> pd.DataFrame:
    """The curved vessel's time series (one robot): time (ms), estimates beside truth."""
    e = e.sort_values("time")
    cols = {
        "time_ms": 1e3 * e["time"],
        "x_c": e["x_c"], "y_c": e["y_c"],
        "diameter_true": e["diameter_true"], "diameter": e["paper_diameter"],
        "diameter_efficient": e["efficient_diameter"],
        "wall_direction_error_deg": e["paper_wall_direction_error_deg"],
        "motion_direction_error_deg": e["paper_motion_direction_error_deg"],
        "wall_direction_error_deg_efficient": e["efficient_wall_direction_error_deg"],
        "motion_direction_error_deg_efficient": e["efficient_motion_direction_error_deg"],
        "distance_true": e["distance_true"], "distance": e["paper_distance_to_wall"],
        "distance_efficient": e["efficient_distance_to_wall"],
        "speed_true": e["speed_true"], "speed": e["paper_speed"],
        "speed_efficient": e["efficient_speed"],
        "omega_true": e["omega_true"], "omega": e["paper_omega"],
        "omega_efficient": e["efficient_omega"],
        "wall_rate_true": e["wall_rate_true"], "wall_rate_5ms_true": e["wall_rate_5ms_true"],
        "correlation_n": e["paper_correlation_n"], "correlation_t": e["paper_correlation_t"],
        "magnitude_ratio": e["paper_magnitude_ratio"], "pc_flag": e["pc_flag"],
        "correlation_flag": e["correlation_flag"],
    }
    return pd.DataFrame({k: np.asarray(v) for k, v in cols.items()})


# -- locomotion -----------------------------------------------------------------------------
def extrapolation_weights(a1: float, a2: float) -> tuple[float, float]:
    """(w1, w2) with f(0) = w1 f(a1) + w2 f(a2) for f linear in the actuation a:
    w1 = a2 / (a2 - a1), w2 = -a1 / (a2 - a1)."""
    if a1 == a2:
        raise ValueError("the two actuations must differ")
    return a2 / (a2 - a1), -a1 / (a2 - a1)


def noise_amplification(a1: float, a2: float) -> dict:
    """Noise of the extrapolated stress from two windows of length T each (independent noise
    sd sigma(T)): sqrt(w1^2 + w2^2) sigma(T); against a passive average over the same total
    2T (sd sigma(2T) = sigma(T) / sqrt(2) in the long-window limit): sqrt(2 (w1^2 + w2^2))."""
    w1, w2 = extrapolation_weights(a1, a2)
    amp = math.hypot(w1, w2)
    return {"w1": w1, "w2": w2, "per_window": amp, "vs_passive_same_total_time":
            amp * math.sqrt(2.0)}


def _mean_over(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Time average of readings f (S, 2, n) sampled at times t (S,) by the trapezoidal rule
    over [t[0], t[-1]] (an ideal sensor's window average); repeated times count once."""
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, f = t[keep], f[keep]
    w = np.zeros(len(t))
    w[:-1] += 0.5 * np.diff(t)
    w[1:] += 0.5 * np.diff(t)
    return np.tensordot(w, f, axes=1) / (t[-1] - t[0])


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Relative RMS difference of a from b over sensors and components."""
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


def _runs(acts: np.ndarray) -> list[np.ndarray]:
    """Index arrays of the runs of constant actuation, in state order."""
    cut = np.flatnonzero(np.diff(acts) != 0) + 1
    return np.split(np.arange(len(acts)), cut)


def locomotion_analysis(df: pd.DataFrame, est: ScenarioEstimators,
                        design: SensorDesign | None = None) -> dict:
    """The locomotion numbers (paper, section "Locomotion"), from the stored scenario.

    Cases (``flowdata.datasets.scenarios.locomotion``): static solves at one geometry (one
    time, one actuation: ``static_x0`` passive, ``static_x0.5``, ``x1``, ``x2``); trajectories with
    states every 0.5 ms: the two-measurement protocol (a run at 2x the intended actuation A
    for T, then a run at 0.5x for T; each run holds its own boundary states) and
    switch-off (passive for 2T); a companion ``<case>_passive`` holds the passive solve at
    each state's geometry. Stresses are the reference design's 30 ideal noise-free sensor
    readings at each state's orientation; a window's reading is the trapezoidal time average
    over its states. Errors are relative RMS over sensors and both components.

    * no drift: f(0) = w1 f(a1) + w2 f(a2) from every pair of actuated static solves against
      the passive one (Stokes linearity: solver precision);
    * with drift (two-measurement): f0 = w1 <f>_1 + w2 <f>_2 against the passive readings P
      at the same geometries (the companion case): combined with the same weights,
      w1 <P>_1 + w2 <P>_2 ("actuation_residual": what is left of the actuation's part once
      the geometry has changed between the windows, the drift error proper); and against
      what a passive robot would read: over the second window ("vs_passive_window_2"), at the
      last state when the estimate is available ("vs_passive_end"), over the whole 2T, at
      the start. These include the pattern's sweep past the sensors as the robot turns,
      which the weights (-1/3 on the first window) extrapolate in time;
    * switch-off: its readings are passive by construction; the drift is the change of the
      geometry during the average: the window mean over T and over 2T against the start
      snapshot, and the robot's lag behind its locomoting path, |v_0 - v_A| T;
    * noise: the reference design's exact finite-time noise sd of one reading for windows T
      and 2T, the extrapolation's sqrt(w1^2 + w2^2) sd(T), and both relative to the
      passive pattern's RMS.
    """
    design = design if design is not None else SensorDesign.reference()
    rob = df[df["role"] == "robot"].sort_values(["case", "state"], kind="stable")
    static, traj, companion = {}, {}, {}
    for case, rows in rob.groupby("case", sort=False):
        acts = rows["actuation"].to_numpy()
        if rows["time"].nunique() == 1 and np.ptp(acts) == 0:
            r = rows.iloc[-1]
            static[case] = (float(acts[0]),
                            scenario_readings(r["fn"], r["ft"], r["angle"], est.n)[0], r)
        elif str(case).endswith("_passive"):
            companion[str(case)[: -len("_passive")]] = rows
        else:
            traj[case] = rows
    out: dict = {"static": [], "trajectories": [], "noise": []}
    passive = [v for v in static.values() if v[0] == 0.0]
    if not passive:
        out["error"] = "no passive (actuation 0) static solve in the locomotion scenario"
        return out
    _, f_pass, pas = passive[0]
    acts = sorted({v[0] for v in static.values() if v[0] != 0.0})
    for i, a1 in enumerate(acts):
        for a2 in acts[i + 1:]:
            f1 = next(v[1] for v in static.values() if v[0] == a1)
            f2 = next(v[1] for v in static.values() if v[0] == a2)
            w1, w2 = extrapolation_weights(a1, a2)
            f0 = w1 * f1 + w2 * f2
            out["static"].append({"a1": a1, "a2": a2, "rel_error": _rel(f0, f_pass),
                                  "max_abs_error_pa": float(np.max(np.abs(f0 - f_pass))),
                                  "a1_vs_passive_rel": _rel(f1, f_pass),
                                  "a2_vs_passive_rel": _rel(f2, f_pass)})
    rms_pass = float(np.sqrt(np.mean(f_pass**2)))

    def readings(rows):
        return scenario_readings(np.stack(rows["fn"].to_numpy()),
                                 np.stack(rows["ft"].to_numpy()), rows["angle"].to_numpy(),
                                 est.n)

    for case, rows in traj.items():
        t = rows["time"].to_numpy()
        f = readings(rows)
        start = rows.iloc[0]
        rec = {"case": case, "duration_s": float(t[-1] - t[0]),
               "displacement_um": float(np.hypot(rows["x_c"].iloc[-1] - start["x_c"],
                                                 rows["y_c"].iloc[-1] - start["y_c"])),
               "y_change_um": float(rows["y_c"].iloc[-1] - start["y_c"]),
               "turn_rad": float(np.ptp(np.unwrap(rows["angle"].to_numpy())))}
        runs = _runs(rows["actuation"].to_numpy())
        run_acts = [float(rows["actuation"].iloc[r[0]]) for r in runs]
        if len(runs) >= 2 and all(a != 0.0 for a in run_acts[-2:]):
            comp = companion.get(case)
            if comp is None or len(comp) != len(rows):
                rec.update(kind="two-measurement", error="no passive companion")
                out["trajectories"].append(rec)
                continue
            fp = readings(comp)
            (r1, r2), (a1, a2) = runs[-2:], run_acts[-2:]
            w1, w2 = extrapolation_weights(a1, a2)
            f0 = w1 * _mean_over(t[r1], f[r1]) + w2 * _mean_over(t[r2], f[r2])
            p1, p2 = _mean_over(t[r1], fp[r1]), _mean_over(t[r2], fp[r2])
            whole = 0.5 * (p1 + p2)
            ref = w1 * p1 + w2 * p2
            rec.update(kind="two-measurement", a1=a1, a2=a2,
                       window_s=float(t[r1][-1] - t[r1][0]),
                       actuation_residual=_rel(f0, ref),
                       actuation_residual_pa=float(np.sqrt(np.mean((f0 - ref) ** 2))),
                       vs_passive_window_2=_rel(f0, p2),
                       vs_passive_end=_rel(f0, fp[-1]),
                       vs_passive_2T=_rel(f0, whole),
                       vs_passive_start=_rel(f0, fp[0]),
                       window_1_actuated_vs_passive=_rel(_mean_over(t[r1], f[r1]), p1))
        elif all(a == 0.0 for a in run_acts):
            half = 0.5 * (t[-1] + t[0])
            first = t <= half + 1e-12
            m1, m2 = _mean_over(t[first], f[first]), _mean_over(t, f)
            rec.update(kind="switch-off", window_s=float(half - t[0]),
                       mean_T_vs_start=_rel(m1, f[0]),
                       mean_2T_vs_start=_rel(m2, f[0]),
                       mean_T_vs_start_pa=float(np.sqrt(np.mean((m1 - f[0]) ** 2))),
                       mean_2T_vs_start_pa=float(np.sqrt(np.mean((m2 - f[0]) ** 2))))
        else:
            rec.update(kind="other")
        out["trajectories"].append(rec)
    a_int = next((a for a in acts if 2 * a in acts and 0.5 * a in acts), None)
    out["intended_actuation"] = a_int
    out["amplification"] = noise_amplification(2.0, 0.5) if a_int is None else \
        noise_amplification(2 * a_int, 0.5 * a_int)
    amp = out["amplification"]["per_window"]
    v_pass = np.array([pas["vx"], pas["vy"]])
    act_rows = [v[2] for v in static.values() if v[0] == a_int]
    v_act = np.array([act_rows[0]["vx"], act_rows[0]["vy"]]) if act_rows else None
    out["passive_velocity_um_s"] = v_pass.tolist()
    out["intended_velocity_um_s"] = None if v_act is None else v_act.tolist()
    out["pattern_rms_pa"] = rms_pass
    for T in (1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2):
        one = float(SensorArray(design, T).noise_sd()[0])
        two = float(SensorArray(design, 2 * T).noise_sd()[0])
        out["noise"].append({
            "window_s": T, "sd_T_pa": one, "sd_2T_pa": two,
            "extrapolated_sd_pa": amp * one, "ratio_vs_passive_2T": amp * one / two,
            "relative_noise_switch_off_T": one / rms_pass,
            "relative_noise_two_measurement": amp * one / rms_pass,
            # off for T: the robot falls behind its locomoting path by |v_0 - v_A| T
            "switch_off_path_lag_um": None if v_act is None
            else float(np.hypot(*(v_pass - v_act)) * T),
        })
    return out


# -- sensor noise ---------------------------------------------------------------------------
def noise_spread(e: pd.DataFrame, df: pd.DataFrame, est: ScenarioEstimators,
                 design: SensorDesign | None = None, times=NOISE_TIMES,
                 realizations: int = NOISE_REALIZATIONS, seed: int = 0,
                 max_states: int | None = None, axes=PAPER_ELLIPSE_AXES,
                 at_times=None) -> pd.DataFrame:
    """Spread of the estimates over noise realizations for the robot states of ``e`` that
    have a 5 ms partner: median and 5 / 95 % quantiles per (state, family, time, quantity).

    Readings: the noise-free snapshots of the two states (the robot frozen during each
    average, the paper's model) plus the design's exact finite-time noise
    (:meth:`SensorArray.noise_sd`), windows of length t ending 5 ms apart, the noise of
    overlapping windows correlated as :class:`SensorArray` draws it (rho = 1 - 5 ms / t).
    ``at_times`` (s): only the states nearest these times; ``max_states``: at most this many,
    evenly spaced.
    Standard normals from SeedSequence(seed); the efficient family weighted by n / sd^2.
    """
    realizations = require_count("realizations", realizations, 1)
    seed = require_seed("seed", seed)
    design = design if design is not None else SensorDesign.reference()
    rows = e[np.isfinite(e["paper_omega"])]
    if at_times is not None and len(rows):
        t = rows["time"].to_numpy()
        rows = rows.iloc[sorted({int(np.argmin(np.abs(t - x))) for x in at_times})]
    if max_states is not None and len(rows) > max_states:
        rows = rows.iloc[np.linspace(0, len(rows) - 1, max_states).round().astype(int)]
    if rows.empty:
        return pd.DataFrame()
    f1, f0 = _state_readings(rows, df, est)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    z = rng.standard_normal((2, len(rows), realizations, 2, est.n))
    out = []
    for t in times:
        array = SensorArray(design, require_physical("time", t), rotation=False)
        sd = array.noise_sd()[:, None]
        rho = array.window_correlation
        z1 = rho * z[0] + math.sqrt(1.0 - rho**2) * z[1] if rho > 0 else z[1]
        r0 = (f0[:, None] + z[0] * sd).reshape(-1, 2, est.n)  # the window dt earlier
        r1 = (f1[:, None] + z1 * sd).reshape(-1, 2, est.n)
        rep = rows.loc[rows.index.repeat(realizations)].reset_index(drop=True)
        fam = _apply(est, r1, r0, MOTION_DT, rep, axes, est.n / array.noise_sd() ** 2)
        keep = [c for c in rep.columns if not c.startswith(("paper_", "efficient_"))]
        full = _errors(pd.concat([rep[keep], fam], axis=1))
        full["state_key"] = np.repeat(np.arange(len(rows)), realizations)
        for fam_name in ("paper", "efficient"):
            for q in ("wall_direction_error_deg", "motion_direction_error_deg",
                      "distance_error", "diameter_error", "speed_rel_error",
                      "omega_rel_error"):
                col = f"{fam_name}_{q}"
                g = full.groupby("state_key")[col]
                stats = g.quantile([0.05, 0.5, 0.95]).unstack()
                for k, (_, row) in enumerate(rows.iterrows()):
                    out.append({"case": row["case"], "body": int(row["body"]),
                                "state": int(row["state"]), "time": float(row["time"]),
                                "family": fam_name, "averaging_time_s": t,
                                "quantity": q, "noise_free": float(row[col]),
                                "median": float(stats.loc[k, 0.5]),
                                "q05": float(stats.loc[k, 0.05]),
                                "q95": float(stats.loc[k, 0.95])})
    return pd.DataFrame(out)


def _state_readings(rows: pd.DataFrame, df: pd.DataFrame, est: ScenarioEstimators):
    """Noise-free readings of each row's state and of its body dt earlier."""
    f1, f0 = [], []
    rob = df[df["role"] == "robot"].sort_values(["case", "body", "state"], kind="stable")
    groups = dict(tuple(rob.groupby(["case", "body"], sort=False)))
    for _, row in rows.iterrows():
        g = groups[(row["case"], row["body"])]
        f = scenario_readings(np.stack(g["fn"].to_numpy()), np.stack(g["ft"].to_numpy()),
                              g["angle"].to_numpy(), est.n)
        prev = _pairs(g, f, MOTION_DT)[0]
        i = int(np.flatnonzero(g["state"].to_numpy() == row["state"])[0])
        f1.append(f[i])
        f0.append(prev[i])
    return np.stack(f1), np.stack(f0)


# -- all scenarios --------------------------------------------------------------------------
@dataclass
class ScenarioResult:
    """One scenario: its estimates frame (``estimate_scenario``), sidecar, the locomotion
    numbers or the curved series where they apply, noise spreads; ``missing`` the reason
    when the stored file could not be read."""

    name: str
    estimates: pd.DataFrame | None = None
    meta: dict = field(default_factory=dict)
    data: pd.DataFrame | None = None
    locomotion: dict | None = None
    series: pd.DataFrame | None = None
    noise: pd.DataFrame | None = None
    missing: str | None = None


def scenario_files_present(name: str, folder=None) -> bool:
    """Whether the table or the sidecar of stored scenario ``name`` is in ``folder``."""
    from flowdata.datasets.scenarios.store import scenario_path

    path = scenario_path(name, folder)
    return path.exists() or path.with_suffix(".json").exists()


def check_stored_scenarios(folder=None, names=SCENARIOS) -> list[str]:
    """Read every stored scenario of ``names`` whose files are in ``folder`` (default
    flowdata's), before any work: raises ``flowdata.ScenarioError`` (a ValueError) for the
    first one refused; returns the names present."""
    present = [n for n in names if scenario_files_present(n, folder)]
    for name in present:
        load_scenario(name, folder)
    return present


def load_scenario(name: str, folder=None):
    """(table, sidecar) of a stored scenario through ``flowdata.datasets.scenarios.store``."""
    from flowdata.datasets.scenarios.store import read_scenario

    df, meta = read_scenario(name, folder)
    # plain Python strings: pandas' arrow-backed strings make row access slow
    text = {c: object for c in ("scenario", "case", "role", "shape") if c in df.columns}
    return df.astype(text), meta


def run_scenarios(folder=None, est: ScenarioEstimators | None = None, *, names=SCENARIOS,
                  noise: bool = True, realizations: int = NOISE_REALIZATIONS, seed: int = 0,
                  curved_noise_times=CURVED_NOISE_TIMES) -> dict[str, ScenarioResult]:
    """Every scenario from the stored data in ``folder`` (default flowdata's); a scenario
    whose files are absent (neither its table nor its sidecar) gets ``missing`` set instead
    of failing. One whose files are there but refused (damaged, altered, of another version
    or another scenario's, e.g. the cells files copied over the ellipse's) raises
    ``flowdata.ScenarioError``: a refused file is never taken for a missing one."""
    from flowdata.datasets.scenarios.store import ScenarioError

    est = est if est is not None else fit_scenario_estimators()
    out = {}
    for name in names:
        if not scenario_files_present(name, folder):
            try:
                load_scenario(name, folder)  # the reader's own "not found" message
            except ScenarioError as exc:
                out[name] = ScenarioResult(name, missing=str(exc))
                continue
        df, meta = load_scenario(name, folder)
        res = ScenarioResult(name, meta=meta, data=df)
        if name == "locomotion":
            res.locomotion = locomotion_analysis(df, est)
            # the estimators on the static solves (passive and actuated at one geometry)
            static = df.groupby("case")["time"].transform("nunique") == 1
            res.estimates = estimate_scenario(df[static], meta, est)
        else:
            res.estimates = estimate_scenario(df, meta, est)
            if name == "curved" and not res.estimates.empty:
                res.series = curved_series(res.estimates)
            if noise and not res.estimates.empty:
                res.noise = noise_spread(
                    res.estimates, df, est, realizations=realizations, seed=seed,
                    at_times=curved_noise_times if name == "curved" else None,
                    axes=body_axes(meta)[:2])
        out[name] = res
    return out
