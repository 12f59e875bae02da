"""The paper's estimators (appendix "Estimation From Stress Measurements").

``orientation`` (the directions to the wall and of motion), ``angular_velocity`` (the maximal
correlation of two patterns), ``pca`` (principal components of the relative magnitudes),
``regression`` (the relative position's logit GLM and the diameter's gamma GLM), ``speed``
(the speed ratio), ``navigation`` (the fitted, serialisable ``NavigationEstimator`` that
combines them).
"""
