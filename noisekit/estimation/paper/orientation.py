"""Direction to the wall and direction of motion (paper, sections "Robot Orientation" and
appendix "Estimating the Direction of Motion").

Angles are in rad from the robot's front, counterclockwise (theta, DESIGN.md).
"""

from __future__ import annotations

import numpy as np

from ..fourier import check_coefficients, interpolate_derivative, trigonometric_extremes
from ..ties import beats

__all__ = ["direction_to_wall", "direction_of_motion", "angle_error"]


def _component_polynomial(c: np.ndarray, s: int) -> np.ndarray:
    """b_k of f_s(theta) = Re sum_k b_k exp(-i k theta): b_0 = c_0, b_k = 2 c_k."""
    c = c[..., s, :]
    return np.concatenate([c[..., :1], 2.0 * c[..., 1:]], axis=-1)


def direction_to_wall(c, *, check: bool = True) -> np.ndarray:
    """theta_wall: the angle maximising |f_t(theta)| of the interpolation (equation
    "interpolation"), found continuously, not restricted to sensor positions. Lobes equal
    within ``TIE_RTOL`` (:mod:`.ties`; the mirror lobes of a window-averaged pattern) go to
    the first in angle from theta = 0, and a tie between the largest f_t and the most
    negative one to the largest f_t.

    ``c``: Fourier coefficients (..., 2, M + 1). For a circular robot the surface normal there
    points at the nearest wall. Returns rad in [0, 2 pi), shape (...). ``check=False``: ``c``
    checked by the caller.
    """
    return _direction_to_wall(check_coefficients(c) if check else c)


def _direction_to_wall(c: np.ndarray) -> np.ndarray:
    b = _component_polynomial(c, 1)
    # the largest f_t and the most negative one (the maximum of -f_t), from one grid; a
    # tie (within TIE_RTOL of sum |b_k|, the largest |f_t| possible) goes to the largest f_t
    theta_max, f_max, theta_min, f_min = trigonometric_extremes(b)
    scale = np.sum(np.abs(b), axis=-1)
    return np.where(beats(f_min, f_max, scale), theta_min, theta_max)


def direction_of_motion(c, theta_wall=None, *, check: bool = True) -> np.ndarray:
    """theta_wall - s pi/2 with s = sign(d f_n / d theta) at theta_wall (appendix "Estimating
    the Direction of Motion"; DESIGN.md: the rule holds with this s for either turning sense).
    A slope within ``TIE_RTOL`` of the largest possible one (:mod:`.ties`) counts as
    positive.

    Returns rad in [0, 2 pi), shape (...). ``check=False``: ``c`` checked by the caller.
    """
    if check:
        c = check_coefficients(c)
    if theta_wall is None:
        theta_wall = _direction_to_wall(c)
    return _direction_of_motion(c, np.asarray(theta_wall, dtype=float))


def _direction_of_motion(c: np.ndarray, theta_wall: np.ndarray) -> np.ndarray:
    slope = interpolate_derivative(c, theta_wall[..., None, None], 1, check=False)[..., 0, 0]
    # s = sign(slope); a slope within TIE_RTOL of the largest possible one, sum_k k |b_k|
    # of f_n, is a tie and counts as positive
    b = _component_polynomial(c, 0)
    scale = np.sum(np.arange(b.shape[-1]) * np.abs(b), axis=-1)
    sign = np.where(beats(0.0, slope, scale), -1.0, 1.0)
    return np.mod(theta_wall - sign * (np.pi / 2.0), 2.0 * np.pi)


def angle_error(estimate, truth) -> np.ndarray:
    """Signed difference estimate - truth wrapped to [-pi, pi) (rad)."""
    return np.mod(np.asarray(estimate) - np.asarray(truth) + np.pi, 2.0 * np.pi) - np.pi
