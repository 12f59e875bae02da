"""Layer 2, estimators from stress readings (paper, appendix "Estimation From Stress
Measurements").

The paper's estimators: ``fourier`` (coefficients, interpolation, relative magnitudes),
``orientation`` (directions to the wall and of motion), ``pca``, ``regression`` (GLMs),
``angular_velocity``, ``speed``, ``navigation`` (the fitted, serialisable
``NavigationEstimator``), ``evaluation`` (truth and error metrics), ``fitting`` (estimators
fitted from readings and truth). At the information limit: ``surrogate`` (the wall-frame
pattern's Legendre surrogate), ``efficient`` (``EfficientEstimator``: matched filter,
posterior means, maximum likelihood), ``sequence`` (a turning robot's windows fused),
``reading_derivatives`` (the mean readings' derivatives), ``bounds`` (Fisher information,
Cramer-Rao and Van Trees bounds), ``side_flip`` (the ideal detector's wrong-side
probability). ``ties`` decides near ties at a stated tolerance.

May import ``noisekit.sensor`` and the foundation modules, never a higher layer.
"""
