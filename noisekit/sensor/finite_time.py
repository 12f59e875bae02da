"""Where the paper's equilibrium SNR formula is off: exact finite-time variance vs t / tau.

Tabulates :mod:`noisekit.sensor.theory` over averaging times and damping regimes; the page
and figure are drawn by :mod:`noisekit.report.finite_time_report`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from .design import SensorDesign
from .theory import equilibrium_reading_variance, finite_time_correction, reading_variance

#: Stiffness as a multiple of critical damping k_c = m gamma^2 / 4.
REGIMES = {"overdamped (k = 0.1 k_c)": 0.1, "critical (k = k_c)": 1.0,
           "underdamped (k = 10 k_c)": 10.0}


def finite_time_table(design: SensorDesign, t_over_tau=None) -> pd.DataFrame:
    """Exact / equilibrium reading variance for both starts, per regime and t / tau.

    Columns: regime, stiffness (N/m), relaxation_time (s), t_over_tau, time (s),
    ratio_rest, ratio_equilibrium, ratio_asymptotic (1 - finite_time_correction).
    """
    if t_over_tau is None:
        t_over_tau = np.geomspace(0.1, 1e4, 41)
    k_crit = replace(design, stiffness=None).spring_constant
    rows = []
    for name, factor in REGIMES.items():
        d = replace(design, stiffness=factor * k_crit)
        osc = d.oscillator()
        for x in t_over_tau:
            t = float(x) * osc.relaxation_time
            eq = equilibrium_reading_variance(osc, t)
            rows.append({
                "regime": name, "stiffness": d.spring_constant,
                "relaxation_time": osc.relaxation_time, "t_over_tau": float(x), "time": t,
                "ratio_rest": reading_variance(osc, t, "rest") / eq,
                "ratio_equilibrium": reading_variance(osc, t, "equilibrium") / eq,
                "ratio_asymptotic": 1.0 - finite_time_correction(osc, t),
            })
    return pd.DataFrame(rows)
