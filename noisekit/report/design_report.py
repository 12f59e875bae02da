"""Design tables and figures of a sweep (presentation layer): ``design.md``, the stored
tables (:mod:`noisekit.report.tables`) and PNG figures under ``reports/``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..storage import write_text_atomic
from ..study.sweep import REFERENCE, TARGETS
from .markdown import markdown_table
from .tables import write_table

__all__ = ["write_design_report", "reference_rows", "MODEL_LABELS"]

MODEL_LABELS = {
    (False, "snapshot"): "no turn during the average (paper's snapshot)",
    (True, "snapshot"): "robot turns; paper's estimators",
    (True, "rotation-aware"): "robot turns; rotation-aware estimators",
}
METRICS = [
    ("wall_direction_mean_error_deg", "direction to wall, mean error (deg)", True),
    ("motion_direction_correct_fraction", "direction of motion, correct fraction", False),
    ("rp_rms", "relative position RMS", True),
    ("diameter_rms", "diameter RMS (um)", True),
    ("omega_mean_abs_error", "angular velocity mean error (rad/s)", True),
    ("speed_mean_rel_error", "speed mean relative error", True),
]


def _select(table: pd.DataFrame, **kw) -> pd.DataFrame:
    sel = np.ones(len(table), dtype=bool)
    for key, value in kw.items():
        col = table[key]
        sel &= np.isclose(col.astype(float), value) if isinstance(value, float) else col == value
    return table[sel]


def reference_rows(table: pd.DataFrame) -> pd.DataFrame:
    """Rows of the reference design (n = 30, coverage 0.5, g = 8, stored flow speeds)."""
    t = table[table["size"].isna()] if "size" in table else table
    return _select(t, n=REFERENCE["n"], coverage=REFERENCE["coverage"],
                   shape=REFERENCE["shape"], speed_scale=REFERENCE["speed_scale"])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fig_snr(table, path) -> bool:
    t = _select(table[table["size"].isna()], coverage=0.5, shape=8.0, speed_scale=1.0,
                rotation=False, variant="snapshot")
    if t["n"].nunique() < 2 or t["time"].nunique() < 2:
        return False
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, col, label in ((axes[0], "snr_analytic_db", "analytic SNR_n at 1 Pa (dB)"),
                           (axes[1], "wall_direction_mean_error_deg",
                            "direction to wall, mean error (deg)")):
        piv = t.pivot_table(index="n", columns="time", values=col)
        data = piv.to_numpy()
        norm = None
        if col != "snr_analytic_db":
            from matplotlib.colors import LogNorm

            norm = LogNorm(vmin=max(np.nanmin(data), 1e-2), vmax=np.nanmax(data))
        im = ax.pcolormesh(np.arange(piv.shape[1] + 1), np.arange(piv.shape[0] + 1), data,
                           cmap="viridis" if norm is None else "magma_r", norm=norm)
        fig.colorbar(im, ax=ax, label=label)
        ax.set_xticks(np.arange(piv.shape[1]) + 0.5,
                      [f"{x:g}" for x in piv.columns], rotation=90, fontsize=7)
        ax.set_yticks(np.arange(piv.shape[0]) + 0.5, [str(x) for x in piv.index])
        ax.set_xlabel("averaging time t (s)")
        ax.set_ylabel("sensor count n")
        if col == "snr_analytic_db":
            for (i, j), v in np.ndenumerate(data):
                ax.text(j + 0.5, i + 0.5, f"{v:.0f}", ha="center", va="center", fontsize=6,
                        color="w")
    axes[0].set_title("SNR_n (coverage 0.5, g = 8)", fontsize=9)
    axes[1].set_title("end-to-end: wall-direction error (no turn)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _metric_panels(draw, title: str, path) -> None:
    """The six METRICS against averaging time on a 2 x 3 grid; ``draw(ax, col)`` plots."""
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, (col, label, logy) in zip(axes.ravel(), METRICS, strict=True):
        draw(ax, col)
        ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
        ax.set_xlabel("averaging time t (s)")
        ax.set_title(label, fontsize=9)
    axes[0, 0].legend(fontsize=7)
    _finish(fig, title, path)


def _finish(fig, title: str, path) -> None:
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)


def _fig_errors_vs_time(table, path, rotation: bool, variant: str) -> bool:
    t = _select(table[table["size"].isna()], coverage=0.5, shape=8.0, speed_scale=1.0,
                rotation=rotation, variant=variant)
    if t["time"].nunique() < 2:
        return False
    counts = sorted(t["n"].unique())
    colors = _plt().cm.viridis(np.linspace(0, 0.9, len(counts)))
    targets = {"wall_direction_mean_error_deg": TARGETS["wall_direction_mean_error_deg"],
               "rp_rms": TARGETS["rp_rms"]}

    def draw(ax, col):
        for n, c in zip(counts, colors, strict=True):
            g = t[t["n"] == n].sort_values("time")
            ax.plot(g["time"], g[col], "o-", ms=3, color=c, label=f"n = {n}")
            ax.plot(g["time"], g[f"{col}_floor"], ":", color=c, lw=1)
        if col in targets:
            ax.axhline(targets[col], color="r", lw=0.8, ls="--")

    _metric_panels(draw, f"{MODEL_LABELS[(rotation, variant)]}: Monte Carlo (solid) and "
                         "noise-free floor (dotted); red: default targets", path)
    return True


def _fig_rotation_cost(table, path) -> bool:
    ref = reference_rows(table)
    if ref["rotation"].nunique() < 2 or ref["time"].nunique() < 2:
        return False

    def draw(ax, col):
        for (rot, var), lab in MODEL_LABELS.items():
            g = ref[(ref["rotation"] == rot) & (ref["variant"] == var)].sort_values("time")
            if len(g):
                line, = ax.plot(g["time"], g[col], "o-", ms=3, label=lab)
                ax.plot(g["time"], g[f"{col}_floor"], ":", color=line.get_color(), lw=1)

    _metric_panels(draw, "what the turn during the average costs (n = 30, coverage 0.5, "
                         "g = 8); dotted: noise-free floor", path)
    return True


def _fig_shortest(shortest, path) -> bool:
    s = shortest[shortest["coverage"].eq(0.5) & np.isclose(shortest["shape"], 8.0)
                 & np.isclose(shortest["speed_scale"], 1.0)]
    if s["n"].nunique() < 2:
        return False
    plt = _plt()
    fig, axes = plt.subplots(1, len(TARGETS), figsize=(4.2 * len(TARGETS), 3.8))
    for ax, (target, value) in zip(np.atleast_1d(axes), TARGETS.items(), strict=True):
        for (rot, var), lab in MODEL_LABELS.items():
            g = s[(s["target"] == target) & (s["rotation"] == rot) & (s["variant"] == var)]
            g = g.sort_values("n")
            if len(g):
                ax.plot(g["n"], g["time"], "o-", label=lab)
        ax.set_yscale("log")
        ax.set_xlabel("sensor count n")
        ax.set_ylabel("shortest averaging time (s)")
        ax.set_title(f"{target} <= {value:g}", fontsize=8)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    _finish(fig, "shortest averaging time reaching the target (missing: not reached)", path)
    return True


def _fig_plausibility(table, path) -> bool:
    t = table[(table["variant"] == "snapshot") & ~table["rotation"]]
    if len(t) < 3:
        return False
    plt = _plt()
    t = t.sort_values("snr_analytic")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    a1.semilogx(t["snr_analytic"], t["flagged_fraction"], ".", alpha=0.6)
    a1.set_xlabel("analytic SNR_n")
    a1.set_ylabel("fraction flagged implausible")
    a2.loglog(t["snr_analytic"], t["rp_rms"], ".", alpha=0.6, label="all estimates")
    a2.loglog(t["snr_analytic"], t["rp_rms_unflagged"], ".", alpha=0.6, label="unflagged")
    a2.set_xlabel("analytic SNR_n")
    a2.set_ylabel("relative position RMS")
    a2.legend(fontsize=7)
    _finish(fig, "plausibility flag: p1, p2 beyond the training range (+25 %), no turn", path)
    return True


def format_time(t: float) -> str:
    """An averaging time for a page: ms below 1 s, "not reached" for NaN."""
    if not math.isfinite(t):
        return "not reached"
    return f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.3g} s"


def answer(shortest: pd.DataFrame) -> list[dict]:
    """The reference design's shortest times for each target and model."""
    s = shortest[shortest["coverage"].eq(0.5) & (shortest["n"] == REFERENCE["n"])
                 & np.isclose(shortest["shape"], 8.0) & np.isclose(shortest["speed_scale"], 1)]
    return s.to_dict("records")


def findings(table: pd.DataFrame, shortest: pd.DataFrame) -> list[str]:
    """Sentences with the sweep's headline numbers (reference design), computed from it."""
    out = []
    for a in answer(shortest):
        model = MODEL_LABELS[(bool(a["rotation"]), a["variant"])]
        best = f"best {a['best']:.3g} at t = {format_time(a['best_time'])}"
        got = (f"reached at {format_time(a['time'])}" if a["reached"] else
               f"not reached on the grid; {best}")
        out.append(f"{a['target']} <= {a['value']:g}, {model}: {got}.")
    ref = reference_rows(table)
    for when in (5e-3, 2e-2, 0.1):
        at = ref[np.isclose(ref["time"], when)]
        if len(at) != 3:
            continue

        def v(rot, var, col, at=at):
            return float(at[(at["rotation"] == rot) & (at["variant"] == var)][col].iloc[0])

        turned = float(at["angle_turned_deg"].max())
        for col, label in (("rp_rms", "relative-position RMS"),
                           ("rp_rms_floor", "noise-free relative-position RMS"),
                           ("wall_direction_mean_error_deg", "mean wall-direction error (deg)")):
            out.append(
                f"At t = {format_time(when)} (mean turn {turned:.3g} deg) the turn changes the "
                f"{label} from {v(False, 'snapshot', col):.3g} (no turn) to "
                f"{v(True, 'snapshot', col):.3g} (paper's estimators) and "
                f"{v(True, 'rotation-aware', col):.3g} (rotation-aware).")
    snap = table[(table["variant"] == "snapshot") & ~table["rotation"].astype(bool)]
    for lo, hi in ((0, 100), (100, 1e3), (1e3, 1e4), (1e4, np.inf)):
        sel = snap[(snap["snr_analytic"] >= lo) & (snap["snr_analytic"] < hi)]
        if len(sel):
            out.append(
                f"Plausibility flag at analytic SNR_n in [{lo:g}, {hi:g}): fires on "
                f"{sel['flagged_fraction'].mean():.1%} of estimates (mean over {len(sel)} "
                f"designs); relative-position RMS {sel['rp_rms'].median():.3g} overall vs "
                f"{sel['rp_rms_unflagged'].median():.3g} unflagged (medians over designs).")
    return out


def write_design_report(table: pd.DataFrame, shortest: pd.DataFrame, out_dir, *,
                        command: str, seed: int, version: str, seconds: float,
                        stem: str = "design") -> dict:
    """Write tables, figures and ``<stem>.md`` under ``out_dir``; return their paths."""
    out = Path(out_dir)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    prov = {"command": command, "seed": seed, "noisekit_version": version}
    paths = {"table": str(write_table(table, out / f"{stem}_table", prov)),
             "shortest_time": str(write_table(shortest, out / f"{stem}_shortest_time", prov))}
    figs = {}
    for name, ok in (
        ("snr_heatmap", _fig_snr(table, figdir / f"{stem}_snr_heatmap.png")),
        ("errors_vs_time", _fig_errors_vs_time(table, figdir / f"{stem}_errors_vs_time.png",
                                               False, "snapshot")),
        ("errors_vs_time_turning", _fig_errors_vs_time(
            table, figdir / f"{stem}_errors_vs_time_turning.png", True, "rotation-aware")),
        ("rotation_cost", _fig_rotation_cost(table, figdir / f"{stem}_rotation_cost.png")),
        ("shortest_time", _fig_shortest(shortest, figdir / f"{stem}_shortest_time.png")),
        ("plausibility", _fig_plausibility(table, figdir / f"{stem}_plausibility.png")),
    ):
        if ok:
            figs[name] = f"figures/{stem}_{name}.png"
    ref = reference_rows(table)
    cols = ["rotation", "variant", "time", "snr_analytic", "snr_mc", "angle_turned_deg",
            "distance_travelled_um", "wall_direction_mean_error_deg",
            "wall_direction_mean_error_deg_floor", "rp_rms", "rp_rms_floor", "diameter_rms",
            "omega_mean_abs_error", "speed_mean_rel_error", "flagged_fraction"]
    ref_md = markdown_table(ref[cols].sort_values(["rotation", "variant", "time"]))
    sh = shortest.copy()
    sh["shortest"] = [format_time(t) for t in sh["time"]]
    sh_cols = ["n", "coverage", "shape", "speed_scale", "rotation", "variant", "target",
               "value", "shortest", "best", "best_time"]
    n_designs = len(table[["n", "coverage", "size", "shape", "time", "speed_scale",
                           "rotation"]].astype(str).drop_duplicates())
    lines = [
        "# Design tables: navigation accuracy from noisy sensors",
        "",
        f"Generated by `{command}` (noisekit {version}, seed {seed}) in {seconds:.0f} s. "
        f"{n_designs} designs, {int(table['realizations'].iloc[0])} noise "
        "realizations of each of the 200 stored test geometries per design (exact path). "
        "Tables: "
        f"`{Path(paths['table']).name}` and `{Path(paths['shortest_time']).name}` (+ .csv, "
        "and a .json sidecar with schema version and SHA-256).",
        "",
        "Models: *no turn* freezes the robot during each average (the paper's snapshot); "
        "*turns* sweeps the pattern past the sensors at the robot's angular velocity. "
        "Directions are scored at the end of the first window; the *rotation-aware* "
        "estimators are fitted on window-averaged training patterns and advance the "
        "directions by -omega_hat t/2. Floors (`*_floor`) are the same pipeline without "
        "thermal noise. Angular velocity uses two windows 5 ms apart (the paper's interval); "
        "windows longer than that overlap and share part of their noise (correlation "
        "1 - 5 ms / t).",
        "",
        "## Findings (computed from the table)",
        "",
        *[f"- {line}" for line in findings(table, shortest)],
        "",
        "## Reference design: n = 30, coverage 0.5, g = 8 (the paper's SNR design)",
        "",
        ref_md,
        "",
        "## Shortest averaging time reaching each target",
        "",
        markdown_table(sh[sh_cols]),
        "",
        "## Figures",
        "",
        *[f"![{k}]({v})" for k, v in figs.items()],
        "",
    ]
    page = write_text_atomic(out / f"{stem}.md", "\n".join(lines))
    paths.update(page=str(page), figures=figs)
    return paths
