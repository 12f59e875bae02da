"""Information bounds of a design's readings (DESIGN.md "Information bounds").

Noise model. The readings of a design are Gaussian around their noise-free means mu(theta)
with the design's exact finite-time noise: independent between the n sensors and the two axes
s (normal, tangential), standard deviation sigma_s (Pa, e.g. ``SensorArray.noise_sd()``), and,
for W windows of length t started ``interval`` apart, correlated between windows that overlap
in time. For t >> the relaxation time the integrated noise is that of a white force, so

    C_ij = corr(window i, window j) = max(0, 1 - |i - j| interval / t),

the overlap fraction (for W = 2 the sensor array's rho = max(0, 1 - interval / t)); a single
number rho therefore fixes the whole W x W Toeplitz matrix: C_ij = max(0, 1 - |i - j| (1 - rho)).
The covariance of the readings is Sigma = C (x) diag(sigma_s^2) (x) I_n.

Fisher information (equation numbers refer to this docstring; units are those of
1 / (parameter_a parameter_b)):

    J_ab = sum_s sigma_s^-2 sum_j sum_{w,w'} D_{a,w,s,j} [C^+]_{w w'} D_{b,w',s,j}      (J)

with D_{a,w,s,j} = d mu_{w,s,j} / d theta_a (Pa per unit of theta_a). C^+ is the
pseudo-inverse of C (eigenvalues below 1e-12 of the largest dropped): with rho = 1 (interval 0)
the windows are one measurement and their information is counted once. (A derivative with a
component outside the range of a singular C would be a noise-free combination with infinite
information; the pseudo-inverse ignores it, which is right when the windows' means agree, as
they do when the windows coincide.)

Cramer-Rao bound (every other parameter unknown, a nuisance):

    sd(theta_hat_a) >= sqrt([J^-1]_aa)                                                   (CR)

computed stably: J is scaled to unit diagonal (the bound is then independent of the
parameters' units), its eigen-directions with eigenvalue <= ``rtol`` (default 1e-10) times
the largest are unidentifiable, a parameter with weight > 1e-8 on them gets inf, and the
others the diagonal of the pseudo-inverse (exact for every parameter orthogonal to the
unidentifiable directions).

Van Trees (Bayesian Cramer-Rao) bound, for theta drawn from a prior p with prior information
J_P = E[grad log p grad log p^T]:

    E[(theta_hat_a - theta_a)^2] >= [(E_p J(theta) + J_P)^-1]_aa,                      (VT)

the expectation over the prior and the noise. It needs a prior that vanishes smoothly at the
edges of its support: a uniform prior has infinite Fisher information at its edges (the
inequality then says nothing). For a parameter sampled uniformly on [low, high] this module
uses the cosine-squared density on the same support,

    p(x) = (2 / w) cos^2(pi (x - c) / w),  c = (low + high) / 2,  w = high - low,
    J_P = (2 pi / w)^2,

the density of least Fisher information among those supported on an interval of width w (the
most conservative smooth choice). The bound is then the bound for that prior: average J over
samples from it, or over uniform samples with importance weights p_smooth / p_uniform
(:func:`cosine_squared_density` (x) * w). A direction uniform on the circle is smooth and
periodic: its prior information is 0 (the bound then applies to errors small compared with
pi; side flips are the subject of :mod:`noisekit.estimation.side_flip`).

The stored set's recipe (flowdata.datasets.sampling) is not a box: d ~ U[5, 10] um,
|u| ~ U[200, 1000] um/s with a random sign, and given d, |y_c| ~ U[0, d/2 - r - gap], i.e.
rp ~ U[0, R(d)] with
R(d) = 1 - gap / (d/2 - r) (0.67 at d = 5 um, 0.875 at 10 um). :func:`recipe_prior_information`
smooths it as p(rp, d, u) = c_d(d) q(rp / R(d)) / R(d) c_u(|u|) / 2, with c_d, c_u the
cosine-squared densities of d and |u| and q that of rho = rp / R on [0, 1]. Its scores give
(rho = rp / R, psi_q = q'/q, a = c_d'/c_d, R' = dR/dd = gap / (2 (d/2 - r)^2)):

    J_P[rp, rp] = (2 pi)^2 E_d[1 / R^2],
    J_P[rp, d]  = -2 pi^2 E_d[R' / R^2],
    J_P[d, d]   = (2 pi / 5 um)^2 + (4 pi^2 / 3 + 1) E_d[(R' / R)^2],
    J_P[u, u]   = (2 pi / 800 um/s)^2,

(using E[psi_q] = 0, E[rho psi_q^2] = 2 pi^2, E[1 + rho psi_q] = 0 and
E[(1 + rho psi_q)^2] = 4 pi^2 / 3 + 1 for q), E_d by Gauss-Legendre quadrature over c_d;
the direction gets 0. :func:`recipe_prior_weights` gives the matching importance weights of
stored (uniformly drawn) samples.
"""

from __future__ import annotations

import numpy as np

from ..validation import require_count, require_in_range, require_positive

__all__ = [
    "CRB_RTOL",
    "check_noise_sd",
    "check_derivatives",
    "axis_gram",
    "correlation_of",
    "noise_whitener",
    "cramer_rao_covariance",
    "window_correlation_matrix",
    "fisher_information",
    "cramer_rao",
    "van_trees_bound",
    "cosine_squared_density",
    "cosine_squared_information",
    "prior_information_matrix",
    "recipe_prior_information",
    "recipe_prior_weights",
]

#: Relative eigenvalue threshold of the unit-diagonal-scaled J below which a direction counts
#: as unidentifiable (condition numbers above 1e10 are not trusted).
CRB_RTOL = 1e-10
#: A parameter with at least this squared weight on an unidentifiable direction gets inf.
_NULL_WEIGHT = 1e-8
#: Relative eigenvalue threshold of the window correlation's pseudo-inverse.
_CORRELATION_RTOL = 1e-12


# --------------------------------------------------------------------------- noise structure
def window_correlation_matrix(windows: int, interval: float, time: float) -> np.ndarray:
    """C_ij = max(0, 1 - |i - j| interval / t), (W, W): the noise correlation of W windows of
    length ``time`` t (s) started ``interval`` s apart (dimensionless, white-force overlap)."""
    windows = require_count("windows", windows, 1)
    interval = require_positive("interval", interval)
    time = require_positive("time", time)
    lag = np.abs(np.subtract.outer(np.arange(windows), np.arange(windows)))
    return np.maximum(0.0, 1.0 - lag * (interval / time))


def correlation_of(value, windows: int) -> np.ndarray:
    """The (W, W) correlation from a scalar rho in [0, 1] or a matrix; validated."""
    c = np.asarray(value, dtype=float)
    if c.ndim == 0:
        rho = require_in_range("window_correlation", float(c), 0.0, 1.0, low_open=False)
        lag = np.abs(np.subtract.outer(np.arange(windows), np.arange(windows)))
        return np.maximum(0.0, 1.0 - lag * (1.0 - rho))
    if c.shape != (windows, windows):
        raise ValueError(f"window_correlation must be a number in [0, 1] or a ({windows}, "
                         f"{windows}) matrix for derivatives with {windows} windows on axis -3; "
                         f"got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("window_correlation must be finite")
    if not np.allclose(c, c.T, rtol=0.0, atol=1e-12):
        raise ValueError("window_correlation must be symmetric")
    if not np.allclose(np.diagonal(c), 1.0, rtol=0.0, atol=1e-12):
        raise ValueError("window_correlation must have unit diagonal (a correlation, not a "
                         "covariance: the noise sd goes in noise_sd)")
    lam = np.linalg.eigvalsh(c)
    if lam[0] < -1e-10 * lam[-1]:
        raise ValueError(f"window_correlation must be positive semi-definite; smallest "
                         f"eigenvalue {lam[0]:.3g}")
    return c


def noise_whitener(c: np.ndarray) -> np.ndarray:
    """M (R, W) with M^T M = C^+ (eigenvalues below 1e-12 of the largest dropped)."""
    lam, v = np.linalg.eigh(c)
    keep = lam > _CORRELATION_RTOL * lam[-1]
    return (v[:, keep] / np.sqrt(lam[keep])).T


def check_noise_sd(value) -> np.ndarray:
    """``value`` as noise standard deviations (..., 2) (normal, tangential; Pa), all finite and
    positive; ValueError naming ``noise_sd`` otherwise."""
    sd = np.asarray(value, dtype=float)
    if sd.ndim < 1 or sd.shape[-1] != 2:
        raise ValueError(f"noise_sd must have shape (..., 2) (normal, tangential; Pa); got "
                         f"shape {sd.shape}")
    if not (np.all(np.isfinite(sd)) and np.all(sd > 0.0)):
        raise ValueError("noise_sd must be finite and > 0 (Pa); allowed range (0, inf)")
    return sd


def check_derivatives(value, windowed: bool) -> np.ndarray:
    """``value`` as real finite reading derivatives (..., P, 2, n), or (..., P, W, 2, n) when
    ``windowed``, Pa per unit parameter; ValueError naming ``derivatives`` otherwise."""
    d = np.asarray(value)
    if np.iscomplexobj(d):
        raise ValueError("derivatives must be real (Pa per unit parameter)")
    d = d.astype(float, copy=False)
    need = 4 if windowed else 3
    form = "(..., P, W, 2, n)" if windowed else "(..., P, 2, n)"
    if d.ndim < need or d.shape[-2] != 2 or d.shape[-1] < 1 or d.shape[-need] < 1:
        raise ValueError(f"derivatives must have shape {form} (parameters, "
                         f"{'windows, ' if windowed else ''}normal/tangential, sensors)"
                         f"{'' if windowed else '; pass window_correlation for W windows'}; "
                         f"got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError("derivatives must be finite (no NaN or inf)")
    return d


def axis_gram(d: np.ndarray, windowed: bool, window_correlation) -> np.ndarray:
    """G_s = D_s^T C^+ D_s summed over sensors: (..., 2, P, P), Pa^2 per parameter units."""
    if windowed:
        m = noise_whitener(correlation_of(window_correlation, d.shape[-3]))
        d = np.einsum("rw,...wsj->...srj", m, d)  # (..., P, 2, R, n)
        d = d.reshape(*d.shape[:-2], -1)  # (..., P, 2, R n)
    x = np.swapaxes(d, -3, -2)  # (..., 2, P, R n)
    return x @ np.swapaxes(x, -1, -2)


def fisher_information(derivatives, noise_sd, window_correlation=None) -> np.ndarray:
    """Fisher information J = D^T Sigma^-1 D of Gaussian readings, equation (J): (..., P, P).

    ``derivatives`` D: d mu / d theta_a, Pa per unit of theta_a, of shape (..., P, 2, n) for
    one window, or (..., P, W, 2, n) for W windows, which needs ``window_correlation``: a
    number rho in [0, 1] (the correlation of consecutive windows, SensorArray's
    ``window_correlation``; lag m gets max(0, 1 - m (1 - rho)), so rho = 0 means independent
    windows) or a (W, W) correlation matrix (:func:`window_correlation_matrix`).
    ``noise_sd`` sigma_s (..., 2), Pa, for the normal and tangential axes.

    The structure is exploited: the per-axis Gram matrices of D are formed once at the batch
    shape of D (a shared window whitening, then one batched matrix product) and weighted by
    sigma_s^-2 at the broadcast batch shape of D and ``noise_sd``, so one set of derivatives
    (geometries) can be combined with many noise levels (designs) cheaply. Units of J_ab:
    1 / (unit_a unit_b).
    """
    windowed = window_correlation is not None
    d = check_derivatives(derivatives, windowed)
    sd = check_noise_sd(noise_sd)
    gram = axis_gram(d, windowed, window_correlation)
    return np.einsum("...spq,...s->...pq", gram, 1.0 / sd**2)


# --------------------------------------------------------------------------- Cramer-Rao
def _information(value, name: str = "J") -> np.ndarray:
    j = np.asarray(value, dtype=float)
    if j.ndim < 2 or j.shape[-1] != j.shape[-2] or j.shape[-1] < 1:
        raise ValueError(f"{name} must have shape (..., P, P); got shape {j.shape}")
    if not np.all(np.isfinite(j)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    scale = np.max(np.abs(j), axis=(-2, -1), keepdims=True)
    if np.any(np.abs(j - np.swapaxes(j, -1, -2)) > 1e-8 * scale):
        raise ValueError(f"{name} must be symmetric")
    if np.any(np.diagonal(j, axis1=-2, axis2=-1) < 0.0):
        raise ValueError(f"{name} must be positive semi-definite (a negative diagonal entry)")
    return 0.5 * (j + np.swapaxes(j, -1, -2))


def _scaled_eigen(j: np.ndarray):
    """The unit-diagonal scaling s = diag(J)^-1/2 (1 where the diagonal is 0), the mask of
    zero diagonal entries, and the eigenvalues and eigenvectors of s J s (ascending)."""
    diag = np.diagonal(j, axis1=-2, axis2=-1)
    zero = diag <= 0.0
    s = np.where(zero, 1.0, 1.0 / np.sqrt(np.where(zero, 1.0, diag)))
    jn = j * s[..., :, None] * s[..., None, :]
    lam, v = np.linalg.eigh(jn)
    top = lam[..., -1:]
    if np.any(lam[..., :1] < -1e-8 * np.maximum(top, 0.0) - 1e-300):
        raise ValueError("J must be positive semi-definite (an eigenvalue below -1e-8 of the "
                         "largest after scaling to unit diagonal)")
    return s, zero, lam, v


def _eigen_inverse_diagonal(s, zero, lam, v, rtol: float) -> np.ndarray:
    """diag(J^-1) from :func:`_scaled_eigen`, inf for unidentifiable parameters."""
    top = lam[..., -1:]
    null = (lam <= rtol * top) | (top <= 0.0)
    inv = np.where(null, 0.0, 1.0 / np.where(null, 1.0, lam))
    w2 = v**2
    var = np.einsum("...im,...m->...i", w2, inv) * s**2
    unidentifiable = np.einsum("...im,...m->...i", w2, null.astype(float)) > _NULL_WEIGHT
    return np.where(unidentifiable | zero, np.inf, var)


def _inverse_diagonal(j: np.ndarray, rtol: float) -> np.ndarray:
    """diag(J^-1) with inf for unidentifiable parameters (see the module docstring)."""
    return _eigen_inverse_diagonal(*_scaled_eigen(j), rtol)


def cramer_rao_covariance(J, *, rtol: float = CRB_RTOL, pinv_rtol: float = 1e-12):
    """(``cramer_rao(J)``, J^+) from one eigendecomposition of the unit-diagonal-scaled J.

    J^+ = s (s J s)^+ s, the pseudo-inverse dropping eigenvalues |lambda| <= ``pinv_rtol``
    times the largest |lambda| (numpy.linalg.pinv's rule for a symmetric matrix with rcond
    ``pinv_rtol``), in the units of J^-1: the covariance bound of every linear combination
    of the parameters. For the batched bound rows, which need both (no checks beyond those
    of :func:`cramer_rao`)."""
    j = _information(J)
    s, zero, lam, v = _scaled_eigen(j)
    crb = np.sqrt(_eigen_inverse_diagonal(s, zero, lam, v, rtol))
    size = np.abs(lam)
    keep = size > pinv_rtol * np.max(size, axis=-1, keepdims=True)
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    cov = (v * inv[..., None, :]) @ np.swapaxes(v, -1, -2)
    return crb, cov * s[..., :, None] * s[..., None, :]


def cramer_rao(J, nuisance=True, *, rtol: float = CRB_RTOL) -> np.ndarray:
    """Cramer-Rao bounds sqrt([J^-1]_aa), equation (CR): shape (..., P), units of theta_a.

    ``J`` (..., P, P): Fisher information (:func:`fisher_information`). ``nuisance``:
    True (default): every other parameter is unknown (the DESIGN.md rule); False: every
    other parameter known, 1 / sqrt(J_aa); or a boolean mask of length P, True for the
    parameters estimated jointly (the others are known, their entry is 0). ``rtol``: relative
    eigenvalue threshold in (0, 1) of the unit-diagonal-scaled J below which a direction is
    unidentifiable (inf for each parameter that has weight on it, never a garbage number).
    """
    j = _information(J)
    rtol = require_in_range("rtol", rtol, 0.0, 1.0, high_open=True)
    p = j.shape[-1]
    if nuisance is True:
        return np.sqrt(_inverse_diagonal(j, rtol))
    if nuisance is False:
        diag = np.diagonal(j, axis1=-2, axis2=-1)
        return np.where(diag > 0.0, 1.0 / np.sqrt(np.where(diag > 0.0, diag, 1.0)), np.inf)
    mask = np.asarray(nuisance)
    if mask.dtype != bool or mask.shape != (p,):
        raise ValueError(f"nuisance must be True, False or a boolean mask of length {p} "
                         f"(True: estimated jointly); got {nuisance!r}")
    out = np.zeros(j.shape[:-1])
    idx = np.flatnonzero(mask)
    if idx.size:
        sub = j[..., idx[:, None], idx[None, :]]
        out[..., idx] = np.sqrt(_inverse_diagonal(sub, rtol))
    return out


# --------------------------------------------------------------------------- Van Trees
def van_trees_bound(J_samples, prior_information, weights=None, *,
                    rtol: float = CRB_RTOL) -> np.ndarray:
    """Bayesian RMS bounds sqrt([(E J + J_P)^-1]_aa), equation (VT): shape (..., P).

    ``J_samples`` (..., N, P, P): the Fisher information at N parameter values drawn from
    the prior (sample axis -3); ``prior_information`` J_P (P, P) or broadcastable, in the same
    units (:func:`prior_information_matrix`; zeros for a flat periodic prior); ``weights``
    (N,), optional importance weights (>= 0, not all 0) when the samples come from another
    distribution than the prior (e.g. uniform samples and the cosine-squared prior).
    """
    j = _information(J_samples, "J_samples")
    if j.ndim < 3 or j.shape[-3] < 1:
        raise ValueError(f"J_samples must have shape (..., N, P, P); got shape {j.shape}")
    p = j.shape[-1]
    jp = np.asarray(prior_information, dtype=float)
    try:
        jp = np.broadcast_to(jp, j.shape[:-3] + (p, p))
    except ValueError:
        raise ValueError(f"prior_information must broadcast to (..., {p}, {p}); got shape "
                         f"{jp.shape}") from None
    jp = _information(jp, "prior_information")
    if weights is None:
        mean = j.mean(axis=-3)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (j.shape[-3],) or not np.all(np.isfinite(w)) or np.any(w < 0.0) \
                or not w.sum() > 0.0:
            raise ValueError(f"weights must be {j.shape[-3]} finite numbers >= 0, not all 0")
        mean = np.einsum("n,...npq->...pq", w / w.sum(), j)
    return cramer_rao(mean + jp, True, rtol=rtol)


def cosine_squared_density(x, low: float, high: float) -> np.ndarray:
    """p(x) = (2 / w) cos^2(pi (x - c) / w) on [low, high] (0 outside), 1 / unit of x.

    The smooth stand-in for the uniform prior on [low, high] (module docstring); times w it is
    the importance weight of a sample drawn uniformly on the same interval.
    """
    low, high = _interval(low, high)
    x = np.asarray(x, dtype=float)
    w, c = high - low, 0.5 * (low + high)
    inside = (x >= low) & (x <= high)
    return np.where(inside, (2.0 / w) * np.cos(np.pi * (x - c) / w) ** 2, 0.0)


def cosine_squared_information(low: float, high: float) -> float:
    """J_P = (2 pi / (high - low))^2 of the cosine-squared density, 1 / unit^2."""
    low, high = _interval(low, high)
    return (2.0 * np.pi / (high - low)) ** 2


def prior_information_matrix(supports) -> np.ndarray:
    """Diagonal J_P (P, P) of independent priors: (low, high) gives the cosine-squared prior
    information (2 pi / (high - low))^2, None a flat periodic (or ignored) prior, 0.

    Example for (theta_wall, rp, d, u) of the stored set:
    ``prior_information_matrix([None, (0.0, 0.87), (5.0, 10.0), (200.0, 1000.0)])``.
    """
    out = []
    for i, s in enumerate(supports):
        if s is None:
            out.append(0.0)
            continue
        try:
            low, high = s
        except (TypeError, ValueError):
            raise ValueError(f"supports[{i}] must be None or a pair (low, high); "
                             f"got {s!r}") from None
        out.append(cosine_squared_information(low, high))
    return np.diag(np.asarray(out, dtype=float))


def _recipe(d_range, speed_range, radius, gap):
    d_lo, d_hi = _interval(*d_range)
    u_lo, u_hi = _interval(*speed_range)
    if u_lo < 0.0:
        raise ValueError(f"speed_range must hold flow speeds |u| >= 0 (um/s); got {speed_range}")
    radius = require_positive("radius", radius)
    gap = require_positive("gap", gap)
    if not d_lo / 2.0 - radius > gap:
        raise ValueError(f"d_range must start above 2 (radius + gap) = {2 * (radius + gap)} um "
                         f"(room for the robot); got {d_range}")
    return d_lo, d_hi, u_lo, u_hi, radius, gap


def recipe_prior_information(d_range=(5.0, 10.0), speed_range=(200.0, 1000.0),
                             radius: float = 1.0, gap: float = 0.5,
                             nodes: int = 200) -> np.ndarray:
    """J_P (4, 4) of the smoothed stored-set prior over (theta_wall, rp, d, u), in 1/rad^2,
    1, 1/um^2, 1/(um/s)^2 (module docstring: the cosine-squared smoothing of flowdata's
    recipe with rp uniform on [0, 1 - gap / (d/2 - radius)] given d). ``nodes``: Gauss-Legendre
    points of the d average (200 reach round-off)."""
    d_lo, d_hi, u_lo, u_hi, radius, gap = _recipe(d_range, speed_range, radius, gap)
    nodes = require_count("nodes", nodes, 2)
    x, w = np.polynomial.legendre.leggauss(nodes)
    d = 0.5 * (d_lo + d_hi) + 0.5 * (d_hi - d_lo) * x
    w = w * 0.5 * (d_hi - d_lo) * cosine_squared_density(d, d_lo, d_hi)
    half = d / 2.0 - radius
    r = 1.0 - gap / half
    dr = gap / (2.0 * half**2)
    jp = np.zeros((4, 4))
    jp[1, 1] = (2.0 * np.pi) ** 2 * np.sum(w / r**2)
    jp[1, 2] = jp[2, 1] = -2.0 * np.pi**2 * np.sum(w * dr / r**2)
    jp[2, 2] = (cosine_squared_information(d_lo, d_hi)
                + (4.0 * np.pi**2 / 3.0 + 1.0) * np.sum(w * (dr / r) ** 2))
    jp[3, 3] = cosine_squared_information(u_lo, u_hi)
    return jp


def recipe_prior_weights(rp, d, u, d_range=(5.0, 10.0), speed_range=(200.0, 1000.0),
                         radius: float = 1.0, gap: float = 0.5) -> np.ndarray:
    """Importance weights p_smooth / p_recipe of samples drawn by the recipe (dimensionless,
    mean 1 over the recipe; 0 outside the support): pass them to :func:`van_trees_bound`
    with :func:`recipe_prior_information`. ``rp`` (1), ``d`` (um), ``u`` (um/s, signed)."""
    d_lo, d_hi, u_lo, u_hi, radius, gap = _recipe(d_range, speed_range, radius, gap)
    d = np.asarray(d, dtype=float)
    rp = np.asarray(rp, dtype=float)
    speed = np.abs(np.asarray(u, dtype=float))
    if not (np.all(np.isfinite(rp)) and np.all(np.isfinite(d)) and np.all(np.isfinite(speed))):
        raise ValueError("rp, d and u must be finite")
    r = 1.0 - gap / np.maximum(d / 2.0 - radius, gap)
    inside = (d >= d_lo) & (d <= d_hi) & (rp >= 0.0) & (rp <= r) & (r > 0.0)
    rho = np.where(inside, rp / np.where(r > 0.0, r, 1.0), 0.5)
    return np.where(inside, (d_hi - d_lo) * cosine_squared_density(d, d_lo, d_hi)
                    * cosine_squared_density(rho, 0.0, 1.0)
                    * (u_hi - u_lo) * cosine_squared_density(speed, u_lo, u_hi), 0.0)


def _interval(low, high) -> tuple[float, float]:
    low = require_in_range("low", low, -np.inf, np.inf)
    high = require_in_range("high", high, low, np.inf)
    return low, high
