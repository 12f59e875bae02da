"""Where the paper's equilibrium SNR formula is off: exact finite-time variance vs t / tau.

Pipeline layer: tabulates :mod:`noisekit.theory` over averaging times and damping regimes
and draws the figure; the CLI command ``noisekit finite-time`` writes both to ``reports/``.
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


def plot_finite_time(table: pd.DataFrame, path) -> None:
    """Figure: exact / equilibrium variance against t / tau, one colour per regime."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for (name, grp), colour in zip(table.groupby("regime", sort=False), ["C0", "C1", "C2"],
                                   strict=False):
        ax.semilogx(grp.t_over_tau, grp.ratio_equilibrium, "-", color=colour,
                    label=f"{name}, from equilibrium")
        ax.semilogx(grp.t_over_tau, grp.ratio_rest, "--", color=colour,
                    label=f"{name}, from rest")
        ok = grp.ratio_asymptotic > 0
        ax.semilogx(grp.t_over_tau[ok], grp.ratio_asymptotic[ok], ":", color=colour, lw=1)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(0, 1.5)
    ax.set_xlabel("averaging time t / relaxation time")
    ax.set_ylabel("exact Var / equilibrium formula")
    ax.set_title("Finite-time reading variance (dotted: 1 - (gamma/omega^2 - 1/gamma)/t)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_finite_time_report(design: SensorDesign, out, command: str, version: str) -> dict:
    """Write finite_time.md, finite_time.csv and figures/finite_time.png under ``out``."""
    from pathlib import Path

    from .markdown import markdown_table
    from .tables import write_text_atomic

    table = finite_time_table(design)
    out = Path(out)
    figure = out / "figures" / "finite_time.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    plot_finite_time(table, figure)
    csv = out / "finite_time.csv"
    table.to_csv(csv, index=False)
    pick = table[table.t_over_tau.isin(table.t_over_tau.unique()[::8])]
    cols = ["regime", "t_over_tau", "time", "ratio_rest", "ratio_equilibrium", "ratio_asymptotic"]
    page = write_text_atomic(
        out / "finite_time.md",
        "# Finite-time correction of the sensor SNR\n\n"
        f"Command: `{command}` (noisekit {version}); deterministic, no seed.\n\n"
        "The paper's SNR (eq. 'signal to noise') uses the equilibrium variance "
        "sigma^2/(omega^4 t), valid for t >> relaxation time tau. The table gives the exact "
        "variance of one reading divided by that formula; 'asymptotic' is the derived "
        "1 - (gamma/omega^2 - 1/gamma)/t (from equilibrium). For the paper's sensor at "
        f"t = 5 ms the correction is {finite_time_correction(design.oscillator(), 5e-3):.2g}.\n\n"
        f"![finite-time variance](figures/{figure.name})\n\n"
        + markdown_table(pick[cols]) + "\n")
    return {"figure": str(figure), "table": str(csv), "page": str(page), "rows": len(table)}
