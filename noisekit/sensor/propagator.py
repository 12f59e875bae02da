"""Exact Gaussian transition of the sensor SDE over a step of any length (paper eq. "noise").

The state y = (V, X, A) obeys the linear SDE dy = (F y + e_1 alpha(t)) dt + sigma e_1 dW with

    F = [[-gamma, -omega^2, 0], [1, 0, 0], [0, 1, 0]],

so over a step h its law is Gaussian (Gillespie, Phys. Rev. E 54, 2084 (1996) for the OU
process and its integral; Norrelykke & Flyvbjerg, Phys. Rev. E 83, 041103 (2011) for the
oscillator in a heat bath): y_h ~ N(Phi y_0 + b0 alpha_0 + b1 beta, Q) for a drive
alpha_0 + beta s inside the step, with Phi = exp(F h),
b0 = int_0^h exp(F u) e_1 du, b1 = int_0^h exp(F u) e_1 (h - u) du and
Q = sigma^2 int_0^h exp(F u) e_1 e_1^T exp(F^T u) du.

Numerics. Steps range from far below the damping time to 1e5 damping times, where Van Loan's
block exponential overflows and closed forms lose digits to cancellation. We therefore take
a short base step h_0 = h / 2^m with max(gamma, omega) h_0 <= 1, where the augmented matrix
exponential (for Phi, b0, b1) and Van Loan's construction (for Q; C. F. Van Loan, IEEE Trans.
Autom. Control 23, 395 (1978)) are accurate to rounding, and double it m times with the exact
composition rules

    Phi(2h) = Phi(h)^2,            Q(2h) = Q(h) + Phi(h) Q(h) Phi(h)^T,
    b0(2h) = Phi(h) b0(h) + b0(h), b1(2h) = Phi(h) b1(h) + b1(h) + h b0(h).

Every doubling adds positive semi-definite terms, so no cancellation builds up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .design import Oscillator


@dataclass(frozen=True)
class Transition:
    """Exact one-step law of the state y = (V, X, A): y_h ~ N(Phi y_0 + b0 alpha_0 + b1 beta, Q).

    ``b0`` is the response to a constant drive alpha_0 (m/s^2) and ``b1`` to a drive slope
    beta (m/s^3) inside the step; ``cov`` (Q) is the covariance of the thermal noise, which
    does not depend on the drive.
    """

    step: float
    phi: np.ndarray  # (3, 3)
    b0: np.ndarray  # (3,)
    b1: np.ndarray  # (3,)
    cov: np.ndarray  # (3, 3)


def drift_matrix(osc: Oscillator) -> np.ndarray:
    """F of eq. "noise" for the state (V, X, A), 1/s and 1/s^2."""
    return np.array([[-osc.gamma, -osc.omega2, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _short_step(osc: Oscillator, h: float) -> Transition:
    f = drift_matrix(osc)
    aug = np.zeros((5, 5))  # exp([[F, e1, 0], [0, 0, 1], [0, 0, 0]] h) holds Phi, b0, b1
    aug[:3, :3] = f
    aug[0, 3] = 1.0
    aug[3, 4] = 1.0
    e = scipy.linalg.expm(aug * h)
    return Transition(step=h, phi=e[:3, :3], b0=e[:3, 3].copy(), b1=e[:3, 4].copy(),
                      cov=van_loan_covariance(osc, h))


def transition(osc: Oscillator, step: float) -> Transition:
    """The exact Gaussian transition of ``osc`` over ``step`` seconds (see module docstring)."""
    h = float(step)
    rate = max(osc.gamma, osc.omega)
    doublings = max(0, math.ceil(math.log2(rate * h))) if rate * h > 1.0 else 0
    tr = _short_step(osc, h / 2.0**doublings)
    phi, b0, b1, q, hc = tr.phi, tr.b0, tr.b1, tr.cov, tr.step
    for _ in range(doublings):
        b1 = phi @ b1 + b1 + hc * b0
        b0 = phi @ b0 + b0
        q = q + phi @ q @ phi.T
        phi = phi @ phi
        hc = 2.0 * hc
    return Transition(step=h, phi=phi, b0=b0, b1=b1, cov=0.5 * (q + q.T))


def van_loan_covariance(osc: Oscillator, step: float) -> np.ndarray:
    """Noise covariance Q of (V, X, A) over ``step`` by Van Loan's block exponential.

    exp([[-F, G G^T], [0, F^T]] h) = [[., M12], [0, M22]] gives Q = M22^T M12, G = sigma e_1.
    Accurate for max(gamma, omega) h <~ 1; it overflows for gamma h >~ 700.
    """
    f = drift_matrix(osc)
    block = np.zeros((6, 6))
    block[:3, :3] = -f
    block[0, 3] = osc.sigma**2
    block[3:, 3:] = f.T
    m = scipy.linalg.expm(block * step)
    q = m[3:, 3:].T @ m[:3, 3:]
    return 0.5 * (q + q.T)
