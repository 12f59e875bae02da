"""``reports/generalizations.md``: the paper's section "Generalizations" beside ours (issue 12,
item 3), from the stored scenario data only (``flowdata/data/scenarios``).

Presentation layer: every number comes from :mod:`noisekit.study.scenarios` (the paper's
estimators fitted as the reproduction fits them, the efficient ones, applied unchanged to the
stored states); the paper's values from :data:`noisekit.report.paper_values.PAPER_GENERALIZATIONS`.
A scenario whose stored file is missing or damaged is named on the page with the reason.

Files: the page, figures in ``figures/`` (``generalizations_*.png``) and the tables
``generalizations_comparison``, ``generalizations_estimates``, ``generalizations_noise``,
``generalizations_locomotion`` and ``generalizations_curved`` (parquet + CSV + JSON sidecar
with SHA-256, :func:`noisekit.report.tables.write_table`).
"""

from __future__ import annotations

import json
import math
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from reprokit.files import write_text_atomic

from ..study.scenarios import (
    CORRELATION_THRESHOLD,
    FLAG_MARGIN,
    MAGNITUDE_FACTOR,
    NOISE_REALIZATIONS,
    SCENARIOS,
    ScenarioResult,
    body_axes,
    fit_scenario_estimators,
    run_scenarios,
)
from . import figures
from .markdown import markdown_table, rounding_or
from .paper_values import PAPER_GENERALIZATIONS as PAPER
from .tables import table_files, write_table

__all__ = ["write_generalizations_report", "comparison_table", "GAP_FACTOR", "EXPLANATIONS"]

FIG_DPI = 90
GAP_FACTOR = 2.0  # |ours / paper| outside [1/2, 2] (or of the other sign) needs a sentence
TITLES = {"ellipse": "Elongated robot", "cells": "Robot between two cells",
          "group": "Four robots", "locomotion": "Locomotion", "curved": "Curved vessel"}

#: Why a row differs from the paper by more than GAP_FACTOR, keyed by (scenario, label
#: [with " (setting)"], quantity); written after reading the numbers and the sidecar's
#: choices. Templates take the row's values: {corr} (smaller maximal correlation over the
#: 5 ms), {turn} (rad turned in the 5 ms), {omega} (actual at t = 0, rad/s), {omega0}
#: (actual at t = -5 ms), {omega_hat}, {rp}, {rp_hat}, {d_hat}, {speed}, {speed_hat},
#: {ratio} (measured / predicted magnitude). Rows without one are marked UNEXPLAINED.
_CIRCLE_OMEGA = (
    "A circle in our infinite straight vessel turns rigidly with a pattern whose shape is "
    "steady (v_y = 0), so the 5 ms pattern shift returns omega to round-off (correlation "
    "{corr:.6f}); the paper's small error comes from its finite 18-20 um segment, along "
    "which the robot moves a few um in 5 ms (the reproduction page's angular-velocity row). "
    "The ratio to a number near zero is not a gap of the estimator.")
_ELLIPSE_OMEGA = (
    "The pattern-shift estimate reads the turn of the whole pattern and an ellipse's pattern "
    "does not turn rigidly with it (maximal correlation {corr:.3f} over the 5 ms; here, "
    "rp = {rp:.2f} in an 8 um vessel, it turns {turn:.2f} rad, at a rate from {omega0:.0f} to "
    "{omega:.0f} rad/s). Neither the high shear of this position nor Jeffery's non-uniform "
    "turn makes the gap: at a low-shear position (y_c = 0.31 um, rp = 0.10), where the "
    "correlation stays above 0.995 and at 90 deg the rate changes by 1.3 % in the 5 ms "
    "(9.5 % at 45 deg), the estimate is still -31 % at 90 deg and -20 % at 45 deg "
    "(`tests/report/test_generalizations_report.py::"
    "test_the_ellipse_gap_stays_at_a_low_shear_position`, slow). The cause both positions "
    "leave standing (not isolated here): the part of the pattern fixed to the body turns "
    "with the sensors and reads as no turn, pulling the estimate low. The paper's ellipse "
    "column (-0.7, -1.6, -3.3 %) is digit for digit "
    "its four robots' 'by itself' column; the paper gives neither the ellipse's position "
    "nor its vessel.")
_GROUP = (
    "In the group the nearest neighbour's surface is {gap:.2f} um away (sidecar 'robots': "
    "gaps of about 0.3 um; the paper shows its group only in a figure), closer than the "
    "wall ({dist:.2f} um from the centre), so the neighbours' disturbances shape the pattern "
    "that the straight-vessel estimators read as a vessel: estimated diameter {d_hat:.2f} um "
    "(actual 9), rp {rp_hat:.2f} (actual {rp:.2f}); and as the robots move relative to each "
    "other the pattern changes during the 5 ms (maximal correlation {corr:.3f}). Speed "
    "(through the speed ratio at rp_hat, times omega_hat) and angular velocity then depend on "
    "the particular arrangement; the paper's own group rows differ from its alone rows by as "
    "much (robot 3: +130 % against -40 %), and the signs of the differences need not agree.")
_CELLS_OMEGA = (
    "Between the cells the pattern changes during the 5 ms as the robot moves relative to "
    "them (maximal correlation {corr:.3f}), and the robot's own turn rate changes from "
    "{omega0:.1f} to {omega:.1f} rad/s over those 5 ms (sidecar 'robot': it sits near the "
    "downstream cell, at x = 1.2 um, chosen for the speed error): the estimate "
    "({omega_hat:.1f} rad/s) is within {vs_turn:+.1%} of the mean turn over the 5 ms but "
    "below the value at t = 0, so the sign of the error against the instantaneous omega "
    "depends on where between its cells the robot is; the paper gives no position.")
EXPLANATIONS: dict[tuple[str, str, str], str] = {
    ("cells", "with cells", "omega"): _CELLS_OMEGA,
    **{("group", f"robot {k} (group)", q): _GROUP for k in range(1, 5)
       for q in ("speed", "omega")},
    ("ellipse", "circle", "omega"): _CIRCLE_OMEGA,
    ("ellipse", "ellipse 90 deg", "omega"): _ELLIPSE_OMEGA,
    ("ellipse", "ellipse 45 deg", "omega"): _ELLIPSE_OMEGA,
    ("ellipse", "ellipse 0 deg", "omega"): _ELLIPSE_OMEGA,
    ("cells", "no cells", "omega"): _CIRCLE_OMEGA,
    **{("group", f"robot {k} (alone)", "omega"): _CIRCLE_OMEGA for k in range(1, 5)},
}


def _fields(r) -> dict:
    """The template fields of EXPLANATIONS from one labelled estimates row."""
    return {"corr": min(r.paper_correlation_n, r.paper_correlation_t),
            "turn": r.omega_turn_5ms_true * 5e-3, "omega": r.omega_true,
            "omega0": r.omega_prev_true, "omega_hat": r.paper_omega,
            "rp": r.relative_position_true, "rp_hat": r.paper_relative_position,
            "d_hat": r.paper_diameter, "speed": r.speed_true, "speed_hat": r.paper_speed,
            "ratio": r.paper_magnitude_ratio, "dist": r.distance_true,
            "gap": getattr(r, "neighbour_gap", float("nan")),
            "vs_turn": r.paper_omega / r.omega_turn_5ms_true - 1.0}


# -- tables ---------------------------------------------------------------------------------
def _final(e: pd.DataFrame) -> pd.DataFrame:
    """Each robot's state at the case's last time (t = 0 of a static pair)."""
    last = e.groupby("case")["time"].transform("max")
    return e[e["time"] == last]


def _labels(name: str, res: ScenarioResult) -> pd.DataFrame:
    """The final states with a ``label`` matching the paper's rows and a ``setting``
    (computed once per result)."""
    cached = getattr(res, "_labelled", None)
    if cached is not None and cached[0] is res.estimates:
        return cached[1]
    e = _label_rows(name, res)
    res._labelled = (res.estimates, e)
    return e


def _label_rows(name: str, res: ScenarioResult) -> pd.DataFrame:
    e = _final(res.estimates).copy()
    if name == "ellipse":
        deg = np.degrees(np.mod(e["angle"], np.pi))
        near = np.array([0, 45, 90, 180])[np.argmin(np.abs(deg.to_numpy()[:, None]
                                                          - [0, 45, 90, 180]), axis=1)] % 180
        e["label"] = np.where(e["shape"] == "circle", "circle",
                              [f"ellipse {int(v)} deg" for v in near])
        e["setting"] = ""
    elif name == "cells":
        with_cells = set(res.data.loc[res.data["role"] == "cell", "case"])
        e["label"] = np.where(e["case"].isin(with_cells), "with cells", "no cells")
        e["setting"] = ""
    elif name == "group":
        counts = e.groupby("case")["body"].transform("size")
        group = e[counts > 1].sort_values("y_c")
        rank = {(r.case, r.body): k + 1 for k, r in enumerate(group.itertuples())}
        labels, settings = [], []
        for r in e.itertuples():
            if (r.case, r.body) in rank:
                labels.append(f"robot {rank[(r.case, r.body)]}")
                settings.append("group")
            else:  # alone: the group robot at the same position
                dist = np.hypot(group["x_c"] - r.x_c, group["y_c"] - r.y_c)
                g = group.iloc[int(np.argmin(dist.to_numpy()))] if len(group) else None
                labels.append(f"robot {rank[(g.case, g.body)]}" if g is not None else r.case)
                settings.append("alone")
        e["label"], e["setting"] = labels, settings
        gaps = []
        for r in e.itertuples():  # nearest other robot's surface, radius-1 circles
            others = e[(e["case"] == r.case) & (e["body"] != r.body)]
            gaps.append(float(np.min(np.hypot(others["x_c"] - r.x_c, others["y_c"] - r.y_c))
                              - 2.0) if len(others) else float("nan"))
        e["neighbour_gap"] = gaps
    else:
        e["label"], e["setting"] = e["case"], ""
    return e


def _paper_value(name: str, label: str, setting: str):
    if name == "group" and label.startswith("robot "):
        return PAPER["group"].get(setting, {}).get(int(label.split()[1]))
    return PAPER.get(name, {}).get(label)


def comparison_table(results: dict[str, ScenarioResult]) -> pd.DataFrame:
    """One row per (scenario, robot label, setting, family, quantity): our signed relative
    error, the paper's, their ratio, and whether the gap exceeds GAP_FACTOR."""
    rows = []
    for name in ("ellipse", "cells", "group"):
        res = results.get(name)
        if res is None or res.missing or res.estimates is None or res.estimates.empty:
            continue
        for r in _labels(name, res).itertuples():
            paper = _paper_value(name, r.label, r.setting)
            for fam in ("paper", "efficient"):
                for k, q in enumerate(("speed", "omega")):
                    ours = float(getattr(r, f"{fam}_{q}_rel_error"))
                    pv = None if paper is None else paper[k]
                    ratio = ours / pv if pv else float("nan")
                    gap = bool(pv is not None and fam == "paper" and not (
                        1.0 / GAP_FACTOR <= ratio <= GAP_FACTOR))
                    rows.append({"scenario": name, "label": r.label, "setting": r.setting,
                                 "case": r.case, "body": int(r.body), "family": fam,
                                 "quantity": q, "ours": ours,
                                 "ours_vs_turn": float(getattr(r, f"{fam}_omega")
                                                       / r.omega_turn_5ms_true - 1.0)
                                 if q == "omega" else float("nan"),
                                 "paper": float("nan") if pv is None else pv,
                                 "ratio": ratio, "gap": gap})
    return pd.DataFrame(rows)


def _pct(v) -> str:
    return "–" if v is None or not np.isfinite(v) else rounding_or(v, "+.3g", 100, " %")


def _num(v, fmt=".3g") -> str:
    """``v`` with ``fmt``; a magnitude below ``ROUNDING`` (deg, um, rad/s, Pa or a ratio of
    such rounding-sized numbers) as "< 1e-10", which reads the same on every machine."""
    return "–" if v is None or not np.isfinite(v) else rounding_or(v, fmt)


def _side_by_side(cmp: pd.DataFrame, name: str) -> str:
    c = cmp[cmp["scenario"] == name]
    if c.empty:
        return "_no estimates_"
    rows = []
    for (label, setting), g in c.groupby(["label", "setting"], sort=False):
        def get(fam, q, col, g=g):
            v = g[(g["family"] == fam) & (g["quantity"] == q)][col]
            return float(v.iloc[0]) if len(v) else float("nan")

        row = {"robot": label}
        if setting:
            row["setting"] = setting
        for q, title in (("speed", "speed"), ("omega", "omega")):
            row[f"{title}: ours"] = _pct(get("paper", q, "ours"))
            row[f"{title}: paper"] = _pct(get("paper", q, "paper"))
            ratio = get("paper", q, "ratio")
            gap = bool(g[(g["family"] == "paper") & (g["quantity"] == q)]["gap"].any())
            row[f"{title}: ratio"] = _num(ratio) + (" (gap)" if gap else "")
            row[f"{title}: efficient"] = _pct(get("efficient", q, "ours"))
        row["omega vs 5 ms mean turn: ours"] = _pct(get("paper", "omega", "ours_vs_turn"))
        rows.append(row)
    frame = pd.DataFrame(rows)
    if name == "group":
        frame = frame.sort_values(["setting", "robot"], ascending=[False, True])
    return markdown_table(frame)


def _estimates_table(name: str, res: ScenarioResult) -> str:
    e = _labels(name, res)
    rows = []
    for r in e.sort_values(["setting", "label"], ascending=[False, True]).itertuples():
        row = {"robot": r.label + (f" ({r.setting})" if r.setting else "")}
        row.update({
            "wall err (deg)": _num(r.paper_wall_direction_error_deg),
            "motion err (deg)": _num(r.paper_motion_direction_error_deg),
            "distance (um)": f"{_num(r.paper_distance_to_wall)} / {_num(r.distance_true)}",
            "R (um)": _num(r.paper_radius, ".4g"),
            "d (um)": f"{_num(r.paper_diameter)} / {_num(r.diameter_true)}",
            "y_c (um)": f"{_num(r.paper_y_c)} / {_num(r.y_c)}",
            "speed (um/s)": f"{_num(r.paper_speed, '.4g')} / {_num(r.speed_true, '.4g')}",
            "omega (rad/s)": f"{_num(r.paper_omega, '.4g')} / {_num(r.omega_true, '.4g')}",
            "correlation": _num(min(r.paper_correlation_n, r.paper_correlation_t), ".5f"),
        })
        rows.append(row)
    return markdown_table(pd.DataFrame(rows))


def _plausibility_rows(results: dict[str, ScenarioResult]) -> pd.DataFrame:
    rows = []
    for name in SCENARIOS:
        res = results.get(name)
        if res is None or res.missing or res.estimates is None or res.estimates.empty:
            continue
        e = res.estimates[np.isfinite(res.estimates["paper_omega"])]
        if name in ("ellipse", "cells", "group"):
            e = _labels(name, res)
            labels = [r.label + (f" ({r.setting})" if r.setting else "") for r in e.itertuples()]
        else:
            labels = [f"{r.case} t = {1e3 * r.time:.1f} ms" for r in e.itertuples()]
        for lab, r in zip(labels, e.itertuples(), strict=True):
            flags = [k for k, on in (("magnitude", r.paper_magnitude_flag),
                                     ("principal components", r.pc_flag),
                                     ("correlation", r.correlation_flag)) if on]
            rows.append({"scenario": name, "robot": lab,
                         "measured / predicted magnitude": float(r.paper_magnitude_ratio),
                         "same, efficient estimates": float(r.efficient_magnitude_ratio),
                         "p1": float(r.paper_p1), "p2": float(r.paper_p2),
                         "correlation": float(min(r.paper_correlation_n,
                                                  r.paper_correlation_t)),
                         "flags (paper's estimates)": ", ".join(flags) or "none",
                         "efficient misfit flag": bool(r.efficient_misfit_flag)})
    return pd.DataFrame(rows)


def _plausibility_summary(p: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for name, g in p.groupby("scenario", sort=False):
        f = g["flags (paper's estimates)"]
        rows.append({"scenario": name, "states": len(g),
                     "magnitude flag": int(f.str.contains("magnitude").sum()),
                     "PC flag": int(f.str.contains("principal").sum()),
                     "correlation flag": int(f.str.contains("correlation").sum()),
                     "efficient misfit flag": int(g["efficient misfit flag"].sum()),
                     "ratio min": float(g["measured / predicted magnitude"].min()),
                     "ratio max": float(g["measured / predicted magnitude"].max())})
    return pd.DataFrame(rows)


# -- figures --------------------------------------------------------------------------------
def _outline(r, axes, cell) -> np.ndarray:
    c = np.array([r.x_c, r.y_c])
    t = np.linspace(0.0, 2.0 * np.pi, 241)
    if r.shape == "ellipse":
        a, b = axes
        loc = np.column_stack([a * np.cos(t), b * np.sin(t)])
    elif r.shape == "cell" and cell is not None:
        loc = cell.points(t)[0]
    else:
        loc = np.column_stack([np.cos(t), np.sin(t)]) * (
            r.contact_radius if r.shape == "cell" else 1.0)
    ca, sa = math.cos(r.angle), math.sin(r.angle)
    return c + loc @ np.array([[ca, sa], [-sa, ca]])


def _cell_shape(meta):
    """The cells' outline: CellShape(kappa, lam, rim, tau) if the sidecar records it, else
    flowdata's cell_shape fitted to the recorded (or default) volume, area and radius."""
    ch = meta.get("choices", {}) if isinstance(meta.get("choices"), dict) else {}
    for where in (meta.get("cell_shape"), ch.get("cell_shape"), meta.get("cell"),
                  ch.get("cell")):
        if isinstance(where, dict) and all(isinstance(where.get(k), (int, float))
                                           for k in ("kappa", "lam", "rim", "tau")):
            from flowdata.bie.shapes import CellShape

            return CellShape(*(float(where[k]) for k in ("kappa", "lam", "rim", "tau")))
    kw = tuple((k, float(ch[k])) for k in ("volume", "area", "max_radius")
               if isinstance(ch.get(k), (int, float)) and not isinstance(ch.get(k), bool))
    return _fitted_cell(kw)


@lru_cache(maxsize=4)
def _fitted_cell(kw: tuple):
    try:
        from flowdata.bie.shapes import cell_shape

        return cell_shape(**dict(kw))
    except Exception:  # noqa: BLE001 - the drawing falls back to a circle of the contact radius
        return None


def _arrow(ax, r, fam="paper", style="-", color="C3", zorder=4):
    """The paper's figure "estimates": from the estimated far wall through the centre to the
    estimated near wall, along the estimated wall direction."""
    phi = r.angle + getattr(r, f"{fam}_theta_wall")
    e = np.array([math.cos(phi), math.sin(phi)])
    c = np.array([r.x_c, r.y_c])
    dist, d = getattr(r, f"{fam}_distance_to_wall"), getattr(r, f"{fam}_diameter")
    near, far = c + dist * e, c - (d - dist) * e
    ax.annotate("", xy=near, xytext=far,
                arrowprops=dict(arrowstyle="->", ls=style, color=color, lw=1.4),
                zorder=zorder)


def _wall_lines(meta) -> list[np.ndarray]:
    """Wall polylines of a curved vessel from its sidecar (lists of [x, y] points, or
    {"x": [...], "y": [...]}, under a key containing "wall")."""
    lines = []

    def take(v):
        try:
            if isinstance(v, dict) and "x" in v and "y" in v:
                arr = np.column_stack([np.asarray(v["x"], float), np.asarray(v["y"], float)])
            else:
                arr = np.asarray(v, dtype=float)
            if arr.ndim == 2 and arr.shape[1] == 2 and len(arr) > 1:
                lines.append(arr)
                return True
        except (TypeError, ValueError):
            pass
        return False

    for key, v in meta.items():
        if "wall" not in key.lower():
            continue
        if take(v):
            continue
        items = v.values() if isinstance(v, dict) else v if isinstance(v, list) else []
        for w in items:
            take(w)
    return lines


def _vessel(ax, rows, meta, xlim):
    lines = _wall_lines(meta)
    if lines:
        for w in lines:
            ax.plot(w[:, 0], w[:, 1], "k-", lw=1)
        return
    d = float(rows["d"].iloc[0])
    ax.axhspan(-d / 2, d / 2, color="0.93", zorder=0)
    ax.axhline(d / 2, color="k", lw=1)
    ax.axhline(-d / 2, color="k", lw=1)


def _arrows_figure(name: str, res: ScenarioResult, figdir: Path) -> str:
    plt = figures.pyplot()
    axes = body_axes(res.meta)[:2]
    cell = _cell_shape(res.meta) if name == "cells" else None
    data = res.data
    t_last = data.groupby("case")["time"].transform("max")
    final_all = data[data["time"] == t_last]
    if name in ("ellipse", "cells", "group"):
        e = _labels(name, res)
        if name == "ellipse":
            panels = [(lab, e[e["label"] == lab], e[e["label"] == "circle"])
                      for lab in sorted(set(e["label"]) - {"circle"}, reverse=True)]
            if not panels:
                panels = [("circle", e[e["label"] == "circle"], e.iloc[:0])]
        elif name == "cells":
            panels = [("with cells (solid), no cells (dashed)", e[e["label"] == "with cells"],
                       e[e["label"] == "no cells"])]
        else:
            panels = [("group (solid), alone (dashed)", e[e["setting"] == "group"],
                       e[e["setting"] == "alone"])]
    else:
        e = res.estimates
        pick = e[np.isfinite(e["paper_omega"])]
        if name == "curved" and len(pick) > 4:
            pick = pick.iloc[np.linspace(0, len(pick) - 1, 6).round().astype(int)]
            panels = [(f"t = {1e3 * r['time']:.1f} ms", pick.iloc[[k]], e.iloc[:0])
                      for k, (_, r) in enumerate(pick.iterrows())]
        else:
            panels = [(name, _final(e), e.iloc[:0])]
    cols = min(len(panels), 3)
    rows_n = -(-len(panels) // cols)
    fig, axs = figures.subplots(rows_n, cols, squeeze=False,
                                figsize=(max(4.2 * cols, 7.0) + 0.8, 4.4 * rows_n))
    for ax, (title, solid, dashed) in zip(axs.ravel(), panels, strict=True):
        both = pd.concat([solid, dashed])
        if both.empty:
            continue
        x0, x1 = both["x_c"].min() - 5.0, both["x_c"].max() + 5.0
        cases = set(solid["case"])
        times = set(solid["time"])
        _vessel(ax, both, res.meta, (x0, x1))
        shown = (data[data["case"].isin(cases) & data["time"].isin(times)] if name == "curved"
                 else final_all[final_all["case"].isin(cases)])
        if name == "cells" and len(shown):  # the whole cells in view
            x0 = min(x0, float(shown["x_c"].min()) - 3.8)
            x1 = max(x1, float(shown["x_c"].max()) + 3.8)
        for r in shown.itertuples():
            out = _outline(r, axes, cell)
            ax.fill(out[:, 0], out[:, 1], color="0.6" if r.role == "robot" else "#e7b3b3",
                    zorder=2)
        for r in solid.itertuples():
            front = np.array([r.x_c, r.y_c]) + r.contact_radius * 0 + np.array(
                [math.cos(r.angle), math.sin(r.angle)]) * (axes[0] if r.shape == "ellipse"
                                                           else 1.0)
            ax.plot([r.x_c, front[0]], [r.y_c, front[1]], color="g", lw=1.5, zorder=3)
            _arrow(ax, r)
            if name == "group" and r.label.startswith("robot"):
                ax.text(r.x_c + 1.1, r.y_c, r.label.split()[1], fontsize=8)
        for r in dashed.itertuples():
            _arrow(ax, r, style="--", color="C0", zorder=5)
        ax.set_aspect("equal")
        ax.set_xlim(x0, x1)
        if not _wall_lines(res.meta):
            half = 0.5 * float(both["d"].iloc[0])
            ax.set_ylim(-half - 0.8, half + 0.8)
        elif len(both) == 1:  # one state of the curved vessel: a window about the robot
            ax.set_ylim(both["y_c"].iloc[0] - 5.0, both["y_c"].iloc[0] + 5.0)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (um)")
        ax.set_ylabel("y (um)")
    fig.suptitle(f"{TITLES.get(name, name)}: estimated direction to the wall, distance and "
                 "diameter (red: paper's estimators)", fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12 / rows_n,
                        top=1.0 - 0.14 / rows_n, wspace=0.3, hspace=0.35)
    file = f"generalizations_arrows_{name}.png"
    fig.savefig(figdir / file, dpi=FIG_DPI)
    plt.close(fig)
    return file


def _curved_figures(res: ScenarioResult, figdir: Path) -> dict[str, str]:
    plt = figures.pyplot()
    s = res.series
    out = {}
    # path through the vessel with time ticks
    fig, ax = figures.subplots(figsize=(9.0, 3.6))
    lines = _wall_lines(res.meta)
    for w in lines:
        ax.plot(w[:, 0], w[:, 1], "k-", lw=1)
    if not lines:
        d = float(res.data["d"].iloc[0])
        ax.axhline(d / 2, color="k")
        ax.axhline(-d / 2, color="k")
    ax.plot(s["x_c"], s["y_c"], "C3-", lw=1.5)
    tick = np.arange(0.0, s["time_ms"].max() + 1e-9, 10.0)
    for tk in tick:
        i = int(np.argmin(np.abs(s["time_ms"] - tk)))
        ax.plot(s["x_c"].iloc[i], s["y_c"].iloc[i], "k|", ms=8)
        ax.annotate(f"{tk:.0f}", (s["x_c"].iloc[i], s["y_c"].iloc[i]), fontsize=7,
                    textcoords="offset points", xytext=(0, 6), ha="center")
    ax.set_aspect("equal")
    ax.set_xlim(float(s["x_c"].min()) - 12.0, float(s["x_c"].max()) + 12.0)
    ax.set_ylim(float(s["y_c"].min()) - 6.0, float(s["y_c"].max()) + 6.0)
    ax.set_xlabel("x (um)")
    ax.set_ylabel("y (um)")
    ax.set_title("curved vessel: the robot's path (ticks every 10 ms)", fontsize=9)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.15, top=0.9)
    fig.savefig(figdir / "generalizations_curved_path.png", dpi=FIG_DPI)
    plt.close(fig)
    out["curved path"] = "generalizations_curved_path.png"
    # angular velocity and correlation
    fig, (a1, a2) = figures.subplots(1, 2, figsize=(10.0, 3.8))
    a1.plot(s["time_ms"], s["omega_true"], "k-", label="actual omega")
    a1.plot(s["time_ms"], s["omega"], "C3-", label="estimate (5 ms correlation)")
    a1.plot(s["time_ms"], s["wall_rate_5ms_true"], "C0--",
            label="-d theta_wall/dt, 5 ms mean")
    a1.plot(s["time_ms"], s["wall_rate_true"], "C0:", lw=0.8, label="-d theta_wall/dt")
    span = pd.concat([s["omega_true"], s["omega"], s["wall_rate_5ms_true"]]).dropna()
    pad = 0.15 * float(span.max() - span.min()) + 1.0
    a1.set_ylim(float(span.min()) - pad, float(span.max()) + pad)
    a1.set_xlabel("time (ms)")
    a1.set_ylabel("rad/s (instantaneous -d theta_wall/dt clipped)")
    a1.legend(fontsize=7)
    a1.set_title("(a) angular velocity", fontsize=9)
    a2.plot(s["time_ms"], s["correlation_n"], "C1-", label="normal")
    a2.plot(s["time_ms"], s["correlation_t"], "C2-", label="tangential")
    a2.set_xlabel("time (ms)")
    a2.set_ylabel("max correlation over 5 ms")
    a2.legend(fontsize=7)
    a2.set_title("(b) correlation of patterns 5 ms apart", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.9, wspace=0.3)
    fig.savefig(figdir / "generalizations_curved_omega.png", dpi=FIG_DPI)
    plt.close(fig)
    out["curved omega"] = "generalizations_curved_omega.png"
    # time series of the relation to the vessel
    fig, ax = figures.subplots(2, 2, figsize=(10.0, 6.4))
    t = s["time_ms"]
    for a, col, ylabel in ((ax[0, 0], "diameter", "diameter at the robot (um)"),
                           (ax[1, 0], "distance", "distance centre to nearest wall (um)"),
                           (ax[1, 1], "speed", "speed (um/s)")):
        a.plot(t, s[f"{col}_true"], "k-", label="actual")
        a.plot(t, s[col], "C3-", label="paper's estimate")
        a.plot(t, s[f"{col}_efficient"], "C2-", lw=0.8, label="efficient")
        a.set_ylabel(ylabel)
    ax[0, 1].plot(t, s["wall_direction_error_deg"], "C3-", label="direction to wall")
    ax[0, 1].plot(t, s["motion_direction_error_deg"], "C0-", label="direction of motion")
    ax[0, 1].plot(t, s["wall_direction_error_deg_efficient"], "C3:", lw=0.8,
                  label="wall, efficient")
    ax[0, 1].set_ylabel("estimate - actual (deg)")
    for a, tag in zip(ax.ravel(), "abcd", strict=True):
        a.set_xlabel("time (ms)")
        a.legend(fontsize=7)
        a.set_title(f"({tag})", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.95, wspace=0.3, hspace=0.4)
    fig.savefig(figdir / "generalizations_curved_series.png", dpi=FIG_DPI)
    plt.close(fig)
    out["curved series"] = "generalizations_curved_series.png"
    return out


# -- sections -------------------------------------------------------------------------------
def _choices(name: str) -> list[str]:
    """Where the scenario's geometry choices are: its sidecar's ``choices``."""
    return [f"Geometry choices: `choices` in the scenario's sidecar, "
            f"`flowdata/data/scenarios/{name}.json`."]


def _gaps(cmp: pd.DataFrame, name: str, labelled: pd.DataFrame) -> list[str]:
    g = cmp[(cmp["scenario"] == name) & cmp["gap"]]
    if g.empty:
        return [f"Every row of the paper's estimators is within a factor {GAP_FACTOR:g} of "
                "the paper (same sign)."]
    out = [f"Rows beyond a factor {GAP_FACTOR:g} of the paper (or of the other sign), with "
           "why (an explanation shared by several rows is written once, with the first "
           "row's numbers):"]
    groups: dict = {}  # explanation template -> [(row text, its fields)]
    for r in g.itertuples():
        label = r.label + (f" ({r.setting})" if r.setting else "")
        template = (EXPLANATIONS.get((name, label, r.quantity))
                    or EXPLANATIONS.get((name, r.label, r.quantity)))
        row = labelled[(labelled["case"] == r.case) & (labelled["body"] == r.body)]
        groups.setdefault(template, []).append(
            (f"{label}, {r.quantity}: ours {_pct(r.ours)}, paper {_pct(r.paper)}",
             _fields(next(row.itertuples())) if template else None))
    for template, rows in groups.items():
        why = (template.format(**rows[0][1]) + (f" (numbers of {rows[0][0].split(',')[0]})"
                                                 if len(rows) > 1 else "")
               if template else "UNEXPLAINED: see the scenario's geometry choices.")
        out.append("- " + "; ".join(text for text, _ in rows) + ". " + why)
    return out


def _static_section(name: str, res: ScenarioResult, cmp: pd.DataFrame, fig: str,
                    est=None) -> list[str]:
    lines = [
        _side_by_side(cmp, name),
        "",
        *_gaps(cmp, name, _labels(name, res)),
        "",
        "Other estimates of the paper's estimators (est / true):",
        "",
        _estimates_table(name, res),
        "",
        f"![arrows {name}](figures/{fig})",
        "",
        *_choices(name),
    ]
    if name == "ellipse":
        e = _labels(name, res)
        ell = e[e["shape"] == "ellipse"]
        if len(ell):
            lines += ["", "With the support function h(theta_hat) = sqrt(a^2 cos^2 + b^2 sin^2) "
                      "(the centre's distance to a wall perpendicular to the estimated direction "
                      "that the ellipse just touches) instead of the polar radius, the distance "
                      "estimates would be: " + ", ".join(
                          f"{r.label} {r.paper_distance_to_wall_support:.3g} um"
                          for r in ell.itertuples()) + f" (axes {body_axes(res.meta)[2]})."]
    if name == "group":
        lines += _robot3(res, est)
    return lines


def _robot3(res: ScenarioResult, est=None) -> list[str]:
    e = _labels("group", res)
    r3 = e[(e["label"] == "robot 3") & (e["setting"] == "group")]
    if r3.empty:
        return []
    r = r3.iloc[0]
    paper = PAPER["group_robot3_measured_over_implied"]
    why = ""
    if est is not None:
        g_hat = float(est.magnitude.predict(r["paper_relative_position"], r["paper_diameter"]))
        g_true = float(est.magnitude.predict(r["relative_position_true"], r["diameter_true"]))
        raised = r["magnitude"] / (r["speed_true"] * g_true)
        why = (f" The ratio factors as (measured / what a robot alone at its true place and "
               f"speed would measure = {raised:.2f}: the neighbours raise its stresses) / "
               f"(estimated / actual speed = {r['paper_speed'] / r['speed_true']:.2f}) / "
               f"(stress per unit speed of the estimated narrow vessel and rp against the true "
               f"ones = {g_hat / g_true:.1f}). The paper's robot 3 also overestimated its "
               "speed 2.3x (+130 %), ours by only "
               f"{r['paper_speed'] / r['speed_true'] - 1:+.0%}, and our neighbours raise its "
               "stresses: hence 1/"
               f"{1 / r['paper_magnitude_ratio']:.1f} rather than 1/40 (a gap beyond 2x from "
               "the arrangement chosen, sidecar 'robots'); the test flags it all the same.")
    return ["", f"Robot 3 in the group: measured / predicted pattern magnitude "
            f"{r['paper_magnitude_ratio']:.3g} (paper: about {paper:.3g}, i.e. 1/40; ratio ours "
            f"/ paper {r['paper_magnitude_ratio'] / paper:.3g}); estimated speed "
            f"{r['paper_speed']:.4g} um/s in an estimated {r['paper_diameter']:.3g} um vessel "
            f"at rp = {r['paper_relative_position']:.3g}; flags: "
            + (", ".join(k for k, on in (("magnitude", r["paper_magnitude_flag"]),
                                        ("principal components", r["pc_flag"]),
                                        ("correlation", r["correlation_flag"])) if on)
               or "none") + "." + why]


def _curved_section(res: ScenarioResult, figs: dict) -> list[str]:
    s = res.series
    ok = s[np.isfinite(s["omega"])]
    phases = [("straight (t < 30 ms)", s["time_ms"] < 30.0),
              ("bump (35-55 ms)", (s["time_ms"] >= 35.0) & (s["time_ms"] <= 55.0)),
              ("bend (t > 60 ms)", s["time_ms"] > 60.0)]
    rows = []
    for label, sel in phases:
        g = s[sel]
        go = g[np.isfinite(g["omega"])]
        if g.empty:
            continue
        rows.append({
            "phase": label, "states": len(g),
            "wall dir. |err| median (deg)": float(np.median(np.abs(
                g["wall_direction_error_deg"]))),
            "motion dir. |err| median (deg)": float(np.median(np.abs(
                g["motion_direction_error_deg"]))),
            "diameter |err| median (um)": float(np.median(np.abs(
                g["diameter"] - g["diameter_true"]))),
            "distance |err| median (um)": float(np.median(np.abs(
                g["distance"] - g["distance_true"]))),
            "speed |rel err| median": float(np.median(np.abs(go["speed"] / go["speed_true"]
                                                             - 1.0))) if len(go) else np.nan,
            "omega - actual, RMS (rad/s)": float(np.sqrt(np.mean(
                (go["omega"] - go["omega_true"]) ** 2))) if len(go) else np.nan,
            "omega - (-dtheta_wall/dt, 5 ms), RMS": float(np.sqrt(np.mean(
                (go["omega"] - go["wall_rate_5ms_true"]) ** 2))) if len(go) else np.nan,
            "min correlation": float(np.minimum(go["correlation_n"],
                                                go["correlation_t"]).min()) if len(go)
            else np.nan,
        })
    lag = _lag(ok)
    bend = ok[ok["time_ms"] > 60.0]
    bend_text = ""
    if len(bend):
        rms_act = float(np.sqrt(np.mean((bend["omega"] - bend["omega_true"]) ** 2)))
        rms_wall = float(np.sqrt(np.mean((bend["omega"] - bend["wall_rate_5ms_true"]) ** 2)))
        bend_text = (f"In the bend (t > 60 ms) the omega estimate differs from the actual "
                     f"angular velocity by {rms_act:.3g} rad/s RMS but from -d theta_wall/dt "
                     f"(5 ms mean) by {rms_wall:.3g} rad/s: it measures the turn relative to "
                     "the wall, eq. 'changing direction to wall' (the paper's observation).")
    lines = [
        f"{len(s)} stored states from {s['time_ms'].min():.1f} to {s['time_ms'].max():.1f} "
        "ms. The angular velocity at t is from the patterns at t - 5 ms and t (the pattern "
        "at t - 5 ms interpolated in time between stored states where none is stored there).",
        "",
        markdown_table(pd.DataFrame(rows)) if rows else "_no states_",
        "",
        f"Lag of the omega estimate behind the actual value (the shift maximising their "
        f"cross-correlation): {lag} (paper: about 5 ms). {bend_text}",
        "",
        " ".join(f"![{k}](figures/{v})" for k, v in figs.items()),
        "",
        "Paper: estimates close to the truth for the first 30 ms, deviating at the bump "
        "(35-55 ms), direction estimates accurate in the gentle bend, omega tracking the "
        "change with a delay of about 5 ms and tracking -d theta_wall/dt in the bend, the "
        "correlation dropping at the bump.",
        "",
        *_choices("curved"),
    ]
    return lines


def _lag(ok: pd.DataFrame) -> str:
    if len(ok) < 10:
        return "not enough states"
    t = ok["time_ms"].to_numpy()
    a = ok["omega_true"].to_numpy() - ok["omega_true"].mean()
    b = ok["omega"].to_numpy() - ok["omega"].mean()
    if not (np.any(a) and np.any(b)):
        return "undefined (constant angular velocity)"
    grid = np.linspace(t.min(), t.max(), 1001)
    ai, bi = np.interp(grid, t, a), np.interp(grid, t, b)
    step = grid[1] - grid[0]
    shifts = np.arange(0, int(15.0 / step))
    score = [np.dot(ai[: len(ai) - k], bi[k:]) for k in shifts]
    return f"{shifts[int(np.argmax(score))] * step:.1f} ms"


def _locomotion_section(res: ScenarioResult) -> tuple[list[str], pd.DataFrame]:
    lo = res.locomotion or {}
    if "error" in lo:
        return [f"Not analysed: {lo['error']}."], pd.DataFrame()
    static = pd.DataFrame(lo.get("static", []))
    traj = pd.DataFrame([{k: v for k, v in r.items() if k != "segments"}
                         for r in lo.get("trajectories", [])])
    noise = pd.DataFrame(lo.get("noise", []))
    amp = lo.get("amplification", {})
    a_int = lo.get("intended_actuation")
    two = traj[traj["kind"] == "two-measurement"] if len(traj) else traj
    off = traj[traj["kind"] == "switch-off"] if len(traj) else traj
    cols2 = [c for c in ("case", "window_s", "displacement_um", "y_change_um", "turn_rad",
                         "actuation_residual", "actuation_residual_pa", "vs_passive_window_2",
                         "vs_passive_end", "vs_passive_2T", "vs_passive_start",
                         "window_1_actuated_vs_passive") if c in two.columns]
    cols0 = [c for c in ("case", "window_s", "displacement_um", "turn_rad", "mean_T_vs_start",
                         "mean_2T_vs_start", "mean_T_vs_start_pa", "mean_2T_vs_start_pa")
             if c in off.columns]
    summary = []
    if len(static):
        summary.append(f"without drift the extrapolation recovers the passive stresses to "
                       f"{rounding_or(static['rel_error'].max(), '.1e')} relative (largest "
                       f"error {rounding_or(static['max_abs_error_pa'].max(), '.1e')} Pa), "
                       f"while the actuation "
                       f"itself changes them by {static['a1_vs_passive_rel'].min():.0%} to "
                       f"{static['a2_vs_passive_rel'].max():.0%}")
    sd = {round(n["window_s"], 6): n["extrapolated_sd_pa"] for n in lo.get("noise", [])}
    for r in two.itertuples():
        noise_sd = sd.get(round(r.window_s, 6))
        summary.append(f"with the robot moving ({r.displacement_um:.1f} um, "
                       f"{r.y_change_um:+.2f} um across, {r.turn_rad:.2f} rad turned over "
                       f"2 x {1e3 * r.window_s:g} ms) the actuation's part cancels to "
                       f"{r.actuation_residual:.1%} ({r.actuation_residual_pa:.3g} Pa"
                       + (f", against the extrapolated reading's noise sd of {noise_sd:.3g} Pa"
                          if noise_sd else "") + "), but the "
                       f"result differs from the passive reading over the second window by "
                       f"{r.vs_passive_window_2:.0%} and at the end by {r.vs_passive_end:.0%}, "
                       "because the pattern sweeps past the sensors as the robot turns and "
                       "the weights extrapolate that sweep in time")
    lines = [
        f"Intended actuation A = {_num(a_int, '.4g')} um/s (slip B1 sin(theta - angle)). "
        "Stresses are the readings of the reference design's 30 sensors (ideal, noise-free), "
        "a window's reading the time average over its stored states (0.5 ms apart); errors "
        "are relative RMS over sensors and both components. In short: "
        + "; ".join(summary) + ".",
        "",
        "**No drift** (static solves at one geometry): f(0) = w1 f(a1) + w2 f(a2) against "
        "the passive solve (Stokes flow is linear in the slip):",
        "",
        markdown_table(static.assign(**{c: static[c].map(rounding_or) for c in (
            "rel_error", "max_abs_error_pa") if c in static})) if len(static)
        else "_no static solves_",
        "",
        "**With drift**, two-measurement protocol (2x A for T, then 0.5x A for T; the stored "
        "passive companion gives the passive readings P at the same geometries): "
        "'actuation_residual' against w1 <P>_1 + w2 <P>_2 (the drift error proper: what is "
        "left of the actuation's part after the geometry changed between the windows); "
        "'vs_passive_window_2', 'vs_passive_end', 'vs_passive_2T', 'vs_passive_start' against "
        "what a passive robot reads over the second window, at the end, over both windows, "
        "at the start:",
        "",
        markdown_table(two[cols2]) if len(two) else "_no two-measurement trajectory_",
        "",
        "**Switch-off** (passive for 2T from the same start): the readings are passive by "
        "construction; what changes is the geometry during the average (mean over T and over "
        "2T against the start snapshot; mostly the robot's own turn) and the robot's lag "
        "behind its locomoting path (last column of the noise table):",
        "",
        markdown_table(off[cols0]) if len(off) else "_no switch-off trajectory_",
        "",
        f"**Noise amplification** (analytic): w1 = {_num(amp.get('w1'))}, w2 = "
        f"{_num(amp.get('w2'))}, sd of f(0) = sqrt(w1^2 + w2^2) sigma(T) = "
        f"{_num(amp.get('per_window'), '.4g')} sigma(T); against a passive average over the "
        f"same total time 2T: {_num(amp.get('vs_passive_same_total_time'), '.4g')}x the sd "
        "(sqrt(34)/3 for 2x and 0.5x). Reference design (n = 30, coverage 0.5, g = 8), exact "
        "finite-time noise sd of one reading (normal axis; the tangential is the same), and "
        "relative to the passive pattern's RMS "
        f"({_num(lo.get('pattern_rms_pa'))} Pa); 'switch_off_path_lag_um' = "
        "|v_passive - v_A| T, how far the robot falls behind its locomoting path while "
        f"locomotion is off for T (v_passive = {_vec(lo.get('passive_velocity_um_s'))}, "
        f"v_A = {_vec(lo.get('intended_velocity_um_s'))} um/s): drift against noise. The "
        "trajectories' windows, 5 and 20 ms, here; every window in "
        "`generalizations_locomotion.csv`.",
        "",
        markdown_table(noise[np.isclose(noise["window_s"], 5e-3)
                             | np.isclose(noise["window_s"], 2e-2)]) if len(noise) else "",
        "",
        *_choices("locomotion"),
    ]
    flat = pd.concat([static.assign(part="static"), traj.assign(part="trajectory"),
                      noise.assign(part="noise")], ignore_index=True)
    return lines, flat


def _vec(v) -> str:
    return "–" if not v else "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _noise_section(results: dict[str, ScenarioResult]) -> tuple[list[str], pd.DataFrame]:
    frames = [r.noise.assign(scenario=n) for n, r in results.items()
              if r.noise is not None and not r.noise.empty]
    if not frames:
        return ["_no scenario data with sensor noise_"], pd.DataFrame()
    noise = pd.concat(frames, ignore_index=True)
    show = {"wall_direction_error_deg": "wall dir. err (deg)",
            "distance_error": "distance err (um)", "diameter_error": "diameter err (um)",
            "speed_rel_error": "speed rel. err", "omega_rel_error": "omega rel. err"}
    names = {}
    for scen in ("ellipse", "cells", "group"):
        res = results.get(scen)
        if res is not None and res.estimates is not None and not res.estimates.empty:
            for r in _labels(scen, res).itertuples():
                names[(scen, r.case, r.body)] = r.label + (f" ({r.setting})" if r.setting
                                                           else "")
    rows = []
    for (scen, case, body, t_state, fam, tav), g in noise.groupby(
            ["scenario", "case", "body", "time", "family", "averaging_time_s"], sort=False):
        row = {"scenario": scen,
               "robot": names.get((scen, case, body), f"{case} t = {1e3 * t_state:.1f} ms"),
               "family": fam, "t (ms)": f"{1e3 * tav:g}"}
        for q, title in show.items():
            r = g[g["quantity"] == q]
            if len(r):
                r = r.iloc[0]
                row[title] = f"{r['median']:.3g} [{r['q05']:.3g}, {r['q95']:.3g}]"
        rows.append(row)
    lines = [
        f"Median and 90 % range [5 %, 95 %] over {NOISE_REALIZATIONS} noise realizations "
        "(seed fixed) of the errors of each state's estimates, reference design (n = 30, "
        "coverage 0.5, g = 8; analytic SNR about 210 at 5 ms and 1 Pa), robot frozen during "
        "each average, the two windows ending 5 ms apart (overlapping windows' noise "
        "correlated, rho = 1 - 5 ms / t). Noise-free values are in the tables above; the "
        "efficient estimators weight the readings by the design's noise. Here t = 5 ms and "
        "three of the errors; every averaging time and quantity is in "
        "`generalizations_noise.csv`.",
        "",
        markdown_table(_families_side_by_side([r for r in rows if r["t (ms)"] == "5"],
                                              list(show.values())[:3])),
    ]
    return lines, noise


def _families_side_by_side(rows: list[dict], quantities: list[str]) -> pd.DataFrame:
    """One row per (scenario, robot) with each of ``quantities`` for every family
    ("<quantity>, <family>"), from rows of one family each."""
    merged: dict = {}
    for r in rows:
        out = merged.setdefault((r["scenario"], r["robot"]),
                                {"scenario": r["scenario"], "robot": r["robot"]})
        for q in quantities:
            out[f"{q}, {r['family']}"] = r.get(q, "-")
    return pd.DataFrame(list(merged.values()))


# -- the page -------------------------------------------------------------------------------
#: The page's tables ``generalizations_<name>`` (.parquet, .csv, .json; each written when
#: its scenarios are stored) and figures ``figures/generalizations_<name>.png``.
TABLES = ("curved", "locomotion", "estimates", "comparison", "noise", "plausibility")
FIGURES = ("arrows_ellipse", "arrows_cells", "arrows_group", "arrows_curved", "curved_path",
           "curved_omega", "curved_series")


def generalizations_files(out_dir) -> list[Path]:
    """Every file :func:`write_generalizations_report` may write under ``out_dir``."""
    out = Path(out_dir)
    return [out / "generalizations.md",
            *(f for name in TABLES for f in table_files(out / f"generalizations_{name}")),
            *(out / "figures" / f"generalizations_{name}.png" for name in FIGURES)]


def write_generalizations_report(out_dir="reports", *, results=None, est=None, folder=None,
                                 command: str = "noisekit scenarios --out reports",
                                 version: str = "", seed: int = 0,
                                 realizations: int = NOISE_REALIZATIONS, flow=None) -> dict:
    """Write ``generalizations.md``, its figures and tables under ``out_dir``; returns the
    paths, the comparison records and the seconds taken. ``folder``: where the stored
    scenarios are (default flowdata's); ``results`` from
    :func:`noisekit.study.scenarios.run_scenarios` to reuse."""
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    figdir = out_dir / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    if results is None:
        est = est if est is not None else fit_scenario_estimators(flow)
        results = run_scenarios(folder, est, realizations=realizations, seed=seed)
    cmp = comparison_table(results)
    provenance = {"command": command, "version": version, "seed": seed}
    figures, tables = {}, {}
    lines = [
        "# The paper's generalizations: straight-vessel estimators on harder scenes",
        "",
        f"Written by `{command}` (noisekit {version}, seed {seed}) from the stored scenario "
        "data only. The paper's estimators are fitted as in the reproduction (the 800 stored "
        "training geometries, noise-free, n = 30 sensors, M = 6 modes) and applied "
        "unchanged; so are the efficient estimators. Sensors sit at polar angles "
        "angle + 2 pi j / 30 about each robot's centre (the stored 720-angle patterns "
        "interpolated). The direction to the wall is scored against the nearest wall point; "
        "for the ellipse the robot radius in the relative-position formula is the "
        "centre-to-surface distance along the estimated wall direction (paper, 'Elongated "
        "Robots').",
        "",
        "How to read the scenario tables: relative errors (estimate / actual - 1) of speed "
        "and angular velocity at t = 0, the angular velocity from the pattern shift over the "
        "5 ms leading to the state against the actual omega at t = 0 (and, last column, "
        "against the mean turn rate over those 5 ms, (angle(0) - angle(-5 ms)) / 5 ms); "
        "'ours' is the paper's estimators fitted on the stored set, 'ratio' = ours / paper, "
        f"'(gap)' beyond a factor {GAP_FACTOR:g} or of the other sign, 'efficient' the "
        "efficient estimators on the same noise-free readings. Under 'Other estimates' the "
        "direction errors are against the nearest wall point and the distance uses the "
        "generalised radius R(theta_hat).",
        "",
        "Stored data:",
        "",
    ]
    for name in SCENARIOS:
        r = results.get(name)
        if r is None or r.missing:
            lines.append(f"- **{name}**: MISSING ({(r.missing if r else 'not run')})")
        else:
            lines.append(f"- **{name}**: {r.meta.get('n_rows')} rows, sha256 "
                         f"`{str(r.meta.get('sha256'))[:16]}…`")
    lines += ["", "Plausibility tests (every scenario, paper's estimates): *magnitude* — the "
              "measured pattern magnitude C = sqrt(sum_{k=1..6} sum_s |c_k,s|^2) against "
              "|v_hat| g(rp_hat, d_hat), g = C/|v| fitted on the stored training set (exp of a "
              "cubic in rp and d), flagged outside a factor "
              f"{MAGNITUDE_FACTOR:g}; *principal components* — (p1, p2) beyond the training "
              f"range widened by {FLAG_MARGIN:g} of its width; *correlation* — the 5 ms "
              f"pattern correlation below {CORRELATION_THRESHOLD:g} (the paper's smallest "
              "over its straight-vessel samples).", ""]
    if est is not None:
        q = est.test_magnitude_ratio
        lines += [f"Calibration on the stored test split (noise-free, paper's estimates): the "
                  f"magnitude ratio lies in [{q[0]:.3g}, {q[4]:.3g}] (5-95 %: {q[1]:.3g}-"
                  f"{q[3]:.3g}, median {q[2]:.3g}); the factor-{MAGNITUDE_FACTOR:g} test flags "
                  f"{100 * est.test_magnitude_flagged:.1f} % of it (the largest ratios are "
                  "robots near the axis, where omega and hence the estimated speed are "
                  "small); g's relative RMS residual on the training set is "
                  f"{100 * est.magnitude.residual:.1f} %; the smallest correlation on the "
                  f"motion pairs is {est.min_pair_correlation:.9f}.", ""]
    for name in ("ellipse", "cells", "group"):
        res = results.get(name)
        lines += [f"## {TITLES[name]}", ""]
        if res is None or res.missing:
            lines += [f"Stored scenario missing: {res.missing if res else 'not run'}", ""]
            continue
        if res.estimates is None or res.estimates.empty:
            lines += ["_the stored scenario has no robot states_", ""]
            continue
        fig = _arrows_figure(name, res, figdir)
        figures[f"arrows {name}"] = fig
        lines += _static_section(name, res, cmp, fig, est) + [""]
    res = results.get("curved")
    lines += [f"## {TITLES['curved']}", ""]
    if res is None or res.missing:
        lines += [f"Stored scenario missing: {res.missing if res else 'not run'}", ""]
    elif res.series is not None and len(res.series):
        figs = _curved_figures(res, figdir)
        figs["arrows curved"] = _arrows_figure("curved", res, figdir)
        figures.update(figs)
        lines += _curved_section(res, figs) + [""]
        tables["curved"] = res.series
    res = results.get("locomotion")
    lines += [f"## {TITLES['locomotion']}", ""]
    if res is None or res.missing:
        lines += [f"Stored scenario missing: {res.missing if res else 'not run'}", ""]
    else:
        loc_lines, loc_table = _locomotion_section(res)
        lines += loc_lines + [""]
        if len(loc_table):
            tables["locomotion"] = loc_table.map(
                lambda v: json.dumps(v) if isinstance(v, (list, dict)) else v)
    plaus = _plausibility_rows(results)
    lines += ["## Plausibility", ""]
    if len(plaus):
        lines += ["Counts of flagged states per scenario: the paper's three tests on its "
                  "estimates, and the efficient family's misfit test (chi-square of the "
                  "readings against its fitted pattern, 1 % level; noise-free readings "
                  "against the surrogate's own accuracy):", "",
                  markdown_table(_plausibility_summary(plaus)), "",
                  "Every state with a 5 ms partner, its magnitude ratios, principal "
                  "components, correlation and flags: `generalizations_plausibility.csv`.",
                  ""]
        tables["plausibility"] = plaus
    else:
        lines += ["_no scenario data_", ""]
    noise_lines, noise = _noise_section(results)
    lines += ["## With sensor noise", "", *noise_lines, ""]
    est_frames = [r.estimates.assign(scenario_name=n) for n, r in results.items()
                  if r.estimates is not None and not r.estimates.empty]
    if est_frames:
        tables["estimates"] = pd.concat(est_frames, ignore_index=True)
    if len(cmp):
        tables["comparison"] = cmp
    if len(noise):
        tables["noise"] = noise
    paths = {k: str(write_table(v.reset_index(drop=True), out_dir / f"generalizations_{k}",
                                provenance)) for k, v in tables.items()}
    lines += ["## Files", "",
              "Tables (each also as parquet with a JSON sidecar holding its SHA-256): "
              + ", ".join(f"[{Path(p).with_suffix('.csv').name}]"
                          f"({Path(p).with_suffix('.csv').name})" for p in paths.values())
              + ".", ""]
    seconds = time.perf_counter() - t0
    lines += [f"_Page written in {seconds:.1f} s._", ""]
    page = write_text_atomic(out_dir / "generalizations.md", "\n".join(lines))
    return {"page": str(page), "figures": figures, "tables": paths,
            "missing": {n: r.missing for n, r in results.items() if r.missing},
            "comparison": cmp.to_dict("records"), "seconds": seconds}


