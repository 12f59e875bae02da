"""noisekit: thermal-noise design of the stress sensors of microscopic robots.

Layers, bottom up:

* physics and numerics: ``design``, ``propagator``, ``theory``, ``snr``, ``response``,
  ``patterns``; integrators ``euler_maruyama``, ``exact``; the sensor array
  ``sensor_array``;
* estimation: ``fourier``, ``orientation``, ``pca``, ``regression``, ``angular_velocity``,
  ``speed``, ``navigation`` (the fitted ``NavigationEstimator``), ``evaluation``;
* pipelines: ``flow`` (the stored flow set, via ``flowdata.load``), ``reproduce``,
  ``montecarlo``, ``sweep``, ``tables``;
* presentation: ``reproduction_report``, ``design_report``, ``main_report``, ``cli``.

See ``../shared/DESIGN.md`` for conventions. SI units in the sensor model; the flow side
(stresses in Pa, lengths in um, speeds in um/s) keeps flowdata's units.
"""

from .design import Fluid, Oscillator, SensorDesign
from .euler_maruyama import simulate_em
from .exact import simulate_exact
from .navigation import NavigationEstimator
from .readings import Readings
from .sensor_array import SensorArray
from .snr import snr_exact, snr_monte_carlo, snr_multiple, snr_single
from .theory import reading_mean, reading_variance

__version__ = "0.1.0"

__all__ = [
    "Fluid",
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
