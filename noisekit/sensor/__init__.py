"""Layer 1, one sensor's physics and its readings (SI units).

``design`` (Fluid, SensorDesign, Oscillator: fluctuation-dissipation parameters),
``constants``, ``propagator`` (exact Gaussian transition), ``exact`` (exact path),
``euler_maruyama`` (numba reference integrator), ``stress_history``, ``readings``,
``theory`` (finite-time mean and variance), ``finite_time`` (its table), ``snr`` (closed
forms and Monte Carlo SNR), ``response`` (mean reading under a periodic drive), ``forward``
(the forward model: mean readings of n sensors from the pattern's modes, static, turning and
window-averaged, with their derivatives; the one path of the Monte Carlo, the bounds and the
estimators' studies).

Imports only the foundation module ``noisekit.validation`` (and ``reprokit``, below both
packages).
"""
