"""Information bounds of a design on the stored geometries (noisekit.study.design_bounds).

Known answers: the bound falls as 1/sqrt(t) once the averaging time is far above the sensor's
relaxation time (the reading variance is then sigma^2 / (omega^4 t) to 1e-6); with the robot
frozen it does not depend on the robot's orientation (up to the aliasing of modes above n/2,
below 1e-6 Pa for n = 30); the direction's bound does not change when rp, d and u become
known (the symmetric pattern's shape derivatives are orthogonal to the rotation's); the
wrong-side probability lies between its lower (largest single hypothesis) and union bounds.
The batched rows: the compiled turning kernel's J equals the public per-design path's to
rounding, its mode-space sensor sums equal direct sums over the sensors (aliasing included),
the Newton mixture medians equal the bisection.
"""

import numpy as np
import pytest

from noisekit.sensor.design import SensorDesign
from noisekit.study.design_bounds import bound_summary, bounds_per_geometry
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
    from noisekit.estimation.fisher import cramer_rao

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
    from noisekit.study.design_bounds import mode_sensitivities

    test = flow.split("test")
    solver = mode_sensitivities(flow, test, source="solver")
    surrogate = mode_sensitivities(flow, test, source="surrogate")
    for a, b, median in zip(surrogate, solver, (5e-3, 2e-2), strict=True):
        rel = np.linalg.norm(a - b, axis=(-2, -1)) / np.linalg.norm(b, axis=(-2, -1))
        assert np.median(rel) < median and np.quantile(rel, 0.9) < 10 * median


@pytest.mark.reproducibility
def test_batched_bound_rows_match_the_per_design_path(flow):
    from noisekit.study.design_bounds import bound_rows, bound_rows_reference
    from noisekit.study.sweep import design_grid

    s = flow.split("test").iloc[:60]
    points = (design_grid(n=(15, 30), time=(1e-3, 2e-2), rotation=(True, False))
              + design_grid(n=(30,), coverage=(0.25,), shape=(3.0,), time=(0.5,),
                            speed_scale=(2.0,), rotation=(True, False)))
    designs = [(SensorArray(p.sensor_design(), p.time, rotation=p.rotation), p.speed_scale)
               for p in points]
    rows = bound_rows(flow, designs, s)
    previous = bound_rows_reference(flow, designs, s)
    for (array, scale), row, old in zip(designs, rows, previous, strict=True):
        per = bounds_per_geometry(flow, array, s, scale)
        ref = bound_summary(per, s)
        assert row.keys() == ref.keys()
        # the turning rows' J is summed in mode space instead of at the sensors: the same J
        # to rounding, which moves a bound by about eps times the condition number kappa of
        # the unit-diagonal J (kappa ~ 1e5 here at 1e-3 s and 2e-2 s, 4e8 at 0.5 s)
        j = np.stack(per["J"].to_numpy())
        diag = np.sqrt(np.einsum("gii->gi", j))
        kappa = np.linalg.cond(j / diag[:, :, None] / diag[:, None, :]).max()
        rtol = 1e-10 + np.finfo(float).eps * kappa
        np.testing.assert_allclose([row[k] for k in ref], list(ref.values()), rtol=rtol,
                                   equal_nan=True)
        # the previous arithmetic, the benchmark's baseline, is the per-design path's: the
        # same J in another order of rounding, so the same tolerance (a BLAS kernel other
        # than the developer's moved the 0.5 s row by 1.1e-8 relative, kappa eps = 9e-8)
        np.testing.assert_allclose([old[k] for k in ref], list(ref.values()), rtol=rtol,
                                   equal_nan=True)
    # a design's row does not depend on the other designs of the batch
    for i in (0, 3, len(designs) - 1):
        alone = bound_rows(flow, designs[i: i + 1], s)[0]
        np.testing.assert_array_equal(list(alone.values()), list(rows[i].values()))


def test_batched_bound_rows_of_an_empty_group_are_nan_without_warnings(flow):
    # Two test geometries near the axis leave the rp >= 0.5 group empty: its columns are
    # NaN (as in the per-design path), the other columns finite, and nothing warns.
    import warnings

    from noisekit.study.design_bounds import bound_rows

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


def test_turning_kernel_gives_the_per_design_fisher_information(flow):
    # J and the wrong-side probabilities of the compiled mode-space kernel against the public
    # per-design path (turning_derivatives, fisher_information at the sensors): equal to
    # rounding, J relative to its diagonal, for aliased (n = 15, 20) and unaliased (n = 90)
    # sensor counts, overlapping (rho -> 1 at 50 s) and separate (1e-3 s) windows
    from noisekit.study import design_bounds as info
    from noisekit.study.sweep import design_grid

    s = flow.split("test").iloc[:30]
    geo = info._Geometry(flow, s)
    for n in (15, 20, 90):
        points = design_grid(n=(n,), time=(1e-3, 0.5, 50.0), speed_scale=(2.0,))
        arrays = [SensorArray(p.sensor_design(), p.time, rotation=True) for p in points]
        per = info._turning_batch(geo, arrays, n, 2.0, info._noise_sds(arrays, {}), False)
        for i, array in enumerate(arrays):
            ref = bounds_per_geometry(flow, array, s, 2.0)
            j, j_ref = per["J"][i], np.stack(ref["J"].to_numpy())
            diag = np.sqrt(np.einsum("gii->gi", j_ref))
            np.testing.assert_allclose(j / diag[:, :, None] / diag[:, None, :],
                                       j_ref / diag[:, :, None] / diag[:, None, :],
                                       rtol=0, atol=1e-13)
            np.testing.assert_allclose(per["wrong_side_union"][i], ref["wrong_side_union"],
                                       rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("n", [1, 2, 7, 15, 30, 49, 90])
def test_sensor_sum_pairs_against_direct_sums(n):
    # sum_j Re(c e^{i k theta_j}) Re(c' e^{i l theta_j}) over n equally spaced sensors,
    # directly and by the mode pairs (aliasing for n <= 2K)
    from noisekit.study.design_bounds import _sensor_sum_pairs

    rng = np.random.default_rng(n)
    size = 25
    c, c2 = rng.standard_normal((2, size)) + 1j * rng.standard_normal((2, size))
    phases = np.exp(1j * np.outer(np.arange(size), 2 * np.pi * np.arange(n) / n))
    direct = np.sum(np.real(c @ phases) * np.real(c2 @ phases))
    k, l, a, b = _sensor_sum_pairs(n, size)
    pairs = np.sum(a * c[k].real * c2[l].real + b * c[k].imag * c2[l].imag)
    assert pairs == pytest.approx(direct, rel=1e-12, abs=1e-12 * n * size)


def test_mixture_medians_newton_equal_the_bisection():
    # heavy-tailed mixtures (sd over eight decades), unidentifiable (inf) components, a row
    # with none identifiable (NaN): Newton's root is the bisection's to rounding
    from noisekit.study.design_bounds import _mixture_medians, mixture_median

    rng = np.random.default_rng(3)
    sd = np.exp(rng.normal(0.0, 3.0, (40, 200)))
    sd[:5, :7] = np.inf
    sd[5] = np.inf
    out = _mixture_medians(sd)
    expected = np.array([mixture_median(row) for row in sd])
    assert np.isnan(out[5]) and np.isnan(expected[5])
    np.testing.assert_allclose(out, expected, rtol=1e-13, equal_nan=True)
