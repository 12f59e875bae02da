"""Design objects: the fluid and the sensor (paper, appendix "Sensor Noise"). SI units throughout.

A sensor of size ``s`` (m) is a damped mechanical oscillator of mass ``m = rho s^3`` whose
viscous drag ``g eta s v`` sets the damping rate ``gamma = g eta s / m`` and, through the
fluctuation-dissipation theorem, the noise amplitude ``sigma = sqrt(2 kB T gamma / m)``.
Each sensor site measures two axes (normal and tangential stress) with their own shape
factor ``g`` and independent noise; :meth:`SensorDesign.oscillator` returns the SDE
parameters of one axis as an :class:`Oscillator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..validation import require_count, require_in_range, require_physical, require_positive
from .constants import (
    BOLTZMANN,
    REFERENCE_COUNT,
    REFERENCE_COVERAGE,
    REFERENCE_SHAPE,
    ROBOT_RADIUS,
    SHAPE_FACTORS,
    WATER_DENSITY,
)

AXES = ("normal", "tangential")


@dataclass(frozen=True)
class Fluid:
    """The fluid around the robot.

    Parameters
    ----------
    temperature : float
        Absolute temperature T, K (default 310 K, body temperature).
    viscosity : float
        Dynamic viscosity eta, Pa s (default 1e-3 Pa s, water/plasma).
    """

    temperature: float = 310.0
    viscosity: float = 1.0e-3

    def __post_init__(self):
        require_physical("temperature", self.temperature)
        require_physical("viscosity", self.viscosity)

    @property
    def thermal_energy(self) -> float:
        """kB T, J."""
        return BOLTZMANN * self.temperature


def shape_factor(value: float | str) -> float:
    """Resolve a shape factor g given as a number or as one of the names in ``SHAPE_FACTORS``."""
    if isinstance(value, str):
        try:
            return SHAPE_FACTORS[value]
        except KeyError:
            names = ", ".join(sorted(SHAPE_FACTORS))
            raise ValueError(f"shape factor name must be one of {names}; got {value!r}") from None
    return require_physical("shape factor g", value, "shape")


@dataclass(frozen=True)
class Oscillator:
    """SDE parameters of one sensor axis, paper equation "noise" (SI units).

    dV = (-gamma V - omega^2 X + alpha(t)) dt + sigma dW,  dX = V dt,  dA = X dt,
    with alpha = p * area / mass for applied stress p (Pa).
    """

    mass: float  # kg
    gamma: float  # 1/s
    omega: float  # rad/s, natural frequency sqrt(k/m)
    sigma: float  # m/s^1.5, noise amplitude
    stiffness: float  # N/m
    area: float  # m^2, s^2
    thermal_energy: float  # J, kB T

    def __post_init__(self):
        for f in ("mass", "gamma", "omega", "sigma", "stiffness", "area", "thermal_energy"):
            object.__setattr__(self, f, require_positive(f, getattr(self, f)))

    @property
    def omega2(self) -> float:
        """omega^2 = k / m, 1/s^2."""
        return self.omega * self.omega

    @property
    def calibration(self) -> float:
        """Factor k / s^2 (Pa/m) turning a time-averaged displacement A/t into a stress."""
        return self.stiffness / self.area

    def alpha(self, stress):
        """Applied force per unit mass alpha = p s^2 / m, m/s^2, for stress p in Pa."""
        return np.asarray(stress, dtype=float) * (self.area / self.mass)

    @property
    def eigenvalues(self) -> tuple[complex, complex]:
        """Roots of lambda^2 + gamma lambda + omega^2 = 0 (decay rates of the mean), 1/s."""
        disc = self.gamma * self.gamma / 4.0 - self.omega2
        if disc < 0.0:
            root = complex(disc) ** 0.5
            return (-self.gamma / 2.0 + root, -self.gamma / 2.0 - root)
        # Real roots: the slow one from the product omega^2 of the roots, since
        # -gamma/2 + sqrt(disc) cancels to 0 when omega^2 << gamma^2 (a very soft spring).
        fast = -self.gamma / 2.0 - math.sqrt(disc)
        return (complex(self.omega2 / fast), complex(fast))

    @property
    def relaxation_time(self) -> float:
        """Slowest relaxation time of the mean, 1 / min |Re lambda|, s."""
        return 1.0 / min(-lam.real for lam in self.eigenvalues)

    @property
    def stationary_covariance(self) -> np.ndarray:
        """Equilibrium covariance of (V, X): diag(kB T / m, kB T / k) (equipartition)."""
        return np.diag([self.thermal_energy / self.mass, self.thermal_energy / self.stiffness])

    @property
    def rms_displacement(self) -> float:
        """Root-mean-square thermal displacement sqrt(kB T / k), m."""
        return math.sqrt(self.thermal_energy / self.stiffness)


def check_oscillator(osc, name: str = "osc") -> Oscillator:
    """Return ``osc`` if it is an :class:`Oscillator` (e.g. ``SensorDesign.oscillator()``)."""
    if not isinstance(osc, Oscillator):
        hint = " (call its .oscillator())" if isinstance(osc, SensorDesign) else ""
        raise ValueError(f"{name} must be an Oscillator (SensorDesign.oscillator()); got "
                         f"{type(osc).__name__}{hint}")
    return osc


@dataclass(frozen=True)
class SensorDesign:
    """A set of identical stress sensors on a robot (paper, appendix "Sensor Noise").

    Parameters
    ----------
    size : float
        Sensor size s, m (area s^2, volume s^3). Use :meth:`from_coverage` to derive it from
        the count n, surface coverage lambda and robot radius r via s^2 = 4 pi r^2 lambda / n.
    count : int
        Number of sensor sites n on the robot (each measures both stress components).
    shape_normal, shape_tangential : float or str
        Drag shape factor g of each axis (default 8, a disk face-on); names "sphere" (3 pi),
        "disk-face-on" (8), "disk-edge-on" (16/3) are accepted.
    density : float
        Mean density of the oscillator rho, kg/m^3 (default water).
    stiffness : float or None
        Spring constant k, N/m. ``None`` (default) picks critical damping of the normal axis,
        k = m gamma^2 / 4, the stiffest spring that does not ring.
    fluid : Fluid
        Temperature and viscosity of the surrounding fluid.
    """

    size: float
    count: int = 1
    shape_normal: float | str = 8.0
    shape_tangential: float | str = 8.0
    density: float = WATER_DENSITY
    stiffness: float | None = None
    fluid: Fluid = field(default_factory=Fluid)

    def __post_init__(self):
        require_physical("size", self.size)
        require_count("count", self.count, 1)
        object.__setattr__(self, "shape_normal", shape_factor(self.shape_normal))
        object.__setattr__(self, "shape_tangential", shape_factor(self.shape_tangential))
        require_physical("density", self.density)
        if self.stiffness is not None:
            require_physical("stiffness", self.stiffness)
        if not isinstance(self.fluid, Fluid):
            raise ValueError(f"fluid must be a Fluid; got {type(self.fluid).__name__}")

    @classmethod
    def from_coverage(
        cls, count: int = REFERENCE_COUNT, coverage: float = REFERENCE_COVERAGE,
        robot_radius: float = ROBOT_RADIUS, **kwargs
    ) -> SensorDesign:
        """n sensors covering a fraction lambda of a robot of radius r: s^2 = 4 pi r^2 lambda/n."""
        count = require_count("count", count, 1)
        coverage = require_in_range("coverage", coverage, 0.0, 1.0)
        robot_radius = require_physical("robot_radius", robot_radius)
        size = math.sqrt(4.0 * math.pi * robot_radius**2 * coverage / count)
        return cls(size=size, count=count, **kwargs)

    @classmethod
    def reference(cls, **kwargs) -> SensorDesign:
        """The paper's reference design: ``REFERENCE_COUNT`` = 30 sensors covering
        ``REFERENCE_COVERAGE`` = 0.5 of a robot of radius ``ROBOT_RADIUS`` = 1 um, shape
        factor ``REFERENCE_SHAPE`` = 8 on both axes (``kwargs``: other fields, e.g. fluid)."""
        kw = {"shape_normal": REFERENCE_SHAPE, "shape_tangential": REFERENCE_SHAPE, **kwargs}
        return cls.from_coverage(REFERENCE_COUNT, REFERENCE_COVERAGE, ROBOT_RADIUS, **kw)

    # --- derived properties (normal axis unless an axis is named) ---------------------------
    @property
    def area(self) -> float:
        """Sensor area s^2, m^2."""
        return self.size**2

    @property
    def mass(self) -> float:
        """Oscillator mass m = rho s^3, kg."""
        return self.density * self.size**3

    def shape(self, axis: str = "normal") -> float:
        """Shape factor g of ``axis`` ("normal" or "tangential")."""
        if axis == "normal":
            return self.shape_normal
        if axis == "tangential":
            return self.shape_tangential
        raise ValueError(f"axis must be one of {AXES}; got {axis!r}")

    def gamma(self, axis: str = "normal") -> float:
        """Velocity damping rate gamma = g eta s / m, 1/s."""
        return self.shape(axis) * self.fluid.viscosity * self.size / self.mass

    def damping_time(self, axis: str = "normal") -> float:
        """Damping time 1 / gamma, s."""
        return 1.0 / self.gamma(axis)

    @property
    def spring_constant(self) -> float:
        """Stiffness k, N/m (critical damping of the normal axis when not given)."""
        if self.stiffness is not None:
            return float(self.stiffness)
        return self.mass * self.gamma("normal") ** 2 / 4.0

    @property
    def natural_frequency(self) -> float:
        """omega = sqrt(k / m), rad/s."""
        return math.sqrt(self.spring_constant / self.mass)

    def sigma(self, axis: str = "normal") -> float:
        """Noise amplitude sigma = sqrt(2 kB T gamma / m), m s^-3/2 (fluctuation-dissipation)."""
        return math.sqrt(2.0 * self.fluid.thermal_energy * self.gamma(axis) / self.mass)

    def oscillator(self, axis: str = "normal") -> Oscillator:
        """The SDE parameters of one axis of one sensor."""
        return Oscillator(
            mass=self.mass,
            gamma=self.gamma(axis),
            omega=self.natural_frequency,
            sigma=self.sigma(axis),
            stiffness=self.spring_constant,
            area=self.area,
            thermal_energy=self.fluid.thermal_energy,
        )

    def relaxation_time(self, axis: str = "normal") -> float:
        """Slowest relaxation time of the oscillator's mean, s."""
        return self.oscillator(axis).relaxation_time

    @property
    def rms_displacement(self) -> float:
        """Root-mean-square thermal displacement sqrt(kB T / k), m (same for both axes)."""
        return self.oscillator().rms_displacement

    def reading_noise(self, time: float, axis: str = "normal") -> float:
        """Equilibrium-limit standard deviation of one calibrated reading, Pa.

        sqrt(2 kB T g eta / (s^3 t)): equation "signal to noise 2" solved for the noise; valid
        for t much longer than :meth:`relaxation_time` (see ``theory.reading_variance`` for the
        exact finite-time value).
        """
        time = require_physical("time", time)
        g = self.shape(axis)
        return math.sqrt(
            2.0 * self.fluid.thermal_energy * g * self.fluid.viscosity / (self.size**3 * time)
        )
