"""The likelihood of the readings under the pattern surrogate, shared by the efficient family.

Model (:mod:`noisekit.estimation.efficient.surrogate`, equation (ML) of
:mod:`noisekit.estimation.efficient.estimator`): the readings' Fourier coefficients c_{k,s},
k = 1..M, are a exp(i k theta) j_s R_{k,s}(rp, d) plus complex Gaussian noise, and

    -l = sum_{k,s} w_s |c_{k,s} - a exp(i k theta) j_s R_{k,s}(rp, d)|^2,  w_s = n / sigma_s^2.

:class:`PatternLikelihood` holds the surrogate, the matched filter's template and the
feasible (rp, d) region, and gives what the estimator, the sequence fit
(:mod:`noisekit.estimation.efficient.sequence`) and the studies
(:mod:`noisekit.study.bound_attainment`) evaluate: the matched filter and its lobes, the
log-posterior over the prior's (rp, d) grid with its evidence and an upper bound on it, the
joint maximum likelihood by Gauss-Newton, the posterior means. Its methods take the
readings' coefficients ``c`` (B, 2, M) (``fourier_coefficients(...)[..., 1:]``) and the
weights ``w`` (2,) = n / sigma_s^2 (:func:`reading_weights` times n), both checked by the
estimator's entry points.

Units: angles rad from the robot's front; rp dimensionless; d um; a um/s; w 1/Pa^2.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from ...validation import require_axis_pair
from ..paper.orientation import angle_error
from ..ties import beats, first_best
from .surrogate import DIAMETER_RANGE, PatternSurrogate, wall_frame

__all__ = ["PatternLikelihood", "reading_weights", "NOISE_FREE_SD", "matched_filter",
           "filter_lobes", "weighted_shift", "refine_sides", "motion_direction", "best_fit",
           "gauss_newton", "gauss_newton_reference"]

GRID = 64  # matched-filter grid over theta (refined by Newton)
NEWTON = 4
#: Lobes of the matched filter whose evidences the posterior compares
#: (:meth:`PatternLikelihood.lobe`).
LOBES = 2
GAUSS_NEWTON = 10
#: A Gauss-Newton iteration has settled when its last step changes theta (rad), rp and d
#: (um) by at most this and no step was clipped; there the compiled kernel equals the numpy
#: reference to rounding (see ``gauss_newton``).
GN_SETTLED = 1e-9
#: Levenberg-Marquardt damping of the Gauss-Newton normal equations (times their diagonal):
#: the least, used while steps lower the cost; a step that raises it is undone and retried
#: with ten times the damping, so that the fit descends and ends at its lowest-cost point.
GN_DAMPING = 1e-6
#: The noise assumed when none is given, Pa: far below any pattern (and above the
#: surrogate's 4e-4 Pa error at 1000 um/s), i.e. noise-free readings.
NOISE_FREE_SD = 1e-3
GRID_D_STEP = 0.5  # um: the posterior grid's spacing in d
GRID_RP_NODES = 24  # posterior grid nodes in rp / rp_max(d)
_J = np.array([1j, 1.0])  # j_s: normal modes imaginary, tangential real in the wall frame


def reading_weights(noise_sd) -> np.ndarray:
    """1 / sigma_s^2 (1/Pa^2) of the noise ``noise_sd`` (normal, tangential; Pa per reading),
    or of ``NOISE_FREE_SD`` on both axes when it is None; ValueError unless two positive
    finite numbers."""
    if noise_sd is None:
        return np.full(2, 1.0 / NOISE_FREE_SD**2)
    return 1.0 / require_axis_pair("noise_sd", noise_sd, "(normal, tangential), Pa") ** 2


@dataclass(frozen=True)
class PatternLikelihood:
    """The likelihood (ML) of the readings' coefficients under ``surrogate`` R(rp, d).

    ``template`` (2, M): the matched filter's shape (the training mean of R); ``rp_max``
    (2,): (gap g, um; robot radius r, um) of rp_max(d) = 1 - g / (d/2 - r); ``radius``: the
    robot's radius, um (for the distance to the wall).
    """

    surrogate: PatternSurrogate
    template: np.ndarray
    rp_max: np.ndarray
    radius: float

    def ml(self, c: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        """Estimator (b) from the readings' Fourier coefficients ``c`` (B, 2, M), k = 1..M."""
        best = self.ml_fit(c, w)
        theta = np.mod(best["theta"], 2.0 * np.pi)
        rp, d = best["rp"], best["d"]
        return {"theta_wall": theta, "theta_motion": motion_direction(theta, best["amplitude"]),
                "relative_position": rp, "diameter": d,
                "distance_to_wall": d / 2.0 - rp * (d / 2.0 - self.radius),
                "flow_speed": np.abs(best["amplitude"]), "amplitude": best["amplitude"]}

    def ml_fit(self, c: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        """The joint fit of :meth:`ml` (:func:`_best_fit`'s keys theta, amplitude, rp, d,
        cost, settled): from the matched filter's direction and its half-turn, each with the
        coarse grid's best (rp, d)."""
        theta0, _ = matched_filter(c, self.template, w)
        rp0, d0 = self.grid_start(c, theta0, w)
        # both sides: the half-turn ambiguity
        return best_fit(c, w, self.surrogate, [(theta0, rp0, d0), (theta0 + np.pi, rp0, d0)],
                         self.rp_max)

    def best_fit(self, c: np.ndarray, w: np.ndarray, starts) -> dict[str, np.ndarray]:
        """The lowest-cost joint fit over ``starts`` (a sequence of (theta, rp, d) starts,
        arrays or scalars), reading by reading (:func:`best_fit`)."""
        return best_fit(c, w, self.surrogate, starts, self.rp_max)

    def posterior(self, c: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        """Posterior means of rp and d under the stored set's sampling prior (d uniform on
        [5, 10] um, rp uniform on [0, rp_max(d)]), the amplitude marginalised with a flat
        prior, at the direction of the matched filter's lobe with the largest evidence
        (:meth:`lobe`); then the direction refined by the matched filter with the
        posterior-mean shape, on the side where |G| is larger. ``c``: the readings' Fourier
        coefficients (B, 2, M), k = 1..M."""
        theta0, post = self.lobe(c, w)
        rr, dd, _, _ = self.prior_grid
        total = post.sum(axis=-1)
        rp, d = (post @ rr) / total, (post @ dd) / total
        # Where the posterior is narrower than the grid, its mean is the grid's: there the
        # likelihood is sharp and the prior flat, so the ML (Gauss-Newton from the mean) is
        # the posterior mean to the grid's resolution.
        sd_d = np.sqrt(np.maximum((post @ dd**2) / total - d**2, 0.0))
        sd_rp = np.sqrt(np.maximum((post @ rr**2) / total - rp**2, 0.0))
        sharp = sd_d < GRID_D_STEP
        if np.any(sharp):
            fit = gauss_newton(c[sharp], w, self.surrogate, theta0[sharp], rp[sharp],
                                d[sharp], self.rp_max)
            rp[sharp], d[sharp] = fit["rp"], fit["d"]
        shape = self.surrogate.evaluate(rp, d)  # (B, 2, M)
        theta, amp = refine_sides(c, shape, w, theta0)
        return {"theta_wall": theta, "theta_motion": motion_direction(theta, amp),
                "relative_position": rp, "diameter": d,
                "distance_to_wall": d / 2.0 - rp * (d / 2.0 - self.radius),
                "flow_speed": np.abs(amp), "amplitude": amp,
                "relative_position_sd": sd_rp, "diameter_sd": sd_d}

    def misfit(self, c: np.ndarray, w: np.ndarray, theta, amplitude, rp, d,
               model_error: float = 0.0) -> np.ndarray:
        """X = sum_{k,s} |c_{k,s} - a j_s R_{k,s}(rp, d) e^{i k theta}|^2 / v_{k,s} (B,):
        the readings' coefficients ``c`` (B, 2, M), k = 1..M, against the fitted pattern
        (direction ``theta`` rad, signed amplitude a = ``amplitude`` um/s, ``rp``, ``d`` um).
        Each of Re, Im of c_{k,s} carries the noise variance 1 / (2 w_s) (w_s = n /
        sigma_s^2: sigma_s^2 / (2 n) for 0 < k < n / 2), plus, where ``model_error`` eps > 0,
        the surrogate's own error spread over the 2M model values, eps^2 a^2 ||R||^2 /
        (2M). For readings of the model X is chi-square with 4M - 4 degrees of freedom
        (4M real values, four fitted parameters) to first order in the noise."""
        shape = self.surrogate.evaluate(rp, d)  # (B, 2, M)
        amplitude = np.asarray(amplitude, dtype=float)[:, None, None]
        k = np.arange(1, c.shape[-1] + 1)
        model = amplitude * _J[:, None] * shape * np.exp(
            1j * k * np.asarray(theta, dtype=float)[:, None, None])
        var = 0.5 / w[:, None]  # (2, 1)
        if model_error > 0.0:
            spread = model_error**2 * np.sum((amplitude * shape) ** 2, axis=(-2, -1))
            var = var + (spread / shape[0].size)[:, None, None]
        return np.sum(np.abs(c - model) ** 2 / var, axis=(-2, -1))

    def lobe(self, c: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(theta0 (B,), the posterior over the prior grid at theta0 (B, G), relative to its
        largest node, as :meth:`log_posterior`): of the matched filter's ``LOBES`` highest
        lobes of |G| (:func:`filter_lobes`), the one with the largest evidence Z(theta) =
        sum_g exp(log p_g(theta)) (:meth:`log_posterior`: the likelihood marginalised over
        the amplitude and the prior's (rp, d)).

        Where the pattern's shape is unknown, a lobe of the mean template's filter can fit
        worse than another lobe a quarter turn away whose shape is better explained by some
        (rp, d); the evidence weighs both against the prior. A lobe is evaluated only where
        it can win, where :meth:`evidence_bound` exceeds the first lobe's evidence."""
        lobes = filter_lobes(c, self.template, w, LOBES)  # (B, LOBES), best |G| first
        theta0 = lobes[:, 0].copy()
        post, evidence = self.log_posterior(c, theta0, w)
        for j in range(1, lobes.shape[1]):
            rows = np.flatnonzero(self.evidence_bound(c, lobes[:, j], w) > evidence)
            if rows.size == 0:
                continue
            p, ev = self.log_posterior(c[rows], lobes[rows, j], w)
            win = beats(ev, evidence[rows], np.abs(evidence[rows]))
            rows, p = rows[win], p[win]
            theta0[rows], post[rows], evidence[rows] = lobes[rows, j], p, ev[win]
        return theta0, post

    def log_posterior(self, c: np.ndarray, theta: np.ndarray, w: np.ndarray):
        """(p_g / max_g p_g (B, G), log Z (B,)) at the directions ``theta`` (B,): over the
        prior grid's shapes S_g, log p_g = (q . w S_g)^2 / N_g - log sqrt(N_g) + log prior_g
        with N_g = sum w S_g^2, the log-likelihood with the amplitude profiled out
        ((q . w S)^2 / N) and its marginalisation over a flat amplitude prior
        (-log sqrt N); Z = sum_g p_g, the evidence up to a factor common to all theta."""
        rr, _, prior, shapes = self.prior_grid
        q = self.wall_coefficients(c, theta)
        weighted = (shapes * w[:, None]).reshape(len(rr), -1)  # (G, 2M)
        norm = np.sum(weighted * shapes.reshape(len(rr), -1), axis=-1)
        logp = q.reshape(len(q), weighted.shape[1]) @ weighted.T  # in place: (B, G)
        logp *= logp
        logp /= norm
        logp += np.log(prior) - 0.5 * np.log(norm)
        top = logp.max(axis=-1)
        logp -= top[:, None]
        post = np.exp(logp, out=logp)
        return post, top + np.log(post.sum(axis=-1))

    def evidence_bound(self, c: np.ndarray, theta: np.ndarray, w: np.ndarray) -> np.ndarray:
        """An upper bound on :meth:`log_posterior`'s log Z at ``theta`` (B,), from Cauchy-
        Schwarz, (q . w S_g)^2 <= ||q||_w^2 N_g: log Z <= ||q||_w^2 + log sum_g prior_g
        N_g^(-1/2), with q the wall-frame coefficients at theta (no sum over the grid)."""
        _, _, prior, shapes = self.prior_grid
        norm = np.einsum("s,gsm->g", w, shapes**2)
        q = self.wall_coefficients(c, theta)
        return np.einsum("s,bsm->b", w, q**2) + np.log(np.sum(prior / np.sqrt(norm)))

    @staticmethod
    def wall_coefficients(c: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The coefficients ``c`` (B, 2, M) rotated to the wall frame at ``theta`` (B,) and
        projected on the model's phases: (B, 2, M) real (imaginary normal, real
        tangential parts; :func:`~noisekit.estimation.efficient.surrogate.wall_frame`)."""
        return wall_frame(np.concatenate([np.zeros_like(c[..., :1]), c], axis=-1), theta)

    @functools.cached_property
    def prior_grid(self):
        """Grid nodes (rp, d) with the sampling prior's weight (uniform d, rp | d uniform on
        [0, rp_max(d)]: equal weights on nodes equally spaced in rp / rp_max) and the
        surrogate's shapes there (G, 2, M): (rr, dd, prior, shapes), computed once."""
        d = np.arange(DIAMETER_RANGE[0], DIAMETER_RANGE[1] + 1e-9, GRID_D_STEP)
        dd, frac = np.meshgrid(d, (np.arange(GRID_RP_NODES) + 0.5) / GRID_RP_NODES,
                               indexing="ij")
        rr = (frac * self.rp_limit(dd)).ravel()
        dd = dd.ravel()
        return rr, dd, np.full(dd.size, 1.0 / dd.size), self.surrogate.evaluate(rr, dd)

    def rp_limit(self, d: np.ndarray) -> np.ndarray:
        """rp_max(d) = 1 - gap / (d/2 - r): the largest feasible rp at diameter d (um)."""
        gap, radius = self.rp_max
        return 1.0 - gap / (d / 2.0 - radius)

    def grid_start(self, c, theta, w):
        """The (rp, d) of a coarse feasible grid whose shape best explains the readings."""
        d_grid = np.linspace(*DIAMETER_RANGE, 6)
        rp_grid = np.linspace(0.0, 1.0, 21)
        dd, rr = np.meshgrid(d_grid, rp_grid, indexing="ij")
        ok = rr <= self.rp_limit(dd)
        dd, rr = dd[ok], rr[ok]
        shapes = self.surrogate.evaluate(rr, dd)  # (G, 2, M)
        wq = self.wall_coefficients(c, theta) * w[:, None]
        score = np.einsum("bsm,gsm->bg", wq, shapes) ** 2 / np.einsum(
            "s,gsm->g", w, shapes**2)
        pick = first_best(score)
        return rr[pick], dd[pick]


def motion_direction(theta_wall: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """theta_motion = theta_wall - sigma pi / 2 with sigma = sign(a) (sigma = sign(u y_c))."""
    return np.mod(theta_wall - np.where(amplitude >= 0, 1.0, -1.0) * np.pi / 2, 2.0 * np.pi)


def matched_filter(c: np.ndarray, template: np.ndarray, w: np.ndarray):
    """(theta maximising |G|, the profiled amplitude a = G / sum w R^2) for coefficients
    c (B, 2, M), k = 1..M, and a ``template`` R (2, M) or one per reading (B, 2, M)."""
    theta, g0 = _maximise(_filter_series(c, template, w), absolute=True)
    norm = np.sum(w[:, None] * template**2, axis=(-2, -1))
    return theta, g0 / norm


def _filter_series(c: np.ndarray, template: np.ndarray, w: np.ndarray) -> np.ndarray:
    """b_k = sum_s w_s R_{k,s} conj(j_s) c_{k,s} (B, M): the matched filter's G(theta) =
    Re sum_k b_k exp(-i k theta) for coefficients ``c`` (B, 2, M) and template R."""
    return np.sum((w * np.conj(_J))[:, None] * template * c, axis=-2)


def _maximise(b: np.ndarray, absolute: bool, span: float = np.pi):
    """(theta, G(theta)) maximising G (or |G|) for G(theta) = Re sum_k b_k exp(-i k theta),
    k = 1..M, over |theta| <= span: the best of a grid of ``GRID`` angles, then
    :func:`_newton`."""
    nodes = span * (2.0 * np.arange(GRID) / GRID - 1.0)
    g = _on_grid(b, nodes)
    theta = nodes[first_best(np.abs(g) if absolute else g)]
    return _newton(b, theta, absolute)


def _on_grid(b: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """G(theta) = Re sum_k b_k exp(-i k theta) of every row of ``b`` (B, M) at ``nodes``."""
    k = np.arange(1, b.shape[-1] + 1)
    return b.real @ np.cos(np.outer(k, nodes)) + b.imag @ np.sin(np.outer(k, nodes))


def _newton(b: np.ndarray, theta: np.ndarray, absolute: bool):
    """``NEWTON`` Newton steps on G'(theta) = 0 towards the extremum of the lobe's sign from
    ``theta`` (B,), each step at most pi / GRID (exp(-i k theta) by powers of exp(-i theta));
    returns (theta mod 2 pi, G(theta))."""
    m = b.shape[-1]
    k = np.arange(1, m + 1)
    k1, k2 = -1j * k, -(k**2.0)
    for _ in range(NEWTON + 1):
        e = np.repeat(np.exp(-1j * theta)[:, None], m, axis=1)
        np.cumprod(e, axis=1, out=e)  # exp(-i k theta), k = 1..M
        e *= b
        g0 = e.real.sum(axis=-1)
        if _ == NEWTON:
            break
        g1 = (e @ k1).real
        g2 = e.real @ k2
        # an extremum of the lobe's sign: G'' < 0 at a maximum of G, > 0 at a minimum
        curv = np.where(g0 >= 0, g2, -g2) if absolute else g2
        step = np.where(curv < 0, -g1 / np.where(g2 != 0, g2, 1.0), 0.0)
        theta = theta + np.clip(step, -np.pi / GRID, np.pi / GRID)
    return np.mod(theta, 2.0 * np.pi), g0


def filter_lobes(c: np.ndarray, template: np.ndarray, w: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` highest lobes of the matched filter's |G| (:func:`matched_filter`) for
    coefficients ``c`` (B, 2, M): directions (B, count), rad, highest first; each the grid's
    local maximum of |G| (``GRID`` angles around the circle) refined by :func:`_newton`. A
    row with fewer local maxima repeats its highest. The first column is
    :func:`matched_filter`'s direction."""
    b = _filter_series(c, template, w)
    nodes = np.pi * (2.0 * np.arange(GRID) / GRID - 1.0)
    g = np.abs(_on_grid(b, nodes))
    peak = (g >= np.roll(g, 1, axis=-1)) & (g > np.roll(g, -1, axis=-1))
    order = np.argsort(np.where(peak, -g, np.inf), axis=-1, kind="stable")[:, :count]
    found = np.take_along_axis(peak, order, axis=-1)
    order = np.where(found, order, order[:, :1])
    # the first lobe from the global maximum, as _maximise (the first node of a tie)
    order[:, 0] = first_best(g)
    rows = np.repeat(np.arange(len(b)), order.shape[1])
    theta, _ = _newton(b[rows], nodes[order.ravel()], absolute=True)
    return theta.reshape(order.shape)


def weighted_shift(c0: np.ndarray, c1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The pattern shift Delta in [-pi/2, pi/2] maximising the noise-weighted correlation
    Re sum_{k,s} w_s conj(c0_{k,s}) c1_{k,s} exp(-i k Delta) (the paper's correlation with
    the inverse-variance weights of (ML) instead of a per-component normalisation). The
    robot turns by less than pi/2 between windows (|omega| dt <= 0.7 rad in the stored set
    at the paper's 5 ms), so no farther lobe is considered."""
    b = np.sum(w[:, None] * np.conj(c0) * c1, axis=-2)
    delta, _ = _maximise(b, absolute=False, span=0.5 * np.pi)
    return angle_error(delta, 0.0)


def _refine(c, shape, w, theta):
    """Newton on G'(theta) = 0 for the matched filter with a per-reading ``shape`` (B, 2, M),
    from ``theta``; returns (theta, a = G / sum w R^2)."""
    k = np.arange(1, c.shape[-1] + 1)
    b = np.einsum("s,bsm,s,bsm->bm", w, shape, np.conj(_J), c)
    for _ in range(NEWTON):
        e = b * np.exp(-1j * np.outer(theta, k))
        g1 = np.real(e @ (-1j * k))
        g2 = np.real(e @ (-(k**2)).astype(complex))
        step = np.where(g2 != 0, -g1 / np.where(g2 != 0, g2, 1.0), 0.0)
        theta = theta + np.clip(step, -np.pi / GRID, np.pi / GRID)
    g0 = np.real((b * np.exp(-1j * np.outer(theta, k))).sum(axis=-1))
    return np.mod(theta, 2.0 * np.pi), g0 / np.einsum("s,bsm->b", w, shape**2)


def refine_sides(c, shape, w, start):
    """:func:`_refine` from ``start`` and from its half turn: the side with the larger
    |amplitude| (a tie, within ``TIE_RTOL`` of it, keeps ``start``'s side). Returns
    (theta, a) as :func:`_refine`."""
    theta, amp = _refine(c, shape, w, start)
    flip, amp_flip = _refine(c, shape, w, start + np.pi)
    better = beats(np.abs(amp_flip), np.abs(amp), np.abs(amp))
    return np.where(better, flip, theta), np.where(better, amp_flip, amp)


def best_fit(c, w, surrogate, starts, rp_max) -> dict:
    """Reading by reading, the lowest-cost :func:`gauss_newton` fit over ``starts``, a
    sequence of (theta, rp, d) starts (arrays or scalars); the first of costs equal within
    ``TIE_RTOL`` (:mod:`~noisekit.estimation.ties`) wins."""
    best = None
    for theta, rp, d in starts:
        fit = gauss_newton(c, w, surrogate, theta, rp, d, rp_max)
        if best is None:
            best = fit
        else:
            better = beats(-fit["cost"], -best["cost"], np.abs(best["cost"]))
            best = {k: np.where(better, fit[k], best[k]) for k in best}
    return best


def gauss_newton(c, w, surrogate, theta, rp, d, rp_max):
    """:func:`gauss_newton_reference` by the compiled kernel :func:`_gauss_newton_rows`
    (the same steps, reading by reading; equal to rounding, see the tests). ``rp_max``: the
    estimator's (gap, radius) of rp_max(d) = 1 - gap / (d/2 - radius)."""
    gap, radius = rp_max
    coef = np.ascontiguousarray(surrogate.coefficients, dtype=float)
    cc = np.ascontiguousarray(c, dtype=complex)
    *out, last = _gauss_newton_rows(cc, np.ascontiguousarray(w, dtype=float), coef,
                                    np.ascontiguousarray(theta, dtype=float),
                                    np.ascontiguousarray(rp, dtype=float),
                                    np.ascontiguousarray(d, dtype=float), float(gap),
                                    float(radius), GAUSS_NEWTON, DIAMETER_RANGE[0],
                                    DIAMETER_RANGE[1])
    # Where the iteration has settled (its last step at most GN_SETTLED, no step clipped)
    # the kernel equals the reference to rounding. Elsewhere the result is the lowest-cost
    # point the descent reached in GAUSS_NEWTON steps, whose last digits the order of
    # rounding sets (the test bounds the difference). Without the descent rule the
    # iteration was chaotic there: a few ulps in the readings moved a fit by 0.1 rad.
    fit = dict(zip(("theta", "amplitude", "rp", "d", "cost"), out, strict=True))
    fit["settled"] = last <= GN_SETTLED
    return fit


@numba.njit(cache=True, nogil=True)
def _legendre_pair(x, count, p, dp):  # pragma: no cover - compiled
    """P_a(x) and P_a'(x), a = 0..count-1, by Bonnet's recursion, into ``p`` and ``dp``."""
    p[0] = 1.0
    dp[0] = 0.0
    if count > 1:
        p[1] = x
        dp[1] = 1.0
    for a in range(1, count - 1):
        p[a + 1] = ((2 * a + 1) * x * p[a] - a * p[a - 1]) / (a + 1)
        dp[a + 1] = dp[a - 1] + (2 * a + 1) * p[a]


@numba.njit(cache=True, nogil=True)
def _gauss_newton_rows(c, w, coef, theta0, rp0, d0, gap, radius, iterations, d_lo, d_hi
                       ):  # pragma: no cover - compiled
    """Row by row, the steps of :func:`gauss_newton_reference`: the surrogate R and its
    derivatives at (rp, d) (Legendre series, ``coef`` (A, B, 2, M)), the profiled amplitude,
    Kaufman's Jacobian, the damped 3 x 3 normal equations (solved with partial pivoting)."""
    rows, _, m = c.shape
    na, nb = coef.shape[0], coef.shape[1]
    out_theta, out_amp = np.empty(rows), np.empty(rows)
    out_rp, out_d, out_cost = np.empty(rows), np.empty(rows), np.empty(rows)
    # the largest change of theta, rp, d (rad, 1, um) in the last step; inf where a step was
    # clipped or a bound reached on the way
    out_last = np.empty(rows)
    px, dpx, py, dpy = np.empty(na), np.empty(na), np.empty(nb), np.empty(nb)
    tx = np.empty((nb, 2, m))
    tdx = np.empty((nb, 2, m))
    base = np.empty((2, m), dtype=np.complex128)
    cols = np.empty((3, 2, m), dtype=np.complex128)
    resid = np.empty((2, m), dtype=np.complex128)
    h = np.empty((3, 3))
    hd = np.empty((3, 3))
    g = np.empty(3)
    j_s = (1j, 1.0 + 0j)
    for r in range(rows):
        theta, rp, d = theta0[r], rp0[r], d0[r]
        amp = 0.0
        cost = 0.0
        last = 0.0
        clipped = False
        # the lowest-cost point so far (each iterate is kept only if it lowers the cost)
        best_theta, best_rp, best_d, best_amp, best_cost = theta, rp, d, 0.0, np.inf
        damping = GN_DAMPING
        for it in range(iterations + 1):
            _legendre_pair(2.0 * rp - 1.0, na, px, dpx)
            _legendre_pair((d - 7.5) / 2.5, nb, py, dpy)
            for b in range(nb):
                for s in range(2):
                    for k in range(m):
                        acc = 0.0
                        dacc = 0.0
                        for a in range(na):
                            acc += coef[a, b, s, k] * px[a]
                            dacc += coef[a, b, s, k] * dpx[a]
                        tx[b, s, k] = acc
                        tdx[b, s, k] = dacc
            norm = 0.0
            num = 0.0
            for s in range(2):
                for k in range(m):
                    val = 0.0
                    val_rp = 0.0
                    val_d = 0.0
                    for b in range(nb):
                        val += tx[b, s, k] * py[b]
                        val_rp += tdx[b, s, k] * py[b]
                        val_d += tx[b, s, k] * dpy[b]
                    rot = np.exp(1j * ((k + 1) * theta)) * j_s[s]
                    base[s, k] = rot * val
                    cols[0, s, k] = 1j * (k + 1) * base[s, k]
                    cols[1, s, k] = rot * (2.0 * val_rp)
                    cols[2, s, k] = rot * (val_d / 2.5)
                    norm += w[s] * (base[s, k].real ** 2 + base[s, k].imag ** 2)
                    num += w[s] * (base[s, k].real * c[r, s, k].real
                                   + base[s, k].imag * c[r, s, k].imag)
            amp = num / norm
            cost = 0.0
            for s in range(2):
                for k in range(m):
                    resid[s, k] = c[r, s, k] - amp * base[s, k]
                    cost += w[s] * (resid[s, k].real ** 2 + resid[s, k].imag ** 2)
            accepted = cost <= best_cost
            if accepted:
                best_theta, best_rp, best_d, best_amp, best_cost = theta, rp, d, amp, cost
                damping = max(0.1 * damping, GN_DAMPING)
            elif best_cost == np.inf:  # a non-finite cost at the start: nothing to descend
                best_amp, best_cost = amp, cost
                break
            else:
                # the step raised the cost (or left the surrogate's range): retried from the
                # best point with ten times the damping and that point's normal equations
                damping *= 10.0
            if it == iterations:
                break
            if accepted:  # the normal equations at the new best point
                for q in range(3):  # Kaufman: -(I - P) a d base / dp
                    proj = 0.0
                    for s in range(2):
                        for k in range(m):
                            proj += w[s] * (base[s, k].real * cols[q, s, k].real
                                            + base[s, k].imag * cols[q, s, k].imag)
                    proj /= norm
                    for s in range(2):
                        for k in range(m):
                            cols[q, s, k] = -amp * (cols[q, s, k] - base[s, k] * proj)
                for q in range(3):
                    acc = 0.0
                    for s in range(2):
                        for k in range(m):
                            acc += w[s] * (cols[q, s, k].real * resid[s, k].real
                                           + cols[q, s, k].imag * resid[s, k].imag)
                    g[q] = acc
                    for p in range(3):
                        acc = 0.0
                        for s in range(2):
                            for k in range(m):
                                acc += w[s] * (cols[q, s, k].real * cols[p, s, k].real
                                               + cols[q, s, k].imag * cols[p, s, k].imag)
                        h[q, p] = acc
            for q in range(3):
                for p in range(3):
                    hd[q, p] = h[q, p]
            for q in range(3):
                hd[q, q] += damping * max(h[q, q], 1e-300)
            step = _solve3(hd, g)
            theta, rp, d, cut = _gn_update(best_theta, best_rp, best_d, step, gap, radius,
                                           d_lo, d_hi)
            clipped = clipped or cut
            last = max(abs(theta - best_theta), abs(rp - best_rp), abs(d - best_d))
        out_theta[r], out_amp[r], out_rp[r], out_d[r] = best_theta, best_amp, best_rp, best_d
        out_cost[r] = best_cost
        out_last[r] = np.inf if clipped else last
    return out_theta, out_amp, out_rp, out_d, out_cost, out_last


@numba.njit(cache=True, nogil=True)
def _gn_update(theta, rp, d, step, gap, radius, d_lo, d_hi):  # pragma: no cover - compiled
    """(theta, rp, d) after the step -``step``, each component limited (0.5 rad, 0.2, 1 um)
    and (rp, d) kept in the prior's range, and whether a limit or a bound cut it."""
    theta += min(max(-step[0], -0.5), 0.5)
    d = min(max(d + min(max(-step[2], -1.0), 1.0), d_lo), d_hi)
    limit = 1.0 - gap / (d / 2.0 - radius)
    rp = min(max(rp + min(max(-step[1], -0.2), 0.2), 0.0), limit)
    cut = (abs(step[0]) >= 0.5 or abs(step[1]) >= 0.2 or abs(step[2]) >= 1.0
           or d <= d_lo or d >= d_hi or rp <= 0.0 or rp >= limit)
    return theta, rp, d, cut


@numba.njit(cache=True, nogil=True)
def _solve3(h, g):  # pragma: no cover - compiled
    """x with h x = g (3 x 3), Gaussian elimination with partial pivoting (as LAPACK's gesv)."""
    a = h.copy()
    x = g.copy()
    for col in range(3):
        piv = col
        for row in range(col + 1, 3):
            if abs(a[row, col]) > abs(a[piv, col]):
                piv = row
        if piv != col:
            for j in range(3):
                a[col, j], a[piv, j] = a[piv, j], a[col, j]
            x[col], x[piv] = x[piv], x[col]
        for row in range(col + 1, 3):
            f = a[row, col] / a[col, col]
            for j in range(col, 3):
                a[row, j] -= f * a[col, j]
            x[row] -= f * x[col]
    for col in range(2, -1, -1):
        for j in range(col + 1, 3):
            x[col] -= a[col, j] * x[j]
        x[col] /= a[col, col]
    return x


def gauss_newton_reference(c, w, surrogate, theta, rp, d, rp_limit):
    """Damped Gauss-Newton (Levenberg-Marquardt) on (theta, rp, d) of the residual of (ML)
    with the amplitude a profiled out (variable projection, Kaufman's Jacobian); batched over
    readings. A step that raises the cost is undone and retried with ten times the damping
    (``GN_DAMPING`` while steps lower it); returns the lowest-cost point."""
    k = np.arange(1, c.shape[-1] + 1)
    wb = w[:, None]  # (2, 1) weights per component
    rp, d, theta = rp.copy(), d.copy(), theta.copy()
    best = {"theta": theta.copy(), "amplitude": np.zeros_like(theta), "rp": rp.copy(),
            "d": d.copy(), "cost": np.full(theta.shape, np.inf)}
    damping = np.full(theta.shape, GN_DAMPING)
    h = np.zeros(theta.shape + (3, 3))
    g = np.zeros(theta.shape + (3,))

    def inner(x, y):  # weighted real inner product over modes and components
        return np.real(np.sum(wb * np.conj(x) * y, axis=(-2, -1)))

    for it in range(GAUSS_NEWTON + 1):
        r, r_rp, r_d = surrogate.derivatives(rp, d)  # (B, 2, M)
        rot = np.exp(1j * k * theta[:, None])[:, None, :] * _J[None, :, None]
        base = rot * r
        norm = inner(base, base)
        amp = inner(base, c) / norm
        resid = c - amp[:, None, None] * base
        cost = inner(resid, resid)
        keep = cost <= best["cost"]
        for key, value in (("theta", theta), ("amplitude", amp), ("rp", rp), ("d", d),
                           ("cost", cost)):
            best[key] = np.where(keep, value, best[key])
        damping = np.where(keep, np.maximum(0.1 * damping, GN_DAMPING), 10.0 * damping)
        if it == GAUSS_NEWTON:
            break
        cols = [1j * k * base, rot * r_rp, rot * r_d]  # d base / d (theta, rp, d)
        # Kaufman: the residual's derivative is -(I - P) a d base / dp, P onto base
        jac = [-amp[:, None, None] * (v - base * (inner(base, v) / norm)[:, None, None])
               for v in cols]
        h_new = np.stack([np.stack([inner(a, b) for b in jac], -1) for a in jac], -2)
        g_new = np.stack([inner(a, resid) for a in jac], -1)
        h = np.where(keep[:, None, None], h_new, h)  # a rejected step: those of the best point
        g = np.where(keep[:, None], g_new, g)
        theta, rp, d = best["theta"], best["rp"], best["d"]
        hd = h + damping[:, None, None] * np.eye(3) * np.maximum(
            np.einsum("bpp->bp", h), 1e-300)[:, None, :]
        step = -np.linalg.solve(hd, g[..., None])[..., 0]
        theta = theta + np.clip(step[:, 0], -0.5, 0.5)
        d = np.clip(d + np.clip(step[:, 2], -1.0, 1.0), *DIAMETER_RANGE)
        rp = np.clip(rp + np.clip(step[:, 1], -0.2, 0.2), 0.0, rp_limit(d))
    return best
