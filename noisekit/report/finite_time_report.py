"""The finite-time note: where the paper's equilibrium SNR formula is off (table, figure, page).

The numbers come from :func:`noisekit.sensor.finite_time.finite_time_table`; the CLI command
``noisekit finite-time --out DIR`` and the main job write this page.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from reprokit.files import write_text_atomic

from ..sensor.design import SensorDesign
from ..sensor.finite_time import finite_time_table
from ..sensor.theory import finite_time_correction
from . import figures
from .markdown import markdown_table

__all__ = ["plot_finite_time", "write_finite_time_report"]


def plot_finite_time(table: pd.DataFrame, path) -> None:
    """Figure: exact / equilibrium variance against t / tau, one colour per regime."""
    fig, ax = figures.subplots(figsize=(7, 4.5))
    for (name, grp), colour in zip(table.groupby("regime", sort=False), ["C0", "C1", "C2"],
                                   strict=False):
        ax.plot(grp.t_over_tau, grp.ratio_equilibrium, "-", color=colour,
                label=f"{name}, from equilibrium")
        ax.plot(grp.t_over_tau, grp.ratio_rest, "--", color=colour, label=f"{name}, from rest")
        ok = grp.ratio_asymptotic > 0
        ax.plot(grp.t_over_tau[ok], grp.ratio_asymptotic[ok], ":", color=colour, lw=1)
    figures.log_scale(ax, "x")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(0, 1.5)
    ax.set_xlabel("averaging time t / relaxation time")
    ax.set_ylabel("exact Var / equilibrium formula")
    ax.set_title("Finite-time reading variance (dotted: 1 - (gamma/omega^2 - 1/gamma)/t)")
    ax.legend(fontsize=7, loc="lower right")
    figures.finish(fig, path, dpi=120, left=0.7, right=0.15, bottom=0.55, top=0.35)


def finite_time_files(out) -> list[Path]:
    """The files :func:`write_finite_time_report` writes under ``out``."""
    out = Path(out)
    return [out / "finite_time.md", out / "finite_time.csv", out / "figures" / "finite_time.png"]


def write_finite_time_report(design: SensorDesign, out, command: str, version: str) -> dict:
    """Write finite_time.md, finite_time.csv and figures/finite_time.png under ``out``."""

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
