"""The forward model: noise-free mean readings of n sensors from the pattern's modes, and
their derivatives. The Monte Carlo's readings (:class:`noisekit.study.sensor_array.
SensorArray`), the information bounds and the estimators' studies all evaluate readings
through :func:`evaluate_modes`, the one kernel of this module.

The vessel-frame pattern is held as its Fourier series (:func:`noisekit.study.patterns.
vessel_modes` computes it from the stored solutions):

    F_s(phi) = sum_{|k| <= K} D_{k,s} exp(i k phi),  D_{-k} = conj(D_k),  s = normal, tangential,

in Pa, ``modes`` of shape (..., 2, K + 1) holding k = 0..K. Sensor j sits at theta_j = 2 pi j / n
from the robot's front, so a robot of orientation psi (its front's angle from the vessel's +x
axis, DESIGN.md "Angles") at rest reads

    mu_{s,j} = Re sum_{k=0}^K w_k F_k D_{k,s} exp(i k (psi + theta_j)),  w_0 = 1, w_{k>0} = 2,

with F_k the response of the reading to mode k (1 for an ideal sensor; a static oscillator's
mean response is chi(0) = 1 exactly, and its lag only matters for a moving pattern).

Parameters and their derivatives (units: readings in Pa, so a derivative is in Pa per unit of
its parameter):

* ``theta_wall`` (rad): the direction of the pattern, e.g. of the nearest wall, measured from the
  robot's front, theta_wall = phi_wall - psi. Turning the pattern by +delta relative to the robot
  is turning the robot by -delta, so d mu / d theta_wall = -d mu / d psi, i.e. the factor
  -i k on mode k. (Any other vessel-frame feature gives the same derivative: only the
  rotation matters.)
* ``omega`` (rad/s, turning robot only): the robot's angular velocity (counterclockwise
  positive). It enters through the kinematics of the sweep only (where the pattern is seen
  and how the window averages it); the pattern's own dependence on the robot's spin is part
  of the stored solution D(rp, d, u).
* ``rp`` (dimensionless) and ``d`` (um): relative position and vessel diameter, through the
  caller's mode derivatives dD/drp and dD/dd (e.g. central differences of neighbouring
  solutions in a flowdata sensitivity table), at the same flow speed as D.
* ``u`` (um/s, signed): the flow speed at which D is given. Stokes flow is linear, so the
  stresses are proportional to u at fixed geometry (and fixed omega for the turning robot):
  d mu / d u = mu / u.

The turning robot (windows W >= 1 of length t started ``interval`` apart, window j on
[j interval, j interval + t]) turns as psi(tau) = psi_0 + omega tau. Mode k is then a drive
at nu = k omega and window j reads (equation of :mod:`noisekit.sensor.response`)

    mu_{j,s,l} = Re sum_k w_k D_{k,s} chi_s(k omega) A(k omega t)
                 exp(i k (psi_0 + omega j interval)) exp(i k theta_l),
    A(x) = (exp(i x) - 1) / (i x) = exp(i x / 2) sinc(x / 2).

The direction is stated at a reference time t_ref (``"start"`` = 0, ``"middle"`` = T / 2,
``"end"`` = T, T = (W - 1) interval + t the span of the observation, or a time in s):
theta_ref = phi_wall - psi(t_ref). At fixed theta_ref, psi_0 = phi_wall - theta_ref -
omega t_ref, and

    d mu_j / d omega = Re sum_k w_k D_k exp(i k (psi_0 + omega t_j)) exp(i k theta_l) k
                       [ i chi (t_j - t_ref) A(x) + i chi t B(x) + chi'(k omega) A(x) ],

    B(x) = int_0^1 s exp(i x s) ds  (so that dA/dx = i B; B(0) = 1/2),

the drift of the pattern across the windows (t_j - t_ref), the within-window averaging (t B)
and the sensor's lag (chi'). The reference time changes only the direction's bound:
theta_end = theta_middle - omega T / 2 is a linear reparametrisation, so the bounds of
(omega, rp, d, u) are the same for every reference and

    Var(theta_end) = Var(theta_middle) - T Cov(theta_middle, omega) + (T / 2)^2 Var(omega).

For a pattern whose phase advances linearly, observed uniformly over the span, the middle is
uncorrelated with omega and Var(omega) = 12 Var(theta_middle) / T^2 (least squares on a
uniform design), so the end (or the start) has 4 times the variance of the middle: about
2 times the RMS bound. With W contiguous windows (interval = t) and negligible amplitude
information on omega (k omega t << 1) the variance ratio is exactly 1 + 3 W^2 / (W^2 - 1)
(5 for W = 2, -> 4 for many windows), which the tests check at omega = 0.

All arrays broadcast over leading batch axes (geometries, designs, orientations).
"""

from __future__ import annotations

import numpy as np

from ..validation import require_count, require_positive
from .design import AXES, Oscillator
from .response import mean_reading_factor, window_average
from .response import susceptibility as oscillator_chi

__all__ = [
    "sensor_angles",
    "evaluate_modes",
    "window_factor",
    "FROZEN_PARAMETERS",
    "TURNING_PARAMETERS",
    "REFERENCES",
    "mode_readings",
    "frozen_derivatives",
    "observation_span",
    "reference_time",
    "turning_readings",
    "turning_derivatives",
    "oscillator_susceptibility",
]

#: Parameter order of :func:`frozen_derivatives` (units rad, 1, um, um/s).
FROZEN_PARAMETERS = ("theta_wall", "rp", "d", "u")
#: Parameter order of :func:`turning_derivatives` (units rad, rad/s, 1, um, um/s).
TURNING_PARAMETERS = ("theta_wall", "omega", "rp", "d", "u")
#: Named reference times of the direction of a turning robot.
REFERENCES = ("start", "middle", "end")

# Below |x| = 1 the closed form of B(x) loses digits to cancellation; its Taylor series
# sum_m (i x)^m / (m! (m + 2)) is used there instead (22 terms: remainder < 1e-22).
_SERIES_LIMIT = 1.0
_SERIES_TERMS = 22


# --------------------------------------------------------------------------- validation
def _modes(name: str, value) -> np.ndarray:
    d = np.asarray(value)
    if d.ndim < 2 or d.shape[-2] != 2 or d.shape[-1] < 1:
        raise ValueError(f"{name} must have shape (..., 2, K + 1) (normal and tangential modes "
                         f"k = 0..K); got shape {d.shape}")
    d = d.astype(complex)
    if not np.all(np.isfinite(d)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return d


def _mode_derivative(name: str, value, modes: np.ndarray) -> np.ndarray:
    d = _modes(name, value)
    if d.shape != modes.shape:
        raise ValueError(f"{name} must have the shape of modes {modes.shape}; got {d.shape}")
    return d


def _finite(name: str, value, unit: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite ({unit}); allowed range (-inf, inf)")
    return arr


def _speed(value) -> np.ndarray:
    u = _finite("u", value, "um/s")
    if np.any(u == 0.0):
        raise ValueError("u must be nonzero (um/s, signed flow speed at which the modes are "
                         "given); allowed range (-inf, 0) or (0, inf)")
    return u


def _factor(value) -> np.ndarray | None:
    if value is None:
        return None
    f = np.asarray(value, dtype=complex)
    if not np.all(np.isfinite(f)):
        raise ValueError("factor must be finite (complex response per mode, broadcastable to "
                         "modes (..., 2, K + 1))")
    return f


# --------------------------------------------------------------------------- evaluation
def sensor_angles(n: int) -> np.ndarray:
    """theta_j = 2 pi j / n, j = 0..n-1 (rad from the robot's front)."""
    return 2.0 * np.pi * np.arange(require_count("n", n, 1)) / n


def _mode_weights(size: int) -> np.ndarray:
    return np.where(np.arange(size) == 0, 1.0, 2.0)


def _sensor_phases(size: int, n: int) -> np.ndarray:
    """exp(i k theta_j), k = 0..K, theta_j = 2 pi j / n: shape (K + 1, n)."""
    k = np.arange(size)
    return np.exp(1j * np.outer(k, 2.0 * np.pi * np.arange(n) / n))


def _evaluate(coeff: np.ndarray, n: int) -> np.ndarray:
    """Re sum_k coeff_k exp(i k theta_j): (..., K + 1) -> (..., n)."""
    return np.real(coeff @ _sensor_phases(coeff.shape[-1], n))


def evaluate_modes(modes, psi, n: int, factor=None, *, check: bool = True) -> np.ndarray:
    """Mean readings mu_{s,j} = Re sum_k w_k F_k D_{k,s} exp(i k (psi + theta_j)), (..., 2, n), Pa.

    ``modes`` D (..., 2, K + 1) in Pa; ``psi`` (rad) broadcastable to the batch; ``n`` sensors
    at theta_j = 2 pi j / n; ``factor`` F_k (complex, broadcastable to ``modes``; default 1):
    the response of the reading to mode k (a window average, a susceptibility,
    :func:`window_factor`). ``check=False``: the arguments checked by the caller.
    """
    if check:
        modes, psi = _modes("modes", modes), _finite("psi", psi, "rad")
        n, factor = require_count("n", n, 1), _factor(factor)
    k = np.arange(modes.shape[-1])
    coeff = modes * _mode_weights(modes.shape[-1])
    if factor is not None:
        coeff = coeff * factor
    # exp(i k (psi + theta_j)) = exp(i k psi) exp(i k theta_j): one phase per mode and sample,
    # then a fixed (K + 1, n) matrix product.
    coeff = coeff * np.exp(1j * k * psi[..., None, None])
    return _evaluate(coeff, n)


def window_factor(design, nu, time: float) -> np.ndarray:
    """F_{k,s} = chi_s(nu_k) A(nu_k t): the mean reading of axis s of ``design`` (a
    :class:`~noisekit.sensor.design.SensorDesign`) per unit of a drive at nu (rad/s, shape
    (..., K + 1)) averaged over ``time`` s (:func:`noisekit.sensor.response.
    mean_reading_factor`); shape (..., 2, K + 1)."""
    return np.stack([mean_reading_factor(design.oscillator(a), nu, time) for a in AXES],
                    axis=-2)


def mode_readings(modes, psi, n: int, factor=None) -> np.ndarray:
    """:func:`evaluate_modes` of a robot at rest, (..., 2, n), Pa (the bounds' mean)."""
    return evaluate_modes(modes, psi, n, factor)


def frozen_derivatives(modes, psi, n: int, d_modes_rp, d_modes_d, u, factor=None) -> np.ndarray:
    """d mu / d (theta_wall, rp, d, u) of a robot at rest: shape (..., 4, 2, n).

    ``modes`` D (..., 2, K + 1), Pa at the flow speed ``u`` (um/s, signed, nonzero);
    ``psi`` the orientation, rad; ``n`` sensors; ``d_modes_rp`` dD/drp (Pa) and ``d_modes_d``
    dD/dd (Pa/um), both of the shape of D; ``factor`` the per-mode response F_k (complex,
    broadcastable to D; default 1, the static response of an oscillator at nu = 0).

    Rows (see :data:`FROZEN_PARAMETERS`): Pa/rad, Pa, Pa/um, Pa/(um/s):

        d mu / d theta_wall = Re sum_k (-i k) w_k F_k D_k e^{i k (psi + theta_j)}
        d mu / d rp         = Re sum_k w_k F_k (dD_k/drp) e^{i k (psi + theta_j)}
        d mu / d d          = Re sum_k w_k F_k (dD_k/dd) e^{i k (psi + theta_j)}
        d mu / d u          = mu / u.
    """
    d = _modes("modes", modes)
    d_rp = _mode_derivative("d_modes_rp", d_modes_rp, d)
    d_d = _mode_derivative("d_modes_d", d_modes_d, d)
    n = require_count("n", n, 1)
    psi = _finite("psi", psi, "rad")
    u = _speed(u)
    f = _factor(factor)
    k = np.arange(d.shape[-1])
    common = _mode_weights(d.shape[-1]) * np.exp(1j * k * psi[..., None, None])
    if f is not None:
        common = common * f
    base = d * common
    rows = np.broadcast_arrays(-1j * k * base, d_rp * common, d_d * common,
                               base / u[..., None, None])
    return _evaluate(np.stack(rows, axis=-3), n)


# --------------------------------------------------------------------------- turning robot
def _window_b(x: np.ndarray) -> np.ndarray:
    """B(x) = int_0^1 s exp(i x s) ds (dimensionless; dA/dx = i B with A the window average)."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _SERIES_LIMIT
    xs = np.where(small, x, 0.0)
    series = np.zeros(x.shape, dtype=complex)
    term = np.ones(x.shape, dtype=complex)  # (i x)^m / m!
    for m in range(_SERIES_TERMS):
        series += term / (m + 2)
        term = term * (1j * xs) / (m + 1)
    xl = np.where(small, 1.0, x)
    e = np.exp(1j * xl)
    closed = e / (1j * xl) + (e - 1.0) / xl**2
    return np.where(small, series, closed)


def observation_span(windows: int, interval: float | None, time: float) -> float:
    """T = (W - 1) interval + t, s: from the start of the first window to the end of the last."""
    windows, interval, time = _window_plan(windows, interval, time)
    return (windows - 1) * interval + time


def reference_time(reference, windows: int, interval: float | None, time: float) -> float:
    """t_ref, s from the start of the first window: "start" 0, "middle" T/2, "end" T, or a
    number of seconds (any finite value)."""
    span = observation_span(windows, interval, time)
    if isinstance(reference, str):
        if reference not in REFERENCES:
            raise ValueError(f"reference must be one of {REFERENCES} or a time in s; "
                             f"got {reference!r}")
        return {"start": 0.0, "middle": 0.5 * span, "end": span}[reference]
    try:
        value = float(reference)
    except (TypeError, ValueError):
        value = float("nan")
    if not np.isfinite(value):
        raise ValueError(f"reference must be one of {REFERENCES} or a finite time in s; "
                         f"got {reference!r}")
    return value


def _window_plan(windows, interval, time) -> tuple[int, float, float]:
    windows = require_count("windows", windows, 1)
    time = require_positive("time", time)
    if windows == 1:
        interval = 0.0 if interval is None else require_positive("interval", interval)
    elif interval is None:
        raise ValueError("interval (s, > 0) is required for windows >= 2")
    else:
        interval = require_positive("interval", interval)
    return windows, interval, time


def oscillator_susceptibility(normal: Oscillator, tangential: Oscillator | None = None):
    """(chi, dchi/dnu) of a sensor's two axes: callables nu (..., 1, K + 1) -> (..., 2, K + 1).

    chi(nu) = omega^2 / (omega^2 - nu^2 + i gamma nu) (:func:`noisekit.sensor.response.
    susceptibility`) and its exact derivative dchi/dnu = chi^2 (2 nu - i gamma) / omega^2, s;
    ``tangential`` defaults to ``normal``. Pass the pair as ``susceptibility``.
    """
    axes = (normal, normal if tangential is None else tangential)
    for name, osc in zip(("normal", "tangential"), axes, strict=True):
        if not isinstance(osc, Oscillator):
            raise ValueError(f"{name} must be an Oscillator; got {type(osc).__name__}")

    def chi(nu):
        nu = np.asarray(nu, dtype=float)
        return np.concatenate([oscillator_chi(o, nu) for o in axes], axis=-2)

    def dchi(nu):
        nu = np.asarray(nu, dtype=float)
        return np.concatenate([oscillator_chi(o, nu) ** 2 * (2.0 * nu - 1j * o.gamma) / o.omega2
                               for o in axes], axis=-2)

    return chi, dchi


def _response(susceptibility, nu: np.ndarray, time: float):
    """chi(nu) and dchi/dnu from ``susceptibility`` (None, callable, or pair of callables)."""
    if susceptibility is None:
        return np.ones(nu.shape, dtype=complex), np.zeros(nu.shape, dtype=complex)
    if callable(susceptibility):
        chi_f, dchi_f = susceptibility, None
    elif (isinstance(susceptibility, tuple | list) and len(susceptibility) == 2
          and all(callable(c) for c in susceptibility)):
        chi_f, dchi_f = susceptibility
    else:
        raise ValueError("susceptibility must be None (ideal sensor, chi = 1), a callable "
                         "chi(nu) or a pair of callables (chi, dchi/dnu)")
    chi = np.asarray(chi_f(nu), dtype=complex)
    if dchi_f is None:
        # central difference, step h = 1e-5 (|nu| + 1/t) rad/s: relative truncation error
        # (h / rate)^2 / 6 for chi varying on the scale ``rate`` (omega^2 / gamma for an
        # overdamped sensor), rounding eps / h; pass (chi, dchi) to avoid both
        h = 1e-5 * (np.abs(nu) + 1.0 / time)
        dchi = (np.asarray(chi_f(nu + h), dtype=complex)
                - np.asarray(chi_f(nu - h), dtype=complex)) / (2.0 * h)
    else:
        dchi = np.asarray(dchi_f(nu), dtype=complex)
    if not (np.all(np.isfinite(chi)) and np.all(np.isfinite(dchi))):
        raise ValueError("susceptibility returned non-finite values")
    return chi, dchi


def _turning_terms(modes, psi, omega, windows, interval, time, susceptibility):
    d = _modes("modes", modes)
    psi = _finite("psi", psi, "rad")
    omega = _finite("omega", omega, "rad/s")
    windows, interval, time = _window_plan(windows, interval, time)
    k = np.arange(d.shape[-1])
    nu = k * omega[..., None, None]  # (..., 1, K + 1)
    chi, dchi = _response(susceptibility, nu, time)
    starts = interval * np.arange(windows)  # (W,)
    # exp(i k (psi_0 + omega t_j)): (..., W, 1, K + 1)
    phase = np.exp(1j * k * (psi[..., None, None, None]
                             + omega[..., None, None, None] * starts[:, None, None]))
    return d, k, nu, chi, dchi, starts, phase, (windows, interval, time)


def turning_readings(modes, psi, omega, n: int, *, windows: int = 1, interval=None,
                     time: float, susceptibility=None) -> np.ndarray:
    """Mean readings of W windows of a turning robot: shape (..., W, 2, n), Pa.

    ``modes`` D (..., 2, K + 1), Pa; ``psi`` the orientation at the start of the first
    window, rad; ``omega`` rad/s (counterclockwise positive); ``windows`` W of length ``time``
    t (s) started ``interval`` s apart (required for W >= 2); ``susceptibility``: None (ideal
    sensor, chi = 1), a callable chi(nu) of nu (..., 1, K + 1) in rad/s returning an array
    broadcastable to (..., 2, K + 1), or a pair (chi, dchi/dnu) such as
    :func:`oscillator_susceptibility` gives.

    mu_j = Re sum_k w_k D_k chi(k omega) A(k omega t) e^{i k (psi + omega j interval + theta_l)}.
    """
    n = require_count("n", n, 1)
    d, k, nu, chi, _, starts, _, (_, _, time) = _turning_terms(
        modes, psi, omega, windows, interval, time, susceptibility)
    psi = np.asarray(psi, dtype=float)
    psi_j = psi[..., None] + np.asarray(omega, dtype=float)[..., None] * starts  # (..., W)
    factor = (chi * window_average(nu, time))[..., None, :, :]  # (..., 1, 1 or 2, K + 1)
    return evaluate_modes(d[..., None, :, :], psi_j, n, factor, check=False)


def turning_derivatives(modes, psi, omega, n: int, d_modes_rp, d_modes_d, u, *,
                        windows: int, interval=None, time: float, reference="middle",
                        susceptibility=None) -> np.ndarray:
    """d mu / d (theta_wall(t_ref), omega, rp, d, u) of W windows: (..., 5, W, 2, n).

    Arguments as for :func:`turning_readings`, plus the mode derivatives ``d_modes_rp``
    (Pa) and ``d_modes_d`` (Pa/um) of the shape of ``modes``, the flow speed ``u`` (um/s,
    signed, nonzero) at which the modes are given, and ``reference``: "start", "middle"
    (default), "end" or a time in s from the start of the first window at which the direction
    is stated (:func:`reference_time`). Rows follow :data:`TURNING_PARAMETERS`
    (Pa/rad, Pa/(rad/s), Pa, Pa/um, Pa/(um/s)); the equations are in the module docstring.
    """
    n = require_count("n", n, 1)
    d, k, nu, chi, dchi, starts, phase, plan = _turning_terms(
        modes, psi, omega, windows, interval, time, susceptibility)
    d_rp = _mode_derivative("d_modes_rp", d_modes_rp, d)
    d_d = _mode_derivative("d_modes_d", d_modes_d, d)
    u = _speed(u)
    windows, interval, time = plan
    t_ref = reference_time(reference, windows, interval, time)
    w = _mode_weights(d.shape[-1])
    x = nu * time
    avg = window_average(nu, time)  # A(x), (..., 1, K + 1)
    lag = (starts - t_ref)[:, None, None]  # (W, 1, 1)
    common = (w * chi * avg)[..., None, :, :] * phase  # (..., W, 1 or 2, K + 1)
    d_w = d[..., None, :, :]
    drift = (1j * chi * time * _window_b(x))[..., None, :, :]  # within-window averaging
    d_omega = d_w * w * k * phase * (1j * (chi * avg)[..., None, :, :] * lag + drift
                                     + (dchi * avg)[..., None, :, :])
    base = d_w * common
    rows = np.broadcast_arrays(-1j * k * base, d_omega, d_rp[..., None, :, :] * common,
                               d_d[..., None, :, :] * common, base / u[..., None, None, None])
    return _evaluate(np.stack(rows, axis=-4), n)

