"""Noise-free stress patterns at the sensors (noisekit.study.patterns): the vessel-frame modes
reproduce the stored stresses, and the rotation average equals quadrature of snapshots
(with the trapezoidal rule's exact error bound and its h^2 convergence).
"""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

import flowdata
from noisekit.study.patterns import sensor_stresses, vessel_modes

# Round-off allowance for quantities of order one computed by FFTs and short trigonometric
# sums of at most 64 terms in double precision (rounding ~ 64 * 2.2e-16 ~ 1e-14).
ROUND = 1e-12


def test_snapshot_on_stored_angles_reproduces_stored_stresses(flow):
    # n = 720 sensors at psi = 2 pi q / 720 read the stored values rolled by q
    # (sensor j sits at phi = psi + theta_j); modes > 96 are < 2e-16 Pa (patterns.py).
    table = flowdata.load().table.set_index("sample_id")
    ids = np.array([0, 401, 999, 1100])
    rows = flow.rows(ids)
    stored = np.stack([np.stack([np.asarray(table.loc[i, "fn"]), np.asarray(table.loc[i, "ft"])])
                       for i in ids])
    q = 17
    got = sensor_stresses(flow.modes[rows], 2 * np.pi * q / 720, 720)
    assert_allclose(got, np.roll(stored, -q, axis=-1), rtol=0, atol=1e-12)
    assert_allclose(vessel_modes(stored[:, 0], stored[:, 1]), flow.modes[rows], atol=1e-15)


def test_rotation_average_matches_quadrature_of_snapshots(flow):
    # (1/t) int_0^t F(psi + omega tau + theta_j) d tau by the composite trapezoidal rule on
    # N intervals of turned angle h = |omega| t / N: error = -(h^2 / 12) F''(xi) for some xi,
    # so |error| <= (h^2 / 12) sum_{k >= 1} 2 k^2 |D_k| (exact bound; rounding added), and the
    # error is c h^2 + O(h^4): halving h divides it by 4 (1 + O(h^2)); here h <= 0.03 rad and
    # the error lives in modes k <~ 10, so the ratio is within 4 (1 +- 0.025).
    ids = np.concatenate([flow.split("motion_t0")["sample_id"].to_numpy()[:3], [5]])
    rows = flow.rows(ids)
    d = flow.modes[rows]
    psi = flow.samples["psi"].to_numpy()[rows]
    omega = flow.samples["omega"].to_numpy()[rows]
    omega[-1] = 150.0  # rad/s: 0.75 rad in 5 ms (DESIGN.md)
    t, n = 5e-3, 30
    exact = sensor_stresses(d, psi, n, omega=omega, time=t)
    assert exact.shape == (4, 2, n)
    k = np.arange(d.shape[-1])
    f2_max = np.sum(2.0 * k**2 * np.abs(d), axis=-1)  # >= max |F_s''|, (4, 2)

    def trapezoid(intervals):
        tau = np.linspace(0.0, t, intervals + 1)
        snaps = np.stack([sensor_stresses(d, psi + omega * x, n) for x in tau])
        w = np.ones(intervals + 1)
        w[[0, -1]] = 0.5
        return np.tensordot(w, snaps, axes=1) / intervals

    errors = []
    for intervals in (32, 64):
        err = trapezoid(intervals) - exact
        h = np.abs(omega) * t / intervals
        bound = (h**2 / 12.0)[:, None] * f2_max + ROUND
        assert np.all(np.abs(err).max(axis=-1) <= bound)
        errors.append(np.linalg.norm(err, axis=(-2, -1)))
    assert_allclose(errors[0] / errors[1], 4.0, rtol=0.025)
    # no rotation: a snapshot
    assert_array_equal(sensor_stresses(d, psi, n, omega=omega, time=0.0),
                       sensor_stresses(d, psi, n))
    assert_allclose(sensor_stresses(d, psi, n, omega=np.zeros(4), time=t),
                    sensor_stresses(d, psi, n), atol=ROUND)
