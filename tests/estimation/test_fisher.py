"""Information bounds: Fisher information, Cramer-Rao, Van Trees, wrong-side probability.

Known answers (closed forms to 1e-12), invariances (orientation, reference time), the window
correlation structure against a dense covariance, derivatives against central finite
differences of the reading model (and of :func:`noisekit.sensor.forward.evaluate_modes`), and
a Monte Carlo of the likelihood-ratio test whose tolerance is a binomial interval of stated
false-alarm probability ``ALPHA`` (fixed seed).
"""

import numpy as np
import pytest
import scipy.stats

from noisekit.estimation.fisher import (
    cosine_squared_density,
    cosine_squared_information,
    cramer_rao,
    fisher_information,
    prior_information_matrix,
    recipe_prior_information,
    recipe_prior_weights,
    van_trees_bound,
    window_correlation_matrix,
)
from noisekit.estimation.side_flip import (
    turning_wrong_side_alternatives,
    wrong_side_alternatives,
    wrong_side_probability,
)
from noisekit.sensor.forward import (
    _window_b,
    frozen_derivatives,
    mode_readings,
    observation_span,
    oscillator_susceptibility,
    reference_time,
    turning_derivatives,
    turning_readings,
)
from tests._stats import ALPHA


def random_modes(rng, shape=(), modes=6, scale=1.0):
    """Random band-limited vessel-frame modes (..., 2, K + 1) with a real k = 0 mode."""
    d = scale * (rng.standard_normal(shape + (2, modes + 1))
                 + 1j * rng.standard_normal(shape + (2, modes + 1)))
    d[..., 0] = d[..., 0].real
    return d


def dense_information(deriv, sd, corr):
    """J = D^T Sigma^-1 D with the full covariance Sigma = C (x) diag(sd^2) (x) I_n."""
    p, w, _, n = deriv.shape
    cov = np.kron(corr, np.kron(np.diag(np.asarray(sd) ** 2), np.eye(n)))
    flat = deriv.reshape(p, -1)
    return flat @ np.linalg.solve(cov, flat.T)


# --------------------------------------------------------------------------- reading model
def test_mode_readings_match_evaluate_modes():
    from noisekit.sensor.forward import evaluate_modes

    rng = np.random.default_rng(1)
    d = random_modes(rng, (5,), modes=8)
    psi = rng.uniform(0, 2 * np.pi, 5)
    factor = rng.standard_normal((5, 2, 9)) + 1j * rng.standard_normal((5, 2, 9))
    for f in (None, factor):
        np.testing.assert_allclose(mode_readings(d, psi, 30, f), evaluate_modes(d, psi, 30, f),
                                   rtol=0, atol=1e-12)


def test_frozen_derivatives_match_finite_differences_of_evaluate_modes():
    """theta_wall = phi_wall - psi: d mu / d theta_wall = -d evaluate_modes / d psi."""
    from noisekit.sensor.forward import evaluate_modes

    rng = np.random.default_rng(2)
    d, d_rp, d_d = (random_modes(rng, (4,)) for _ in range(3))
    psi = rng.uniform(0, 2 * np.pi, 4)
    u = np.array([300.0, -700.0, 950.0, -210.0])
    factor = 1.0 + 0.1j * rng.standard_normal((4, 2, 7))
    got = frozen_derivatives(d, psi, 30, d_rp, d_d, u, factor=factor)
    assert got.shape == (4, 4, 2, 30)
    h = 1e-5
    rot = -(evaluate_modes(d, psi + h, 30, factor)
            - evaluate_modes(d, psi - h, 30, factor)) / (2 * h)
    scale = np.abs(rot).max()
    np.testing.assert_allclose(got[:, 0], rot, rtol=0, atol=1e-8 * scale)
    for row, dm in ((1, d_rp), (2, d_d)):
        fd = (evaluate_modes(d + h * dm, psi, 30, factor)
              - evaluate_modes(d - h * dm, psi, 30, factor)) / (2 * h)
        np.testing.assert_allclose(got[:, row], fd, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(got[:, 3], evaluate_modes(d, psi, 30, factor) / u[:, None, None],
                               rtol=1e-12, atol=0)


def test_window_b_matches_quadrature_on_both_branches():
    x = np.array([0.0, 1e-6, 0.3, 0.999999, 1.0, 1.000001, 2.5, -0.7, -40.0])
    s = np.linspace(0.0, 1.0, 20001)
    quad = np.array([scipy.integrate.simpson(s * np.exp(1j * xi * s), x=s) for xi in x])
    np.testing.assert_allclose(_window_b(x), quad, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- Cramer-Rao
@pytest.mark.parametrize(("n", "k"), [(30, 1), (30, 2), (7, 3), (13, 6)])
def test_single_mode_closed_form(n, k):
    """A cos(k (theta - theta0)) at n > 2k sensors, noise sigma: Var theta0 >= sigma^2 /
    (A^2 k^2 n / 2), with A known or unknown (sum_j sin cos = 0)."""
    amp, theta0, sigma = 1.7, 0.4, 0.3
    theta = 2 * np.pi * np.arange(n) / n
    expected = sigma / np.sqrt(amp**2 * k**2 * n / 2)
    deriv = np.zeros((2, 2, n))
    deriv[0, 0] = amp * k * np.sin(k * (theta - theta0))  # d/d theta0 (normal axis only)
    deriv[1, 0] = np.cos(k * (theta - theta0))  # d/dA
    j = fisher_information(deriv, [sigma, 2.0])
    np.testing.assert_allclose(cramer_rao(j[:1, :1]), [expected], rtol=1e-12)  # A known
    np.testing.assert_allclose(cramer_rao(j)[0], expected, rtol=1e-12)  # A unknown
    np.testing.assert_allclose(cramer_rao(j, nuisance=False)[0], expected, rtol=1e-12)
    # the same through the frozen reading model: 2 Re(D_k e^{i k phi}) = A cos(k (theta - theta0))
    # for psi + arg(D_k) / k = -theta0; u plays the amplitude; rp, d carry no information
    modes = np.zeros((2, k + 1), dtype=complex)
    psi = 1.1
    modes[0, k] = 0.5 * amp * np.exp(-1j * k * (theta0 + psi))
    zero = np.zeros_like(modes)
    der = frozen_derivatives(modes, psi, n, zero, zero, 500.0)
    np.testing.assert_allclose(der[0, 0], deriv[0, 0], rtol=0, atol=1e-12)
    bound = cramer_rao(fisher_information(der, [sigma, 2.0]))
    np.testing.assert_allclose(bound[[0, 3]], [expected, sigma / np.sqrt(n / 2) * 500 / amp],
                               rtol=1e-12)
    assert np.all(np.isinf(bound[[1, 2]]))


def test_bound_scales_as_inverse_sqrt_time():
    """Equilibrium limit: sd proportional to t^-1/2, so the bound for 4 t is half that for t."""
    rng = np.random.default_rng(3)
    d, d_rp, d_d = (random_modes(rng, (10,)) for _ in range(3))
    der = frozen_derivatives(d, rng.uniform(0, 6, 10), 30, d_rp, d_d, 800.0)
    sd = lambda t: np.array([0.8, 1.3]) * (5e-3 / t) ** 0.5  # noqa: E731
    b1 = cramer_rao(fisher_information(der, sd(2e-3)))
    b4 = cramer_rao(fisher_information(der, sd(8e-3)))
    np.testing.assert_allclose(b1 / b4, 2.0, rtol=1e-12)


def test_frozen_bound_does_not_depend_on_orientation():
    """Full circle of n sensors, band-limited pattern K < n/2: J is psi-independent exactly."""
    rng = np.random.default_rng(4)
    d, d_rp, d_d = (random_modes(rng, (), modes=9) for _ in range(3))
    psi = rng.uniform(-10.0, 10.0, 64)
    bc = np.broadcast_to
    der = frozen_derivatives(bc(d, (64, 2, 10)), psi, 21, bc(d_rp, (64, 2, 10)),
                             bc(d_d, (64, 2, 10)), -450.0)
    j = fisher_information(der, [0.5, 0.9])
    np.testing.assert_allclose(j, bc(j[0], j.shape), rtol=1e-11, atol=1e-11 * np.abs(j).max())
    b = cramer_rao(j)
    np.testing.assert_allclose(b, bc(b[0], b.shape), rtol=1e-9)


def test_cramer_rao_singular_and_masks():
    j = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 4.0]])
    b = cramer_rao(j)
    assert np.isinf(b[0]) and np.isinf(b[1])
    assert b[2] == pytest.approx(0.5, rel=1e-12)
    # a parameter with no information at all, beside identifiable ones
    j0 = np.diag([4.0, 0.0, 9.0])
    j0[0, 2] = j0[2, 0] = 1.0
    b0 = cramer_rao(j0)
    expected = np.sqrt(np.diag(np.linalg.inv(j0[np.ix_([0, 2], [0, 2])])))
    assert np.isinf(b0[1])
    np.testing.assert_allclose(b0[[0, 2]], expected, rtol=1e-12)
    # nearly singular beyond rtol (a 1e-14 perturbation of a rank-1 J): inf, not garbage
    v = np.array([1.0, 2.0])
    jn = np.outer(v, v) + 1e-14 * np.eye(2)
    assert np.all(np.isinf(cramer_rao(jn)))
    # well conditioned: the plain inverse; parameters in wildly different units
    a = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 3.0]])
    s = np.diag([1e-6, 1.0, 1e5])
    ja = s @ a @ s
    np.testing.assert_allclose(cramer_rao(ja), np.sqrt(np.diag(np.linalg.inv(ja))), rtol=1e-10)
    # mask: parameter 2 known (bound 0), 0 and 1 jointly estimated
    mb = cramer_rao(ja, nuisance=np.array([True, True, False]))
    np.testing.assert_allclose(mb[:2], np.sqrt(np.diag(np.linalg.inv(ja[:2, :2]))), rtol=1e-10)
    assert mb[2] == 0.0
    np.testing.assert_allclose(cramer_rao(ja, nuisance=False), 1 / np.sqrt(np.diag(ja)),
                               rtol=1e-14)
    # batched
    batch = np.stack([ja, j])
    bb = cramer_rao(batch)
    np.testing.assert_allclose(bb[0], cramer_rao(ja), rtol=1e-14)
    assert np.isinf(bb[1, 0]) and bb[1, 2] == pytest.approx(0.5)



def test_cramer_rao_with_covariance_is_the_inverse_and_the_pseudo_inverse():
    # one eigendecomposition for both: the bounds of cramer_rao, and J^-1 (well conditioned,
    # wildly different units) or, for a singular J of unit diagonal, its pseudo-inverse (the
    # inverse on its range, 0 on its null space)
    from noisekit.estimation.fisher import cramer_rao_covariance

    a = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 3.0]])
    s = np.diag([1e-6, 1.0, 1e5])
    ja = s @ a @ s
    v = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    w = np.array([0.0, 0.0, 1.0])
    singular = 2.0 * np.outer(v, v) + np.outer(w, w)  # rank 2, null (1, -1, 0) / sqrt 2
    crb, cov = cramer_rao_covariance(np.stack([ja, singular]))
    np.testing.assert_array_equal(crb, cramer_rao(np.stack([ja, singular])))
    inv = np.linalg.inv(ja)
    np.testing.assert_allclose(cov[0], inv, rtol=1e-12, atol=1e-12 * np.abs(inv).max())
    pinv = np.outer(v, v) / 2.0 + np.outer(w, w)
    np.testing.assert_allclose(cov[1], pinv, rtol=0, atol=1e-12)

# --------------------------------------------------------------------------- windows
def test_window_correlation_limits():
    rng = np.random.default_rng(5)
    one = rng.standard_normal((4, 2, 30))
    same = np.repeat(one[:, None], 3, axis=1)  # 3 identical windows
    sd = [0.7, 1.9]
    j1 = fisher_information(one, sd)
    np.testing.assert_allclose(fisher_information(same, sd, 1.0), j1, rtol=1e-12)
    np.testing.assert_allclose(fisher_information(same, sd, 0.0), 3 * j1, rtol=1e-12)
    np.testing.assert_allclose(fisher_information(same, sd, np.ones((3, 3))), j1, rtol=1e-12)


def test_window_correlation_against_dense_covariance():
    from noisekit.sensor.design import SensorDesign
    from noisekit.study.sensor_array import SensorArray

    rng = np.random.default_rng(6)
    interval, t = 5e-3, 8e-3
    arr = SensorArray(SensorDesign.from_coverage(30, 0.5), t, interval=interval)
    c = window_correlation_matrix(4, interval, t)
    assert c[0, 1] == pytest.approx(arr.window_correlation, rel=1e-14)
    np.testing.assert_allclose(c[0], [1.0, 0.375, 0.0, 0.0], rtol=1e-14)
    deriv = rng.standard_normal((5, 4, 2, 12))
    sd = [0.4, 1.1]
    dense = dense_information(deriv, sd, c)
    np.testing.assert_allclose(fisher_information(deriv, sd, c), dense, rtol=1e-10)
    # the scalar form: lag m gets max(0, 1 - m (1 - rho))
    np.testing.assert_allclose(fisher_information(deriv, sd, arr.window_correlation), dense,
                               rtol=1e-10)


def test_fisher_information_batches_designs_over_geometries():
    rng = np.random.default_rng(7)
    deriv = rng.standard_normal((6, 3, 2, 10))  # 6 geometries
    sd = rng.uniform(0.5, 2.0, (4, 1, 2))  # 4 designs
    j = fisher_information(deriv, sd)
    assert j.shape == (4, 6, 3, 3)
    for a in range(4):
        for g in range(6):
            y = deriv[g] / sd[a, 0][:, None]
            np.testing.assert_allclose(j[a, g], np.einsum("psj,qsj->pq", y, y), rtol=1e-12)


# --------------------------------------------------------------------------- turning robot
def _design(stiffness=None):
    from noisekit.sensor.design import SensorDesign

    return SensorDesign.from_coverage(30, 0.5, stiffness=stiffness)


def test_turning_readings_match_the_sensor_array():
    from noisekit.study.patterns import sensor_stresses
    from noisekit.study.sensor_array import SensorArray

    rng = np.random.default_rng(8)
    d = random_modes(rng, (3,))
    psi, omega = rng.uniform(0, 6, 3), np.array([120.0, -80.0, 15.0])
    t, interval = 5e-3, 5e-3
    two = turning_readings(d, psi, omega, 30, windows=2, interval=interval, time=t)
    np.testing.assert_allclose(two[:, 0], sensor_stresses(d, psi, 30, omega=omega, time=t),
                               atol=1e-12)
    np.testing.assert_allclose(two[:, 1], sensor_stresses(d, psi + omega * interval, 30,
                                                          omega=omega, time=t), atol=1e-12)
    design = _design(stiffness=1e-6)  # a soft spring: a visible lag
    arr = SensorArray(design, t)
    chi = oscillator_susceptibility(design.oscillator("normal"), design.oscillator("tangential"))
    got = turning_readings(d, psi, omega, 30, time=t, susceptibility=chi)[:, 0]
    np.testing.assert_allclose(got, arr.mean_readings(d, psi, omega), atol=1e-12)
    assert np.abs(got - sensor_stresses(d, psi, 30, omega=omega, time=t)).max() > 1e-3


@pytest.mark.parametrize("reference", ["start", "middle", "end", 3.3e-3])
@pytest.mark.parametrize("lag", [False, True])
def test_turning_derivatives_match_finite_differences(reference, lag):
    rng = np.random.default_rng(9)
    d, d_rp, d_d = (random_modes(rng, (2,)) for _ in range(3))
    psi, omega, u = rng.uniform(0, 6, 2), np.array([140.0, -95.0]), np.array([600.0, -300.0])
    kw = dict(windows=3, interval=4e-3, time=6e-3)
    if lag:
        design = _design(stiffness=1e-6)
        kw["susceptibility"] = oscillator_susceptibility(design.oscillator("normal"),
                                                         design.oscillator("tangential"))
    got = turning_derivatives(d, psi, omega, 30, d_rp, d_d, u, reference=reference, **kw)
    assert got.shape == (2, 5, 3, 2, 30)
    t_ref = reference_time(reference, 3, 4e-3, 6e-3)
    mu = lambda m, p, w: turning_readings(m, p, w, 30, **kw)  # noqa: E731
    h, hw = 1e-6, 1e-3
    rot = -(mu(d, psi + h, omega) - mu(d, psi - h, omega)) / (2 * h)
    # omega at fixed direction at t_ref: psi_0 = phi_wall - theta_ref - omega t_ref
    dom = (mu(d, psi - hw * t_ref, omega + hw) - mu(d, psi + hw * t_ref, omega - hw)) / (2 * hw)
    drp = (mu(d + h * d_rp, psi, omega) - mu(d - h * d_rp, psi, omega)) / (2 * h)
    ddd = (mu(d + h * d_d, psi, omega) - mu(d - h * d_d, psi, omega)) / (2 * h)
    du = mu(d, psi, omega) / u[:, None, None, None]
    for row, fd in enumerate((rot, dom, drp, ddd, du)):
        scale = np.abs(fd).max()
        np.testing.assert_allclose(got[:, row], fd, rtol=0, atol=1e-7 * scale)


def test_callable_susceptibility_derivative_by_central_difference():
    rng = np.random.default_rng(10)
    d = random_modes(rng)
    design = _design(stiffness=1e-6)
    exact = oscillator_susceptibility(design.oscillator("normal"), design.oscillator("tangential"))
    kw = dict(windows=2, interval=5e-3, time=5e-3)
    a = turning_derivatives(d, 0.3, 130.0, 30, d, d, 700.0, susceptibility=exact, **kw)
    b = turning_derivatives(d, 0.3, 130.0, 30, d, d, 700.0, susceptibility=exact[0], **kw)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())


def test_reference_time_changes_only_the_direction_bound():
    rng = np.random.default_rng(11)
    d, d_rp, d_d = (random_modes(rng) for _ in range(3))
    kw = dict(windows=4, interval=3e-3, time=5e-3)
    rho = 1 - 3e-3 / 5e-3
    sd = [0.05, 0.08]
    cov = {}
    for ref in ("start", "middle", "end"):
        der = turning_derivatives(d, 0.7, 110.0, 30, d_rp, d_d, 650.0, reference=ref, **kw)
        cov[ref] = np.linalg.inv(fisher_information(der, sd, rho))
    bounds = {r: np.sqrt(np.diag(c)) for r, c in cov.items()}
    for ref in ("start", "end"):
        np.testing.assert_allclose(bounds[ref][1:], bounds["middle"][1:], rtol=1e-8)
    # theta(t_ref) = theta(t_mid) - omega (t_ref - t_mid): the covariance transforms linearly
    span = observation_span(4, 3e-3, 5e-3)
    for ref, shift in (("start", -span / 2), ("end", span / 2)):
        c = cov["middle"]
        var = c[0, 0] - 2 * shift * c[0, 1] + shift**2 * c[1, 1]
        assert cov[ref][0, 0] == pytest.approx(var, rel=1e-8)


@pytest.mark.parametrize("windows", [2, 3, 10])
def test_direction_bound_end_versus_middle_closed_form(windows):
    """omega = 0, contiguous windows (interval = t, independent noise), ideal sensor,
    direction and omega unknown: Var(end) / Var(middle) = 1 + 3 W^2 / (W^2 - 1)."""
    rng = np.random.default_rng(12)
    d = random_modes(rng)
    kw = dict(windows=windows, interval=5e-3, time=5e-3)
    var = {}
    for ref in ("middle", "end"):
        der = turning_derivatives(d, 0.2, 0.0, 30, d, d, 500.0, reference=ref, **kw)
        j = fisher_information(der, [0.1, 0.1], 0.0)
        var[ref] = cramer_rao(j, nuisance=np.array([True, True, False, False, False]))[0] ** 2
    w2 = windows**2
    assert var["end"] / var["middle"] == pytest.approx(1 + 3 * w2 / (w2 - 1), rel=1e-10)


# --------------------------------------------------------------------------- Van Trees
def test_van_trees_limits():
    rng = np.random.default_rng(13)
    a = rng.standard_normal((4, 4))
    j = a @ a.T + 0.5 * np.eye(4)
    same = np.repeat(j[None], 7, axis=0)
    np.testing.assert_allclose(van_trees_bound(same, np.zeros((4, 4))), cramer_rao(j),
                               rtol=1e-12)
    jp = prior_information_matrix([None, (0.0, 0.87), (5.0, 10.0), (200.0, 1000.0)])
    with_prior = van_trees_bound(same, jp)
    assert np.all(with_prior < cramer_rao(j))
    np.testing.assert_allclose(with_prior, np.sqrt(np.diag(np.linalg.inv(j + jp))), rtol=1e-10)
    # the mean of different J_i, and importance weights
    js = np.stack([j, 3 * j, 2 * j])
    np.testing.assert_allclose(van_trees_bound(js, 0.0), cramer_rao(2 * j), rtol=1e-12)
    np.testing.assert_allclose(van_trees_bound(js, 0.0, weights=[1, 0, 1]), cramer_rao(1.5 * j),
                               rtol=1e-12)


def test_cosine_squared_prior():
    low, high = 5.0, 10.0
    x = np.linspace(low, high, 200001)
    p = cosine_squared_density(x, low, high)
    assert scipy.integrate.simpson(p, x=x) == pytest.approx(1.0, rel=1e-10)
    # Fisher information int p'^2 / p = int 4 (pi/w)^2 (2/w) sin^2: no division by p -> 0
    w, c = high - low, 0.5 * (low + high)
    integrand = 4 * (np.pi / w) ** 2 * (2 / w) * np.sin(np.pi * (x - c) / w) ** 2
    info = scipy.integrate.simpson(integrand, x=x)
    assert cosine_squared_information(low, high) == pytest.approx(info, rel=1e-10)
    assert cosine_squared_information(low, high) == pytest.approx((2 * np.pi / 5) ** 2)
    assert cosine_squared_density(4.9, low, high) == 0.0


def test_recipe_prior_information_against_numerical_scores():
    """The smoothed stored-set prior over (rp, d): E[score score^T] by quadrature of central-
    difference scores of log p(rp, d) = log c_d(d) + log q(rp / R(d)) - log R(d)."""
    radius, gap = 1.0, 0.5
    big_r = lambda d: 1 - gap / (d / 2 - radius)  # noqa: E731

    def log_p(rp, d):
        rho = rp / big_r(d)
        return (np.log(cosine_squared_density(d, 5.0, 10.0))
                + np.log(cosine_squared_density(rho, 0.0, 1.0)) - np.log(big_r(d)))

    x, wx = np.polynomial.legendre.leggauss(120)
    rho, d = np.meshgrid(0.5 + 0.5 * x, 7.5 + 2.5 * x, indexing="ij")
    wq = np.outer(0.5 * wx, 2.5 * wx) * cosine_squared_density(d, 5.0, 10.0) \
        * cosine_squared_density(rho, 0.0, 1.0)  # p(rp, d) drp dd = c_d q drho dd
    rp = rho * big_r(d)
    h = 1e-6
    s_rp = (log_p(rp + h, d) - log_p(rp - h, d)) / (2 * h)
    s_d = (log_p(rp, d + h) - log_p(rp, d - h)) / (2 * h)
    num = np.array([[np.sum(wq * s_rp**2), np.sum(wq * s_rp * s_d)],
                    [np.sum(wq * s_rp * s_d), np.sum(wq * s_d**2)]])
    jp = recipe_prior_information(radius=radius, gap=gap)
    np.testing.assert_allclose(jp[1:3, 1:3], num, rtol=1e-6)  # FD scores near the edges
    assert jp[3, 3] == pytest.approx((2 * np.pi / 800) ** 2)
    assert jp[0, 0] == 0.0 and np.all(jp[0, 1:] == 0.0) and np.all(jp[3, :3] == 0.0)
    # the weights have mean 1 over the recipe (rp ~ U[0, R(d)], d ~ U[5, 10], |u| ~ U[200, 1000])
    xs, ws = np.polynomial.legendre.leggauss(40)
    r3, d3, u3 = np.meshgrid(0.5 + 0.5 * xs, 7.5 + 2.5 * xs, 600 + 400 * xs, indexing="ij")
    w3 = np.einsum("i,j,k->ijk", 0.5 * ws, 2.5 * ws / 5, 400 * ws / 800)
    weights = recipe_prior_weights(r3 * big_r(d3), d3, -u3)
    assert np.sum(w3 * weights) == pytest.approx(1.0, rel=1e-10)
    assert recipe_prior_weights(0.9, 5.0, 500.0) == 0.0  # outside rp <= R(5) = 2/3


# --------------------------------------------------------------------------- side flip
def test_wrong_side_probability_monte_carlo():
    """MC of the likelihood-ratio test, W = 3 correlated windows, turning robot. The count of
    errors lies in the two-sided binomial interval of false-alarm probability ALPHA."""
    rng = np.random.default_rng(14)
    n, windows, interval, t = 12, 3, 4e-3, 6e-3
    d = random_modes(rng, modes=4)
    kw = dict(windows=windows, interval=interval, time=t)
    mu0 = turning_readings(d, 0.4, 90.0, n, **kw)
    alt = turning_wrong_side_alternatives(d, 0.4, 90.0, n, **kw)
    c = window_correlation_matrix(windows, interval, t)
    sd = np.array([1.0, 1.5])
    raw = wrong_side_probability(mu0, alt, sd, c)
    sd = sd * raw.distance.min() / 2.2  # the closer alternative at delta = 2.2 (P ~ 0.14)
    res = wrong_side_probability(mu0, alt, sd, c)
    assert res.pairwise.shape == (2,) and res.largest <= res.union
    # draws: noise (N, W, 2, n) with window correlation C, sd per axis
    count = 40000
    z = rng.standard_normal((count, windows, 2, n))
    noise = np.einsum("wv,nvsj->nwsj", np.linalg.cholesky(c), z) * sd[:, None]
    y = (mu0 + noise).reshape(count, -1)
    cov = np.kron(c, np.kron(np.diag(sd**2), np.eye(n)))
    prec = np.linalg.inv(cov)

    def quad(m):
        r = y - m.reshape(-1)
        return np.einsum("ni,ij,nj->n", r, prec, r)

    q0 = quad(mu0)
    wins = np.stack([quad(m) < q0 for m in alt])  # the alternative's likelihood beats the truth
    for a in range(2):
        p = res.pairwise[a]
        lo, hi = scipy.stats.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], count, p)
        assert lo <= wins[a].sum() <= hi, (a, wins[a].sum() / count, p)
    anyerr = wins.any(axis=0).sum()
    lo = scipy.stats.binom.ppf(ALPHA / 2, count, res.largest)
    hi = scipy.stats.binom.ppf(1 - ALPHA / 2, count, res.union)
    assert lo <= anyerr <= hi


def test_wrong_side_single_alternative_closed_form():
    rng = np.random.default_rng(15)
    mu0 = rng.standard_normal((2, 20))
    mu1 = mu0 + 0.3 * rng.standard_normal((2, 20))
    sd = np.array([0.4, 0.9])
    res = wrong_side_probability(mu0, mu1[None], sd)
    delta = np.sqrt(np.sum(((mu1 - mu0) / sd[:, None]) ** 2))
    assert res.distance[0] == pytest.approx(delta, rel=1e-12)
    assert res.largest == pytest.approx(scipy.stats.norm.cdf(-delta / 2), rel=1e-12)
    assert res.union == res.largest


def test_wrong_side_alternatives_rotation_and_sign():
    rng = np.random.default_rng(16)
    d = random_modes(rng, (3,))
    psi = rng.uniform(0, 6, 3)
    mu = mode_readings(d, psi, 30)
    alt = wrong_side_alternatives(d, psi, 30)
    assert alt.shape == (2, 3, 2, 30)
    # n even: a half turn is a shift of the sensors by n / 2
    np.testing.assert_allclose(alt[0], np.roll(mu, 15, axis=-1), atol=1e-12)
    np.testing.assert_allclose(alt[1], -alt[0], atol=0)


def test_opposite_sign_alternative_is_the_mirror_image(flow):
    """The stored set: the robot mirrored across the vessel's axis, (F_n(-phi), -F_t(-phi)),
    reads exactly the negated half-turned pattern (fore-aft symmetry of Stokes flow)."""
    rng = np.random.default_rng(17)
    rows = rng.choice(len(flow.samples), 20, replace=False)
    d = flow.modes[rows]
    mirror = np.stack([np.conj(d[:, 0]), -np.conj(d[:, 1])], axis=1)
    psi = rng.uniform(0, 2 * np.pi, 20)
    alt = wrong_side_alternatives(d, psi, 30)
    mirrored = mode_readings(mirror, psi, 30)
    scale = np.abs(mirrored).max(axis=(-2, -1), keepdims=True)
    assert np.all(np.abs(alt[1] - mirrored) <= 1e-10 * scale)
    assert np.all(np.abs(alt[0] - mirrored).max(axis=(-2, -1)) > 1e-3 * scale[:, 0, 0])
    # the mirror image turns the other way: omega is odd in y_c (same flow), so the turning
    # robot's opposite-sign alternative is the mirrored pattern seen while turning at -omega
    s = flow.samples
    assert np.all(np.sign(s["omega"]) == np.sign(s["y_c"] * s["u"]))
    omega = s["omega"].to_numpy()[rows]
    kw = dict(windows=2, interval=5e-3, time=5e-3)
    turning = turning_wrong_side_alternatives(d, psi, omega, 30, **kw)
    mirror_turning = turning_readings(mirror, psi, -omega, 30, **kw)
    scale = np.abs(mirror_turning).max(axis=(-3, -2, -1), keepdims=True)
    assert np.all(np.abs(turning[1] - mirror_turning) <= 1e-10 * scale)
    np.testing.assert_allclose(turning[0], turning_readings(d, psi + np.pi, omega, 30, **kw))


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: fisher_information(np.ones((2, 2, 5)), [1.0, 0.0]), "noise_sd"),
        (lambda: fisher_information(np.ones((2, 2, 5)), [1.0]), "noise_sd"),
        (lambda: fisher_information(np.ones((2, 3, 5)), [1.0, 1.0]), "derivatives"),
        (lambda: fisher_information(np.full((2, 2, 5), np.nan), [1.0, 1.0]), "derivatives"),
        (lambda: fisher_information(np.ones((2, 3, 2, 5)), [1.0, 1.0], 1.5),
         "window_correlation"),
        (lambda: fisher_information(np.ones((2, 3, 2, 5)), [1.0, 1.0], np.eye(2)),
         "window_correlation"),
        (lambda: fisher_information(np.ones((2, 2, 2, 5)), [1.0, 1.0], 2 * np.eye(2)),
         "window_correlation"),
        (lambda: cramer_rao(np.ones((2, 3))), "J"),
        (lambda: cramer_rao(np.array([[1.0, 0.0], [2.0, 1.0]])), "J"),
        (lambda: cramer_rao(np.array([[1.0, 2.0], [2.0, 1.0]])), "J"),
        (lambda: cramer_rao(np.eye(2), nuisance=[1, 0]), "nuisance"),
        (lambda: cramer_rao(np.eye(2), rtol=0.0), "rtol"),
        (lambda: van_trees_bound(np.eye(2)[None], np.eye(3)), "prior_information"),
        (lambda: van_trees_bound(np.eye(2)[None], 0.0, weights=[-1.0]), "weights"),
        (lambda: window_correlation_matrix(3, 0.0, 1.0), "interval"),
        (lambda: cosine_squared_information(2.0, 1.0), "high"),
        (lambda: prior_information_matrix([(1.0,)]), "supports"),
        (lambda: recipe_prior_information(d_range=(2.0, 10.0)), "d_range"),
        (lambda: recipe_prior_weights(0.1, np.nan, 300.0), "rp, d and u"),
        (lambda: frozen_derivatives(np.ones((2, 3)), 0.0, 5, np.ones((2, 3)), np.ones((2, 3)),
                                    0.0), "u"),
        (lambda: frozen_derivatives(np.ones((2, 3)), 0.0, 5, np.ones((2, 4)), np.ones((2, 3)),
                                    1.0), "d_modes_rp"),
        (lambda: frozen_derivatives(np.ones((3, 3)), 0.0, 5, np.ones((3, 3)), np.ones((3, 3)),
                                    1.0), "modes"),
        (lambda: mode_readings(np.ones((2, 3)), np.inf, 5), "psi"),
        (lambda: turning_readings(np.ones((2, 3)), 0.0, 1.0, 5, windows=2, time=1.0),
         "interval"),
        (lambda: turning_readings(np.ones((2, 3)), 0.0, 1.0, 5, time=-1.0), "time"),
        (lambda: turning_readings(np.ones((2, 3)), 0.0, 1.0, 5, time=1.0, susceptibility=3),
         "susceptibility"),
        (lambda: reference_time("later", 2, 1.0, 1.0), "reference"),
        (lambda: wrong_side_probability(np.ones((2, 5)), np.ones((2, 5)), [1.0, 1.0]),
         "mu_alternatives"),
        (lambda: oscillator_susceptibility("sensor"), "normal"),
    ],
)
def test_bad_input_names_the_parameter(call, name):
    with pytest.raises(ValueError, match=name):
        call()
