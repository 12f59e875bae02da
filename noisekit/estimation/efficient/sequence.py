"""A turning robot observed in a sequence of short windows: a batch fit over the windows
(issue "Estimation at the information limit", item 3c).

A single long average smears the pattern of a turning robot (mode k is attenuated by
sinc(k omega t / 2)), so longer averaging stops helping. Cutting the time into W consecutive
windows of length t_w and fitting one rigid rotation to all of them keeps adding
information instead. Model (:mod:`noisekit.estimation.efficient.estimator`, wall frame): window j,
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

All fitting is batched over readings; every step is a fixed number of array operations. The
two inner loops, the profiled likelihood over the omega grids and the normal equations of
the joint fit (sums over every window), run in compiled kernels reading by reading
(:func:`_profile_rows`, :func:`_normal_equations_rows`); the numpy versions
(:func:`_refine_omega_reference`, :func:`_joint_fit_reference`) are the reference that the
tests compare them with (equal to rounding: the kernels take the exponentials of the modes as
powers of k = 1 and sum in another order; 3e-10 relative on the tracking study, where a
Gauss-Newton fit that has not settled after its six steps amplifies rounding).
"""

from __future__ import annotations

import numba
import numpy as np

from ...validation import require_physical, require_stress_array
from ..fourier import fourier_coefficients
from ..ties import first_best
from .estimator import EfficientEstimator
from .likelihood import GRID, NEWTON, matched_filter, motion_direction, refine_sides, weighted_shift
from .surrogate import DIAMETER_RANGE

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
    # one window leaves omega unidentified: its attenuation cancels in the matched filter, so
    # the likelihood is flat in omega and rounding would pick its sign
    if f.shape[-3] < 2:
        raise ValueError(f"f must hold W >= 2 windows (axis -3) to tell omega; got W = "
                         f"{f.shape[-3]}")
    window = require_physical("window", window, "time")
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}; got {reference!r}")
    w = est.weights(noise_sd)
    shape = f.shape[:-3]
    out = _fit(est, f.reshape(-1, *f.shape[-3:]), window, w, reference)
    return {k: v.reshape(shape) for k, v in out.items()}


def _fit(est, f, window, w, reference):
    b, nw = f.shape[:2]
    m = est.modes
    k = np.arange(1, m + 1)
    c = np.ascontiguousarray(fourier_coefficients(f, m, check=False)[..., 1:])  # (B, W, 2, M)
    centres = window * (np.arange(nw) + 0.5)
    # 1. omega from the stacked shifts between consecutive windows
    if nw > 1:
        pairs = np.sum(w[:, None] * np.conj(c[:, :-1]) * c[:, 1:], axis=1)  # (B, 2, M)
        omega0 = -weighted_shift(np.ones_like(pairs), pairs, np.ones(2)) / window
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
    theta0, _ = matched_filter(stack, est.template * atten, w)
    rp, d = _posterior_shape(est, stack, theta0, atten, w, nw)
    shape0 = est.surrogate.evaluate(rp, d)
    # 4. the joint maximum likelihood of (theta_0, omega, rp, d) over all windows, from
    #    there: it removes the bias that the template's and the posterior shape's own errors
    #    put on omega (of order 1/T^2), and the grid's resolution
    theta0, _ = matched_filter(stack, shape0 * atten, w)
    theta0, omega = _joint_fit(est, c, centres, window, w, theta0, omega, rp, d)
    stack, atten = _stack(c, centres, omega, window, k)
    shape = shape0 * atten
    theta, amp = refine_sides(stack, shape, w, theta0)
    amp = amp / nw
    t_ref = {"start": 0.0, "middle": 0.5 * nw * window, "end": nw * window}[reference]
    theta = np.mod(theta - omega * t_ref, 2.0 * np.pi)
    return {"theta_wall": theta, "theta_motion": motion_direction(theta, amp), "omega": omega,
            "relative_position": rp, "diameter": d,
            "distance_to_wall": d / 2.0 - rp * (d / 2.0 - est.radius),
            "flow_speed": np.abs(amp)}


def _refine_omega(c, centres, omega, span, count, window, w, template,
                  stages: int = OMEGA_STAGES):
    """Coarse-to-fine maximisation of the profiled likelihood over omega: ``stages`` grids of
    ``count`` (then ``OMEGA_GRID``) nodes, each 5x finer around the best node and closed by a
    parabola; returns (omega, last step). :func:`_refine_omega_reference` with the scores of
    every grid from the compiled :func:`_profile_rows` (:func:`_profiles`), for windows back
    to back (``centres`` = (j + 1/2) ``window``, as :func:`_fit` has them)."""
    c_re = np.ascontiguousarray(c.real).reshape(*c.shape[:2], -1)  # (B, W, 2M)
    c_im = np.ascontiguousarray(c.imag).reshape(*c.shape[:2], -1)
    return _omega_stages(lambda trials: _profiles(c_re, c_im, trials, window, w, template),
                         omega, span, count, stages)


def _profiles(c_re, c_im, trials, window, w, template) -> np.ndarray:
    """:func:`_profile` (B, T) at trial omegas ``trials`` (B, T), rad/s, of windows back to
    back (tau_j = (j + 1/2) ``window``), for coefficients with real and imaginary parts
    ``c_re``, ``c_im`` (B, W, 2M) and a template R (2, M); by :func:`_profile_rows`."""
    m = template.shape[-1]
    k = np.arange(1, m + 1)
    nodes = np.pi * (2.0 * np.arange(GRID) / GRID - 1.0)  # as efficient._maximise
    return _profile_rows(c_re, c_im, np.ascontiguousarray(trials, dtype=float),
                         float(window), np.ascontiguousarray(w, dtype=float),
                         np.ascontiguousarray(template, dtype=float),
                         np.cos(np.outer(k, nodes)), np.sin(np.outer(k, nodes)), NEWTON)


def _refine_omega_reference(c, centres, omega, span, count, window, w, template,
                            stages: int = OMEGA_STAGES):
    """:func:`_refine_omega` in numpy, one trial omega after another (:func:`_profile`)."""

    def score(trials):
        return np.stack([_profile(c, centres, trials[:, i], window, w, template)
                         for i in range(trials.shape[1])], axis=1)

    return _omega_stages(score, omega, span, count, stages)


def _omega_stages(score_of, omega, span, count, stages):
    """The grids of :func:`_refine_omega` with the profiled likelihood ``score_of(trials)``
    (B, count) at trial omegas (B, count), rad/s."""
    rows = np.arange(len(omega))
    for _ in range(stages):
        trials = omega[:, None] + np.linspace(-span, span, count)[None, :]
        score = score_of(trials)
        best = np.clip(first_best(score, axis=1), 1, count - 2)
        step = 2.0 * span / (count - 1)
        y0, y1, y2 = score[rows, best - 1], score[rows, best], score[rows, best + 1]
        denom = y0 - 2.0 * y1 + y2
        frac = np.where(denom < 0, 0.5 * (y0 - y2) / np.where(denom < 0, denom, -1.0), 0.0)
        omega = trials[rows, best] + np.clip(frac, -1.0, 1.0) * step
        span, count = 2.0 * step, OMEGA_GRID
    return omega, step


@numba.njit(cache=True, nogil=True)
def _profile_rows(c_re, c_im, trials, window, w, template, cos_kt, sin_kt, newton
                  ):  # pragma: no cover - compiled
    """Reading by reading, :func:`_profile` at each trial omega of ``trials`` (B, T), rad/s,
    for coefficients ``c_re`` + i ``c_im`` (B, W, 2M) of windows ``window`` s long, back to
    back: the stack by Horner's rule, the attenuated template, the matched filter (the best
    of the grid of angles whose cos(k theta), sin(k theta) are ``cos_kt``, ``sin_kt``
    (M, GRID), then ``newton`` Newton steps, as efficient._maximise) and G^2 / (W sum w T^2).
    The reference's operations, but exp(i k omega t_w) and exp(i k omega t_w / 2) as powers
    of k = 1 (and sin(k omega t_w / 2), sinc's numerator, from the latter) and the sums in
    another order: equal to it to rounding."""
    rows, nw, m2 = c_re.shape
    m = m2 // 2
    nt = trials.shape[1]
    grid = cos_kt.shape[1]
    out = np.empty((rows, nt))
    sr, si, zr, zi = np.empty(2 * m), np.empty(2 * m), np.empty(2 * m), np.empty(2 * m)
    z0r, z0i = np.empty(m), np.empty(m)
    tmpl = np.empty((2, m))
    br, bi = np.empty(m), np.empty(m)
    g = np.empty(grid)
    clip = np.pi / grid
    for r in range(rows):
        for t in range(nt):
            omega = trials[r, t]
            # z_k = exp(i k omega t_w) and z0_k = exp(i k omega t_w / 2) (the first window's
            # centre) as powers of k = 1; sin(k omega t_w / 2) = Im z0_k is sinc's numerator
            arg = omega * window
            c1, s1 = np.cos(arg), np.sin(arg)
            h1, hs1 = np.cos(0.5 * arg), np.sin(0.5 * arg)
            zr[0], zi[0], z0r[0], z0i[0] = c1, s1, h1, hs1
            for q in range(1, m):
                zr[q] = zr[q - 1] * c1 - zi[q - 1] * s1
                zi[q] = zr[q - 1] * s1 + zi[q - 1] * c1
                z0r[q] = z0r[q - 1] * h1 - z0i[q - 1] * hs1
                z0i[q] = z0r[q - 1] * hs1 + z0i[q - 1] * h1
            for q in range(m):  # the same z_k for both components
                zr[m + q], zi[m + q] = zr[q], zi[q]
            norm = 0.0
            for q in range(m):
                x = (q + 1) * omega * window / (2.0 * np.pi)  # sinc(x) = sin(pi x) / (pi x)
                y = np.pi * (x if x != 0.0 else 1e-20)
                atten = z0i[q] / y if x != 0.0 else np.sin(y) / y
                for s in range(2):
                    tmpl[s, q] = template[s, q] * atten
                    norm += w[s] * tmpl[s, q] ** 2
            # Horner's rule over the windows, real and imaginary parts apart (as numpy's
            # complex product: (a z)_r = a_r z_r - a_i z_i, (a z)_i = a_r z_i + a_i z_r), four
            # of the (component, mode) chains at a time in registers, then any left over
            last = nw - 1
            for i in range(0, 2 * m - 3, 4):
                xr0, xr1, xr2, xr3 = zr[i], zr[i + 1], zr[i + 2], zr[i + 3]
                xi0, xi1, xi2, xi3 = zi[i], zi[i + 1], zi[i + 2], zi[i + 3]
                a0, a1, a2, a3 = (c_re[r, last, i], c_re[r, last, i + 1],
                                  c_re[r, last, i + 2], c_re[r, last, i + 3])
                b0, b1, b2, b3 = (c_im[r, last, i], c_im[r, last, i + 1],
                                  c_im[r, last, i + 2], c_im[r, last, i + 3])
                for j in range(nw - 2, -1, -1):
                    a0, b0 = ((a0 * xr0 - b0 * xi0) + c_re[r, j, i],
                              (a0 * xi0 + b0 * xr0) + c_im[r, j, i])
                    a1, b1 = ((a1 * xr1 - b1 * xi1) + c_re[r, j, i + 1],
                              (a1 * xi1 + b1 * xr1) + c_im[r, j, i + 1])
                    a2, b2 = ((a2 * xr2 - b2 * xi2) + c_re[r, j, i + 2],
                              (a2 * xi2 + b2 * xr2) + c_im[r, j, i + 2])
                    a3, b3 = ((a3 * xr3 - b3 * xi3) + c_re[r, j, i + 3],
                              (a3 * xi3 + b3 * xr3) + c_im[r, j, i + 3])
                sr[i], sr[i + 1], sr[i + 2], sr[i + 3] = a0, a1, a2, a3
                si[i], si[i + 1], si[i + 2], si[i + 3] = b0, b1, b2, b3
            for i in range(2 * m - (2 * m) % 4, 2 * m):
                a0, b0 = c_re[r, last, i], c_im[r, last, i]
                for j in range(nw - 2, -1, -1):
                    a0, b0 = ((a0 * zr[i] - b0 * zi[i]) + c_re[r, j, i],
                              (a0 * zi[i] + b0 * zr[i]) + c_im[r, j, i])
                sr[i], si[i] = a0, b0
            for q in range(m):
                z0 = complex(z0r[q], z0i[q])
                sn = complex(sr[q], si[q]) * z0
                st = complex(sr[m + q], si[m + q]) * z0
                # b_k = sum_s w_s conj(j_s) T_s S_s with j = (i, 1)
                wn, wt = w[0] * tmpl[0, q], w[1] * tmpl[1, q]
                br[q] = wn * sn.imag + wt * st.real
                bi[q] = wt * st.imag - wn * sn.real
            # the grid's best |G|, then Newton on G' = 0 towards the lobe's extremum
            for a in range(grid):
                g[a] = br[0] * cos_kt[0, a] + bi[0] * sin_kt[0, a]
            for q in range(1, m):
                for a in range(grid):
                    g[a] += br[q] * cos_kt[q, a] + bi[q] * sin_kt[q, a]
            best, pick = -1.0, 0
            for a in range(grid):
                if abs(g[a]) > best:
                    best, pick = abs(g[a]), a
            theta = np.pi * (2.0 * pick / grid - 1.0)
            g0 = 0.0
            for it in range(newton + 1):
                cr, ci = np.cos(theta), -np.sin(theta)  # exp(-i theta)
                pr, pi_ = cr, ci
                g0, g1, g2 = 0.0, 0.0, 0.0
                for q in range(m):
                    er = pr * br[q] - pi_ * bi[q]  # exp(-i k theta) b_k
                    ei = pr * bi[q] + pi_ * br[q]
                    pr, pi_ = pr * cr - pi_ * ci, pr * ci + pi_ * cr
                    g0 += er
                    g1 += (q + 1) * ei  # Re(-i k e_k)
                    g2 -= (q + 1) ** 2 * er
                if it == newton:
                    break
                curv = g2 if g0 >= 0 else -g2
                step = -g1 / (g2 if g2 != 0 else 1.0) if curv < 0 else 0.0
                theta += min(max(step, -clip), clip)
            amp = g0 / norm
            out[r, t] = amp**2 * norm / nw
    return out


def _joint_fit(est, c, centres, window, w, theta, omega, rp, d, iterations: int = 6):
    """:func:`_joint_fit_reference` with its normal equations (the sums over every window)
    from the compiled :func:`_normal_equations_rows`; the surrogate, the solve and the
    clipped steps are the reference's own numpy code."""
    k = np.arange(1, c.shape[-1] + 1)
    cc = np.ascontiguousarray(c, dtype=complex)
    centres = np.ascontiguousarray(centres, dtype=float)
    w = np.ascontiguousarray(w, dtype=float)
    rp, d, theta, omega = rp.copy(), d.copy(), theta.copy(), omega.copy()
    for _ in range(iterations):
        r, r_rp, r_d = (np.ascontiguousarray(x) for x in est.surrogate.derivatives(rp, d))
        h, g = _normal_equations_rows(cc, r, r_rp, r_d, theta, omega, centres,
                                      float(window), w)
        theta, omega, rp, d = _joint_step(est, h, g, theta, omega, rp, d, k[-1] * window
                                          * c.shape[1])
    return theta, omega


def _joint_step(est, h, g, theta, omega, rp, d, duration):
    """One damped Gauss-Newton step of :func:`_joint_fit` from the normal equations h x = -g
    (B, 4, 4), (B, 4) of (theta_0, omega, rp, d), each parameter's step clipped (omega's to
    pi / (M T), with ``duration`` = M T, s) and (rp, d) kept feasible."""
    h = h + 1e-6 * np.eye(4) * np.maximum(np.einsum("bpp->bp", h), 1e-300)[:, None, :]
    step = -np.linalg.solve(h, g[..., None])[..., 0]
    theta = theta + np.clip(step[:, 0], -0.2, 0.2)
    omega = omega + np.clip(step[:, 1], -np.pi / duration, np.pi / duration)
    d = np.clip(d + np.clip(step[:, 3], -0.5, 0.5), *DIAMETER_RANGE)
    rp = np.clip(rp + np.clip(step[:, 2], -0.1, 0.1), 0.0, est.likelihood.rp_limit(d))
    return theta, omega, rp, d


@numba.njit(cache=True, nogil=True)
def _normal_equations_rows(c, r, r_rp, r_d, theta, omega, centres, window, w
                           ):  # pragma: no cover - compiled
    """Reading by reading, the Gauss-Newton normal equations of :func:`_joint_fit_reference`
    at (theta_0, omega) and the surrogate R, dR/drp, dR/dd (B, 2, M): the windows' model
    base = j_s sinc(k omega t_w / 2) R exp(i k (theta_0 - omega tau_j)), the profiled
    amplitude, Kaufman's Jacobian of (theta_0, omega, rp, d) and its products h (B, 4, 4),
    g (B, 4) with the residual, weighted by ``w`` over every window, mode and component.
    Two passes over the windows: the model, its derivatives and their projections on it;
    then the Jacobian and every product at once (h is symmetric: its upper triangle). The
    operations of :func:`_normal_equations`, but exp(i k (theta_0 - omega tau_j)) as
    powers of k = 1 and the sums in another order: equal to it to rounding."""
    rows, nw, _, m = c.shape
    h_out = np.empty((rows, 4, 4))
    g_out = np.empty((rows, 4))
    base = np.empty((nw, 2, m), dtype=np.complex128)
    cols = np.empty((nw, 2, m, 4), dtype=np.complex128)
    atten = np.empty(m)
    datten = np.empty(m)
    for row in range(rows):
        om = omega[row]
        for q in range(m):
            x = (q + 1) * om * window / 2.0
            xs = x / np.pi  # np.sinc(xs) = sin(pi xs) / (pi xs)
            y = np.pi * (xs if xs != 0.0 else 1e-20)
            atten[q] = np.sin(y) / y
            # d sinc(x)/dx = (cos x - sinc x) / x, and dx / d omega = k t_w / 2
            slope = (np.cos(x) - atten[q]) / x if abs(x) > 1e-8 else -x / 3.0
            datten[q] = slope * (q + 1) * window / 2.0
        norm = num = p0 = p1 = p2 = p3 = 0.0
        for j in range(nw):
            tau = centres[j]
            arg = theta[row] - om * tau
            ph1 = complex(np.cos(arg), np.sin(arg))
            ph = ph1
            for q in range(m):
                if q > 0:
                    ph = ph * ph1  # exp(i k (theta_0 - omega tau)) as a power of k = 1
                kta = (q + 1) * tau * atten[q]
                for s in range(2):
                    # j_s exp(i k (theta_0 - omega tau)): j_n = i, j_t = 1
                    jp = complex(-ph.imag, ph.real) if s == 0 else ph
                    bv = jp * (atten[q] * r[row, s, q])
                    v0 = complex(-(q + 1) * bv.imag, (q + 1) * bv.real)
                    v1 = (jp * r[row, s, q]) * complex(datten[q], -kta)
                    v2 = jp * (atten[q] * r_rp[row, s, q])
                    v3 = jp * (atten[q] * r_d[row, s, q])
                    base[j, s, q] = bv
                    cols[j, s, q, 0], cols[j, s, q, 1] = v0, v1
                    cols[j, s, q, 2], cols[j, s, q, 3] = v2, v3
                    cv = c[row, j, s, q]
                    wr, wi = w[s] * bv.real, w[s] * bv.imag  # Re(w conj(base) y)
                    norm += wr * bv.real + wi * bv.imag
                    num += wr * cv.real + wi * cv.imag
                    p0 += wr * v0.real + wi * v0.imag
                    p1 += wr * v1.real + wi * v1.imag
                    p2 += wr * v2.real + wi * v2.imag
                    p3 += wr * v3.real + wi * v3.imag
        amp = num / norm
        p0, p1, p2, p3 = p0 / norm, p1 / norm, p2 / norm, p3 / norm
        h00 = h01 = h02 = h03 = h11 = h12 = h13 = h22 = h23 = h33 = 0.0
        g0 = g1 = g2 = g3 = 0.0
        for j in range(nw):
            for s in range(2):
                for q in range(m):
                    bv = base[j, s, q]
                    # Kaufman: -a (I - P) d base / dp, P onto base
                    a0 = -amp * (cols[j, s, q, 0] - bv * p0)
                    a1 = -amp * (cols[j, s, q, 1] - bv * p1)
                    a2 = -amp * (cols[j, s, q, 2] - bv * p2)
                    a3 = -amp * (cols[j, s, q, 3] - bv * p3)
                    cv = c[row, j, s, q]
                    er = cv.real - amp * bv.real
                    ei = cv.imag - amp * bv.imag
                    ws = w[s]
                    w0r, w0i = ws * a0.real, ws * a0.imag
                    w1r, w1i = ws * a1.real, ws * a1.imag
                    w2r, w2i = ws * a2.real, ws * a2.imag
                    w3r, w3i = ws * a3.real, ws * a3.imag
                    h00 += w0r * a0.real + w0i * a0.imag
                    h01 += w0r * a1.real + w0i * a1.imag
                    h02 += w0r * a2.real + w0i * a2.imag
                    h03 += w0r * a3.real + w0i * a3.imag
                    h11 += w1r * a1.real + w1i * a1.imag
                    h12 += w1r * a2.real + w1i * a2.imag
                    h13 += w1r * a3.real + w1i * a3.imag
                    h22 += w2r * a2.real + w2i * a2.imag
                    h23 += w2r * a3.real + w2i * a3.imag
                    h33 += w3r * a3.real + w3i * a3.imag
                    g0 += w0r * er + w0i * ei
                    g1 += w1r * er + w1i * ei
                    g2 += w2r * er + w2i * ei
                    g3 += w3r * er + w3i * ei
        h_out[row, 0, 0], h_out[row, 1, 1] = h00, h11
        h_out[row, 2, 2], h_out[row, 3, 3] = h22, h33
        h_out[row, 0, 1] = h_out[row, 1, 0] = h01
        h_out[row, 0, 2] = h_out[row, 2, 0] = h02
        h_out[row, 0, 3] = h_out[row, 3, 0] = h03
        h_out[row, 1, 2] = h_out[row, 2, 1] = h12
        h_out[row, 1, 3] = h_out[row, 3, 1] = h13
        h_out[row, 2, 3] = h_out[row, 3, 2] = h23
        g_out[row, 0], g_out[row, 1], g_out[row, 2], g_out[row, 3] = g0, g1, g2, g3
    return h_out, g_out


def _joint_fit_reference(est, c, centres, window, w, theta, omega, rp, d, iterations: int = 6):
    """Gauss-Newton on (theta_0, omega, rp, d) of the residual over every window, the
    amplitude profiled out (variable projection, Kaufman's Jacobian); returns the refined
    (theta_0, omega). rp and d move only within the feasible region. In numpy, the
    reference of :func:`_joint_fit`."""
    k = np.arange(1, c.shape[-1] + 1)
    rp, d, theta, omega = rp.copy(), d.copy(), theta.copy(), omega.copy()
    for _ in range(iterations):
        r, r_rp, r_d = est.surrogate.derivatives(rp, d)
        h, g = _normal_equations(c, r, r_rp, r_d, theta, omega, centres, window, w)
        theta, omega, rp, d = _joint_step(est, h, g, theta, omega, rp, d, k[-1] * window
                                          * c.shape[1])
    return theta, omega


def _normal_equations(c, r, r_rp, r_d, theta, omega, centres, window, w):
    """The normal equations (h (B, 4, 4), g (B, 4)) of one Gauss-Newton step of
    :func:`_joint_fit_reference` at (theta_0, omega), with the surrogate R, dR/drp, dR/dd
    (B, 2, M) at the current (rp, d); in numpy, the reference of
    :func:`_normal_equations_rows`."""
    k = np.arange(1, c.shape[-1] + 1)
    jw = np.array([1j, 1.0])[None, None, :, None]  # j_s
    wb = w[None, None, :, None]

    def inner(x, y):
        return np.real(np.sum(wb * np.conj(x) * y, axis=(-3, -2, -1)))

    tau = centres[None, :, None, None]
    r, r_rp, r_d = r[:, None], r_rp[:, None], r_d[:, None]  # (B, 1, 2, M)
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
    return h, g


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
    _, amp = matched_filter(stack, template, w)
    norm = np.sum(w[:, None] * template**2, axis=(-2, -1))
    return amp**2 * norm / c.shape[1]


def _posterior_shape(est, stack, theta, atten, w, windows: int):
    """Posterior means of (rp, d) from the stacked coefficients: the stack is W times the
    signal with W times one window's noise variance, so the profiled log-likelihood is
    (sum w q S)^2 / (W sum w S^2)."""
    rr, dd, prior, shapes = est.likelihood.prior_grid
    q = est.likelihood.wall_coefficients(stack, theta)
    # per reading: the attenuated shapes S_g * atten_b; score (sum w q S)^2 / sum w S^2
    qa = q * atten * w[:, None]  # (B, 2, M)
    proj = qa.reshape(len(q), -1) @ shapes.reshape(len(rr), -1).T  # (B, G)
    norm = (atten**2 * w[:, None]).reshape(len(q), -1) @ (shapes**2).reshape(len(rr), -1).T
    logp = proj**2 / (norm * windows) - 0.5 * np.log(norm) + np.log(prior)
    logp -= logp.max(axis=-1, keepdims=True)
    post = np.exp(logp)
    total = post.sum(axis=-1)
    return (post @ rr) / total, (post @ dd) / total

