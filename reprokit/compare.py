"""Stored floats compared at a stated tolerance, not bit for bit.

Between numerical environments (:mod:`reprokit.environment`) a result agrees only to the
tolerance its arithmetic allows: a solver's to about 1e-12 of each quantity's scale, a Monte
Carlo table to a small fraction of its own resolution. :func:`table_differences` lists the
columns of two tables that differ beyond ``atol + rtol * scale`` (scale: the value's stored
magnitude, at least ``floor`` times the column's largest, so that a value near zero is
judged against the column's size, as its rounding is); :func:`assert_tables_close` raises with the
environments that made each table named. Columns of arrays (one array per row, such as a
stress pattern) are compared element by element with the scale of each row's array.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .environment import describe, numerical_environment, same_environment

__all__ = ["table_differences", "assert_tables_close", "TableMismatch"]


class TableMismatch(AssertionError):
    """Two tables differ beyond the stated tolerance (the message names both environments)."""


def _per_column(value, column: str) -> float:
    if isinstance(value, dict):
        return float(value.get(column, value.get("*", 0.0)))
    return float(value)


def _numeric(x: np.ndarray) -> bool:
    return x.dtype.kind in "fiu"


def table_differences(fresh: pd.DataFrame, stored: pd.DataFrame, rtol=1e-12, atol=0.0,
                      floor=1.0) -> list[dict]:
    """The columns of ``fresh`` that differ from ``stored`` beyond ``atol + rtol * scale``
    (``rtol``, ``atol``, ``floor``: numbers, or dicts by column name with "*" for the
    rest), the scale of a value being the larger of its stored magnitude and ``floor`` times
    the column's largest (``floor`` = 1: the column's scale for every value); each as
    {column, count, max_abs, max_scaled}, max_scaled the largest |difference| / scale.
    Other columns (strings, flags, integers) must be equal; NaN equals NaN. A difference in
    the shape or the column names is reported as the column "(shape)"."""
    if list(fresh.columns) != list(stored.columns) or len(fresh) != len(stored):
        return [{"column": "(shape)", "count": 1, "max_abs": float("nan"),
                 "max_scaled": float("nan")}]
    out = []
    for col in stored.columns:
        a, b = fresh[col].to_numpy(), stored[col].to_numpy()
        if b.dtype == object and len(b) and isinstance(b[0], (list, np.ndarray)):
            bad, worst_abs, worst = 0, 0.0, 0.0
            for x, y in zip(a, b, strict=True):
                x, y = np.asarray(x, float), np.asarray(y, float)
                if x.shape != y.shape:
                    bad += 1
                    worst_abs = worst = float("inf")
                    continue
                scale = np.max(np.abs(y), initial=0.0)
                d = np.abs(x - y)
                tol = _per_column(atol, col) + _per_column(rtol, col) * scale
                bad += int(np.sum(d > tol))
                worst_abs = max(worst_abs, float(np.max(d, initial=0.0)))
                worst = max(worst, float(np.max(d, initial=0.0) / scale) if scale else 0.0)
            if bad:
                out.append({"column": col, "count": bad, "max_abs": worst_abs,
                            "max_scaled": worst})
            continue
        if not (_numeric(a) and _numeric(b)) or a.dtype.kind in "iu" and b.dtype.kind in "iu":
            same = pd.Series(a).equals(pd.Series(b)) or bool(np.all(
                (a == b) | (pd.isna(a) & pd.isna(b))))
            if not same:
                out.append({"column": col, "count": int(np.sum(a != b)),
                            "max_abs": float("nan"), "max_scaled": float("nan")})
            continue
        a, b = a.astype(float), b.astype(float)
        nan = np.isnan(a) != np.isnan(b)
        both = np.isfinite(a) & np.isfinite(b)
        inf = ~both & ~np.isnan(a) & ~np.isnan(b) & (a != b)
        top = np.max(np.abs(b[np.isfinite(b)]), initial=0.0)
        a, b = np.where(both, a, 0.0), np.where(both, b, 0.0)
        scale = np.where(both, np.maximum(np.abs(b), _per_column(floor, col) * top), 0.0)
        d = np.abs(a - b)
        bad = (d > _per_column(atol, col) + _per_column(rtol, col) * scale) | nan | inf
        if bad.any():
            scaled = np.where(scale > 0, d / np.where(scale > 0, scale, 1.0),
                              np.where(d > 0, np.inf, 0.0))
            out.append({"column": col, "count": int(bad.sum()), "max_abs": float(d.max()),
                        "max_scaled": float(scaled.max())})
    return out


def assert_tables_close(fresh: pd.DataFrame, stored: pd.DataFrame, rtol=1e-12, atol=0.0, *,
                        floor=1.0, stored_environment=None,
                        what: str = "table") -> None:
    """Raise :class:`TableMismatch` unless ``fresh`` equals ``stored`` within the tolerance
    (:func:`table_differences`), naming the differing columns, the environment that made
    the stored table (``stored_environment``, its sidecar's fingerprint) and this one.
    Where the two environments are the same, the tables must be equal bit for bit."""
    here = numerical_environment()
    exact = same_environment(stored_environment, here)
    diffs = table_differences(fresh, stored, 0.0, 0.0) if exact else table_differences(
        fresh, stored, rtol, atol, floor)
    if not diffs:
        return
    lines = ", ".join(f"{d['column']} ({d['count']} values, up to {d['max_abs']:.3g}, "
                      f"{d['max_scaled']:.3g} of the scale)" for d in diffs)
    rule = ("bit for bit (the same environment)" if exact else
            f"beyond atol {atol} + rtol {rtol} of each value's scale (floor {floor} of "
            f"the column's)")
    raise TableMismatch(f"{what} differs from the stored one {rule}: {lines}. Stored: made "
                        f"in {describe(stored_environment)}; this run: {describe(here)}")
