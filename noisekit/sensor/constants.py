"""Physical constants and named sensor shape factors (SI units)."""

import math

#: Boltzmann's constant, J/K (exact, 2019 SI).
BOLTZMANN = 1.380649e-23

#: Density of water, kg/m^3 (paper, table "fluid parameters").
WATER_DENSITY = 1.0e3

#: Dimensionless drag factors g in f_drag = g * eta * s * v (paper, appendix "Sensor Noise";
#: Berg, Random Walks in Biology, 1993). s is the sphere's or disk's diameter.
SHAPE_FACTORS = {
    "sphere": 3.0 * math.pi,
    "disk-face-on": 8.0,
    "disk-edge-on": 16.0 / 3.0,
}

#: Micrometres per metre: the one place where flow units (um) meet noise units (m).
MICROMETRE = 1.0e-6

#: The paper's robot radius r, m (a disk in 2D; the stored flow set's ``radius_um``).
ROBOT_RADIUS = 1.0e-6

#: The same radius in flow units, um.
ROBOT_RADIUS_UM = 1.0

#: The paper's reference design (its SNR example, section "Sensor Noise"): n = 30 sensors
#: covering a fraction 0.5 of the robot's surface, shape factor g = 8 (a disk face-on) on
#: both axes. ``SensorDesign.reference()`` builds it.
REFERENCE_COUNT = 30
REFERENCE_COVERAGE = 0.5
REFERENCE_SHAPE = 8.0
