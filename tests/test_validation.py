"""Validation at the public boundary, once (noisekit.validation and the public entries).

Every public function checks its input and names the parameter; internal calls trust their
callers. The counting test replaces every check of stress or coefficient arrays in every
noisekit module by a counting wrapper and walks one public call through the layers.
"""

import sys

import numpy as np
import pytest

import noisekit
from noisekit.estimation.fitting import fit_on_readings
from noisekit.sensor.design import SensorDesign
from noisekit.study.montecarlo import monte_carlo, snapshot_estimator
from noisekit.study.sensor_array import SensorArray

ARRAY_CHECKS = ("require_stress_array", "check_coefficients", "_check_modes",
                "_finite_motion", "_check_pair")


@pytest.fixture
def count_checks(monkeypatch):
    """Dict check name -> number of calls, over every loaded noisekit module."""
    calls = dict.fromkeys(ARRAY_CHECKS, 0)

    def counting(name, func):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return func(*args, **kwargs)
        return wrapper

    for modname, module in list(sys.modules.items()):
        if modname.split(".")[0] != "noisekit":
            continue
        for name in ARRAY_CHECKS:
            func = getattr(module, name, None)
            if callable(func):
                monkeypatch.setattr(module, name, counting(name, func))
    return calls


def test_one_estimate_checks_each_reading_once(flow, count_checks):
    est = snapshot_estimator(flow, 30)
    ids = flow.split("test").index[:5]
    f0, f1 = flow.stresses(ids, 30), flow.stresses(ids, 30, flow.split("test")["psi"][:5] + 0.1)
    for key in count_checks:
        count_checks[key] = 0
    est.estimate(f0, f1, 5e-3)
    assert count_checks["require_stress_array"] == 2  # f and f_next, at the estimator's door
    assert sum(count_checks.values()) == 2


def test_a_monte_carlo_runs_no_array_check_below_its_door(flow, count_checks):
    array = SensorArray(SensorDesign.from_coverage(30, 0.5, 1e-6), 5e-3)
    monte_carlo(flow, array, realizations=2, max_samples=4)  # fits and caches the estimators
    for key in count_checks:
        count_checks[key] = 0
    monte_carlo(flow, array, realizations=2, max_samples=4)
    assert sum(count_checks.values()) == 0, count_checks


def test_the_public_entries_still_check_their_input(flow):
    est = snapshot_estimator(flow, 30)
    with pytest.raises(ValueError, match="f must be finite"):
        est.estimate(np.full((2, 30), np.nan))
    with pytest.raises(ValueError, match="f_next must have the shape"):
        est.estimate(np.ones((2, 30)) + np.arange(30), np.ones((3, 2, 30)), 1e-3)
    with pytest.raises(ValueError, match="dt must be > 0"):
        est.estimate(np.ones((2, 30)) + np.arange(30), np.ones((2, 30)) + np.arange(30), 0.0)
    array = SensorArray(SensorDesign.from_coverage(30, 0.5, 1e-6), 5e-3)
    modes = flow.modes[:1]
    with pytest.raises(ValueError, match="psi and omega must be finite"):
        array.mean_readings(modes, [np.nan], [1.0])
    with pytest.raises(ValueError, match="modes must have shape"):
        array.mean_readings(modes[:, :1], [0.0], [1.0])
    with pytest.raises(ValueError, match="speed_scale must lie in"):
        array.readings(modes, [0.0], [1.0], 2, 1, speed_scale=-1.0)
    train = flow.split("train").iloc[:20]
    with pytest.raises(ValueError, match="f must have shape"):
        fit_on_readings(train, np.zeros((20, 3, 30)))
    assert noisekit.SensorArray is SensorArray


def test_numpy_booleans_are_booleans_not_numbers():
    """Found by tests/test_fuzz.py: under numpy 2 (numpy.bool_ is named "bool") a numpy bool
    was refused as a flag, and taken as the count 1 or the number 1.0 (silent coercion)."""
    from noisekit.validation import require_bool, require_count, require_physical

    assert require_bool("rotation", np.True_) is True
    assert require_bool("rotation", np.False_) is False
    with pytest.raises(ValueError, match="count must be an integer"):
        require_count("count", np.True_)
    with pytest.raises(ValueError, match="time must be a real number"):
        require_physical("time", np.True_)
    assert not SensorArray(SensorDesign.from_coverage(30, 0.5, 1e-6), 5e-3,
                           rotation=np.False_).rotation  # accepted, not refused


def test_sensor_array_checks_em_dt_modes_motion_and_speed(flow):
    """Found by tests/test_fuzz.py: NaN modes and speed_scale=1e300 gave NaN or infinite
    readings, psi='abc' numpy's unnamed error, em_dt=0 an error naming dt only at the draw."""
    design = SensorDesign.from_coverage(30, 0.5, 1e-6)
    with pytest.raises(ValueError, match="em_dt must lie in"):
        SensorArray(design, 1e-9, integrator="em", em_dt=0.0)
    array = SensorArray(design, 5e-3)
    modes = flow.modes[:1]
    for call, match in [
        (lambda: array.mean_readings(modes * np.nan, [0.0], [1.0]), "modes must be finite"),
        (lambda: array.mean_readings(modes, "abc", [1.0]), "psi must be an array of real"),
        (lambda: array.mean_readings(modes, [0.0], [1.0], 1e300), "speed_scale must lie in"),
        (lambda: array.readings([["a"]], [0.0], [1.0], 2, 1), "modes must be an array of"),
    ]:
        with pytest.raises(ValueError, match=match):
            call()
