"""noisekit: thermal-noise design of the stress sensors of microscopic robots.

Layers, bottom up (a module never imports one of a higher layer; ``tests/test_layers.py``
enforces it):

* foundation: ``validation`` (checks at the public boundary); atomic writes, checksums and
  the table store are ``reprokit.files`` and ``reprokit.tables``, below both packages;
* ``noisekit.sensor``: one sensor's physics (design, oscillator, exact path, Euler-Maruyama,
  finite-time theory, SNR, response);
* ``noisekit.estimation``: Fourier features and the paper's estimators, the fitted
  ``NavigationEstimator``;
* ``noisekit.study``: the flow set, the sensor array on a turning robot, Monte Carlo, design
  sweeps, the paper reproduction;
* ``noisekit.report``: pages, figures and table files, the main job;
* ``noisekit.cli`` on top.

``flowdata`` (flow solver and stored solutions) sits beside ``noisekit.sensor``: it knows
nothing of noise and never imports noisekit. See ``../shared/DESIGN.md`` for conventions. SI
units in the sensor model; the flow side (stresses in Pa, lengths in um, speeds in um/s) keeps
flowdata's units.
"""

from reprokit.paths import configure_numba_cache

configure_numba_cache()  # compiled kernels go to the per-user cache, not beside the sources

from .estimation.efficient.estimator import EfficientEstimator  # noqa: E402
from .estimation.paper.navigation import NavigationEstimator  # noqa: E402
from .sensor.design import Fluid, Oscillator, SensorDesign  # noqa: E402
from .sensor.euler_maruyama import simulate_em  # noqa: E402
from .sensor.exact import simulate_exact  # noqa: E402
from .sensor.readings import Readings  # noqa: E402
from .sensor.snr import snr_exact, snr_monte_carlo, snr_multiple, snr_single  # noqa: E402
from .sensor.theory import reading_mean, reading_variance  # noqa: E402
from .study.flow import FlowSet, load_flow  # noqa: E402
from .study.montecarlo import monte_carlo  # noqa: E402
from .study.sensor_array import SensorArray  # noqa: E402
from .study.sweep import (  # noqa: E402
    DesignPoint,
    SweepConfig,
    default_grid,
    design_grid,
    run_sweep,
    shortest_times,
)

__version__ = "0.1.0"

__all__ = [
    "DesignPoint",
    "EfficientEstimator",
    "FlowSet",
    "Fluid",
    "SweepConfig",
    "default_grid",
    "design_grid",
    "load_flow",
    "monte_carlo",
    "run_sweep",
    "shortest_times",
    "NavigationEstimator",
    "SensorArray",
    "Oscillator",
    "Readings",
    "SensorDesign",
    "reading_mean",
    "reading_variance",
    "simulate_em",
    "simulate_exact",
    "snr_exact",
    "snr_monte_carlo",
    "snr_multiple",
    "snr_single",
    "__version__",
]
