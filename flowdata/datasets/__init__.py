"""Stored flow solutions and the pipelines that make them, built on ``flowdata.vessels``:
the table files (``store``, flowdata's names for ``reprokit.tables``), the sample set's
random geometries (``sampling``), its pipeline (``generate``) and loader (``samples``:
``load``, ``SampleSet``), the pattern sensitivities (``sensitivities``) and the
generalization scenarios (``scenarios``).
"""
