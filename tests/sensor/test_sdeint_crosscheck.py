"""Cross-check of the numba Euler-Maruyama kernel against ``sdeint.itoEuler``.

Same SDE (paper eq. "noise"), same step and the very same Wiener increments: the block's
random stream is replayed with numpy (numba's Generator.standard_normal reproduces numpy's
sequence), so both integrators must agree to rounding. A second check compares them in
distribution with independent noise.
"""

import numpy as np
import pytest
import scipy.stats

from tests._stats import ALPHA

sdeint = pytest.importorskip("sdeint")

from noisekit import SensorDesign, simulate_em  # noqa: E402
from noisekit.sensor.euler_maruyama import block_generators  # noqa: E402

OSC = SensorDesign.from_coverage(30, 0.5, 1e-6, stiffness=3e-2).oscillator()


def drift(p):
    a = OSC.alpha(p)
    return lambda y, t: np.array([a - OSC.gamma * y[0] - OSC.omega2 * y[1], y[0], y[1]])


def noise(y, t):
    return np.array([[OSC.sigma], [0.0], [0.0]])


@pytest.mark.parametrize("p", [0.0, 1.0, -2.5])
def test_same_wiener_increments_same_path(p):
    t = 4 * OSC.relaxation_time
    ours = simulate_em(OSC, np.array([p]), t, seed=17)
    n = ours.steps
    xi = block_generators(17, 1)[0].standard_normal(n)
    tspan = np.linspace(0.0, t, n + 1)
    path = sdeint.itoEuler(drift(p), noise, np.zeros(3), tspan,
                           dW=(xi * np.sqrt(ours.dt))[:, None])
    v, x, a = path[-1]
    assert ours.velocity[0] == pytest.approx(v, rel=1e-9, abs=1e-12 * OSC.sigma)
    assert ours.position[0] == pytest.approx(x, rel=1e-9, abs=1e-9 * OSC.rms_displacement)
    assert ours.displacement[0] * t == pytest.approx(a, rel=1e-9)


def test_same_law_with_independent_noise():
    # Two-sample KS between 300 sdeint paths and 300 kernel paths: false alarm ALPHA.
    t, n_paths = 2 * OSC.relaxation_time, 300
    ours = simulate_em(OSC, np.ones(n_paths), t, seed=1)
    tspan = np.linspace(0.0, t, ours.steps + 1)
    rng = np.random.default_rng(2)
    theirs = np.array([sdeint.itoEuler(drift(1.0), noise, np.zeros(3), tspan,
                                       generator=rng)[-1, 2] for _ in range(n_paths)])
    assert scipy.stats.ks_2samp(ours.displacement * t, theirs).pvalue > ALPHA
