"""noisekit: thermal-noise design of the stress sensors of microscopic robots.

Layers, bottom up: design objects and physics (``design``, ``propagator``, ``theory``,
``snr``), integrators (``euler_maruyama``, ``exact``), presentation (``cli``).
See ``../shared/DESIGN.md`` for conventions; SI units throughout this package.
"""

from .design import Fluid, Oscillator, SensorDesign
from .euler_maruyama import simulate_em
from .exact import simulate_exact
from .readings import Readings
from .snr import snr_exact, snr_monte_carlo, snr_multiple, snr_single
from .theory import reading_mean, reading_variance

__version__ = "0.1.0"

__all__ = [
    "Fluid",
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
