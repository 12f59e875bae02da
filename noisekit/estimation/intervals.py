"""95 % intervals of Monte Carlo metrics whose draws come in clusters (geometries).

A design metric averages N = G R draws: R noise realizations of each of G geometries. The
draws of one geometry share its error scale (a geometry near the axis is hard for every
realization), so the N draws are not independent and an interval that treats them so is too
narrow. The intervals here treat the geometries as the sampling unit (the stored test
geometries are a random sample of the sampling recipe; the realizations are nested in them),
with the cluster-robust (sandwich) variance of a ratio estimator (Cochran, *Sampling
Techniques*, 3rd ed., 1977, section 6.4; the "cluster-robust" standard error of
econometrics), which captures both the geometry-to-geometry and the noise variation:

* a mean of the non-NaN values x (a mean error, a mean of squares for an RMS, a fraction of
  indicators): m = sum_g S_g / sum_g n_g with S_g, n_g the sum and count of geometry g, and
  var(m) = G / (G - 1) sum_g (S_g - m n_g)^2 / (sum_g n_g)^2; the interval m -/+ z se
  (z = 1.96). A fraction uses the Clopper-Pearson interval at the effective sample size
  n_eff = p (1 - p) / se^2 (the cluster design effect; Korn and Graubard's interval), which
  stays inside [0, 1] and is conservative; an RMS is the square root of its mean-square
  interval;
* a median: Woodruff's interval (Woodruff 1952, J. Am. Stat. Assoc. 47, 635; the standard
  one for quantiles of clustered survey samples): the fraction p of draws at or below the
  median has the cluster-robust standard error se_p of a mean of indicators, and the
  interval is the pooled sample's quantiles at 1/2 -/+ z se_p.

All are large-sample intervals over G clusters; ``tests/estimation/test_intervals.py``
measures their coverage on clustered draws with known answers (G = 200, R = 30: within the
binomial band of 95 % for means, medians and RMS; at least 95 % for fractions, conservative
where their hits fall in a handful of clusters).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Z95", "cluster_mean", "mean_interval", "fraction_interval", "rms_interval",
           "median_interval"]

#: The standard normal's 97.5 % quantile: two-sided 95 % intervals.
Z95 = 1.959963984540054


def cluster_mean(x: np.ndarray, cluster: np.ndarray) -> tuple[float, float, int]:
    """(mean of the non-NaN ``x``, its cluster-robust standard error, the number of clusters
    with a value) for draws ``x`` labelled by ``cluster`` (any hashable labels, e.g. sample
    ids); (NaN, NaN, 0) without a value."""
    x = np.asarray(x, dtype=float)
    keep = ~np.isnan(x)
    if not keep.any():
        return float("nan"), float("nan"), 0
    labels = np.asarray(cluster)[keep]
    if labels.dtype.kind in "iu" and labels.min() >= 0:  # sample ids: counted directly
        g = labels
    else:
        _, g = np.unique(labels, return_inverse=True)
    total = np.bincount(g, weights=x[keep])
    count = np.bincount(g).astype(float)
    present = count > 0
    total, count = total[present], count[present]
    m = total.sum() / count.sum()
    n_clusters = len(count)
    if n_clusters < 2:
        return float(m), float("nan"), n_clusters
    var = n_clusters / (n_clusters - 1) * np.sum((total - m * count) ** 2) / count.sum() ** 2
    return float(m), float(np.sqrt(var)), n_clusters


def mean_interval(x, cluster) -> tuple[float, float]:
    """95 % interval of the mean of the non-NaN ``x`` (module docstring)."""
    m, se, _ = cluster_mean(x, cluster)
    return m - Z95 * se, m + Z95 * se


def fraction_interval(hit, cluster) -> tuple[float, float]:
    """95 % interval of the fraction of true ``hit`` (booleans, or NaN where undefined):
    the Korn-Graubard interval (Korn and Graubard 1998, Survey Methodology 24, 193), the
    Clopper-Pearson interval at the cluster design's effective sample size n_eff = p (1 - p)
    / se^2 (at most the number of draws; the number of clusters where p is 0 or 1 and se
    vanishes), with their degrees-of-freedom factor (z / t_df)^2 on n_eff. The variance of a
    rare fraction rests on the k clusters that hold its hits, so df = k - 1 here (Korn and
    Graubard take the design's clusters less strata): without it the interval undercovered
    rare events (measured at p = 0.27 % in about 5 of 200 clusters: 83 %; with it 99.5 %)."""
    from scipy.stats import beta, t

    p, se, n_clusters = cluster_mean(hit, cluster)
    if not np.isfinite(p) or n_clusters < 2:
        return float("nan"), float("nan")
    hit = np.asarray(hit, dtype=float)
    keep = ~np.isnan(hit)
    n = float(n_clusters)
    if 0.0 < p < 1.0 and se > 0.0:
        holding = np.unique(np.asarray(cluster)[keep][hit[keep] > 0.0]).size
        df = max(holding - 1, 1)
        n = min(p * (1.0 - p) / se**2, float(keep.sum())) * (Z95 / t.ppf(0.975, df)) ** 2
    x = p * n
    low = 0.0 if x <= 0.0 else float(beta.ppf(0.025, x, n - x + 1.0))
    high = 1.0 if x >= n else float(beta.ppf(0.975, x + 1.0, n - x))
    return low, high


def rms_interval(x, cluster) -> tuple[float, float]:
    """95 % interval of the root mean square of the non-NaN ``x``: the square root of its
    mean square's interval (the lower end at least 0)."""
    low, high = mean_interval(np.asarray(x, dtype=float) ** 2, cluster)
    return float(np.sqrt(max(low, 0.0))), float(np.sqrt(high))


def median_interval(x, cluster) -> tuple[float, float]:
    """Woodruff's 95 % interval of the median of the non-NaN ``x``."""
    x = np.asarray(x, dtype=float)
    keep = ~np.isnan(x)
    if not keep.any():
        return float("nan"), float("nan")
    values, labels = x[keep], np.asarray(cluster)[keep]
    median = np.median(values)
    _, se, n_clusters = cluster_mean((values <= median).astype(float), labels)
    if n_clusters < 2:
        return float("nan"), float("nan")
    q = np.clip([0.5 - Z95 * se, 0.5 + Z95 * se], 0.0, 1.0)
    low, high = np.quantile(values, q)
    return float(low), float(high)
