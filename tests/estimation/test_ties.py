"""Ties decided with a tolerance and a fixed tie-break (noisekit.estimation.ties): a decision
between candidates equal in exact arithmetic does not depend on the last bits of the input."""

import numpy as np
import pytest

from noisekit.estimation.fourier import _maximise_trigonometric_numpy, maximise_trigonometric
from noisekit.estimation.paper.orientation import direction_of_motion, direction_to_wall
from noisekit.estimation.ties import TIE_RTOL, beats, first_best

pytestmark = pytest.mark.reproducibility


def _ulps(x, rng, size=4):
    """x moved by up to ``size`` units in the last place, independently per element."""
    return x + rng.integers(-size, size + 1, np.shape(x)) * np.spacing(np.abs(x))


def test_first_best_and_beats():
    v = np.array([[1.0, 3.0, 3.0 * (1 + 1e-12), 2.0], [0.0, -1.0, 5.0, 5.0 + 1e-3]])
    assert first_best(v).tolist() == [1, 3]  # a tie goes to the first; a real lead wins
    assert first_best(v.T, axis=0).tolist() == [1, 3]
    assert not beats(1.0 + 1e-12, 1.0, 1.0) and beats(1.0 + 1e-9, 1.0, 1.0)
    assert beats(1.0 + 2 * TIE_RTOL, 1.0, 1.0) and not beats(1.0 + TIE_RTOL / 2, 1.0, 1.0)


@pytest.mark.parametrize("k", [2, 3, 5])
def test_equal_lobes_go_to_the_first_whatever_the_rounding(k):
    """cos(k theta) has k equal maxima, at 2 pi j / k: the first (theta = 0) wins for the
    kernel and the numpy reference, under any few-ulp perturbation of the coefficients;
    without the tie band the winner was whichever lobe rounding favoured."""
    rng = np.random.default_rng(k)
    b = np.zeros((200, k + 1), dtype=complex)
    b[:, k] = 1.0
    b[:, 0] = 0.25
    b = _ulps(b.real, rng) + 1j * _ulps(np.zeros_like(b.real), rng)
    for theta in (maximise_trigonometric(b)[0], _maximise_trigonometric_numpy(b)[0]):
        wrapped = np.abs(np.angle(np.exp(1j * theta)))
        assert np.max(wrapped) < 1e-7


def test_mirror_lobes_of_f_t_and_the_sign_rule_are_decided_alike():
    """A pattern whose extreme of f_t has two equal mirror lobes (f_t = cos 2 theta + cos
    4 theta / 2 on the robot's frame, mirror-symmetric about theta = 0: |f_t| peaks at 0 and
    pi equally): every few-ulp perturbation gives the same wall direction, and a zero slope
    of f_n counts as positive (motion at theta_wall - pi/2)."""
    rng = np.random.default_rng(7)
    c = np.zeros((300, 2, 7), dtype=complex)
    c[:, 1, 2] = 0.5
    c[:, 1, 4] = 0.25
    c[:, 0, 2] = 0.5  # f_n = cos 2 theta: zero slope at 0 and pi
    c = _ulps(c.real, rng) + 0j
    wall = direction_to_wall(c)
    assert np.ptp(np.abs(np.angle(np.exp(1j * wall)))) < 1e-7
    motion = direction_of_motion(c, wall)
    assert np.allclose(np.angle(np.exp(1j * (motion - wall + np.pi / 2))), 0.0, atol=1e-7)
