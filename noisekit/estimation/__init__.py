"""Layer 2, estimators from stress readings (paper, appendix "Estimation From Stress
Measurements") and the bounds on any estimator.

``fourier`` (coefficients, interpolation, relative magnitudes, the trigonometric maximiser),
``paper`` (sub-package of the paper's estimators: orientation, angular velocity, PCA, GLMs,
speed, and the fitted, serialisable ``NavigationEstimator``), ``efficient`` (sub-package of the
efficient family at the information limit: the pattern surrogate, the shared
``PatternLikelihood``, the ``EfficientEstimator`` and the sequence fit of a turning robot's
windows), ``fitting`` (estimators of both families fitted from readings and truth),
``evaluation`` (truth and error metrics), ``intervals`` (95 % intervals of Monte Carlo
metrics over clustered draws), ``fisher`` (Fisher information, Cramer-Rao and Van
Trees bounds), ``side_flip`` (the ideal detector's wrong-side probability), ``ties`` (near ties
decided at a stated tolerance).

Public functions check their input; where a caller has checked it already (the Monte Carlo's
own draws), it passes ``check=False`` instead of calling a private twin. May import
``noisekit.sensor`` and the foundation modules, never a higher layer.
"""
