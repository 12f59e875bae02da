"""The efficient family: estimators at the information limit.

``surrogate`` (the wall-frame pattern's Legendre surrogate over (rp, d)), ``likelihood``
(``PatternLikelihood``: the readings' likelihood under the surrogate, its matched filter,
evidence and joint fit, shared by the estimator, the sequence fit and the studies),
``estimator`` (``EfficientEstimator``: posterior means and maximum likelihood), ``sequence``
(a turning robot's back-to-back windows fused in one fit).
"""
