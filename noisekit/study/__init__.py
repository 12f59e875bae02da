"""Layer 3, studies that combine flow, sensors and estimators.

``flow`` (the stored flow set as noisekit sees it, ``FlowSet``), ``patterns`` (vessel-frame
patterns at the sensors), ``sensor_array`` (noisy readings on a turning robot),
``montecarlo``, ``sweep`` (design sweeps through ``reprokit.tasks``, resumable),
``reproduce`` (the paper reproduction), ``information`` (the bounds of a design, per
geometry), ``efficiency`` (the efficient family against its bound, the ambiguity
diagnosis), ``tracking`` (a turning robot's windows fused over time), ``scenarios`` (the
straight-vessel estimators on the stored generalization scenarios).

May import ``noisekit.sensor``, ``noisekit.estimation``, ``flowdata`` and the foundation
modules, never ``noisekit.report`` or the CLI.
"""
