"""The Euler-Maruyama kernel cut into calls (issue 20, item 3: Ctrl-C between calls) gives
the readings of the uncut kernel bit for bit, for any cut, batch, start and stress history.

``_reference`` is the kernel as it was before the cut (commit db3b640), one call per group
of blocks; ``DIGESTS`` are the SHA-256 prefixes of that code's readings on the same cases,
so that the copy here cannot drift from it unnoticed."""

import hashlib
import math

import numba
import numpy as np
import pytest

import noisekit.sensor.euler_maruyama as em
from noisekit import SensorDesign, simulate_em

OSC = SensorDesign.from_coverage(30, 0.5, 1e-6).oscillator()


@numba.njit(nogil=True)
def _reference_block(rng, alpha, times, n_steps, dt, gamma, w2, noise, v_sd, x_sd, from_eq,
                     out):
    nb, k = alpha.shape
    for i in range(nb):
        a = alpha[i, 0]
        if from_eq:
            v = v_sd * rng.standard_normal()
            x = a / w2 + x_sd * rng.standard_normal()
        else:
            v = 0.0
            x = 0.0
        acc = 0.0
        if k == 1:
            for _ in range(n_steps):
                dv = (a - gamma * v - w2 * x) * dt + noise * rng.standard_normal()
                acc += x * dt
                x += v * dt
                v += dv
        else:
            j = 0
            slope = (alpha[i, 1] - alpha[i, 0]) / (times[1] - times[0])
            for n in range(n_steps):
                t = n * dt
                while j < k - 2 and t >= times[j + 1]:
                    j += 1
                    slope = (alpha[i, j + 1] - alpha[i, j]) / (times[j + 1] - times[j])
                a = alpha[i, j] + slope * (t - times[j])
                dv = (a - gamma * v - w2 * x) * dt + noise * rng.standard_normal()
                acc += x * dt
                x += v * dt
                v += dv
        out[i, 0] = acc
        out[i, 1] = v
        out[i, 2] = x


def _reference(osc, stress, time, times=None, start="rest", seed=None):
    """(A, V, X) of every oscillator by the uncut kernel, with simulate_em's set-up."""
    from noisekit.sensor.stress_history import stress_history

    history = stress_history(stress, time, times)
    dt = em.default_dt(osc)
    n_steps = em.em_steps(osc, history.duration, dt)
    dt = history.duration / n_steps
    alpha = np.ascontiguousarray(osc.alpha(history.values))
    generators = em.block_generators(seed, -(-history.batch // em.BLOCK_SIZE))
    out = np.empty((history.batch, 3))
    v_sd, x_sd = np.sqrt(np.diag(osc.stationary_covariance))
    for b, rng in enumerate(generators):
        lo, hi = b * em.BLOCK_SIZE, min((b + 1) * em.BLOCK_SIZE, history.batch)
        _reference_block(rng, alpha[lo:hi], history.times, n_steps, dt, osc.gamma,
                         osc.omega2, osc.sigma * math.sqrt(dt), v_sd, x_sd,
                         start == "equilibrium", out[lo:hi])
    return out


_HISTORY = np.random.default_rng(0).uniform(-2, 2, (130, 5))
#: 130 oscillators: two full blocks and a partial one; 1000 steps each (MIN_STEPS) or 2855.
CASES = {
    "const-rest": dict(stress=np.full(130, 1.0), time=1e-7, start="rest", seed=3),
    "const-eq": dict(stress=np.linspace(-1, 2, 130), time=2e-7, start="equilibrium", seed=5),
    "hist-rest": dict(stress=_HISTORY, time=1e-7, times=np.linspace(0, 1e-7, 5),
                      start="rest", seed=7),
    "hist2-eq": dict(stress=_HISTORY[:, :2], time=1e-7, times=np.array([0, 1e-7]),
                     start="equilibrium", seed=9),
    "long-eq": dict(stress=np.full(70, 0.5), time=1e-6, start="equilibrium", seed=11),
}
#: SHA-256 (first 16 hex digits) of displacement, velocity and position, by the code before
#: the cut (commit db3b640), for the first four cases.
DIGESTS = {"const-rest": "c08f1a44d1a67e96", "const-eq": "a3e7c7e7532dd2b2",
           "hist-rest": "2353ec5b555d06df", "hist2-eq": "2f532ee0edaca734"}


def _digest(r) -> str:
    h = hashlib.sha256()
    for a in (r.displacement, r.velocity, r.position):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("call_steps", [37, 999, 1000, 1001, 64 * 1000 - 1, 10**9])
@pytest.mark.parametrize("name", sorted(CASES))
def test_cut_kernel_gives_the_uncut_readings_bit_for_bit(monkeypatch, name, call_steps):
    """Cuts within an oscillator, at its end, across oscillators of a block and none at all:
    the same draws in the same order, the same arithmetic, the same bits."""
    kw = dict(CASES[name])
    stress, time = kw.pop("stress"), kw.pop("time")
    monkeypatch.setattr(em, "CALL_STEPS", call_steps)
    r = simulate_em(OSC, stress, time, **kw)
    ref = _reference(OSC, stress, time, **kw)
    assert np.array_equal(r.displacement, ref[:, 0] / r.time)
    assert np.array_equal(r.velocity, ref[:, 1]) and np.array_equal(r.position, ref[:, 2])
    if name in DIGESTS:
        assert _digest(r) == DIGESTS[name]


def test_a_long_run_is_cut_into_short_calls(monkeypatch):
    """Each kernel call takes at most CALL_STEPS steps per block and control returns to
    Python between calls (where Ctrl-C takes effect): 2 oscillators of 1.4e5 steps in
    28 calls of 1e4 steps, the readings those of one uncut call."""
    calls = []
    kernel = em._advance_blocks

    def counted(*args):
        calls.append(args[12])  # the budget of steps per block
        return kernel(*args)

    monkeypatch.setattr(em, "_advance_blocks", counted)
    monkeypatch.setattr(em, "CALL_STEPS", 10**4)
    cut = simulate_em(OSC, np.ones(2), 5e-5, seed=1)
    assert cut.steps == em.em_steps(OSC, 5e-5) > 10**5
    assert calls == [10**4] * math.ceil(2 * cut.steps / 10**4)
    monkeypatch.setattr(em, "CALL_STEPS", 10**9)
    whole = simulate_em(OSC, np.ones(2), 5e-5, seed=1)
    assert len(calls) == math.ceil(2 * cut.steps / 10**4) + 1
    assert np.array_equal(cut.stress, whole.stress)
