"""Efficient estimators: every mode of both components, the vessel's symmetry, and the
likelihood of the readings (issue "Estimation at the information limit", items 3a, 3b).

Model (:mod:`noisekit.estimation.surrogate`). Rotated to the wall frame, the readings' Fourier
coefficients are z_{k,n} = i a B_k(rp, d), z_{k,t} = a A_k(rp, d), k = 1..M, with one signed
amplitude a = sigma |u| (sigma = +-1: the side of the wall and the direction of the flow;
|u| the flow speed, um/s). The noise of c_{k,s} (1 <= k < n/2) is complex Gaussian with
variance sigma_s^2 / n per coefficient, independent between modes and components
(DESIGN.md "Information bounds"), so the log-likelihood is, up to a constant,

    -l = sum_{k,s} w_s |c_{k,s} - a exp(i k theta) j_s R_{k,s}(rp, d)|^2,
    w_s = n / sigma_s^2,  j_n = i, j_t = 1.                                       (ML)

a. ``direction``: the matched filter. For a fixed shape R the amplitude a profiles out and
   the likelihood is largest where |G(theta)| is, G(theta) = Re sum_k b_k exp(-i k theta),
   b_k = sum_s w_s R_{k,s} conj(j_s) c_{k,s}: a trigonometric polynomial of degree M in
   theta. R is the training mean shape; sign(G) is sigma, which gives the direction of
   motion theta_wall - sigma pi / 2 (the robot moves with the flow, v_y = 0).
b. ``estimate``: the joint maximum likelihood (ML) over (theta, a, rp, d) by Gauss-Newton
   with a Levenberg damping, from the matched filter's direction and both sides (theta and
   theta + pi, the wrong-side hypotheses of :mod:`noisekit.estimation.side_flip`) and from
   the best point of a coarse (rp, d) grid; the lower residual wins. rp stays in
   [0, rp_max(d)] (the training set's largest rp at that diameter) and d in [5, 10] um.
   ``estimate``'s default, the posterior: rp and d as posterior means under the stored set's
   prior, at the direction of whichever of the matched filter's two highest lobes has the
   larger evidence (the likelihood marginalised over a, rp and d). That is the Bayes
   decision between a lobe and its look-alike a quarter turn away, whose pattern another
   (rp, d) explains (``reports/information-limit.md``).

Units: angles rad from the robot's front; rp dimensionless; d, distances um; a, speeds um/s.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numba
import numpy as np

from ..sensor.constants import ROBOT_RADIUS_UM
from ..validation import require_count, require_positive, require_stress_array
from .fourier import _coefficients
from .navigation import check_readings
from .orientation import angle_error
from .surrogate import DIAMETER_RANGE, PatternSurrogate, fit_surrogate, wall_frame
from .ties import beats, first_best

__all__ = ["EfficientEstimator", "SCHEMA_VERSION", "operation_counts"]

SCHEMA_VERSION = 1
GRID = 64  # matched-filter grid over theta (refined by Newton)
NEWTON = 4
#: Lobes of the matched filter whose evidences the posterior compares
#: (:meth:`EfficientEstimator._lobe`).
LOBES = 2
GAUSS_NEWTON = 10
#: A Gauss-Newton iteration has settled when its last step changes theta (rad), rp and d
#: (um) by at most this and no step was clipped; there the compiled kernel equals the numpy
#: reference to rounding (see ``_gauss_newton``).
GN_SETTLED = 1e-9
#: Levenberg-Marquardt damping of the Gauss-Newton normal equations (times their diagonal):
#: the least, used while steps lower the cost; a step that raises it is undone and retried
#: with ten times the damping, so that the fit descends and ends at its lowest-cost point.
GN_DAMPING = 1e-6
METHODS = ("posterior", "ml")
#: The noise assumed when none is given, Pa: far below any pattern (and above the
#: surrogate's 4e-4 Pa error at 1000 um/s), i.e. noise-free readings.
NOISE_FREE_SD = 1e-3
GRID_D_STEP = 0.5  # um: the posterior grid's spacing in d
GRID_RP_NODES = 24  # posterior grid nodes in rp / rp_max(d)
_J = np.array([1j, 1.0])  # j_s: normal modes imaginary, tangential real in the wall frame


@dataclass(frozen=True)
class EfficientEstimator:
    """The fitted surrogate, the matched filter's template and the feasible (rp, d) region.

    ``template`` (2, M): the training mean of R; ``rp_max`` (2,): rp_max(d) = 1 - g / (d/2 -
    r) with g = rp_max[0] the smallest training gap (um) and r = rp_max[1] the robot radius
    (um); ``speed`` a surrogate of |v| / |u| over (rp, d).
    """

    modes: int
    n_sensors: int
    surrogate: PatternSurrogate
    speed: PatternSurrogate
    template: np.ndarray
    rp_max: np.ndarray
    radius: float = ROBOT_RADIUS_UM

    # -- fitting ---------------------------------------------------------------------------
    @classmethod
    def fit(cls, f, theta_wall, sign, u, rp, d, speed, *, modes: int = 6,
            degrees: tuple[int, int] = (10, 5), radius: float = ROBOT_RADIUS_UM
            ) -> EfficientEstimator:
        """Fit on noise-free training readings ``f`` (N, 2, n), Pa, with their true wall
        directions (rad), signs sigma = sign(u y_c), flow speeds ``u`` (um/s, signed),
        relative positions, diameters (um) and robot speeds |v| (um/s)."""
        modes = require_count("modes", modes, 1)
        f = require_stress_array("f", f, n_min=2 * modes + 1)
        if f.ndim != 3:
            raise ValueError(f"training readings must have shape (N, 2, n); got {f.shape}")
        arrays = [np.asarray(v, dtype=float) for v in (theta_wall, sign, u, rp, d, speed)]
        if any(v.shape != (f.shape[0],) for v in arrays) or not all(
                np.all(np.isfinite(v)) for v in arrays):
            raise ValueError(f"theta_wall, sign, u, rp, d and speed must be finite arrays of "
                             f"shape ({f.shape[0]},)")
        theta_wall, sign, u, rp, d, speed = arrays
        q = wall_frame(_coefficients(f, modes), theta_wall) * sign[:, None, None]
        surrogate = fit_surrogate(q, u, rp, d, degrees)
        speed_fit = fit_surrogate(speed[:, None], u, rp, d, degrees)
        gap = np.min((d / 2.0 - radius) * (1.0 - rp))
        return cls(modes=modes, n_sensors=int(f.shape[-1]), surrogate=surrogate,
                   speed=speed_fit, template=np.mean(q / np.abs(u)[:, None, None], axis=0),
                   rp_max=np.array([gap, radius]),
                   radius=require_positive("radius", radius))

    def with_test_error(self, f, theta_wall, sign, u, rp, d) -> EfficientEstimator:
        """A copy whose surrogate records its relative error on held-out readings."""
        q = wall_frame(_coefficients(np.asarray(f, dtype=float), self.modes),
                       np.asarray(theta_wall, dtype=float))
        q = q * np.asarray(sign, dtype=float)[:, None, None] / np.abs(u)[:, None, None]
        err = self.surrogate.evaluate(rp, d) - q
        rel = np.sqrt(np.sum(err**2, axis=(-2, -1)) / np.sum(q**2, axis=(-2, -1)))
        s = PatternSurrogate(self.surrogate.coefficients, (float(rel.max()),
                                                           float(np.median(rel))))
        return EfficientEstimator(self.modes, self.n_sensors, s, self.speed, self.template,
                                  self.rp_max, self.radius)

    # -- estimation ------------------------------------------------------------------------
    def _weights(self, noise_sd) -> np.ndarray:
        if noise_sd is None:
            return np.full(2, 1.0 / NOISE_FREE_SD**2)
        sd = np.asarray(noise_sd, dtype=float)
        if sd.shape != (2,) or not np.all(np.isfinite(sd)) or np.any(sd <= 0):
            raise ValueError(f"noise_sd must be two positive numbers (normal, tangential), Pa; "
                             f"got {noise_sd!r}")
        return 1.0 / sd**2

    def direction(self, f, noise_sd=None) -> dict[str, np.ndarray]:
        """Estimator (a): theta_wall and theta_motion (rad) and the amplitude a (um/s)."""
        f = check_readings(f, None, None, self.modes, self.n_sensors)[0]
        return self._direction(f, self._weights(noise_sd))

    def _direction(self, f: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        c = _coefficients(f, self.modes)[..., 1:]
        theta, amp = _matched_filter(c, self.template, w)
        return {"theta_wall": theta, "theta_motion": _motion(theta, amp), "amplitude": amp}

    def estimate(self, f, f_next=None, dt: float | None = None, noise_sd=None,
                 method: str = "posterior") -> dict[str, np.ndarray]:
        """Estimates from readings ``f`` (..., 2, n), Pa, with the noise ``noise_sd`` (normal,
        tangential; Pa per reading) that weights the components and sets the posterior's
        width (default ``NOISE_FREE_SD`` = 1 mPa: readings as good as noise-free).

        ``method``: "posterior" (default; rp and d as posterior means under the stored set's
        prior, the direction by the matched filter of the posterior-mean shape) or "ml" (the
        joint maximum likelihood of (theta, a, rp, d), estimator (b)). With ``f_next`` ``dt``
        s later also omega (rad/s, from the two directions) and the speed (um/s, |a| times
        the surrogate of |v| / |u|). Keys: theta_wall, theta_motion, relative_position,
        diameter, distance_to_wall, flow_speed [, omega, speed]."""
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}; got {method!r}")
        f, f_next, dt = check_readings(f, f_next, dt, self.modes, self.n_sensors)
        weights = self.n_sensors * self._weights(noise_sd)
        return self._estimate(f, f_next, dt, weights, method)

    def _estimate(self, f: np.ndarray, f_next=None, dt=None, w=None,
                  method: str = "posterior") -> dict[str, np.ndarray]:
        """:meth:`estimate` on checked input; ``w`` = n / sigma_s^2 (default: noise-free)."""
        w = self.n_sensors * self._weights(None) if w is None else w
        window = self._posterior if method == "posterior" else self._ml
        shape = f.shape[:-2]
        c0 = _coefficients(f.reshape(-1, 2, f.shape[-1]), self.modes)[..., 1:]  # (B, 2, M)
        first = window(c0, w)
        out = {key: v.reshape(shape) for key, v in first.items()}
        if f_next is None:
            return out
        # omega from the shift of the pattern between the windows (weighted correlation):
        # f(theta + Delta, t + dt) = f(theta, t) with Delta = -omega dt
        c1 = _coefficients(f_next.reshape(-1, 2, f.shape[-1]), self.modes)[..., 1:]
        out["omega"] = -_shift(c0, c1, w).reshape(shape) / dt
        ratio = self.speed.evaluate(out["relative_position"], out["diameter"])[..., 0]
        out["speed"] = out["flow_speed"] * ratio
        return out

    def _ml(self, c: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        """Estimator (b) from the readings' Fourier coefficients ``c`` (B, 2, M), k = 1..M."""
        best = self._ml_fit(c, w)
        theta = np.mod(best["theta"], 2.0 * np.pi)
        rp, d = best["rp"], best["d"]
        return {"theta_wall": theta, "theta_motion": _motion(theta, best["amplitude"]),
                "relative_position": rp, "diameter": d,
                "distance_to_wall": d / 2.0 - rp * (d / 2.0 - self.radius),
                "flow_speed": np.abs(best["amplitude"])}

    def _ml_fit(self, c: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        """The joint fit of :meth:`_ml` (:func:`_best_fit`'s keys theta, amplitude, rp, d,
        cost, settled): from the matched filter's direction and its half-turn, each with the
        coarse grid's best (rp, d)."""
        theta0, _ = _matched_filter(c, self.template, w)
        rp0, d0 = self._grid_start(c, theta0, w)
        # both sides: the half-turn ambiguity
        return _best_fit(c, w, self.surrogate, [(theta0, rp0, d0), (theta0 + np.pi, rp0, d0)],
                         self.rp_max)

    def _posterior(self, c: np.ndarray, w: np.ndarray) -> dict[str, np.ndarray]:
        """Posterior means of rp and d under the stored set's sampling prior (d uniform on
        [5, 10] um, rp uniform on [0, rp_max(d)]), the amplitude marginalised with a flat
        prior, at the direction of the matched filter's lobe with the largest evidence
        (:meth:`_lobe`); then the direction refined by the matched filter with the
        posterior-mean shape, on the side where |G| is larger. ``c``: the readings' Fourier
        coefficients (B, 2, M), k = 1..M."""
        theta0, post = self._lobe(c, w)
        rr, dd, _, _ = self._prior_grid()
        total = post.sum(axis=-1)
        rp, d = (post @ rr) / total, (post @ dd) / total
        # Where the posterior is narrower than the grid, its mean is the grid's: there the
        # likelihood is sharp and the prior flat, so the ML (Gauss-Newton from the mean) is
        # the posterior mean to the grid's resolution.
        sd_d = np.sqrt(np.maximum((post @ dd**2) / total - d**2, 0.0))
        sd_rp = np.sqrt(np.maximum((post @ rr**2) / total - rp**2, 0.0))
        sharp = sd_d < GRID_D_STEP
        if np.any(sharp):
            fit = _gauss_newton(c[sharp], w, self.surrogate, theta0[sharp], rp[sharp],
                                d[sharp], self.rp_max)
            rp[sharp], d[sharp] = fit["rp"], fit["d"]
        shape = self.surrogate.evaluate(rp, d)  # (B, 2, M)
        theta, amp = refine_sides(c, shape, w, theta0)
        return {"theta_wall": theta, "theta_motion": _motion(theta, amp),
                "relative_position": rp, "diameter": d,
                "distance_to_wall": d / 2.0 - rp * (d / 2.0 - self.radius),
                "flow_speed": np.abs(amp), "relative_position_sd": sd_rp, "diameter_sd": sd_d}

    def _lobe(self, c: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(theta0 (B,), the posterior over the prior grid at theta0 (B, G), relative to its
        largest node, as :meth:`_log_posterior`): of the matched filter's ``LOBES`` highest
        lobes of |G| (:func:`_lobes`), the one with the largest evidence Z(theta) =
        sum_g exp(log p_g(theta)) (:meth:`_log_posterior`: the likelihood marginalised over
        the amplitude and the prior's (rp, d)).

        Where the pattern's shape is unknown, a lobe of the mean template's filter can fit
        worse than another lobe a quarter turn away whose shape is better explained by some
        (rp, d); the evidence weighs both against the prior. A lobe is evaluated only where
        it can win, where :meth:`_evidence_bound` exceeds the first lobe's evidence."""
        lobes = _lobes(c, self.template, w, LOBES)  # (B, LOBES), best |G| first
        theta0 = lobes[:, 0].copy()
        post, evidence = self._log_posterior(c, theta0, w)
        for j in range(1, lobes.shape[1]):
            rows = np.flatnonzero(self._evidence_bound(c, lobes[:, j], w) > evidence)
            if rows.size == 0:
                continue
            p, ev = self._log_posterior(c[rows], lobes[rows, j], w)
            win = beats(ev, evidence[rows], np.abs(evidence[rows]))
            rows, p = rows[win], p[win]
            theta0[rows], post[rows], evidence[rows] = lobes[rows, j], p, ev[win]
        return theta0, post

    def _log_posterior(self, c: np.ndarray, theta: np.ndarray, w: np.ndarray):
        """(p_g / max_g p_g (B, G), log Z (B,)) at the directions ``theta`` (B,): over the
        prior grid's shapes S_g, log p_g = (q . w S_g)^2 / N_g - log sqrt(N_g) + log prior_g
        with N_g = sum w S_g^2, the log-likelihood with the amplitude profiled out
        ((q . w S)^2 / N) and its marginalisation over a flat amplitude prior
        (-log sqrt N); Z = sum_g p_g, the evidence up to a factor common to all theta."""
        rr, _, prior, shapes = self._prior_grid()
        q = self._wall_coefficients(c, theta)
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

    def _evidence_bound(self, c: np.ndarray, theta: np.ndarray, w: np.ndarray) -> np.ndarray:
        """An upper bound on :meth:`_log_posterior`'s log Z at ``theta`` (B,), from Cauchy-
        Schwarz, (q . w S_g)^2 <= ||q||_w^2 N_g: log Z <= ||q||_w^2 + log sum_g prior_g
        N_g^(-1/2), with q the wall-frame coefficients at theta (no sum over the grid)."""
        _, _, prior, shapes = self._prior_grid()
        norm = np.einsum("s,gsm->g", w, shapes**2)
        q = self._wall_coefficients(c, theta)
        return np.einsum("s,bsm->b", w, q**2) + np.log(np.sum(prior / np.sqrt(norm)))

    @staticmethod
    def _wall_coefficients(c: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The coefficients ``c`` (B, 2, M) rotated to the wall frame at ``theta`` (B,) and
        projected on the model's phases: (B, 2, M) real (imaginary normal, real
        tangential parts; :func:`~noisekit.estimation.surrogate.wall_frame`)."""
        return wall_frame(np.concatenate([np.zeros_like(c[..., :1]), c], axis=-1), theta)

    def _prior_grid(self):
        """Grid nodes (rp, d) with the sampling prior's weight (uniform d, rp | d uniform on
        [0, rp_max(d)]: equal weights on nodes equally spaced in rp / rp_max) and the
        surrogate's shapes there (G, 2, M); computed once per estimator."""
        cached = getattr(self, "_grid_cache", None)
        if cached is None:
            d = np.arange(DIAMETER_RANGE[0], DIAMETER_RANGE[1] + 1e-9, GRID_D_STEP)
            dd, frac = np.meshgrid(d, (np.arange(GRID_RP_NODES) + 0.5) / GRID_RP_NODES,
                                   indexing="ij")
            rr = (frac * self._rp_limit(dd)).ravel()
            dd = dd.ravel()
            cached = (rr, dd, np.full(dd.size, 1.0 / dd.size), self.surrogate.evaluate(rr, dd))
            object.__setattr__(self, "_grid_cache", cached)
        return cached

    def _rp_limit(self, d: np.ndarray) -> np.ndarray:
        gap, radius = self.rp_max
        return 1.0 - gap / (d / 2.0 - radius)

    def _grid_start(self, c, theta, w):
        """The (rp, d) of a coarse feasible grid whose shape best explains the readings."""
        d_grid = np.linspace(*DIAMETER_RANGE, 6)
        rp_grid = np.linspace(0.0, 1.0, 21)
        dd, rr = np.meshgrid(d_grid, rp_grid, indexing="ij")
        ok = rr <= self._rp_limit(dd)
        dd, rr = dd[ok], rr[ok]
        shapes = self.surrogate.evaluate(rr, dd)  # (G, 2, M)
        wq = self._wall_coefficients(c, theta) * w[:, None]
        score = np.einsum("bsm,gsm->bg", wq, shapes) ** 2 / np.einsum(
            "s,gsm->g", w, shapes**2)
        pick = first_best(score)
        return rr[pick], dd[pick]

    # -- serialisation ---------------------------------------------------------------------
    def to_json(self) -> str:
        """Strict JSON with a SHA-256 of the payload, verified by :meth:`from_json`."""
        payload = {"schema_version": SCHEMA_VERSION, "kind": "noisekit.EfficientEstimator",
                   "modes": self.modes, "n_sensors": self.n_sensors, "radius_um": self.radius,
                   "surrogate": self.surrogate.to_dict(), "speed": self.speed.to_dict(),
                   "template": self.template.tolist(), "rp_max": self.rp_max.tolist()}
        return json.dumps({**payload, "sha256": _digest(payload)}, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> EfficientEstimator:
        """Load :meth:`to_json` output; refuses a missing or wrong checksum, another kind or
        schema, and fields of the wrong shape."""
        try:
            d = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"not valid JSON: {exc}") from None
        if not isinstance(d, dict) or "sha256" not in d:
            raise ValueError("the serialised estimator has no sha256 checksum: refused")
        if d.pop("sha256") != _digest(d):
            raise ValueError("checksum mismatch: the serialised estimator was altered")
        if d.get("kind") != "noisekit.EfficientEstimator":
            raise ValueError("not a serialised EfficientEstimator (kind)")
        if d.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(f"schema_version must be {SCHEMA_VERSION}; "
                             f"got {d.get('schema_version')!r}")
        try:
            modes = require_count("modes", d["modes"], 1)
            est = cls(modes=modes,
                      n_sensors=require_count("n_sensors", d["n_sensors"], 2 * modes + 1),
                      surrogate=PatternSurrogate.from_dict(d["surrogate"]),
                      speed=PatternSurrogate.from_dict(d["speed"]),
                      template=np.asarray(d["template"], dtype=float),
                      rp_max=np.asarray(d["rp_max"], dtype=float),
                      radius=require_positive("radius_um", d["radius_um"]))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed serialised EfficientEstimator: {exc!r}") from None
        if (est.template.shape != (2, modes) or est.surrogate.coefficients.shape[2:] != (2, modes)
                or est.rp_max.shape != (2,)):
            raise ValueError("serialised EfficientEstimator: template, surrogate or rp_max "
                             "has the wrong shape for its modes")
        return est


def _digest(payload: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _motion(theta_wall: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """theta_motion = theta_wall - sigma pi / 2 with sigma = sign(a) (sigma = sign(u y_c))."""
    return np.mod(theta_wall - np.where(amplitude >= 0, 1.0, -1.0) * np.pi / 2, 2.0 * np.pi)


def _matched_filter(c: np.ndarray, template: np.ndarray, w: np.ndarray):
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


def _lobes(c: np.ndarray, template: np.ndarray, w: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` highest lobes of the matched filter's |G| (:func:`_matched_filter`) for
    coefficients ``c`` (B, 2, M): directions (B, count), rad, highest first; each the grid's
    local maximum of |G| (``GRID`` angles around the circle) refined by :func:`_newton`. A
    row with fewer local maxima repeats its highest. The first column is
    :func:`_matched_filter`'s direction."""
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


def _shift(c0: np.ndarray, c1: np.ndarray, w: np.ndarray) -> np.ndarray:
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


def _best_fit(c, w, surrogate, starts, rp_max) -> dict:
    """Reading by reading, the lowest-cost :func:`_gauss_newton` fit over ``starts``, a
    sequence of (theta, rp, d) starts (arrays or scalars); the first of costs equal within
    ``TIE_RTOL`` (:mod:`~noisekit.estimation.ties`) wins."""
    best = None
    for theta, rp, d in starts:
        fit = _gauss_newton(c, w, surrogate, theta, rp, d, rp_max)
        if best is None:
            best = fit
        else:
            better = beats(-fit["cost"], -best["cost"], np.abs(best["cost"]))
            best = {k: np.where(better, fit[k], best[k]) for k in best}
    return best


def _gauss_newton(c, w, surrogate, theta, rp, d, rp_max):
    """:func:`_gauss_newton_reference` by the compiled kernel :func:`_gauss_newton_rows`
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
    """Row by row, the steps of :func:`_gauss_newton_reference`: the surrogate R and its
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


def _gauss_newton_reference(c, w, surrogate, theta, rp, d, rp_limit):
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


def operation_counts(n: int = 30, modes: int = 6) -> dict[str, int]:
    """Floating-point operations per update of each estimator (counted from the formulas).

    A real FFT of n points costs about 2.5 n log2 n operations (two components here); a
    complex multiply-add 8. The paper's budget (section "Computational Requirements") is a few
    thousand operations per estimate.
    """
    fft = int(2 * 2.5 * n * np.log2(n))
    matched = 2 * modes * 8 + GRID * modes * 8 + NEWTON * 3 * modes * 8
    surrogate = 3 * 66 * 2 * modes * 2  # R and its two derivatives, 66 terms each
    gn_step = surrogate + 2 * modes * 4 * 4 * 2 + 4**3
    grid = 6 * 21 * 2 * modes * 2
    nodes = 11 * GRID_RP_NODES  # the posterior grid over (rp, d)
    posterior = nodes * (2 * 2 * modes + 30) + 2 * NEWTON * 3 * modes * 8
    return {
        "paper (peak of abs f_t, PCA, GLMs)": fft + 2 * 64 * modes * 8 + 4 * modes * 8 + 40,
        "efficient direction (a)": fft + matched,
        "efficient, posterior rp and d (default)": fft + matched + posterior,
        "joint ML (b)": fft + matched + grid + 2 * GAUSS_NEWTON * gn_step,
    }
