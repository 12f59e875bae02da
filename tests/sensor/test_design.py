"""Design objects: the paper's numbers, the fluctuation-dissipation relations, bad input."""

import math

import pytest

from noisekit import Fluid, SensorDesign
from noisekit.sensor.constants import BOLTZMANN, SHAPE_FACTORS


def paper_design(**kw):
    return SensorDesign.from_coverage(30, 0.5, 1e-6, **kw)


def test_paper_sensor_parameters():
    # Paper, appendix "Sensor Noise": gamma ~ 3.8e7 /s, damping time 1/gamma ~ 30 ns.
    d = paper_design()
    assert 3.6e7 <= d.gamma() <= 4.0e7
    assert 26e-9 <= d.damping_time() <= 30e-9
    assert d.size == pytest.approx(math.sqrt(4 * math.pi * 1e-12 * 0.5 / 30), rel=1e-15)


def test_derived_properties_follow_their_definitions():
    d = SensorDesign(size=2e-7, shape_normal="sphere", shape_tangential="disk-edge-on",
                     density=1500.0, stiffness=0.02, fluid=Fluid(300.0, 2e-3))
    m = 1500.0 * 2e-7**3
    assert d.mass == pytest.approx(m, rel=1e-15)
    assert d.gamma("normal") == pytest.approx(3 * math.pi * 2e-3 * 2e-7 / m, rel=1e-15)
    assert d.gamma("tangential") == pytest.approx(16 / 3 * 2e-3 * 2e-7 / m, rel=1e-15)
    kt = BOLTZMANN * 300.0
    assert d.sigma() ** 2 == pytest.approx(2 * kt * d.gamma() / m, rel=1e-14)
    assert d.natural_frequency == pytest.approx(math.sqrt(0.02 / m), rel=1e-15)
    assert d.rms_displacement == pytest.approx(math.sqrt(kt / 0.02), rel=1e-15)
    osc = d.oscillator("tangential")
    assert osc.calibration * osc.alpha(1.0) / osc.omega2 == pytest.approx(1.0, rel=1e-14)


def test_default_stiffness_is_critical_damping():
    d = paper_design()
    lam1, lam2 = d.oscillator().eigenvalues
    assert lam1 == pytest.approx(lam2, rel=1e-7)  # double root
    assert d.relaxation_time() == pytest.approx(2.0 / d.gamma(), rel=1e-7)


def test_relaxation_time_overdamped_limit():
    # Strongly overdamped: the slow rate is omega^2 / gamma to first order in omega^2/gamma^2.
    base = paper_design()
    k = base.mass * base.gamma() ** 2 * 1e-4
    d = paper_design(stiffness=k)
    rate = d.natural_frequency**2 / d.gamma()
    assert 1.0 / d.relaxation_time() == pytest.approx(rate, rel=2e-4)


def test_reading_noise_is_equilibrium_formula():
    d = paper_design()
    osc = d.oscillator()
    direct = osc.calibration * osc.sigma / (osc.omega2 * math.sqrt(5e-3))
    assert d.reading_noise(5e-3) == pytest.approx(direct, rel=1e-13)


def test_named_shape_factors():
    assert SHAPE_FACTORS["sphere"] == pytest.approx(3 * math.pi)
    assert SensorDesign(size=1e-7, shape_normal="disk-face-on").shape_normal == 8.0


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: Fluid(temperature=0.0), "temperature"),
        (lambda: Fluid(temperature=-5.0), "temperature"),
        (lambda: Fluid(viscosity=0.0), "viscosity"),
        (lambda: SensorDesign(size=0.0), "size"),
        (lambda: SensorDesign(size=-1e-7), "size"),
        (lambda: SensorDesign(size=float("nan")), "size"),
        (lambda: SensorDesign(size=1e-7, density=0.0), "density"),
        (lambda: SensorDesign(size=1e-7, stiffness=-1.0), "stiffness"),
        (lambda: SensorDesign(size=1e-7, shape_normal=0.0), "shape"),
        (lambda: SensorDesign(size=1e-7, shape_normal="cube"), "shape"),
        # found by tests/test_fuzz.py: g = 1e-300 gave a ZeroDivisionError, 1e300 an overflow
        (lambda: SensorDesign(size=1e-7, shape_normal=1e-300), "shape"),
        (lambda: SensorDesign(size=1e-7, shape_tangential=1e300), "shape"),
        (lambda: SensorDesign.from_coverage(0, 0.5), "count"),
        (lambda: SensorDesign.from_coverage(30, 0.0), "coverage"),
        (lambda: SensorDesign.from_coverage(30, 1.5), "coverage"),
        (lambda: SensorDesign.from_coverage(30, 0.5, robot_radius=0.0), "robot_radius"),
        (lambda: SensorDesign(size=1e-7).gamma("diagonal"), "axis"),
    ],
)
def test_bad_input_names_parameter(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_full_coverage_is_allowed():
    assert SensorDesign.from_coverage(1, 1.0, 1e-6).size == pytest.approx(2 * math.sqrt(math.pi)
                                                                          * 1e-6)


def test_relaxation_time_of_a_very_soft_spring():
    """Found by tests/test_fuzz.py: with omega^2 << gamma^2 the slow root -gamma/2 +
    sqrt(gamma^2/4 - omega^2) cancelled to 0 (ZeroDivisionError); it is -omega^2/gamma."""
    d = SensorDesign(size=1e-2, density=1e5, stiffness=1e-12, fluid=Fluid(1e-3, 1e3))
    osc = d.oscillator()
    assert osc.relaxation_time == pytest.approx(osc.gamma / osc.omega2, rel=1e-12)


@pytest.mark.parametrize("osc", [None, "abc", 1.0, SensorDesign(size=1e-7)])
def test_entries_taking_an_oscillator_refuse_anything_else(osc):
    """Found by tests/test_fuzz.py: a SensorDesign (or None) passed for the oscillator gave
    AttributeError deep inside; now a ValueError naming osc, with a hint for a design."""
    from noisekit import reading_mean, reading_variance, simulate_em, simulate_exact, snr_exact

    for call in (lambda: reading_mean(osc, 1.0, 5e-3), lambda: reading_variance(osc, 5e-3),
                 lambda: snr_exact(osc, 1.0, 5e-3), lambda: simulate_exact(osc, [1.0], 5e-3),
                 lambda: simulate_em(osc, [1.0], 1e-9)):
        with pytest.raises(ValueError, match="osc must be an Oscillator"):
            call()


def test_oscillator_fields_must_be_positive_numbers():
    osc = SensorDesign(size=1e-7).oscillator()
    for bad in (0.0, -1.0, float("nan"), "abc", None):
        with pytest.raises(ValueError, match="gamma"):
            type(osc)(**{**osc.__dict__, "gamma": bad})
