"""Layer 3, studies that combine flow, sensors and estimators.

``flow`` (the stored flow set as noisekit sees it, ``FlowSet``), ``patterns`` (vessel-frame
patterns at the sensors), ``sensor_array`` (noisy readings on a turning robot),
``montecarlo``, ``sweep`` (design sweeps on a local pool or Dask, resumable), ``reproduce``
(the paper reproduction).

May import ``noisekit.sensor``, ``noisekit.estimation``, ``flowdata`` and the foundation
modules, never ``noisekit.report`` or the CLI.
"""
