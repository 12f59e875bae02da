"""The Monte Carlo's estimates do not depend on the last bits of the stored patterns.

The stored vessel-frame modes are perturbed by up to 4 units in the last place (what another
BLAS kernel, or another numpy's exp, does to them) and the Monte Carlo rerun with the same
seed. A flipped decision would move an estimate by a lobe's separation (0.1 rad and more) or
a fit by its basin (1e-3 of rp and more); rounding moves it by eps times the condition of the
readings -> estimate chain. Each estimate must move by at most 1e-7 rad (angles) or 1e-6 of
its column's largest magnitude (measured at most 3e-10 rad and 2e-7 of the scale). Before
the tie band and the descending Gauss-Newton fit, the first case moved a wall direction by
4.5 rad (two mirror lobes, sample 876) and the second a flow speed by 3e4 um/s (a chaotic
fit, sample 842).
"""

import numpy as np
import pytest

from noisekit.study.flow import FlowSet
from noisekit.study.montecarlo import monte_carlo
from noisekit.study.sensor_array import SensorArray
from noisekit.study.sweep import DesignPoint

pytestmark = pytest.mark.reproducibility

ANGLES = ("theta_wall", "theta_motion")
ESTIMATES = ANGLES + ("relative_position", "diameter", "distance_to_wall", "omega", "speed",
                      "flow_speed", "speed_ratio", "p1", "p2")


def _perturbed(flow: FlowSet, seed: int = 123) -> FlowSet:
    rng = np.random.default_rng(seed)
    m = flow.modes

    def ulps(x):
        return x + rng.integers(-4, 5, x.shape) * np.spacing(np.abs(x))

    return FlowSet(flow.samples, ulps(m.real) + 1j * ulps(m.imag), flow.meta)


@pytest.mark.parametrize("time, coverage, noise, realizations", [
    (0.05, 0.5, False, 1),  # turning half a turn: the averaged pattern's mirror lobes
    (20.0, 1.0, True, 10),  # a long turning average: misspecified readings, the fit
    (5e-3, 0.5, True, 5),  # the reference design
])
def test_estimates_move_by_rounding_only(flow, time, coverage, noise, realizations):
    point = DesignPoint(30, time, coverage=coverage, rotation=True)
    array = SensorArray(point.sensor_design(), time, rotation=True, noise=noise)
    kw = dict(realizations=realizations, seed=0, max_samples=80,
              variants=("snapshot", "rotation-aware", "efficient"))
    a = monte_carlo(flow, array, **kw).estimates
    b = monte_carlo(_perturbed(flow), array, **kw).estimates
    for variant, rows in a.groupby("variant"):
        for col in ESTIMATES:
            x, y = rows[col].to_numpy(float), b.loc[rows.index, col].to_numpy(float)
            assert np.array_equal(np.isnan(x), np.isnan(y)), (variant, col)
            ok = ~np.isnan(x)
            if not ok.any():
                continue
            if col in ANGLES:
                moved = np.abs(np.angle(np.exp(1j * (x[ok] - y[ok]))))
                bound = 1e-7
            else:
                moved = np.abs(x[ok] - y[ok])
                bound = 1e-6 * np.max(np.abs(x[ok]))
            assert np.max(moved) <= bound, (variant, col, np.max(moved), bound)
