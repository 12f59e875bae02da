"""Side flips: the error of the ideal test between the true side and the wrong side.

A rotation is only locally identifiable: the pattern of a robot near the vessel's axis is
nearly symmetric under a half turn (DESIGN.md "Information bounds"). The *wrong-side
probability* is the error probability of the ideal likelihood-ratio detector that knows the
pattern's magnitudes (rp, d, |u|, and omega for a turning robot) but not on which side the
wall lies. Noise is Gaussian with the covariance of :mod:`noisekit.estimation.fisher`
(independent sensors and axes, sd sigma_s, windows correlated by C).

The two wrong-side hypotheses, for the robot-frame pattern g(theta) = F(psi + theta):

* ``same sign``, mu_1(theta) = g(theta - pi): the same vessel, position and flow, the robot
  turned by a half turn relative to the vessel (orientation psi + pi). Normal and tangential
  components keep their values (a rotation preserves the normal and the counterclockwise
  tangent). In the robot frame both the wall direction and the direction of motion are off by
  pi. A turning robot turns the same way (omega unchanged).
* ``opposite sign``, mu_2(theta) = -g(theta - pi): the mirror image across the vessel's axis,
  i.e. the robot at -y_c in the same flow with the same orientation. Fore-aft symmetry of
  Stokes flow in a straight vessel (reflection x -> -x with the flow reversed; the stored set
  obeys F_n(pi - phi) = -F_n(phi), F_t(pi - phi) = F_t(phi) to 1e-12) makes the mirrored
  pattern (F_n(-phi), -F_t(-phi)) equal to -F(phi + pi), both components negated. In the
  robot frame the wall is off by pi while the direction of motion is right; the mirror image
  turns the other way (omega -> -omega), which a turning robot can see.

Error probability. Between the truth mu_0 and one alternative mu_a with equal priors, the
ideal (likelihood-ratio, threshold 1) test errs with probability

    P_a = Phi(-delta_a / 2),  delta_a^2 = ||mu_a - mu_0||^2_Sigma
        = sum_s sigma_s^-2 sum_j sum_{w,w'} dmu_{w,s,j} [C^+]_{w w'} dmu_{w',s,j},

the same under either hypothesis (Phi the standard normal distribution function). With
several alternatives the detector errs, given the truth, when any alternative's likelihood
beats the truth's; that probability lies between ``largest`` = max_a P_a (an exact lower
bound: one pair's event is contained in the union) and ``union`` = min(1, sum_a P_a) (the
union bound, an upper bound).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.special import ndtr

from ..sensor.forward import mode_readings, turning_readings
from .fisher import axis_gram, check_derivatives, check_noise_sd

__all__ = ["WrongSide", "wrong_side_probability", "wrong_side_alternatives",
           "turning_wrong_side_alternatives"]


class WrongSide(NamedTuple):
    """Wrong-side probabilities (dimensionless) and distances of the alternatives."""

    union: np.ndarray  # (...): min(1, sum_a P_a), upper bound of the detector's error
    largest: np.ndarray  # (...): max_a P_a, lower bound (exact for one alternative)
    pairwise: np.ndarray  # (..., A): P_a = Phi(-delta_a / 2)
    distance: np.ndarray  # (..., A): delta_a, the Mahalanobis distance


def wrong_side_probability(mu_true, mu_alternatives, noise_sd,
                           window_correlation=None) -> WrongSide:
    """Error probability of the ideal likelihood-ratio test against wrong-side alternatives.

    ``mu_true`` mu_0: mean readings (..., 2, n), or (..., W, 2, n) with ``window_correlation``
    (a number rho in [0, 1] or a (W, W) matrix, as in :func:`~noisekit.estimation.fisher.
    fisher_information`), Pa; ``mu_alternatives``: (A, ...) the A alternatives stacked on a
    leading axis (e.g. :func:`wrong_side_alternatives`), each shaped like ``mu_true`` (or
    broadcastable to it); ``noise_sd`` (..., 2) Pa. Returns :class:`WrongSide`; see the module
    docstring for the equations.
    """
    windowed = window_correlation is not None
    mu0 = np.asarray(mu_true, dtype=float)
    if mu0.ndim < (3 if windowed else 2):
        form = "(..., W, 2, n)" if windowed else "(..., 2, n)"
        raise ValueError(f"mu_true must have shape {form}; got shape {mu0.shape}")
    mu0 = check_derivatives(mu0[None], windowed)[0]
    alt = np.asarray(mu_alternatives, dtype=float)
    if alt.ndim < 1 or alt.shape[0] < 1:
        raise ValueError("mu_alternatives must have a leading axis of A >= 1 alternatives")
    try:
        delta = alt - mu0  # (A, ..., [W,] 2, n)
    except ValueError:
        raise ValueError(f"mu_alternatives (A, ...) must broadcast to mu_true's shape "
                         f"{mu0.shape} after its leading axis; got {alt.shape}") from None
    if delta.ndim != mu0.ndim + 1:
        raise ValueError(f"mu_alternatives must have one more axis than mu_true (the leading "
                         f"A); got {alt.shape} for {mu0.shape}")
    if not np.all(np.isfinite(delta)):
        raise ValueError("mu_alternatives must be finite (no NaN or inf)")
    sd = check_noise_sd(noise_sd)
    core = 4 if windowed else 3
    # the alternatives take the place of the parameters: (..., A, [W,] 2, n)
    delta = np.moveaxis(delta, 0, delta.ndim - core)
    gram = axis_gram(delta, windowed, window_correlation)  # (..., 2, A, A)
    d2 = np.einsum("...saa,...s->...a", gram, 1.0 / sd**2)
    distance = np.sqrt(np.maximum(d2, 0.0))
    pairwise = ndtr(-0.5 * distance)
    return WrongSide(union=np.minimum(1.0, pairwise.sum(axis=-1)),
                     largest=pairwise.max(axis=-1), pairwise=pairwise, distance=distance)


def wrong_side_alternatives(modes, psi, n: int, factor=None) -> np.ndarray:
    """The two wrong-side mean readings of a robot at rest: (2, ..., 2, n), Pa.

    [0]: same sign, g(theta - pi) (readings at orientation psi + pi: mode k times (-1)^k);
    [1]: opposite sign, -g(theta - pi) (the mirror image across the vessel's axis).
    Arguments as for :func:`~noisekit.sensor.forward.mode_readings`.
    """
    mu1 = mode_readings(modes, np.asarray(psi, dtype=float) + np.pi, n, factor)
    return np.stack([mu1, -mu1])


def turning_wrong_side_alternatives(modes, psi, omega, n: int, *, windows: int = 1,
                                    interval=None, time: float,
                                    susceptibility=None) -> np.ndarray:
    """The two wrong-side mean readings of a turning robot: (2, ..., W, 2, n), Pa.

    [0]: the robot turned by pi, turning at omega: readings at psi + pi;
    [1]: the mirror image: negated readings at psi + pi while turning at -omega.
    Arguments as for :func:`~noisekit.sensor.forward.turning_readings`.
    """
    psi1 = np.asarray(psi, dtype=float) + np.pi
    omega = np.asarray(omega, dtype=float)
    kw = dict(windows=windows, interval=interval, time=time, susceptibility=susceptibility)
    return np.stack([turning_readings(modes, psi1, omega, n, **kw),
                     -turning_readings(modes, psi1, -omega, n, **kw)])
