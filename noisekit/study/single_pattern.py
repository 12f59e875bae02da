"""One stress pattern, both estimator families: from a vessel-frame pattern of one's own to
the estimates of the Monte Carlo's variants over N noise realizations.

A designer's geometry (``flowdata solve --json``, or a CSV of angle, normal and tangential
stress) is read as a vessel-frame pattern on uniformly spaced angles phi (rad, from the
vessel's +x axis, DESIGN.md), turned into its Fourier modes
(:func:`~noisekit.study.patterns.vessel_modes`), read by a
:class:`~noisekit.study.sensor_array.SensorArray` of a design at orientation psi (noisy over R
realizations from ``np.random.default_rng(seed)``, or noise-free) and estimated by the Monte
Carlo's variants (:data:`~noisekit.study.variants.VARIANT_TYPES`: ``snapshot``, ``efficient``
and, when the array models the turn during the average, ``rotation-aware``), each fitted on
the stored flow set through its own ``fit`` and giving its estimates and plausibility flags
through its own ``estimate``, as in the Monte Carlo.

Statistics over the realizations: the median and the 95 % interval (the 2.5 and 97.5 %
quantiles). Directions are angles: their centre is the circular mean mu, their median and
quantiles those of the differences wrapped to [-pi, pi) from mu, put back on [0, 2 pi); an
interval of an angle runs counterclockwise from its first end to its second (it may pass
through 0). Where the input carries the truth (the solver's JSON: d, y_c, vx, vy, omega), the
errors are those of the Monte Carlo (:func:`~noisekit.estimation.evaluation.truth` and
:func:`~noisekit.estimation.evaluation.errors`: absolute direction errors in degrees, the
direction to the wall scored at the end of the first window), with the same median and
interval.

Units: the pattern's angles in rad, its stresses in Pa; the truth in flowdata's units (um,
um/s, rad/s); the estimates as the estimators give them (rad, um, um/s, rad/s).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..estimation.evaluation import errors, truth
from ..sensor.constants import ROBOT_RADIUS, ROBOT_RADIUS_UM
from ..sensor.design import SensorDesign
from ..validation import (
    PHYSICAL_RANGES,
    require_bool,
    require_count,
    require_physical,
    require_seed,
)
from .flow import FlowSet
from .patterns import VESSEL_MODES, vessel_modes
from .sensor_array import SensorArray
from .variants import VARIANT_TYPES, Draws

__all__ = ["Pattern", "SinglePatternResult", "read_pattern", "pattern_from_arrays",
           "estimate_pattern", "FAMILIES", "ESTIMATE_KEYS", "ERROR_KEYS", "UNITS",
           "MIN_ANGLES", "SPACING_RTOL", "DEFAULT_REALIZATIONS", "NOISE_FREE_TIME",
           "INTERVAL", "TRUTH_KEYS"]

#: The variants run, in this order, where they apply to the array.
FAMILIES = ("snapshot", "rotation-aware", "efficient")
#: The estimates reported, and the errors where the truth is known.
ESTIMATE_KEYS = ("theta_wall", "theta_motion", "relative_position", "diameter",
                 "distance_to_wall", "omega", "speed")
ANGLE_KEYS = ("theta_wall", "theta_motion")
ERROR_KEYS = ("wall_direction_error_deg", "motion_direction_error_deg", "rp_error",
              "diameter_error", "distance_error", "omega_error", "speed_rel_error")
UNITS = {"theta_wall": "rad", "theta_motion": "rad", "relative_position": "1",
         "diameter": "um", "distance_to_wall": "um", "omega": "rad/s", "speed": "um/s",
         "wall_direction_error_deg": "deg", "motion_direction_error_deg": "deg",
         "rp_error": "1", "diameter_error": "um", "distance_error": "um",
         "omega_error": "rad/s", "speed_rel_error": "1"}
#: The interval reported beside each median: these quantiles over the realizations.
INTERVAL = (0.025, 0.975)
#: The fewest angles accepted: more than 2 K for the K = ``VESSEL_MODES`` modes the sensors
#: see (the stored patterns carry modes up to k = 60 above 2e-14 Pa).
MIN_ANGLES = 2 * VESSEL_MODES + 1
#: Angles are uniform when each lies within this fraction of the spacing 2 pi / P of the
#: grid phi_0 + 2 pi j / P (a CSV with 6 significant digits passes at P = 720).
SPACING_RTOL = 1e-3
#: Noise realizations by default.
DEFAULT_REALIZATIONS = 50
#: The averaging time of a noise-free run (s): with the robot frozen during the average,
#: its noise-free readings and every variant's fit do not depend on it.
NOISE_FREE_TIME = 5e-3
#: The truth keys of a pattern JSON (flowdata units: um, um/s, rad/s); all or none.
TRUTH_KEYS = ("d", "y_c", "vx", "vy", "omega")


@dataclass(frozen=True)
class Pattern:
    """A vessel-frame stress pattern: ``phi`` (P,) uniformly spaced angles, rad; ``fn``,
    ``ft`` (P,) normal and tangential stress, Pa; ``truth`` (d, y_c, vx, vy, omega and
    optionally u, in flowdata's units, or None); where it came from (``source``,
    ``format``)."""

    phi: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    truth: dict | None
    source: str
    format: str

    @property
    def omega(self) -> float:
        """The robot's angular velocity for the readings, rad/s: the truth's, else 0."""
        return 0.0 if self.truth is None else float(self.truth["omega"])

    def modes(self) -> np.ndarray:
        """Vessel-frame modes D_{k,s}, k = 0..``VESSEL_MODES``: (2, K + 1), Pa, referred to
        phi = 0 (a grid starting at phi_0 is turned back by exp(-i k phi_0))."""
        d = vessel_modes(self.fn, self.ft)
        phi0 = float(self.phi[0])
        if phi0 != 0.0:
            d = d * np.exp(-1j * np.arange(d.shape[-1]) * phi0)
        return d

    def record(self) -> dict:
        """What the output says of the input."""
        rec = {"source": self.source, "format": self.format, "angles": int(self.phi.size),
               "first_angle": float(self.phi[0]), "omega": self.omega,
               "truth": None if self.truth is None else dict(self.truth)}
        if self.truth is not None:
            rec["truth"].update(_derived_geometry(self.truth))
        return rec


def _derived_geometry(t: dict) -> dict:
    """rp = |y_c| / (d/2 - r) and the distance d/2 - |y_c| (DESIGN.md), um."""
    r = ROBOT_RADIUS_UM
    return {"relative_position": abs(t["y_c"]) / (t["d"] / 2.0 - r),
            "distance_to_wall": t["d"] / 2.0 - abs(t["y_c"])}


def read_pattern(text: str, format: str = "auto", source: str = "pattern") -> Pattern:
    """Parse a pattern: the JSON of ``flowdata solve --json`` (keys phi, rad; fn, ft, Pa; the
    truth d, y_c, vx, vy, omega, and u, radius) or a CSV with a header naming the columns
    angle (rad), normal and tangential (Pa) (other columns ignored). ``format``: "json",
    "csv" or "auto" (JSON when the text starts with "{"). ``source`` names the input in every
    error (ValueError)."""
    if format not in ("auto", "json", "csv"):
        raise ValueError(f"format must be 'auto', 'json' or 'csv'; got {format!r}")
    if not isinstance(text, str):
        raise ValueError(f"{source}: the pattern must be text; got {type(text).__name__}")
    if not text.strip():
        raise ValueError(f"{source}: the pattern is empty (expected the JSON of `flowdata "
                         "solve --json` or a CSV of angle, normal, tangential)")
    if format == "auto":
        format = "json" if text.lstrip().startswith("{") else "csv"
    if format == "json":
        return _read_json(text, source)
    return _read_csv(text, source)


def _read_json(text: str, source: str) -> Pattern:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{source}: not valid JSON ({exc.msg} at line {exc.lineno} column "
                         f"{exc.colno})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{source}: the pattern JSON must be an object with keys phi, fn, ft; "
                         f"got a {type(data).__name__}")
    if "error" in data and "fn" not in data:
        raise ValueError(f"{source}: the input is an error report, not a pattern: "
                         f"{data['error']}")
    missing = [k for k in ("phi", "fn", "ft") if k not in data]
    if missing:
        raise ValueError(f"{source}: the pattern JSON lacks {', '.join(missing)} (expected "
                         "phi, rad; fn, ft, Pa: the output of `flowdata solve --json`)")
    present = [k for k in TRUTH_KEYS if data.get(k) is not None]
    if present and len(present) < len(TRUTH_KEYS):
        absent = [k for k in TRUTH_KEYS if k not in present]
        raise ValueError(f"{source}: the pattern JSON carries {', '.join(present)} of the "
                         f"truth but not {', '.join(absent)}: give all of "
                         f"{', '.join(TRUTH_KEYS)} or none")
    truth_ = None
    if present:
        truth_ = {k: _real(data[k], k, source) for k in TRUTH_KEYS}
        if data.get("u") is not None:
            truth_["u"] = _real(data["u"], "u", source)
    radius = data.get("radius")
    if radius is not None and _real(radius, "radius", source) != ROBOT_RADIUS_UM:
        raise ValueError(f"{source}: the pattern is solved for a robot of radius {radius!r} "
                         f"um; the estimators are fitted for {ROBOT_RADIUS_UM:g} um")
    return pattern_from_arrays(data["phi"], data["fn"], data["ft"], truth_, source=source,
                               format="json")


def _real(value, key: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f"{source}: {key} must be a finite number; got {value!r}")
    return float(value)


def _read_csv(text: str, source: str) -> Pattern:
    try:
        table = pd.read_csv(io.StringIO(text), comment="#", skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeError) as exc:
        raise ValueError(f"{source}: not a readable CSV ({_first_line(exc)})") from None
    table.columns = [str(c).strip().lower() for c in table.columns]
    missing = [c for c in ("angle", "normal", "tangential") if c not in table.columns]
    if missing:
        raise ValueError(f"{source}: the CSV lacks the column(s) {', '.join(missing)} (expected "
                         f"a header naming angle (rad), normal and tangential (Pa); got "
                         f"{', '.join(table.columns) or 'none'})")
    columns = {}
    for c in ("angle", "normal", "tangential"):
        values = pd.to_numeric(table[c], errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy() & table[c].notna().to_numpy())
        if bad.size:
            raise ValueError(f"{source}: column {c} holds a value that is not a number, "
                             f"{table[c].iloc[bad[0]]!r} in data row {bad[0] + 1}")
        columns[c] = values.to_numpy(dtype=float)
    return pattern_from_arrays(columns["angle"], columns["normal"], columns["tangential"],
                               None, source=source, format="csv")


def _first_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def pattern_from_arrays(phi, fn, ft, truth: dict | None = None, *, source: str = "pattern",
                        format: str = "arrays") -> Pattern:
    """A :class:`Pattern` from arrays, checked: the same number P >= ``MIN_ANGLES`` of
    angles and stresses, all finite, the stresses within the physical range, the angles
    ascending and uniform (phi_j = phi_0 + 2 pi j / P within ``SPACING_RTOL`` of the
    spacing); ``truth`` (the keys ``TRUTH_KEYS``, flowdata units, u optional) a geometry of a
    robot inside its vessel. Every refusal is a ValueError that begins with ``source``."""
    arrays = {}
    for name, label, value in (("phi", "the angles", phi), ("fn", "the normal stress", fn),
                               ("ft", "the tangential stress", ft)):
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{source}: {label} ({name}) must be a list of numbers") from None
        if a.ndim != 1:
            raise ValueError(f"{source}: {label} ({name}) must be a flat list of numbers; got "
                             f"shape {a.shape}")
        arrays[name] = a
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) != 1:
        raise ValueError(f"{source}: the angles and stresses differ in length ("
                         + ", ".join(f"{k} {v}" for k, v in sizes.items()) + ")")
    count = sizes["phi"]
    if count < MIN_ANGLES:
        raise ValueError(f"{source}: {count} angles; at least {MIN_ANGLES} uniformly spaced "
                         f"angles are needed ({VESSEL_MODES} Fourier modes: the patterns the "
                         "sensors see carry modes up to k = 60; e.g. flowdata solve --points "
                         "720)")
    low, high = PHYSICAL_RANGES["stress"]
    for name, label in (("phi", "angle"), ("fn", "normal stress"), ("ft", "tangential stress")):
        a = arrays[name]
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"{source}: {bad.size} {label} value(s) are not finite (NaN or "
                             f"inf), the first at index {bad[0]}")
        if name != "phi" and not (low <= a.min() and a.max() <= high):
            raise ValueError(f"{source}: the {label} must lie in [{low:g}, {high:g}] Pa; got "
                             f"values from {a.min():g} to {a.max():g}")
    phi = arrays["phi"]
    _check_uniform(phi, source)
    if truth is not None:
        truth = _check_truth(truth, source)
    return Pattern(phi, arrays["fn"], arrays["ft"], truth, source, format)


def _check_uniform(phi: np.ndarray, source: str) -> None:
    count = phi.size
    step = 2.0 * np.pi / count
    deviation = np.abs(phi - (phi[0] + step * np.arange(count)))
    worst = int(np.argmax(deviation))
    if deviation[worst] <= SPACING_RTOL * step:
        return
    span = phi[-1] - phi[0]
    if abs(span - 2 * np.pi) <= SPACING_RTOL * step * count:
        hint = "; the last angle repeats the first one turn later: leave that row out"
    elif span > 2 * np.pi + step:
        hint = f"; the angles span {span:.4g}: are they in degrees? give them in radians"
    else:
        hint = ""
    raise ValueError(f"{source}: the angles must be uniformly spaced over one turn, ascending "
                     f"(P = {count} angles 2 pi / P = {step:.4g} rad apart, within "
                     f"{SPACING_RTOL:g} of the spacing); angle {worst} is "
                     f"{phi[worst]:.6g} rad, {deviation[worst]:.3g} rad off that grid{hint}")


def _check_truth(t: dict, source: str) -> dict:
    if not isinstance(t, dict) or any(k not in t for k in TRUTH_KEYS):
        raise ValueError(f"{source}: the truth must give {', '.join(TRUTH_KEYS)}")
    out = {k: _real(t[k], k, source) for k in (*TRUTH_KEYS, "u") if t.get(k) is not None}
    r = ROBOT_RADIUS_UM
    if not out["d"] > 2 * r:
        raise ValueError(f"{source}: d = {out['d']:g} um must exceed the robot's diameter "
                         f"{2 * r:g} um")
    if not abs(out["y_c"]) < out["d"] / 2 - r:
        raise ValueError(f"{source}: y_c = {out['y_c']:g} um puts the robot (radius {r:g} um) "
                         f"through the wall of a vessel of diameter {out['d']:g} um")
    return out


@dataclass(frozen=True)
class SinglePatternResult:
    """Every variant's estimates of one pattern: ``families`` maps a variant's name to its
    columns over the R realizations (the estimates, ``flagged`` and, with the truth, the
    Monte Carlo's truth and error columns), arrays of length R."""

    pattern: Pattern
    array: SensorArray
    noise: bool
    orientation: float
    realizations: int
    seed: int
    families: dict
    notes: tuple

    def design_record(self) -> dict:
        d = self.array.design
        return {"n": d.count, "coverage": d.count * d.size**2 / (4.0 * np.pi * ROBOT_RADIUS**2),
                "shape": d.shape_normal, "sensor_size": d.size,
                "time": self.array.time if self.noise else None,
                "rotation": self.array.rotation, "noise": self.noise,
                "noise_sd": self.array.noise_sd().tolist() if self.noise else None,
                "realizations": self.realizations, "seed": self.seed if self.noise else None,
                "orientation": self.orientation}

    def family_record(self, name: str) -> dict:
        """One family's median estimates, their 95 % intervals (None without noise), with
        the truth the median errors and their intervals and the wrong-side fraction, and the
        fraction of realizations that the family's plausibility rule flags."""
        c = self.families[name]
        rec = {"estimates": {}, "intervals": {} if self.noise else None}
        for key in ESTIMATE_KEYS:
            if key in c:
                centre, interval = _statistics(c[key], key in ANGLE_KEYS)
                rec["estimates"][key] = centre
                if self.noise:
                    rec["intervals"][key] = interval
        if self.pattern.truth is not None:
            rec["errors"], rec["error_intervals"] = {}, {} if self.noise else None
            for key in ERROR_KEYS:
                if key in c:
                    centre, interval = _statistics(c[key], False)
                    rec["errors"][key] = centre
                    if self.noise:
                        rec["error_intervals"][key] = interval
            rec["errors"]["wrong_side_fraction"] = float(np.mean(
                c["wall_direction_error_deg"] > 90.0))
        rec["flagged_fraction"] = float(np.mean(c["flagged"]))
        return rec

    def to_dict(self) -> dict:
        """The record of ``noisekit estimate --json``."""
        return {"input": {**self.pattern.record(), "notes": list(self.notes)},
                "design": self.design_record(),
                "statistics": ("median over the realizations; interval: the 2.5 and 97.5 % "
                               "quantiles over the realizations; angles by circular "
                               "statistics, an interval running counterclockwise from its "
                               "first end to its second" if self.noise else
                               "noise-free: one estimate per family, no interval"),
                "units": dict(UNITS),
                "families": {name: self.family_record(name) for name in self.families}}


def _statistics(x, angle: bool):
    """(median, [2.5 %, 97.5 %] quantiles) of the finite values of x (None where there are
    none); an angle's by circular statistics about its circular mean."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return None, None
    if not angle:
        lo, hi = np.quantile(x, INTERVAL)
        return float(np.median(x)), [float(lo), float(hi)]
    mu = float(np.angle(np.mean(np.exp(1j * x))))
    dev = np.mod(x - mu + np.pi, 2 * np.pi) - np.pi
    centre, lo, hi = (float(np.mod(mu + v, 2 * np.pi))
                      for v in (np.median(dev), *np.quantile(dev, INTERVAL)))
    return centre, [lo, hi]


def estimate_pattern(flow: FlowSet, pattern: Pattern, design: SensorDesign | None = None,
                     time: float | None = None, *, realizations: int | None = None,
                     orientation: float = 0.0, rotation: bool = False, seed: int = 0,
                     modes: int = 6) -> SinglePatternResult:
    """Both families' estimates of ``pattern`` read by ``design`` (default the reference:
    n = 30, coverage 0.5, g = 8) at orientation ``orientation`` (psi, rad).

    ``time`` (s): the averaging time, with ``realizations`` (None: ``DEFAULT_REALIZATIONS``)
    noisy readings of both windows from ``np.random.default_rng(seed)``; ``time`` None: one
    noise-free reading (``realizations`` and ``rotation`` are then refused). ``rotation``:
    the robot turns at the pattern's omega during the average (adds the rotation-aware
    family). Every variant is fitted on ``flow``'s training split at the stored speeds
    (cached on it), through :data:`~noisekit.study.variants.VARIANT_TYPES`."""
    if not isinstance(flow, FlowSet):
        raise ValueError(f"flow must be a FlowSet (load_flow()); got {type(flow).__name__}")
    if not isinstance(pattern, Pattern):
        raise ValueError(f"pattern must be a Pattern (read_pattern()); got "
                         f"{type(pattern).__name__}")
    design = SensorDesign.reference() if design is None else design
    if not isinstance(design, SensorDesign):
        raise ValueError(f"design must be a SensorDesign; got {type(design).__name__}")
    rotation = require_bool("rotation", rotation)
    seed = require_seed("seed", seed)
    modes = require_count("modes", modes, 1)
    if 2 * modes + 1 > design.count:
        raise ValueError(f"modes must satisfy 2 M + 1 <= n = {design.count}; got M = {modes}")
    orientation = _finite("orientation", orientation)
    noise = time is not None
    if noise:
        time = require_physical("time", time)
        realizations = require_count("realizations", DEFAULT_REALIZATIONS
                                     if realizations is None else realizations, 1)
    else:
        if rotation:
            raise ValueError("rotation models the turn during an average: give a time too")
        if realizations is not None:
            raise ValueError("realizations are noise draws: give a time too, or leave them "
                             "out (noise-free: one estimate)")
        time, realizations = NOISE_FREE_TIME, 1
    array = SensorArray(design, time, rotation=rotation, noise=noise)

    d = pattern.modes()[None]  # (1, 2, K + 1)
    psi = np.array([orientation])
    omega = np.array([pattern.omega])
    f0, f1 = array.readings(d, psi, omega, realizations, np.random.default_rng(seed))
    draws = Draws(array, f0, f1, d, psi, omega, realizations, seed, 1.0)
    truth_columns = (None if pattern.truth is None else
                     _truth_columns(pattern, array, orientation, realizations))
    families = {}
    for name in FAMILIES:
        variant = VARIANT_TYPES[name]
        if not variant.applies(array):
            continue
        with np.errstate(divide="ignore"):  # a robot not turning: speed ratio |v / omega r|
            e, flagged = variant.estimate(variant.fit(flow, array, modes, 1.0), draws)
        columns = {k: np.asarray(v) for k, v in e.items()}
        columns["flagged"] = np.asarray(flagged, dtype=bool)
        if truth_columns is not None:
            columns = errors({**truth_columns, **columns})
        families[name] = columns
    return SinglePatternResult(pattern, array, noise, orientation, realizations, seed,
                               families, _notes(flow, pattern))


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                         np.integer)) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number (rad); got {value!r}")
    return float(value)


def _truth_columns(pattern: Pattern, array: SensorArray, psi: float,
                   realizations: int) -> dict:
    """The Monte Carlo's truth columns (:func:`~noisekit.estimation.evaluation.truth`),
    repeated per realization: directions scored at the end of the first window
    (psi + omega t when the robot turns during the average)."""
    t = pattern.truth
    scored = psi + (t["omega"] * array.time if array.rotation else 0.0)
    geometry = _derived_geometry(t)
    sample = pd.DataFrame({"sample_id": [0], "psi": [scored], "y_c": [t["y_c"]],
                           "vx": [t["vx"]], "vy": [t["vy"]], "omega": [t["omega"]],
                           "relative_position": [geometry["relative_position"]],
                           "d": [t["d"]], "distance_to_wall": [geometry["distance_to_wall"]]})
    rows = truth(sample)
    return {c: np.repeat(rows[c].to_numpy(), realizations) for c in rows.columns}


def _notes(flow: FlowSet, pattern: Pattern) -> tuple:
    """Where the pattern's geometry lies outside the stored training set's ranges of d, rp,
    |u| and the robot-wall gap (the estimators then extrapolate)."""
    if pattern.truth is None:
        return ()
    train = flow.split("train")
    t = {**pattern.truth, **_derived_geometry(pattern.truth)}
    notes = []
    for key, label, unit in (("d", "d", " um"), ("relative_position", "rp", ""),
                             ("u", "|u|", " um/s")):
        if key not in t:
            continue
        values, value = train[key].to_numpy(), t[key]
        if key == "u":
            value, values = abs(value), np.abs(values)
        lo, hi = float(values.min()), float(values.max())
        if not lo <= value <= hi:
            notes.append(f"{label} = {value:.4g}{unit} is outside the training set's range "
                         f"[{lo:.4g}, {hi:.4g}]{unit}: the estimators extrapolate")
    gap = t["distance_to_wall"] - ROBOT_RADIUS_UM
    smallest = float((train["distance_to_wall"] - ROBOT_RADIUS_UM).min())
    if gap < smallest:
        notes.append(f"the robot-wall gap d/2 - |y_c| - r = {gap:.4g} um is below the training "
                     f"set's smallest, {smallest:.4g} um: the estimators extrapolate")
    return tuple(notes)
