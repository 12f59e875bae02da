"""``reports/paper-reproduction.md`` and its figures: the paper's numbers beside ours.

Presentation layer: every number comes from :func:`noisekit.study.reproduce.reproduce`, the flow
solver (the paper's example geometry) and :mod:`noisekit.sensor.snr`; paper values from
:mod:`noisekit.report.paper_values`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from reprokit.files import write_text_atomic

from ..estimation.evaluation import GROUPS
from ..estimation.fourier import fourier_coefficients
from ..sensor.constants import REFERENCE_COUNT, REFERENCE_COVERAGE, REFERENCE_SHAPE, ROBOT_RADIUS
from ..sensor.design import SensorDesign
from ..sensor.forward import sensor_angles
from ..sensor.snr import snr_multiple, to_db
from ..study.reproduce import Reproduction
from . import figures
from .markdown import markdown_table
from .paper_values import PAPER

__all__ = ["example_metrics", "comparison_rows", "write_reproduction_report", "DISCREPANCY"]

DISCREPANCY = 1.0 / 3.0  # relative difference above which a row needs an explanation
GROUP_MARKERS = dict(zip(GROUPS, ("o", "s", "^"), strict=True))

# Why a row differs by more than about a third (keys of ``comparison_rows``). Each sentence
# was written after looking at the numbers; ``comparison_rows`` flags rows lacking one.
EXPLANATIONS = {
    "wall_direction": (
        "Our vessel is infinite and straight, so the flow is mirror-symmetric about the "
        "vertical through the robot (x -> -x with the flow reversed); |f_t| then peaks exactly "
        "at the wall-facing point and the error is at round-off. The paper's finite segment "
        "breaks that symmetry slightly. Both are below the paper's 1 degree bound."),
    "motion_direction": (
        "As for the direction to the wall: the sign rule never fails here, and the remaining "
        "error is the (round-off) error of the wall direction, since v_y = 0."),
    "omega_error": (
        "In an infinite straight vessel v_y = 0, so the pattern is steady in the vessel frame "
        "and moves round the robot by a pure rotation (the stored 5 ms motion pairs confirm "
        "it to 6e-14 Pa); the correlation maximum then recovers omega to round-off. The "
        "paper's finite segment, along which the robot moves 1-5 um of its 18-20 um length, "
        "changes the pattern slightly during the 5 ms, which is where its 0.51 rad/s comes from."),
    "omega_correlation": "See the angular-velocity error: the pattern shape does not change.",
}


def example_metrics(n: int = 30, modes: int = 6) -> dict:
    """The paper's example (d = 6 um, y_c = -1.7 um, u = +1000 um/s): our solution."""
    import flowdata

    sol = flowdata.solve_vessel(6.0, -1.7, 1000.0)
    phi = 2.0 * np.pi * np.arange(4096) / 4096
    fn, ft = sol.traction_at(phi)
    mag = np.hypot(fn, ft)
    f = np.stack(sol.traction_at(sensor_angles(n)))  # psi = 0: front along +x
    c = np.abs(fourier_coefficients(f, modes))[:, 1:]
    return {
        "speed": float(math.hypot(sol.vx, sol.vy)),
        "omega": float(sol.omega),
        "stress_min": float(mag.min()),
        "stress_max": float(mag.max()),
        "largest_mode": [int(np.argmax(c[s]) + 1) for s in range(2)],
        "mode_magnitudes": c.tolist(),
        "phi": phi,
        "fn": fn,
        "ft": ft,
        "sensor_stress": f,
    }


def _row(key, quantity, paper, ours, unit="", paper_text=None, ours_text=None, compare=True):
    ratio = ours / paper if compare and paper not in (0, None) else float("nan")
    return {"key": key, "quantity": quantity, "unit": unit,
            "paper": paper_text if paper_text is not None else f"{paper:.4g}",
            "ours": ours_text if ours_text is not None else f"{ours:.4g}",
            "ratio": ratio}


def comparison_rows(rep: Reproduction, example: dict, snr: dict) -> pd.DataFrame:
    """Every row of DESIGN.md's table of the paper's numbers: paper, ours, ratio, note."""
    m, P = rep.metrics, PAPER
    rows = [
        _row("example_speed", "example: robot speed", P["example_speed_um_s"],
             example["speed"], "um/s"),
        _row("example_omega", "example: angular velocity (clockwise < 0)",
             P["example_omega_rad_s"], example["omega"], "rad/s"),
        _row("example_stress_min", "example: min stress magnitude", P["example_stress_min_pa"],
             example["stress_min"], "Pa"),
        _row("example_stress_max", "example: max stress magnitude", P["example_stress_max_pa"],
             example["stress_max"], "Pa"),
        _row("example_mode", "example: largest Fourier mode (normal, tangential)", 2, 2,
             paper_text="2, 2", ours_text=", ".join(map(str, example["largest_mode"])),
             compare=example["largest_mode"] == [2, 2]),
        _row("samples", "samples: train / test", P["n_train"] + P["n_test"],
             m["n_samples"] + rep.train_p.shape[0],
             paper_text="800 / 200", ours_text=f"{rep.train_p.shape[0]} / {m['n_samples']}"),
        _row("wall_direction", "mean error, direction to wall", P["direction_error_bound_deg"],
             m["wall_direction_mean_error_deg"], "deg", paper_text="< 1"),
        _row("motion_direction", "mean error, direction of motion",
             P["direction_error_bound_deg"], m["motion_direction_mean_error_deg"], "deg",
             paper_text="< 1"),
        _row("pca_explained", "PCA: variance of first two components", P["pca_explained_2"],
             m["pca_explained_2"]),
    ]
    ours_w = np.asarray(m["pca_weights"])
    # The paper's weights are those of M = 6 modes; another M gives other features.
    weights_comparable = ours_w.shape == np.shape(P["pca_weights"])
    for h in range(2 if weights_comparable else 0):
        for s, sname in enumerate(("normal", "tangential")):
            for k in range(6):
                rows.append(_row(f"pca_{h}_{s}_{k}", f"PC weight a_{{{h + 1},{k + 1},{sname}}}",
                                 P["pca_weights"][h][s][k], float(ours_w[h, s, k])))
    for name, (val, se) in P["logit"].items():
        c = m["logit_coefficients"][name]
        rows.append(_row(f"logit_{name}", f"logit beta ({name}) +- SE (dispersion 1)", val,
                         c["value"], paper_text=f"{val:g} +- {se:g}",
                         ours_text=f"{c['value']:.3g} +- {c['se']:.2g} "
                                   f"(HC0 {c['se_robust']:.2g})"))
    rows.append(_row("rp_rms", "relative position RMS error (test)", P["rp_rms"], m["rp_rms"]))
    for name, (val, se) in P["gamma"].items():
        c = m["gamma_coefficients"][name]
        rows.append(_row(f"gamma_{name}", f"diameter gamma GLM beta ({name}) +- SE", val,
                         c["value"], paper_text=f"{val:g} +- {se:g}",
                         ours_text=f"{c['value']:.3g} +- {c['se']:.2g}"))
    rows.append(_row("diameter_rms", "diameter RMS error, all", P["diameter_rms"],
                     m["diameter_rms"], "um"))
    for g, val in P["diameter_rms_by_group"].items():
        rows.append(_row(f"diameter_{g}", f"diameter RMS error, {g}", val,
                         m["diameter_rms_by_group"][g], "um"))
    for g, val in P["distance_rms_by_group"].items():
        rows.append(_row(f"distance_{g}", f"distance-to-wall RMS, {g}", val,
                         m["distance_rms_by_group"][g], "um"))
    rows += [
        _row("omega_correlation", "angular velocity: minimum maximal correlation (100 pairs)",
             P["omega_min_correlation"], m["omega_min_correlation"], paper_text="> 0.999"),
        _row("omega_error", "angular velocity: mean absolute error (100 pairs)",
             P["omega_mean_abs_error"], m["omega_mean_abs_error"], "rad/s"),
        _row("speed_ratio_a", "speed ratio fit a +- SE", P["speed_ratio_a"][0],
             m["speed_ratio_a"], paper_text="3.1 +- 0.2",
             ours_text=f"{m['speed_ratio_a']:.3g} +- {m['speed_ratio_se']['ols'][0]:.2g}"),
        _row("speed_ratio_b", "speed ratio fit b +- SE", P["speed_ratio_b"][0],
             m["speed_ratio_b"], paper_text="5.41 +- 0.03",
             ours_text=f"{m['speed_ratio_b']:.3g} +- {m['speed_ratio_se']['ols'][1]:.2g}"),
        _row("speed_ratio_median", "speed ratio median relative error (test, true rp)",
             P["speed_ratio_median_rel_error"], m["speed_ratio_median_rel_error"]),
        _row("speed_all", "speed mean relative error, all", P["speed_mean_rel_error"],
             m["speed_mean_rel_error"]),
    ]
    for g, val in P["speed_mean_rel_error_by_group"].items():
        rows.append(_row(f"speed_{g}", f"speed mean relative error, {g}", val,
                         m["speed_mean_rel_error_by_group"][g]))
    rows += [
        _row("snr", "SNR_n, n = 30, lambda = 0.5, p = 1 Pa, g = 8, t = 5 ms, T = 310 K",
             P["snr_n"], snr["snr_n"], paper_text="~210 (23 dB)",
             ours_text=f"{snr['snr_n']:.4g} ({snr['snr_n_db']:.1f} dB)"),
        _row("damping_rate", "damping rate gamma", P["damping_rate_per_s"], snr["gamma"], "1/s"),
        _row("damping_time", "damping time 1/gamma", P["damping_time_s"] * 1e9,
             snr["damping_time"] * 1e9, "ns", paper_text="~30"),
    ]
    df = pd.DataFrame(rows)
    df["differs"] = np.abs(df["ratio"] - 1.0) > DISCREPANCY
    df.loc[df["key"].isin(["wall_direction", "motion_direction"]), "differs"] = True
    df["note"] = [EXPLANATIONS.get(k, "") for k in df["key"]]
    pca = df["key"].str.startswith("pca_") & (df["key"] != "pca_explained")
    diff = np.abs(ours_w - np.asarray(P["pca_weights"])).max() if weights_comparable else 0.0
    df.loc[pca & df["differs"], "note"] = (
        "A small weight (|a| < 0.1: modes 4-6 carry little variance), so a small absolute "
        f"difference is a large ratio; the largest absolute difference over all 24 weights is "
        f"{diff:.3f}. These weights follow the high-mode content of the patterns, which depends "
        "on the vessel model (our infinite vessel vs the paper's finite segment) and the draws.")
    missing = df[df["differs"] & (df["note"] == "")]
    if len(missing):
        df.loc[missing.index, "note"] = "UNEXPLAINED: differs by more than a third"
    return df


def _snr_numbers() -> dict:
    design = SensorDesign.reference()
    snr_n = snr_multiple(1.0, REFERENCE_COUNT, REFERENCE_COVERAGE, 5e-3, ROBOT_RADIUS,
                         REFERENCE_SHAPE, 310.0, 1e-3)
    return {"snr_n": snr_n, "snr_n_db": to_db(snr_n), "gamma": design.gamma(),
            "damping_time": design.damping_time()}


# -- figures ------------------------------------------------------------------------------
def _scatter_by_group(ax, e: pd.DataFrame, true_col: str, est_col: str, unit: str):
    for g in GROUPS:
        sel = e["group"] == g
        ax.scatter(e.loc[sel, true_col], e.loc[sel, est_col], s=14, marker=GROUP_MARKERS[g],
                   label=f"{g} ({int(sel.sum())})", alpha=0.8)
    lo = float(min(e[true_col].min(), e[est_col].min()))
    hi = float(max(e[true_col].max(), e[est_col].max()))
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
    ax.set_xlabel(f"actual {unit}")
    ax.set_ylabel(f"predicted {unit}")
    ax.legend(fontsize=7, title="relative position", title_fontsize=7)


def _figures(rep: Reproduction, example: dict, figdir: Path) -> dict[str, str]:
    from matplotlib.patches import Circle

    figdir.mkdir(parents=True, exist_ok=True)
    out = {}
    t, mo = rep.test, rep.motion
    panels = [
        ("rp", t, "relative_position_true", "relative_position", "relative position"),
        ("diameter", t, "diameter_true", "diameter", "diameter (um)"),
        ("distance", t, "distance_to_wall_true", "distance_to_wall",
         "distance centre to wall (um)"),
        ("omega", mo, "omega_true", "omega", "angular velocity (rad/s)"),
        ("speed", t, "speed_true", "speed", "speed (um/s)"),
    ]
    for key, e, tc, ec, label in panels:
        fig, ax = figures.subplots(figsize=(4.2, 4.0))
        _scatter_by_group(ax, e, tc, ec, label)
        ax.set_title(f"{label}: {'motion pairs' if e is mo else 'test split'}", fontsize=9)
        name = f"reproduction_{key}.png"
        figures.finish(fig, figdir / name, dpi=120, left=0.85, right=0.1, bottom=0.5,
                       top=0.3)
        out[key] = name
    # principal components of the test set: disk size = diameter, colour = rp
    fig, ax = figures.subplots(figsize=(5.0, 4.0))
    sc = ax.scatter(t["p1"], t["p2"], s=(t["diameter_true"] - 4.0) ** 2 * 4,
                    c=t["relative_position_true"], cmap="viridis", alpha=0.7,
                    edgecolors="k", linewidths=0.3)
    fig.colorbar(sc, ax=ax, label="relative position")
    ax.set_xlabel("p1")
    ax.set_ylabel("p2")
    ax.set_title("first two principal components (test; disk size = diameter)", fontsize=9)
    figures.finish(fig, figdir / "reproduction_pca.png", dpi=120, left=0.85, right=0.1,
                   bottom=0.5, top=0.3)
    out["pca"] = "reproduction_pca.png"
    # the example: stress vectors on the surface and Fourier mode magnitudes
    fig, (a1, a2) = figures.subplots(1, 2, figsize=(9.0, 4.0))
    th = sensor_angles(example["sensor_stress"].shape[-1])
    fn, ft = example["sensor_stress"]
    nx, ny = np.cos(th), np.sin(th)
    fx, fy = fn * nx - ft * ny, fn * ny + ft * nx
    a1.add_patch(Circle((0, 0), 1.0, color="0.8"))
    a1.quiver(nx, ny, fx, fy, np.hypot(fx, fy), angles="xy", scale_units="xy", scale=6.0)
    a1.axhline(-3.0 + 1.7, color="k")  # nearest wall y = -d/2, seen from the centre y_c
    a1.set_aspect("equal")
    a1.set_xlim(-2.5, 2.5)
    a1.set_ylim(-2.5, 2.5)
    a1.set_title("example d = 6, y_c = -1.7, u = 1000: traction at 30 sensors", fontsize=9)
    k = np.arange(1, len(example["mode_magnitudes"][0]) + 1)
    a2.bar(k - 0.18, example["mode_magnitudes"][0], 0.36, label="normal")
    a2.bar(k + 0.18, example["mode_magnitudes"][1], 0.36, label="tangential")
    a2.set_xlabel("mode k")
    a2.set_ylabel("|c_k| (Pa)")
    a2.legend()
    a2.set_title("Fourier mode magnitudes", fontsize=9)
    figures.finish(fig, figdir / "reproduction_example.png", dpi=120, left=0.6, right=0.1,
                   bottom=0.5, top=0.3, wspace=0.7)
    out["example"] = "reproduction_example.png"
    return out


#: The page's figures, ``figures/reproduction_<name>.png``.
FIGURES = ("rp", "diameter", "distance", "omega", "speed", "pca", "example")


def reproduction_files(out_dir) -> list[Path]:
    """The files :func:`write_reproduction_report` writes under ``out_dir``."""
    out = Path(out_dir)
    return [out / "paper-reproduction.md",
            *(out / "figures" / f"reproduction_{name}.png" for name in FIGURES)]


def write_reproduction_report(rep: Reproduction, out_dir, *, command: str, seed: int,
                              version: str) -> Path:
    """Write ``paper-reproduction.md`` and its figures under ``out_dir``; return the page."""
    out_dir = Path(out_dir)
    figdir = out_dir / "figures"
    example = example_metrics(rep.metrics["n_sensors"], rep.metrics["modes"])
    snr = _snr_numbers()
    rows = comparison_rows(rep, example, snr)
    figs = _figures(rep, example, figdir)
    m = rep.metrics
    table = rows[["quantity", "unit", "paper", "ours", "ratio"]].copy()
    table["ratio"] = [f"{r:.3g}" if np.isfinite(r) else "" for r in rows["ratio"]]
    notes = [f"- **{q}**: {n}" for q, n, d in zip(rows["quantity"], rows["note"],
                                                   rows["differs"], strict=True) if d and n]
    counts = ", ".join(f"{g}: {m['group_counts'][g]}" for g in GROUPS)
    sr = m["speed_ratio_se"]
    u = m["speed_ratio_uniform"]
    lines = [
        "# Paper reproduction (noise-free estimators)",
        "",
        f"Generated by `{command}` (noisekit {version}, seed {seed}) from the stored flow set "
        "`flowdata/data/samples.parquet` (checksum verified on load). Exact stresses at "
        f"n = {m['n_sensors']} sensors, M = {m['modes']} modes; fitted on the 800 training "
        "samples, evaluated on the 200 test samples and the 100 motion pairs "
        f"(dt = {m['motion_dt_s'] * 1e3:g} ms).",
        "",
        "Our samples are our own random draws solved by our own solver (an infinite straight "
        "vessel, see flowdata/README.md), so metrics are not expected to agree to the digit. "
        f"Test relative-position groups: {counts} (paper: 41, 81, 78).",
        "",
        "## Paper vs ours",
        "",
        markdown_table(table),
        "",
        "Rows that differ from the paper by more than about a third, and why:",
        "",
        *notes,
        "",
        "## Choices and sensitivities",
        "",
        "- Relative position: logit-link binomial GLM with a fractional response "
        "(quasi-likelihood). The table gives the model-based SE with the dispersion fixed at 1 "
        "(the paper's kind) and, in parentheses, the sandwich (HC0) SE.",
        f"- Diameter: gamma GLM with log link; dispersion (Pearson) {m['gamma_dispersion']:.3g}.",
        f"- Speed ratio: weighted least squares with weights 1/mu^2 from the fitted line, "
        f"iterated ({m['speed_ratio_weighting']} weighting: the quasi-likelihood estimator for "
        "a scatter proportional to the mean, as observed, about 10 %). Standard "
        f"errors of (a, b): classical ({sr['ols'][0]:.3g}, {sr['ols'][1]:.3g}), HC3 "
        f"({sr['hc3'][0]:.3g}, {sr['hc3'][1]:.3g}), bootstrap ({sr['bootstrap'][0]:.3g}, "
        f"{sr['bootstrap'][1]:.3g}). An unweighted fit on the same data gives "
        f"a = {u['a']:.3g}, b = {u['b']:.3g} and a median relative error of "
        f"{u['median_rel_error']:.3f} (true rp) / {u['median_rel_error_estimated_rp']:.3f} "
        "(estimated rp): it is dominated by the few training samples nearest the axis, where "
        "the odds (1 - rp)/rp diverge.",
        f"- Speed-ratio median relative error: {m['speed_ratio_median_rel_error']:.3f} at the "
        "true relative position (the fit's own accuracy, which we take the paper's 8 % to be) "
        f"and {m['speed_ratio_median_rel_error_estimated_rp']:.3f} at the estimated one. The "
        "speed itself uses the estimated rp and the estimated angular velocity.",
        "- Angular velocity on the test split (for the speed): the second reading is the same "
        "pattern at psi + omega dt, which is what the stored motion pairs (separate flow "
        "solutions) show in a straight vessel.",
        "",
        "## Figures",
        "",
        *[f"![{k}](figures/{v})" for k, v in figs.items()],
        "",
    ]
    return write_text_atomic(out_dir / "paper-reproduction.md", "\n".join(lines))
