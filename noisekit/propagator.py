"""Exact Gaussian transition of the sensor SDE over a step of any length (paper eq. "noise").

For constant drive alpha over a step h the linear SDE

    dV = (-gamma V - omega^2 X + alpha) dt + sigma dW,   dX = V dt,   dA = X dt

has a Gaussian transition (Gillespie, Phys. Rev. E 54, 2084 (1996) for the OU process and its
integral; Norrelykke & Flyvbjerg, Phys. Rev. E 83, 041103 (2011) for the oscillator). We
compute it without the integrator A ever entering a matrix exponential, which is what makes
long steps (gamma h ~ 1e5) safe from overflow. Integrating the V equation over the step gives
the exact identity

    omega^2 (A_h - A_0) = -(V_h - V_0) - gamma (X_h - X_0) + integral(alpha) + sigma W_h,   (*)

so A follows from the stable 2D (V, X) process and the Wiener increment W_h, whose joint
law is Gaussian with

    E = exp(J h),  J = [[-gamma, -omega^2], [1, 0]],
    Cov[(V, X)_h] = P - E P E^T  (P = diag(kB T/m, kB T/k), the equilibrium covariance),
    Cov[(V, X)_h, W_h] = sigma J^-1 (E - I) e_1,   Var W_h = h.

A linear drive alpha_0 + beta s inside the step adds J^-1 (E - I) e_1 alpha_0 +
J^-2 (E - I - J h) e_1 beta to the mean of (V, X) and h alpha_0 + beta h^2 / 2 to the
integral in (*).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .design import Oscillator


@dataclass(frozen=True)
class Transition:
    """Exact one-step law of the state y = (V, X, A): y_h ~ N(Phi y_0 + b0 alpha_0 + b1 beta, Q).

    ``b0`` is the response to a constant drive alpha_0 (m/s^2) and ``b1`` to a drive slope
    beta (m/s^3) inside the step; ``Q`` is the covariance of the thermal noise, which does not
    depend on the drive.
    """

    step: float
    phi: np.ndarray  # (3, 3)
    b0: np.ndarray  # (3,)
    b1: np.ndarray  # (3,)
    cov: np.ndarray  # (3, 3)


def transition(osc: Oscillator, step: float) -> Transition:
    """The exact Gaussian transition of ``osc`` over ``step`` seconds (see module docstring)."""
    h = float(step)
    gamma, w2 = osc.gamma, osc.omega2
    jac = np.array([[-gamma, -w2], [1.0, 0.0]])
    e = scipy.linalg.expm(jac * h)
    eye = np.eye(2)
    jinv = np.array([[0.0, 1.0], [-1.0 / w2, -gamma / w2]])  # inverse of jac
    e1 = np.array([1.0, 0.0])
    g0 = jinv @ ((e - eye) @ e1)  # response of (V, X) to unit constant drive
    g1 = jinv @ (jinv @ ((e - eye - jac * h) @ e1))  # response to unit drive slope

    # A row from identity (*): omega^2 (A_h - A_0) = -(dV) - gamma (dX) + int alpha + sigma W.
    row_a = np.array([-(e[0, 0] - 1.0) - gamma * e[1, 0], -e[0, 1] - gamma * (e[1, 1] - 1.0)]) / w2
    phi = np.zeros((3, 3))
    phi[:2, :2] = e
    phi[2, :2] = row_a
    phi[2, 2] = 1.0
    b0 = np.array([g0[0], g0[1], (h - g0[0] - gamma * g0[1]) / w2])
    b1 = np.array([g1[0], g1[1], (0.5 * h * h - g1[0] - gamma * g1[1]) / w2])

    p = osc.stationary_covariance
    c = np.zeros((3, 3))  # covariance of (xi_V, xi_X, W_h)
    c[:2, :2] = p - e @ p @ e.T
    c[:2, 2] = c[2, :2] = osc.sigma * g0
    c[2, 2] = h
    t = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0 / w2, -gamma / w2, osc.sigma / w2]])
    cov = t @ c @ t.T
    return Transition(step=h, phi=phi, b0=b0, b1=b1, cov=0.5 * (cov + cov.T))


def van_loan_covariance(osc: Oscillator, step: float) -> np.ndarray:
    """Noise covariance of (V, X, A) over ``step`` by Van Loan's matrix exponential.

    C. F. Van Loan, IEEE Trans. Autom. Control 23, 395 (1978): with F the 3x3 drift matrix
    and G = sigma e_1, exp([[-F, G G^T], [0, F^T]] h) = [[., M12], [0, M22]] and
    Q = M22^T M12. An independent second method for :func:`transition`; it overflows for
    gamma h >~ 700, so it serves only short steps (tests, cross-checks).
    """
    gamma, w2 = osc.gamma, osc.omega2
    f = np.array([[-gamma, -w2, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    gg = np.zeros((3, 3))
    gg[0, 0] = osc.sigma**2
    block = np.zeros((6, 6))
    block[:3, :3] = -f
    block[:3, 3:] = gg
    block[3:, 3:] = f.T
    m = scipy.linalg.expm(block * step)
    q = m[3:, 3:].T @ m[:3, 3:]
    return 0.5 * (q + q.T)
