"""The flow set's memo (noisekit.study.flow.FlowSet.cached) and the Monte Carlo's variants
(noisekit.study.variants): caches live on their owner, one protocol for every variant."""

import pickle

import numpy as np

from noisekit.sensor.design import AXES, SensorDesign
from noisekit.sensor.forward import oscillator_susceptibility, turning_readings
from noisekit.study.flow import FlowSet
from noisekit.study.sensor_array import SensorArray
from noisekit.study.variants import VARIANT_TYPES, VARIANTS, fit_on_array, snapshot_estimator


def _small(flow) -> FlowSet:
    """A fresh flow set of the stored one's first rows (its own, empty memo)."""
    return FlowSet(flow.samples.iloc[:4], flow.modes[:4], dict(flow.meta))


def test_cached_computes_once_per_key_and_keeps_the_most_recent(flow):
    f = _small(flow)
    calls = []
    for key in (1, 2, 1, 3, 1):
        f.cached("kind", key, lambda k=key: calls.append(k) or k * 10, maxsize=2)
    # 1 and 2 computed, 1 reused, 3 computed (evicts 2, the least recently used), 1 reused
    assert calls == [1, 2, 3]
    f.cached("kind", 2, lambda: calls.append(2) or 20, maxsize=2)
    assert calls == [1, 2, 3, 2]
    # another kind is another store; clearing forgets everything
    assert f.cached("other", 1, lambda: "x") == "x"
    f.cache_clear()
    f.cached("kind", 1, lambda: calls.append(1) or 10, maxsize=2)
    assert calls[-1] == 1 and len(calls) == 5


def test_a_pickled_flow_set_leaves_its_memo_behind(flow):
    f = _small(flow)
    f.cached("kind", 0, lambda: np.zeros(3))
    g = pickle.loads(pickle.dumps(f))
    assert g.cached("kind", 0, lambda: "recomputed") == "recomputed"
    assert isinstance(f.cached("kind", 0, lambda: "recomputed"), np.ndarray)
    assert np.array_equal(g.modes, f.modes) and g.samples.equals(f.samples)


def test_fitted_estimators_are_memoised_on_their_flow_set(flow):
    assert snapshot_estimator(flow, 30) is snapshot_estimator(flow, 30)
    array = SensorArray(SensorDesign.reference(), 5e-3)
    assert fit_on_array(flow, array) is fit_on_array(flow, array)
    # noise settings do not enter the key of a fit on the array's noise-free readings
    assert fit_on_array(flow, array) is fit_on_array(flow, SensorArray(array.design, 5e-3,
                                                                        noise=False))
    # another flow set (the same data) has its own memo: a fit of its own
    other = FlowSet(flow.samples, flow.modes, dict(flow.meta))
    assert snapshot_estimator(other, 30) is not snapshot_estimator(flow, 30)


def test_every_variant_follows_the_protocol_and_applies_as_documented():
    frozen = SensorArray(SensorDesign.reference(), 5e-3, rotation=False)
    turning = SensorArray(SensorDesign.reference(), 2e-2)
    assert VARIANTS == ("snapshot", "rotation-aware", "efficient", "sequence")
    for name, v in VARIANT_TYPES.items():
        assert all(callable(getattr(v, m)) for m in ("applies", "fit", "estimate")), name
    applies = {name: (v.applies(frozen), v.applies(turning)) for name, v in VARIANT_TYPES.items()}
    # the rotation-aware and sequence variants need the turn; the sequence one 2 <= W <= 10
    # windows of 5 ms (20 ms: W = 4)
    assert applies == {"snapshot": (True, True), "rotation-aware": (False, True),
                       "efficient": (True, True), "sequence": (False, True)}


def test_the_arrays_mean_readings_are_the_forward_models_one_window(flow):
    """SensorArray.mean_readings (one window, exact response) against the forward model's
    turning_readings with the design's susceptibility pair: the same model evaluated through
    the same kernel, so equal to rounding (a few ulps of the largest reading)."""
    s = flow.split("test").iloc[:5]
    modes, psi, omega = (flow.modes[flow.rows(s.index)], s["psi"].to_numpy(),
                         s["omega"].to_numpy())
    design = SensorDesign.reference()
    for time in (5e-3, 0.1):
        array = SensorArray(design, time)
        mine = array.mean_readings(modes, psi, omega)
        chi = oscillator_susceptibility(*(design.oscillator(a) for a in AXES))
        forward = turning_readings(modes, psi, omega, design.count, time=time,
                                   susceptibility=chi)[:, 0]
        scale = np.max(np.abs(mine))
        assert np.max(np.abs(mine - forward)) <= 1e-14 * scale


def test_the_efficient_prior_is_the_sampling_recipes_and_its_surrogate_error_is_recorded(flow):
    """Issue 21 item 5. The prior's rp limit is the recipe's, 1 - 0.5 um / (d/2 - r) (the
    recipe draws |y_c| <= d/2 - r - 0.5 um, flowdata/datasets/sampling.py), so that every
    stored test geometry lies inside it (with the training split's smallest gap, 0.5055 um,
    two did not); the fitted estimator records its surrogate's error on the test split's
    noise-free readings (it carried NaN): finite, and within 3x of the 2.4e-4 median and
    2.1e-3 largest that an independent fit measured (the issue's numbers)."""
    from noisekit.study.variants import efficient_on_array

    est = efficient_on_array(flow, SensorArray(SensorDesign.reference(), 5e-3, rotation=False))
    test = flow.split("test")
    d = test["d"].to_numpy()
    limit = est.likelihood.rp_limit(d)
    np.testing.assert_allclose(limit, 1.0 - 0.5 / (d / 2.0 - 1.0), rtol=0, atol=1e-15)
    assert np.all(test["relative_position"].to_numpy() <= limit + 1e-12)
    largest, median = est.surrogate.test_error
    assert 2.4e-4 / 3 < median < 2.4e-4 * 3 and 2.1e-3 / 3 < largest < 2.1e-3 * 3
