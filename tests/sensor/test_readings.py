"""Statistical checks of simulated readings: Euler-Maruyama and the exact path vs exact theory.

Each assertion helper in ``_stats`` has false-alarm probability ALPHA = 1e-5 for the fixed
seed; a test with c checks therefore has false-alarm probability at most c * 1e-5.
"""

import math

import numpy as np
import pytest
import scipy.stats

from noisekit import SensorDesign, simulate_em, simulate_exact
from noisekit.sensor.euler_maruyama import check_dt, default_dt, stationary_covariance_em
from noisekit.sensor.exact import mean_response
from noisekit.sensor.stress_history import stress_history
from noisekit.sensor.theory import reading_mean, reading_variance
from tests._stats import ALPHA, assert_mean, assert_variance, relative_variance_se

PAPER = SensorDesign.from_coverage(30, 0.5, 1e-6)
OSC = PAPER.oscillator()
TAU = OSC.relaxation_time
#: A step whose stationary-variance bias (0.1 %) is far below the statistical resolution.
FINE_DT = 0.1 * default_dt(OSC)


def check_readings(readings, osc, p, t, start):
    """Mean and variance of calibrated readings against the exact finite-time theory."""
    var = reading_variance(osc, t, start)
    assert_mean(readings.stress, reading_mean(osc, p, t, start), np.sqrt(var))
    assert_variance(readings.stress, var)


# --- exact path: 2 checks per case, false alarm <= 2e-5 each -------------------------------
@pytest.mark.parametrize("start", ["rest", "equilibrium"])
@pytest.mark.parametrize("t", [0.5 * TAU, 2 * TAU, 20 * TAU, 5e-3])
def test_exact_path_matches_theory(start, t):
    r = simulate_exact(OSC, np.full(200_000, 1.0), t, start=start, seed=11)
    check_readings(r, OSC, 1.0, t, start)


def test_exact_path_noise_does_not_depend_on_history():
    # Readings minus the deterministic response have the stress-free variance.
    t = 10 * TAU
    grid = np.linspace(0.0, t, 21)
    values = np.tile(3.0 * np.cos(2 * np.pi * grid / t), (100_000, 1))
    r = simulate_exact(OSC, values, t, times=grid, start="equilibrium", seed=5)
    mean = OSC.calibration * mean_response(OSC, stress_history(values, t, grid), "equilibrium")
    assert_variance(r.stress - mean, reading_variance(OSC, t, "equilibrium"), mean=0.0)


# --- Euler-Maruyama: 2 checks per case --------------------------------------------------------
@pytest.mark.parametrize("start", ["rest", "equilibrium"])
@pytest.mark.parametrize("t_over_tau", [1.0, 3.0])
def test_em_matches_theory_short_times(start, t_over_tau):
    t = t_over_tau * TAU
    r = simulate_em(OSC, np.full(20_000, 1.0), t, dt=FINE_DT, start=start, seed=3)
    check_readings(r, OSC, 1.0, t, start)


@pytest.mark.parametrize("t", [1e-12, 0.5 * default_dt(OSC), 1.5 * default_dt(OSC)])
def test_em_matches_theory_below_two_default_steps(t):
    # Regression: a time spanning fewer than two default steps was one EM step from rest,
    # whose left-point sum gives A = 0 exactly (readings of 0.0 Pa). At least MIN_STEPS = 1000
    # steps leave an O(1e-3) relative error, far below the resolution of 20 000 readings.
    r = simulate_em(OSC, np.full(20_000, 1.0), t, start="rest", seed=8)
    assert r.steps >= 1000
    check_readings(r, OSC, 1.0, t, "rest")


@pytest.mark.slow  # a long validation (python3 -m pytest -m slow): 34 s; the CLI's EM-vs-theory
# checks (tests/test_cli.py) and the short-time ones here stay in the default run
@pytest.mark.parametrize("start", ["rest", "equilibrium"])
def test_em_matches_theory_paper_sensor_5ms(start):
    # The paper's design and averaging time at the default step (7e6 steps per reading).
    r = simulate_em(OSC, np.full(64, 1.0), 5e-3, start=start, seed=8)
    check_readings(r, OSC, 1.0, 5e-3, start)


@pytest.mark.parametrize("stiffness_factor", [0.05, 20.0])
def test_em_matches_theory_other_damping_regimes(stiffness_factor):
    osc = SensorDesign.from_coverage(
        30, 0.5, 1e-6, stiffness=stiffness_factor * PAPER.spring_constant).oscillator()
    # t >> 1/gamma here, so the default step's O(dt/t) reading bias is negligible.
    t = 2 * osc.relaxation_time
    r = simulate_em(osc, np.full(10_000, 2.0), t, seed=4)
    check_readings(r, osc, 2.0, t, "rest")


def test_equipartition():
    # After 20 relaxation times from rest with zero stress: <X^2> = kT/k and <V^2> = kT/m,
    # up to the scheme's own O(dt) bias (0.3 % here, below the 4.4 * 0.45 % resolution).
    # 2 checks against equipartition + 2 against the scheme's exact stationary covariance.
    n = 100_000
    r = simulate_em(OSC, np.zeros(n), 20 * TAU, dt=3 * FINE_DT, seed=21)
    kt = OSC.thermal_energy
    assert_variance(r.position, kt / OSC.stiffness, mean=0.0)
    assert_variance(r.velocity, kt / OSC.mass, mean=0.0)
    p_dt = stationary_covariance_em(OSC, r.dt)
    assert_variance(r.position, p_dt[1, 1], mean=0.0)
    assert_variance(r.velocity, p_dt[0, 0], mean=0.0)


def test_em_and_exact_agree_in_distribution():
    # Kolmogorov-Smirnov, one- and two-sample, each at false-alarm ALPHA.
    t, n = 2 * TAU, 20_000
    em = simulate_em(OSC, np.full(n, 1.0), t, dt=FINE_DT, start="equilibrium", seed=30).stress
    ex = simulate_exact(OSC, np.full(n, 1.0), t, start="equilibrium", seed=31).stress
    law = scipy.stats.norm(reading_mean(OSC, 1.0, t, "equilibrium"),
                           np.sqrt(reading_variance(OSC, t, "equilibrium")))
    assert scipy.stats.kstest(em, law.cdf).pvalue > ALPHA
    assert scipy.stats.ks_2samp(em, ex).pvalue > ALPHA


@pytest.mark.slow  # a long validation: python3 -m pytest -m slow
def test_em_variance_bias_is_first_order():
    # Derived (module euler_maruyama): Var_dt[V] / (kT/m) - 1 = dt (gamma/2 + omega^2/gamma)
    # + O(dt^2). Measure it at three coarse steps; the fitted log-log slope must be 1 within
    # 4.4 standard errors (false alarm 1e-5), and each measured variance must match the
    # scheme's exact stationary covariance (3 checks at 1e-5).
    n = 400_000
    biases = (0.2, 0.1, 0.05)
    dts, measured, errors = [], [], []
    for b in biases:
        dt = b / (OSC.gamma / 2 + OSC.omega2 / OSC.gamma)
        r = simulate_em(OSC, np.zeros(n), 40 * TAU, dt=dt, seed=40, max_bias=0.5)
        v = np.mean(r.velocity**2) / (OSC.thermal_energy / OSC.mass)
        assert_variance(r.velocity, stationary_covariance_em(OSC, r.dt)[0, 0], mean=0.0)
        dts.append(r.dt)
        measured.append(v - 1.0)
        errors.append(np.sqrt(2.0 / n) * v)
    x, y = np.log(dts), np.log(measured)
    w = (np.array(measured) / np.array(errors)) ** 2  # 1 / Var(log bias)
    slope, _ = np.polyfit(x, y, 1, w=np.sqrt(w))
    xm = np.sum(w * x) / np.sum(w)
    slope_se = 1.0 / np.sqrt(np.sum(w * (x - xm) ** 2))
    assert abs(slope - 1.0) < scipy.stats.norm.isf(ALPHA / 2) * slope_se, (slope, slope_se)


def test_em_history_mean_matches_exact_path():
    # Piecewise-linear history: the EM mean (left-point sampling, fine dt) vs exact response.
    t = 8 * TAU
    grid = np.linspace(0.0, t, 9)
    values = np.tile(1.0 + 2.0 * np.sin(2 * np.pi * grid / t), (20_000, 1))
    r = simulate_em(OSC, values, t, times=grid, dt=FINE_DT, start="rest", seed=50)
    mean = OSC.calibration * mean_response(OSC, stress_history(values[:1], t, grid), "rest")[0]
    assert_mean(r.stress, mean, np.sqrt(reading_variance(OSC, t, "rest")))


def test_em_reproducible_whatever_threads_and_chunking():
    stress = np.linspace(0.5, 1.5, 300)
    a = simulate_em(OSC, stress, 3 * TAU, seed=9, threads=1).stress
    b = simulate_em(OSC, stress, 3 * TAU, seed=9, threads=2).stress
    c = simulate_em(OSC, stress, 3 * TAU, seed=9, threads=2, progress=True).stress
    d = simulate_em(OSC, stress[:100], 3 * TAU, seed=9).stress  # a prefix of the batch
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(a[:100], d)
    assert not np.array_equal(a, simulate_em(OSC, stress, 3 * TAU, seed=10).stress)


def test_exact_reproducible():
    a = simulate_exact(OSC, np.ones(1000), 1e-3, seed=1).stress
    np.testing.assert_array_equal(a, simulate_exact(OSC, np.ones(1000), 1e-3, seed=1).stress)


def test_em_refuses_unstable_and_inaccurate_steps():
    with pytest.raises(ValueError, match="unstable"):
        check_dt(OSC, 10.0 / OSC.gamma)
    with pytest.raises(ValueError, match="too coarse"):
        check_dt(OSC, 0.5 / OSC.gamma)
    with pytest.raises(ValueError, match="dt"):
        simulate_em(OSC, np.ones(4), 1e-6, dt=-1.0)
    assert check_dt(OSC, default_dt(OSC)) == default_dt(OSC)
    with pytest.raises(ValueError, match="threads"):
        simulate_em(OSC, np.ones(4), 1e-7, threads=0)


def test_variance_resolution_helper():
    assert relative_variance_se(20_001) == pytest.approx(0.01)


@pytest.mark.parametrize("bad", [dict(time=0.0), dict(time=-1.0), dict(start="hot")])
def test_bad_arguments(bad):
    kwargs = dict(time=1e-6, start="rest") | bad
    for simulate in (simulate_em, simulate_exact):
        with pytest.raises(ValueError, match="time|start"):
            simulate(OSC, np.ones(3), kwargs["time"], start=kwargs["start"])


def test_bad_history_shapes():
    with pytest.raises(ValueError, match="times"):
        simulate_exact(OSC, np.ones((3, 4)), 1e-6, times=np.linspace(0, 2e-6, 4))
    with pytest.raises(ValueError, match="shape"):
        simulate_exact(OSC, np.ones((3, 5)), 1e-6, times=np.linspace(0, 1e-6, 4))
    with pytest.raises(ValueError, match="finite"):
        simulate_exact(OSC, np.array([1.0, np.nan]), 1e-6)


@pytest.mark.parametrize("seed", [True, np.True_, -1, 1.5, "3", 2**63, [1, 2]])
def test_seeds_are_integers_seed_sequences_or_generators(seed):
    """Found by tests/test_fuzz.py: simulate_exact(seed=True) ran with seed 1 (silent
    coercion) and other bad seeds raised numpy's unnamed errors; now all name the seed."""
    osc = SensorDesign(size=1e-7).oscillator()
    with pytest.raises(ValueError, match="seed must be an integer"):
        simulate_exact(osc, [1.0], 5e-3, seed=seed)
    with pytest.raises(ValueError, match="seed must be an integer"):
        simulate_em(osc, [1.0], 1e-9, seed=seed)
    assert simulate_exact(osc, [1.0], 5e-3, seed=np.random.default_rng(1)).stress.shape == (1,)


@pytest.mark.parametrize("stress, times", [
    ("abc", None), ({}, None), ([[1.0, 2.0], [3.0]], None), (True, None), ([1 + 1j], None),
    (np.ones((1, 2)), "abc"), (np.ones((1, 2)), [False, True]),
])
def test_stress_and_times_must_be_real_numbers(stress, times):
    """Found by tests/test_fuzz.py: strings and ragged lists raised numpy's unnamed errors,
    True was taken as 1 Pa and a complex stress lost its imaginary part."""
    osc = SensorDesign(size=1e-7).oscillator()
    name = "stress" if times is None else "times"
    with pytest.raises(ValueError, match=f"{name} must be an array of real numbers"):
        simulate_exact(osc, stress, 5e-3, times=None if times is None else times)


@pytest.mark.parametrize("kwargs, match", [
    (dict(dt=1e-300), "dt must lie in"),  # ran ~1e291 steps (for ever)
    (dict(threads="abc"), "threads must be an integer"),  # "invalid literal for int()"
    (dict(threads=[1]), "threads must be an integer"),
    (dict(max_bias="abc"), "max_bias must"),  # "'>' not supported between ..."
    (dict(dt=1e-11, max_bias=math.nan), "max_bias must"),  # accepted any stable step
    (dict(progress="no"), "progress must be True or False"),  # a truthy string
])
def test_em_options_are_checked(kwargs, match):
    """Found by tests/test_fuzz.py (the comments say what each did before)."""
    with pytest.raises(ValueError, match=match):
        simulate_em(SensorDesign(size=1e-7).oscillator(), [1.0], 1e-9, **kwargs)


def test_an_empty_batch_is_refused():
    """Found by tests/test_fuzz.py: simulate_em of no stress raised 'range() arg 3 must not
    be zero' (simulate_exact returned no readings)."""
    osc = SensorDesign(size=1e-7).oscillator()
    for simulate in (simulate_exact, simulate_em):
        with pytest.raises(ValueError, match="stress must hold at least one value"):
            simulate(osc, [], 1e-9)


def test_em_cost_guard_refuses_a_long_job_before_any_step(monkeypatch):
    """Issue 20: a job that ``noisekit simulate`` refuses (10 trials of 10 s: about 3e3
    s on one thread) ran silently from the API. Now simulate_em refuses an estimate above
    max_seconds (default: the command line's budget) before any step, naming max_seconds,
    with simulate_exact and max_seconds=None as the ways out. The estimate is made to
    exceed the budget by a slower assumed kernel, so that a missing guard fails the test
    at once instead of integrating for hours."""
    import noisekit.cli
    from noisekit.sensor import euler_maruyama as em

    assert em.MAX_SECONDS == noisekit.cli.BUDGET_SECONDS
    assert em.em_seconds(PAPER.oscillator(), 10, 10.0, threads=1) > 4 * em.MAX_SECONDS
    monkeypatch.setattr(em, "STEPS_PER_SECOND", 1.0)  # 4 x 1000 steps: "4000 s"
    with pytest.raises(ValueError, match=r"would take about 4e\+03 s, above max_seconds=600") \
            as exc:
        simulate_em(OSC, np.ones(4), 1e-7, threads=1)
    assert "simulate_exact" in str(exc.value) and "max_seconds=None" in str(exc.value)
    assert simulate_em(OSC, np.ones(4), 1e-7, threads=1, max_seconds=None).stress.size == 4
    for bad in (0, -1.0, math.nan, "600"):
        with pytest.raises(ValueError, match="max_seconds must"):
            simulate_em(OSC, np.ones(4), 1e-7, max_seconds=bad)


def test_em_cost_guard_leaves_the_readings_unchanged():
    """The guard only refuses: a run it allows, and the same run with it lifted, give the
    same readings bit for bit."""
    stress = np.linspace(-1.0, 2.0, 130)
    a = simulate_em(OSC, stress, 3 * TAU, seed=12)
    b = simulate_em(OSC, stress, 3 * TAU, seed=12, max_seconds=None)
    c = simulate_em(OSC, stress, 3 * TAU, seed=12, max_seconds=1e6)
    assert np.array_equal(a.stress, b.stress) and np.array_equal(a.stress, c.stress)
    assert np.array_equal(a.velocity, b.velocity) and a.steps == b.steps
