"""A turning robot observed in a sequence of short windows: a batch fit over the windows
(issue "Estimation at the information limit", item 3c).

A single long average smears the pattern of a turning robot (mode k is attenuated by
sinc(k omega t / 2)), so longer averaging stops helping. Cutting the time into W consecutive
windows of length t_w and fitting one rigid rotation to all of them keeps adding
information instead. Model (:mod:`noisekit.estimation.efficient`, wall frame): window j,
centred at tau_j = (j + 1/2) t_w, reads

    c_{k,s,j} = a j_s R_{k,s}(rp, d) sinc(k omega t_w / 2) exp(i k theta(tau_j)),
    theta(tau) = theta_0 - omega tau,

(theta = phi_wall - psi falls as the robot turns; the sensor's own lag, |chi(k omega) - 1| <
1e-6 for the paper's sensors at these rates, is neglected). For a trial omega the windows
are rotated back and stacked, S_k(omega) = sum_j c_{k,j} exp(i k omega tau_j), which is W
times one window's pattern at theta_0 with W times less noise variance; the matched filter
of S with the attenuated template gives theta_0 and the profiled likelihood, maximised over
omega on a local grid around the stacked pairwise shift of consecutive windows, then by a
parabola. rp and d are posterior means on the stacked coefficients (as the efficient
estimator's), the direction is refined with that shape, and it is reported at a stated
reference time: ``reference`` "end" (default: when the estimate is available), "middle" or
"start" of the observation.

All fitting is batched over readings; every step is a fixed number of array operations.
"""

from __future__ import annotations

import numpy as np

from ..validation import require_count, require_physical, require_stress_array
from .efficient import EfficientEstimator, _matched_filter, _motion, _refine, _shift
from .fourier import _coefficients
from .surrogate import DIAMETER_RANGE, wall_frame

__all__ = ["sequence_estimate", "REFERENCES", "OMEGA_GRID"]

REFERENCES = ("start", "middle", "end")
OMEGA_GRID = 21  # trial angular velocities of each refining grid
MAX_OMEGA_NODES = 401  # of the first, coarse grid
OMEGA_STAGES = 3


def sequence_estimate(est: EfficientEstimator, f, window: float, noise_sd,
                      reference: str = "end") -> dict[str, np.ndarray]:
    """Batch fit of W consecutive windows ``f`` (..., W, 2, n), Pa, each ``window`` s long
    and started ``window`` s after the previous one, with per-reading noise ``noise_sd``
    (normal, tangential), Pa. Returns theta_wall and theta_motion at the ``reference`` time
    (rad), omega (rad/s), relative_position, diameter (um), distance_to_wall (um) and
    flow_speed (um/s), each of the batch shape."""
    f = require_stress_array("f", f, n_min=2 * est.modes + 1)
    if f.ndim < 3 or f.shape[-1] != est.n_sensors:
        raise ValueError(f"f must have shape (..., W, 2, {est.n_sensors}); got {f.shape}")
    require_count("windows", f.shape[-3], 1)
    window = require_physical("window", window, "time")
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}; got {reference!r}")
    w = est._weights(noise_sd) * est.n_sensors
    shape = f.shape[:-3]
    out = _fit(est, f.reshape(-1, *f.shape[-3:]), window, w, reference)
    return {k: v.reshape(shape) for k, v in out.items()}


def _fit(est, f, window, w, reference):
    b, nw = f.shape[:2]
    m = est.modes
    k = np.arange(1, m + 1)
    c = _coefficients(f, m)[..., 1:]  # (B, W, 2, M)
    centres = window * (np.arange(nw) + 0.5)
    # 1. omega from the stacked shifts between consecutive windows
    if nw > 1:
        pairs = np.sum(w[:, None] * np.conj(c[:, :-1]) * c[:, 1:], axis=1)  # (B, 2, M)
        omega0 = -_shift(np.ones_like(pairs), pairs, np.ones(2)) / window
    else:
        omega0 = np.zeros(b)
    # 2. the profiled likelihood over omega, coarse to fine: first a grid over the pairwise
    #    estimate's ambiguity (a quarter turn of the highest mode within one window) with
    #    nodes half the likelihood's main lobe (pi / (M T)) apart, then two finer grids
    #    around the best node (each 5x finer), each closed by a parabola through the best
    #    three nodes (to a few per cent of the lobe, where step 4 takes over)
    lobe = np.pi / (m * window * nw)
    span = max(0.5 * np.pi / (m * window), lobe)
    count = min(MAX_OMEGA_NODES, 2 * int(np.ceil(2.0 * span / lobe)) + 1)
    omega, _ = _refine_omega(c, centres, omega0, span, count, window, w, est.template)
    # 3. theta_0 and the shape posterior on the stack at that omega
    stack, atten = _stack(c, centres, omega, window, k)
    theta0, _ = _matched_filter(stack, est.template * atten, w)
    rp, d = _posterior_shape(est, stack, theta0, atten, w, nw)
    shape0 = est.surrogate.evaluate(rp, d)
    # 4. the joint maximum likelihood of (theta_0, omega, rp, d) over all windows, from
    #    there: it removes the bias that the template's and the posterior shape's own errors
    #    put on omega (of order 1/T^2), and the grid's resolution
    theta0, _ = _matched_filter(_stack(c, centres, omega, window, k)[0],
                                shape0 * _stack(c, centres, omega, window, k)[1], w)
    theta0, omega = _joint_fit(est, c, centres, window, w, theta0, omega, rp, d)
    stack, atten = _stack(c, centres, omega, window, k)
    shape = shape0 * atten
    theta, amp = _refine(stack, shape, w, theta0)
    flip, amp_flip = _refine(stack, shape, w, theta0 + np.pi)
    better = np.abs(amp_flip) > np.abs(amp)
    theta = np.where(better, flip, theta)
    amp = np.where(better, amp_flip, amp) / nw
    t_ref = {"start": 0.0, "middle": 0.5 * nw * window, "end": nw * window}[reference]
    theta = np.mod(theta - omega * t_ref, 2.0 * np.pi)
    return {"theta_wall": theta, "theta_motion": _motion(theta, amp), "omega": omega,
            "relative_position": rp, "diameter": d,
            "distance_to_wall": d / 2.0 - rp * (d / 2.0 - est.radius),
            "flow_speed": np.abs(amp)}


def _refine_omega(c, centres, omega, span, count, window, w, template,
                  stages: int = OMEGA_STAGES):
    """Coarse-to-fine maximisation of the profiled likelihood over omega: ``stages`` grids of
    ``count`` (then ``OMEGA_GRID``) nodes, each 5x finer around the best node and closed by a
    parabola; returns (omega, last step)."""
    b = len(c)
    rows = np.arange(b)
    for _ in range(stages):
        trials = omega[:, None] + np.linspace(-span, span, count)[None, :]
        score = np.stack([_profile(c, centres, trials[:, i], window, w, template)
                          for i in range(count)], axis=1)
        best = np.clip(np.argmax(score, axis=1), 1, count - 2)
        step = 2.0 * span / (count - 1)
        y0, y1, y2 = score[rows, best - 1], score[rows, best], score[rows, best + 1]
        denom = y0 - 2.0 * y1 + y2
        frac = np.where(denom < 0, 0.5 * (y0 - y2) / np.where(denom < 0, denom, -1.0), 0.0)
        omega = trials[rows, best] + np.clip(frac, -1.0, 1.0) * step
        span, count = 2.0 * step, OMEGA_GRID
    return omega, step


def _joint_fit(est, c, centres, window, w, theta, omega, rp, d, iterations: int = 6):
    """Gauss-Newton on (theta_0, omega, rp, d) of the residual over every window, the
    amplitude profiled out (variable projection, Kaufman's Jacobian); returns the refined
    (theta_0, omega). rp and d move only within the feasible region."""
    k = np.arange(1, c.shape[-1] + 1)
    jw = np.array([1j, 1.0])[None, None, :, None]  # j_s
    wb = w[None, None, :, None]

    def inner(x, y):
        return np.real(np.sum(wb * np.conj(x) * y, axis=(-3, -2, -1)))

    rp, d, theta, omega = rp.copy(), d.copy(), theta.copy(), omega.copy()
    tau = centres[None, :, None, None]
    for _ in range(iterations):
        r, r_rp, r_d = (x[:, None] for x in est.surrogate.derivatives(rp, d))  # (B,1,2,M)
        x = k * omega[:, None, None, None] * window / 2.0
        atten = np.sinc(x / np.pi)
        # d sinc(x)/dx = (cos x - sinc x) / x, and dx / d omega = k t_w / 2
        datten = np.where(np.abs(x) > 1e-8, (np.cos(x) - atten) / np.where(
            np.abs(x) > 1e-8, x, 1.0), -x / 3.0) * k * window / 2.0
        phase = np.exp(1j * k * (theta[:, None, None, None] - omega[:, None, None, None] * tau))
        base = jw * atten * r * phase  # (B, W, 2, M)
        norm = inner(base, base)
        amp = inner(base, c) / norm
        resid = c - amp[:, None, None, None] * base
        cols = [1j * k * base,
                jw * r * phase * (datten - 1j * k * tau * atten),
                jw * atten * r_rp * phase, jw * atten * r_d * phase]
        jac = [-amp[:, None, None, None]
               * (v - base * (inner(base, v) / norm)[:, None, None, None]) for v in cols]
        h = np.stack([np.stack([inner(a, b) for b in jac], -1) for a in jac], -2)
        g = np.stack([inner(a, resid) for a in jac], -1)
        h = h + 1e-6 * np.eye(4) * np.maximum(np.einsum("bpp->bp", h), 1e-300)[:, None, :]
        step = -np.linalg.solve(h, g[..., None])[..., 0]
        theta = theta + np.clip(step[:, 0], -0.2, 0.2)
        omega = omega + np.clip(step[:, 1], -np.pi / (k[-1] * window * c.shape[1]),
                                np.pi / (k[-1] * window * c.shape[1]))
        d = np.clip(d + np.clip(step[:, 3], -0.5, 0.5), *DIAMETER_RANGE)
        rp = np.clip(rp + np.clip(step[:, 2], -0.1, 0.1), 0.0, est._rp_limit(d))
    return theta, omega


def _stack(c, centres, omega, window, k):
    """S_k(omega) = sum_j c_{k,j} exp(i k omega tau_j) (B, 2, M) and sinc(k omega t_w / 2)
    (B, 1, M). The windows are back to back (tau_j = (j + 1/2) t_w), so the sum is a
    polynomial in z_k = exp(i k omega t_w), evaluated by Horner's rule (no exponentials
    per window)."""
    z = np.exp(1j * k[None, :] * omega[:, None] * window)[:, None, :]  # (B, 1, M)
    stack = c[:, -1].copy()
    for j in range(c.shape[1] - 2, -1, -1):
        stack *= z
        stack += c[:, j]
    stack *= np.exp(1j * k[None, :] * omega[:, None] * centres[0])[:, None, :]
    atten = np.sinc(k[None, :] * omega[:, None] * window / (2.0 * np.pi))[:, None, :]
    return stack, atten


def _profile(c, centres, omega, window, w, template):
    """The profiled log-likelihood G^2 / (W sum w T^2) at trial omega, for a template R (2, M)
    or one per reading (B, 2, M), attenuated by the window average."""
    k = np.arange(1, c.shape[-1] + 1)
    stack, atten = _stack(c, centres, omega, window, k)
    template = template * atten
    _, amp = _matched_filter(stack, template, w)
    norm = np.sum(w[:, None] * template**2, axis=(-2, -1))
    return amp**2 * norm / c.shape[1]


def _posterior_shape(est, stack, theta, atten, w, windows: int):
    """Posterior means of (rp, d) from the stacked coefficients: the stack is W times the
    signal with W times one window's noise variance, so the profiled log-likelihood is
    (sum w q S)^2 / (W sum w S^2)."""
    rr, dd, prior, shapes = est._prior_grid()
    q = wall_frame(np.concatenate([np.zeros_like(stack[..., :1]), stack], axis=-1), theta)
    # per reading: the attenuated shapes S_g * atten_b; score (sum w q S)^2 / sum w S^2
    qa = q * atten * w[:, None]  # (B, 2, M)
    proj = qa.reshape(len(q), -1) @ shapes.reshape(len(rr), -1).T  # (B, G)
    norm = (atten**2 * w[:, None]).reshape(len(q), -1) @ (shapes**2).reshape(len(rr), -1).T
    logp = proj**2 / (norm * windows) - 0.5 * np.log(norm) + np.log(prior)
    logp -= logp.max(axis=-1, keepdims=True)
    post = np.exp(logp)
    total = post.sum(axis=-1)
    return (post @ rr) / total, (post @ dd) / total

