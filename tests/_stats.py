"""Statistical acceptance rules shared by the tests.

Every check has a stated false-alarm probability ``ALPHA`` (the chance that a correct
implementation fails it with the fixed seed drawn at random); tolerances follow from the
sample size, never from tuning.
"""

import numpy as np
import scipy.stats

#: False-alarm probability of one check (two-sided).
ALPHA = 1e-5


def assert_mean(samples, mu, sd, alpha=ALPHA):
    """Sample mean within z_{alpha/2} standard errors of ``mu`` (exact sd ``sd`` known)."""
    x = np.asarray(samples, dtype=float)
    k = scipy.stats.norm.isf(alpha / 2)
    z = (x.mean() - mu) / (sd / np.sqrt(x.size))
    assert abs(z) < k, f"mean {x.mean():.6g} vs {mu:.6g}: z = {z:.2f}, limit {k:.2f}"


def assert_variance(samples, var, alpha=ALPHA, mean=None):
    """Sample variance consistent with ``var`` by the two-sided chi-square test.

    With ``mean`` known the statistic has N degrees of freedom, else N - 1.
    """
    x = np.asarray(samples, dtype=float)
    if mean is None:
        df, ss = x.size - 1, np.sum((x - x.mean()) ** 2)
    else:
        df, ss = x.size, np.sum((x - mean) ** 2)
    stat = ss / var
    lo, hi = scipy.stats.chi2.ppf([alpha / 2, 1 - alpha / 2], df)
    assert lo < stat < hi, (
        f"variance ratio {stat / df:.5f} outside [{lo / df:.5f}, {hi / df:.5f}] (df={df})"
    )


def relative_variance_se(n):
    """Standard error of s^2 / sigma^2 for n Gaussian samples: sqrt(2 / (n - 1))."""
    return np.sqrt(2.0 / (n - 1))
