"""Euler-Maruyama integration of the sensor SDE: the reference integrator (paper eq. "noise").

Scheme (Ito, explicit, step dt, stress sampled at the left end of each step):

    V_{n+1} = V_n + (-gamma V_n - omega^2 X_n + alpha(t_n)) dt + sigma sqrt(dt) xi_n
    X_{n+1} = X_n + V_n dt,        A_{n+1} = A_n + X_n dt,        xi_n ~ N(0, 1).

Step control. The scheme's amplification matrix M = I + J dt must have spectral radius < 1
(stability; roughly gamma dt < 2 and omega^2 dt < gamma). Its stationary covariance P_dt
solves P = M P M^T + diag(sigma^2 dt, 0); to first order in dt (derived by expanding that
equation around the equilibrium covariance),

    Var_dt[X] = (kB T / k) (1 + dt omega^2 / gamma),
    Var_dt[V] = (kB T / m) (1 + dt (gamma / 2 + omega^2 / gamma)),

so the relative bias is first order, b(dt) = dt (gamma / 2 + omega^2 / gamma) for the
velocity. A step with b(dt) > ``max_bias`` is refused as inaccurate; ``dt=None`` picks
b(dt) = 0.01. (The reading A(t)/t is more forgiving: summing the V update shows
omega^2 A_N = -(V_N - V_0) - gamma (X_N - X_0) + sum alpha_n dt + sigma W_N exactly, so the
bias of the reading variance is O(dt / t).)

Parallelism and reproducibility. Oscillators are grouped in fixed blocks of
``BLOCK_SIZE``; block b draws from its own ``numpy.random.Generator`` spawned from the seed
(``SeedSequence.spawn``). Blocks run in parallel under numba's ``prange``, each block
sequentially on one thread, so the readings depend on the seed alone, never on the thread
count. The kernel runs in calls of at most ``CALL_STEPS`` steps per block, each block's
oscillators carried across calls with their state (the same draws in the same order, the
same arithmetic: bit-identical readings for any cut), so that Ctrl-C and SIGTERM, handled by
Python between two calls, stop a run of any length within a fraction of a second.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import scipy.linalg
from tqdm import tqdm

from ..validation import (
    require_bool,
    require_count,
    require_in_range,
    require_physical,
    require_positive,
    require_random_state,
)
from .design import Oscillator, check_oscillator
from .readings import Readings
from .stress_history import stress_history
from .theory import check_start

#: Oscillators per random stream. Fixed: changing it changes the readings for a seed.
BLOCK_SIZE = 64

#: Relative bias of the stationary variance that the default step aims at.
DEFAULT_BIAS = 0.01

#: Fewest steps over an averaging time. The left-point sums of the scheme integrate the
#: deflection from rest with a relative error of order 1 / steps (one step from rest gives
#: A = 0 exactly), so a time shorter than the stable step is still cut into this many steps.
MIN_STEPS = 1000

#: Conservative single-thread speed of the kernel, steps per second per oscillator step
#: (measured 1.7e8, reports/benchmarks.md); used only to estimate the cost of a run.
STEPS_PER_SECOND = 1.0e8

#: Most steps that one call of the kernel takes per block of oscillators (about 0.1-0.3 s
#: per call at the kernel's speed): between calls, Ctrl-C and SIGTERM take effect. The
#: readings do not depend on it.
CALL_STEPS = 20_000_000
#: Default cost guard of :func:`simulate_em`, estimated seconds of wall time (the command
#: line's budget, ``noisekit.cli.BUDGET_SECONDS``); ``max_seconds=None`` lifts it.
MAX_SECONDS = 600.0


def variance_bias(osc: Oscillator, dt: float) -> float:
    """First-order relative bias of the EM stationary variance of V: dt (gamma/2 + w^2/gamma)."""
    return dt * (osc.gamma / 2.0 + osc.omega2 / osc.gamma)


def amplification_matrix(osc: Oscillator, dt: float) -> np.ndarray:
    """The EM update M = I + J dt of the (V, X) system."""
    return np.array([[1.0 - osc.gamma * dt, -osc.omega2 * dt], [dt, 1.0]])


def spectral_radius(osc: Oscillator, dt: float) -> float:
    """Spectral radius of the EM amplification matrix (stability needs < 1)."""
    return float(np.max(np.abs(np.linalg.eigvals(amplification_matrix(osc, dt)))))


def stationary_covariance_em(osc: Oscillator, dt: float) -> np.ndarray:
    """Exact stationary covariance of (V, X) under EM: P = M P M^T + diag(sigma^2 dt, 0)."""
    scale = np.sqrt(np.diag(osc.stationary_covariance))  # solve in equilibrium units
    m = amplification_matrix(osc, dt) * scale[None, :] / scale[:, None]
    q = np.diag([osc.sigma**2 * dt / scale[0] ** 2, 0.0])
    return scipy.linalg.solve_discrete_lyapunov(m, q) * np.outer(scale, scale)


def default_dt(osc: Oscillator) -> float:
    """A safe step: relative stationary-variance bias ``DEFAULT_BIAS`` (1 %), s."""
    return DEFAULT_BIAS / variance_bias(osc, 1.0)


def em_steps(osc: Oscillator, time: float, dt: float | None = None) -> int:
    """Steps per oscillator that :func:`simulate_em` takes over ``time`` (s) with step ``dt``."""
    dt = default_dt(osc) if dt is None else dt
    return max(MIN_STEPS, math.ceil(time / dt - 1e-9))


def em_seconds(osc: Oscillator, batch: int, time: float, dt: float | None = None,
               threads: int = 1) -> float:
    """Estimated wall time of :func:`simulate_em` for ``batch`` oscillators, s."""
    return batch * em_steps(osc, time, dt) / (STEPS_PER_SECOND * max(1, threads))


def check_dt(osc: Oscillator, dt: float, max_bias: float = 0.05, name: str = "dt") -> float:
    """Refuse a step that makes the scheme unstable or biased by more than ``max_bias``
    (ValueError naming ``name``, e.g. the command line's ``--dt``)."""
    dt = require_physical(name, dt, "time")
    max_bias = require_in_range("max_bias", max_bias, 0.0, 1.0)
    gdt, wdt = osc.gamma * dt, osc.omega * dt
    safe = default_dt(osc)
    if spectral_radius(osc, dt) >= 1.0:
        raise ValueError(
            f"{name}={dt:.3g} s makes Euler-Maruyama unstable (gamma*dt={gdt:.3g}, "
            f"omega*dt={wdt:.3g}; stability needs gamma*dt < 2 and omega^2*dt < gamma); "
            f"use dt <= {safe:.3g} s"
        )
    bias = variance_bias(osc, dt)
    if bias > max_bias:
        raise ValueError(
            f"{name}={dt:.3g} s is too coarse: gamma*dt={gdt:.3g}, omega*dt={wdt:.3g} give a "
            f"relative variance bias of {bias:.3g} > max_bias={max_bias:g}; "
            f"use dt <= {max_bias / bias * dt:.3g} s (default {safe:.3g} s)"
        )
    return dt


@numba.njit(nogil=True, cache=True)
def _advance(rng, alpha, times, n_steps, dt, gamma, w2, noise, v_sd, x_sd, from_eq, budget,
             cursor, state, out):
    """EM over one block, at most ``budget`` steps from where ``cursor`` and ``state`` left it:
    alpha (nb, K) on times (K+1 if K == 1 else K,).

    The block's oscillators run one after the other, each over its ``n_steps`` steps, as one
    uninterrupted call would run them: the same draws from ``rng`` in the same order and the
    same arithmetic, so cutting the work into calls leaves the readings bit-identical.
    ``cursor`` = (oscillator, its next step, its stress segment j) and ``state`` = (A, V, X,
    slope) carry an oscillator across calls (step 0: not started). Writes the final (A, V, X)
    of oscillator i to out[i, 0:3].
    """
    nb, k = alpha.shape
    i, n, j = cursor[0], cursor[1], cursor[2]
    acc, v, x, slope = state[0], state[1], state[2], state[3]
    while i < nb and budget > 0:
        a = alpha[i, 0]
        if n == 0:
            if from_eq:
                v = v_sd * rng.standard_normal()
                x = a / w2 + x_sd * rng.standard_normal()
            else:
                v = 0.0
                x = 0.0
            acc = 0.0
            if k > 1:
                j = 0
                slope = (alpha[i, 1] - alpha[i, 0]) / (times[1] - times[0])
        stop = min(n_steps, n + budget)
        if k == 1:
            for _ in range(n, stop):
                dv = (a - gamma * v - w2 * x) * dt + noise * rng.standard_normal()
                acc += x * dt
                x += v * dt
                v += dv
        else:
            for m in range(n, stop):
                t = m * dt
                while j < k - 2 and t >= times[j + 1]:
                    j += 1
                    slope = (alpha[i, j + 1] - alpha[i, j]) / (times[j + 1] - times[j])
                a = alpha[i, j] + slope * (t - times[j])
                dv = (a - gamma * v - w2 * x) * dt + noise * rng.standard_normal()
                acc += x * dt
                x += v * dt
                v += dv
        budget -= stop - n
        n = stop
        if n == n_steps:
            out[i, 0] = acc
            out[i, 1] = v
            out[i, 2] = x
            i += 1
            n = 0
    cursor[0], cursor[1], cursor[2] = i, n, j
    state[0], state[1], state[2], state[3] = acc, v, x, slope


@numba.njit(parallel=True, cache=True)
def _advance_blocks(rngs, alpha, times, n_steps, dt, gamma, w2, noise, v_sd, x_sd, from_eq,
                    block, budget, cursors, states, out):
    """:func:`_advance` on every block of a group (block b: rows b*block...), in parallel."""
    n_blocks = len(rngs)
    for ib in numba.prange(n_blocks):
        b = np.int64(ib)  # prange indices are unsigned; typed-list indexing wants int64
        lo = b * block
        hi = min(lo + block, alpha.shape[0])
        _advance(rngs[b], alpha[lo:hi], times, n_steps, dt, gamma, w2, noise, v_sd, x_sd,
                 from_eq, budget, cursors[b], states[b], out[lo:hi])


def block_generators(seed, n_blocks: int) -> list[np.random.Generator]:
    """One independent Generator per block, spawned from ``seed`` (int, SeedSequence or None)."""
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [np.random.Generator(np.random.PCG64(s)) for s in seq.spawn(n_blocks)]


def simulate_em(
    osc: Oscillator,
    stress,
    time: float,
    *,
    times=None,
    dt: float | None = None,
    start: str = "rest",
    seed=None,
    max_bias: float = 0.05,
    threads: int | None = None,
    progress: bool = False,
    max_seconds: float | None = MAX_SECONDS,
) -> Readings:
    """Readings of a batch of sensor axes by Euler-Maruyama (reference integrator).

    Parameters
    ----------
    osc : Oscillator
        One axis of a sensor design (``SensorDesign.oscillator``).
    stress : array_like
        Applied stress in Pa: shape (batch,) constant in time, or (batch, K) on ``times``.
    time : float
        Averaging time t, s.
    times : array_like, optional
        Time grid (K,) from 0 to ``time`` for a stress history (piecewise linear).
    dt : float, optional
        Step, s; rounded down so that a whole number of steps, at least ``MIN_STEPS``, spans
        ``time``. ``None`` picks :func:`default_dt`. Refused when unstable or biased beyond
        ``max_bias``.
    start : {"rest", "equilibrium"}
        Initial state: at rest, or drawn from equilibrium for the initial stress.
    seed : int, SeedSequence or None
        Seed of the random streams; the result depends on it alone.
    threads : int, optional
        Number of numba threads (default: numba's current setting).
    progress : bool
        Show a progress bar over blocks of oscillators (does not change the readings).
    max_seconds : float or None
        Cost guard: a run whose estimated wall time (:func:`em_seconds`, batch x steps at
        ``STEPS_PER_SECOND`` per thread) exceeds it is refused with the estimate before any
        step (default ``MAX_SECONDS``, the command line's budget); ``None`` lifts it. The
        readings do not depend on it.
    """
    check_oscillator(osc)
    check_start(start)
    require_random_state("seed", seed, generator=False)
    progress = require_bool("progress", progress)
    max_bias = require_in_range("max_bias", max_bias, 0.0, 1.0)
    most = numba.config.NUMBA_NUM_THREADS
    if threads is not None and require_count("threads", threads, 1) > most:
        raise ValueError(f"threads must be an integer in [1, {most}]; got {threads!r}")
    if max_seconds is not None:
        max_seconds = require_positive("max_seconds", max_seconds)
    history = stress_history(stress, time, times)
    dt = default_dt(osc) if dt is None else check_dt(osc, dt, max_bias)
    n_steps = em_steps(osc, history.duration, dt)
    if max_seconds is not None:
        workers = threads if threads is not None else numba.get_num_threads()
        seconds = history.batch * n_steps / (STEPS_PER_SECOND * workers)
        if seconds > max_seconds:
            raise ValueError(
                f"simulate_em of {history.batch} oscillators x {n_steps} steps (time "
                f"{history.duration:g} s, dt {history.duration / n_steps:.3g} s, {workers} "
                f"threads) would take about {seconds:.3g} s, above max_seconds={max_seconds:g}; "
                "use simulate_exact (the same distribution, one random number per reading), "
                "a smaller batch or a shorter time, or pass max_seconds=None to run it anyway")
    dt = history.duration / n_steps
    alpha = np.ascontiguousarray(osc.alpha(history.values))
    n_blocks = -(-history.batch // BLOCK_SIZE)
    generators = block_generators(seed, n_blocks)
    out = np.empty((history.batch, 3))
    v_sd, x_sd = np.sqrt(np.diag(osc.stationary_covariance))
    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(int(threads))
    args = (history.times, n_steps, dt, osc.gamma, osc.omega2, osc.sigma * math.sqrt(dt),
            v_sd, x_sd, start == "equilibrium", BLOCK_SIZE)
    try:
        # Groups of whole blocks, each advanced by at most CALL_STEPS steps per call: a call
        # takes a fraction of a second, and Python runs its signal handlers between calls,
        # so Ctrl-C stops a run of any length at once. Each block keeps its stream and its
        # order of draws, so the readings do not depend on the cuts (nor on the threads).
        per_block = BLOCK_SIZE * n_steps
        group = numba.get_num_threads() * max(1, CALL_STEPS // per_block)
        with tqdm(total=history.batch, unit="osc", disable=not progress, leave=False) as bar:
            for first in range(0, n_blocks, group):
                last = min(first + group, n_blocks)
                lo, hi = first * BLOCK_SIZE, min(last * BLOCK_SIZE, history.batch)
                streams = numba.typed.List(generators[first:last])
                cursors = np.zeros((last - first, 3), dtype=np.int64)
                states = np.zeros((last - first, 4))
                for _ in range(-(-min(per_block, (hi - lo) * n_steps) // CALL_STEPS)):
                    before = int(cursors[:, 0].sum())
                    _advance_blocks(streams, alpha[lo:hi], *args, CALL_STEPS, cursors, states,
                                    out[lo:hi])
                    bar.update(int(cursors[:, 0].sum()) - before)
    finally:
        numba.set_num_threads(previous)
    displacement = out[:, 0] / history.duration
    return Readings(displacement=displacement, stress=osc.calibration * displacement,
                    time=history.duration, dt=dt, steps=n_steps, velocity=out[:, 1].copy(),
                    position=out[:, 2].copy())
