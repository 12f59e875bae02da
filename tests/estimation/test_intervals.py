"""Coverage of the clustered Monte Carlo intervals (noisekit.estimation.intervals) on draws
with a known answer.

Draws as the design sweep's: G = 200 clusters ("geometries") of R = 30 draws each, x = |a_g +
e_gr| with a cluster effect a_g ~ N(0, 1) shared by the cluster's draws and a draw effect
e_gr ~ N(0, 0.5^2). Marginally a + e ~ N(0, sigma^2), sigma^2 = 1.25, so the population
values are known in closed form: mean E|x| = sigma sqrt(2 / pi), median sigma z_{0.75}, RMS
sigma, and the fraction beyond c sigma 2 (1 - Phi(c)). For each metric, T = 400 independent
samples: a 95 % interval covers the population value in K of them, K ~ Binomial(400, 0.95)
(mean 380, sd 4.36) if its coverage is exact. The test accepts 380 -/+ 3.29 sd, i.e. 366 <= K
<= 394: a two-sided false-alarm probability of 1e-3 for an exact interval. Intervals that
ignored the clustering would cover far less (checked: the naive standard error is ~3x too
small here, coverage about 40 %). Fixed seed.
"""

import math
import zlib

import numpy as np
import pytest
from scipy import stats

from noisekit.estimation.intervals import (
    fraction_interval,
    mean_interval,
    median_interval,
    rms_interval,
)

G, R, T = 200, 30, 400
SIGMA = math.sqrt(1.25)
LOW, HIGH = 366, 394


def _samples(seed: int):
    rng = np.random.default_rng(seed)
    cluster = np.repeat(np.arange(G), R)
    for _ in range(T):
        a = rng.standard_normal(G)
        e = 0.5 * rng.standard_normal(G * R)
        yield np.abs(a[cluster] + e), cluster


@pytest.mark.parametrize("name, interval, truth, transform", [
    ("mean", mean_interval, SIGMA * math.sqrt(2.0 / math.pi), None),
    ("median", median_interval, SIGMA * stats.norm.ppf(0.75), None),
    ("rms", rms_interval, SIGMA, None),
    ("fraction beyond 2 sigma", fraction_interval, 2.0 * stats.norm.sf(2.0),
     lambda x: x > 2.0 * SIGMA),
    ("fraction beyond 2.5 sigma (rare: 1.2 %)", fraction_interval, 2.0 * stats.norm.sf(2.5),
     lambda x: x > 2.5 * SIGMA),
    ("fraction beyond 3 sigma (0.27 %, in about 5 clusters)", fraction_interval,
     2.0 * stats.norm.sf(3.0), lambda x: x > 3.0 * SIGMA),
])
def test_a_95_percent_interval_covers_the_known_answer_95_percent_of_the_time(
        name, interval, truth, transform):
    hits = 0
    for x, cluster in _samples(seed=zlib.crc32(name.encode())):
        low, high = interval(transform(x) if transform else x, cluster)
        hits += low <= truth <= high
    # the fractions' Clopper-Pearson interval is conservative by construction (coverage at
    # least nominal): only its lower side is tested (false-alarm probability 5e-4)
    high_ok = hits <= HIGH or interval is fraction_interval
    assert LOW <= hits and high_ok, f"{name}: {hits} of {T} intervals cover {truth:.4g}"


def test_ignoring_the_clusters_would_undercover():
    """The check above can fail: with one cluster per draw the same data give intervals
    about three times too narrow, which cover far fewer than 366 of 400."""
    hits = 0
    truth = SIGMA * math.sqrt(2.0 / math.pi)
    for x, _ in _samples(seed=7):
        low, high = mean_interval(x, np.arange(x.size))
        hits += low <= truth <= high
    assert hits < LOW


def test_nan_draws_are_left_out_and_empty_input_gives_nan():
    x = np.array([1.0, np.nan, 3.0, 5.0])
    cluster = np.array([0, 0, 1, 2])
    low, high = mean_interval(x, cluster)
    assert low < 3.0 < high
    assert all(math.isnan(v) for v in mean_interval(np.full(3, np.nan), np.arange(3)))
    assert all(math.isnan(v) for v in median_interval(np.full(3, np.nan), np.arange(3)))


def test_a_fraction_of_zero_has_a_positive_upper_end_within_0_1():
    low, high = fraction_interval(np.zeros(G * R, dtype=bool), np.repeat(np.arange(G), R))
    # no hit in any of the G clusters: Clopper-Pearson's 0 of G, 1 - 0.025^(1 / G)
    assert low == 0.0 and high == pytest.approx(1.0 - 0.025 ** (1.0 / G), rel=1e-12)
