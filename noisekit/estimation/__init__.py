"""Layer 2, estimators from stress readings (paper, appendix "Estimation From Stress
Measurements").

``fourier`` (coefficients, interpolation, relative magnitudes), ``orientation`` (directions to
the wall and of motion), ``pca``, ``regression`` (GLMs), ``angular_velocity``, ``speed``,
``navigation`` (the fitted, serialisable ``NavigationEstimator``), ``evaluation`` (truth and
error metrics), ``fitting`` (the estimator fitted from readings and truth).

May import ``noisekit.sensor`` and the foundation modules, never a higher layer.
"""
