"""Information bounds of a design on the stored geometries (noisekit.study.information).

Known answers: the bound falls as 1/sqrt(t) once the averaging time is far above the sensor's
relaxation time (the reading variance is then sigma^2 / (omega^4 t) to 1e-6); with the robot
frozen it does not depend on the robot's orientation (up to the aliasing of modes above n/2,
below 1e-6 Pa for n = 30); the direction's bound does not change when rp, d and u become
known (the symmetric pattern's shape derivatives are orthogonal to the rotation's); the
wrong-side probability lies between its lower (largest single hypothesis) and union bounds.
"""

import numpy as np

from noisekit.sensor.design import SensorDesign
from noisekit.study.information import bound_summary, bounds_per_geometry
from noisekit.study.sensor_array import SensorArray

DESIGN = SensorDesign.from_coverage(30, 0.5, 1e-6)


def _bounds(flow, t, rotation=False, psi_shift=0.0, count=40):
    s = flow.split("test").iloc[:count]
    s = s.assign(psi=s["psi"] + psi_shift)
    return bounds_per_geometry(flow, SensorArray(DESIGN, t, rotation=rotation), s), s


def test_bound_falls_as_one_over_sqrt_time(flow):
    a, _ = _bounds(flow, 0.02)
    b, _ = _bounds(flow, 0.08)
    for col in ("crb_direction_deg", "crb_rp", "crb_diameter_um", "crb_distance_um"):
        np.testing.assert_allclose(b[col] / a[col], 0.5, rtol=1e-5)


def test_frozen_bound_does_not_depend_on_orientation(flow):
    a, _ = _bounds(flow, 0.02)
    b, _ = _bounds(flow, 0.02, psi_shift=1.234)
    np.testing.assert_allclose(b["crb_direction_deg"], a["crb_direction_deg"], rtol=1e-6)
    np.testing.assert_allclose(b["crb_rp"], a["crb_rp"], rtol=1e-6)


def test_direction_bound_is_orthogonal_to_the_shape_parameters(flow):
    from noisekit.estimation.bounds import cramer_rao

    a, _ = _bounds(flow, 0.02)
    j = np.stack(a["J"].to_numpy())
    known = np.degrees(cramer_rao(j, nuisance=False)[:, 0])
    np.testing.assert_allclose(a["crb_direction_deg"], known, rtol=1e-6)


def test_wrong_side_between_its_bounds_and_summary_keys(flow):
    a, s = _bounds(flow, 5e-3, count=200)
    assert np.all(a["wrong_side_largest"] <= a["wrong_side_union"] + 1e-15)
    assert np.all(a["wrong_side_union"] <= 2 * a["wrong_side_largest"] + 1e-15)
    summary = bound_summary(a, s)
    # the local bounds exceed the prior ranges at 5 ms while the Bayesian bound cannot
    assert summary["rp_rms"] > 1.0 > summary["rp_rms_van_trees"]
    assert summary["diameter_rms_van_trees"] < 5 / np.sqrt(12)  # below the prior's own sd, um
    turning, _ = _bounds(flow, 5e-3, rotation=True)
    assert np.all(np.isfinite(turning["crb_omega"]))


def test_surrogate_derivatives_agree_with_the_solvers_central_differences(flow):
    # The bounds use the solver's stored central differences on the test split; the
    # surrogate's analytic derivatives (used elsewhere) must agree with them to the few per
    # cent that matter for a bound.
    from noisekit.study.information import mode_sensitivities

    test = flow.split("test")
    solver = mode_sensitivities(flow, test, source="solver")
    surrogate = mode_sensitivities(flow, test, source="surrogate")
    for a, b, median in zip(surrogate, solver, (5e-3, 2e-2), strict=True):
        rel = np.linalg.norm(a - b, axis=(-2, -1)) / np.linalg.norm(b, axis=(-2, -1))
        assert np.median(rel) < median and np.quantile(rel, 0.9) < 10 * median


def test_batched_bound_rows_match_the_per_design_path(flow):
    from noisekit.study.information import bound_rows
    from noisekit.study.sweep import design_grid

    s = flow.split("test").iloc[:60]
    points = (design_grid(n=(15, 30), time=(1e-3, 2e-2), rotation=(True, False))
              + design_grid(n=(30,), coverage=(0.25,), shape=(3.0,), time=(0.5,),
                            speed_scale=(2.0,), rotation=(True, False)))
    designs = [(SensorArray(p.sensor_design(), p.time, rotation=p.rotation), p.speed_scale)
               for p in points]
    rows = bound_rows(flow, designs, s)
    for (array, scale), row in zip(designs, rows, strict=True):
        ref = bound_summary(bounds_per_geometry(flow, array, s, scale), s)
        assert row.keys() == ref.keys()
        np.testing.assert_allclose([row[k] for k in ref], list(ref.values()), rtol=1e-10,
                                   equal_nan=True)
    # a design's row does not depend on the other designs of the batch
    for i in (0, 3, len(designs) - 1):
        alone = bound_rows(flow, designs[i: i + 1], s)[0]
        np.testing.assert_array_equal(list(alone.values()), list(rows[i].values()))


def test_batched_bound_rows_of_an_empty_group_are_nan_without_warnings(flow):
    # Two test geometries near the axis leave the rp >= 0.5 group empty: its columns are
    # NaN (as in the per-design path), the other columns finite, and nothing warns.
    import warnings

    from noisekit.study.information import bound_rows

    test = flow.split("test")
    s = test[test["relative_position"] < 0.2].iloc[:2]
    design = (SensorArray(DESIGN, 2e-2, rotation=False), 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        row = bound_rows(flow, [design], s)[0]
    ref = bound_summary(bounds_per_geometry(flow, design[0], s, 1.0), s)
    assert np.isnan(row["rp_rms:rp>=0.5"]) and np.isnan(ref["rp_rms:rp>=0.5"])
    assert np.isfinite(row["rp_rms"])
    np.testing.assert_allclose([row[k] for k in ref], list(ref.values()), rtol=1e-10,
                               equal_nan=True)
