"""Markdown tables from pandas DataFrames without the optional ``tabulate`` dependency, and
the printing of numbers that measure rounding."""

from __future__ import annotations

import pandas as pd

#: Significant digits a value is rounded to before it is printed: two machines' values differ
#: in their last bits (1e-15 relative), and a value that lies on a printed digit's tie (such
#: as 0.99985 at 4 digits) would otherwise print differently on each.
SETTLE_DIGITS = 12


def settle(value: float) -> float:
    """``value`` rounded to ``SETTLE_DIGITS`` significant digits (what a page prints from)."""
    return float(f"{value:.{SETTLE_DIGITS}g}")


#: A relative error (or an error in Pa of a pattern of about 1 Pa) below this is rounding:
#: zero in exact arithmetic, its digits set by the BLAS kernel and the order of the sums.
#: Pages print it as "< 1e-10" so that they read the same on every machine.
ROUNDING = 1e-10


def rounding_or(value: float, fmt: str = ".3g", scale: float = 1.0, unit: str = "") -> str:
    """``value`` formatted with ``fmt``, or "< ROUNDING" (times ``scale``, e.g. 100 for a
    per cent) where 0 < |value| < ``ROUNDING``; ``unit`` is appended to either."""
    if 0.0 < abs(value) < ROUNDING:
        return f"< {ROUNDING * scale:g}{unit}"
    return f"{format(settle(value * scale), fmt)}{unit}"


def markdown_table(frame: pd.DataFrame, floatfmt: str = ".4g") -> str:
    """GitHub-flavoured Markdown table of ``frame`` (floats formatted with ``floatfmt``)."""

    def cell(value) -> str:
        return format(settle(value), floatfmt) if isinstance(value, float) else str(value)

    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---:" if pd.api.types.is_numeric_dtype(frame[c]) else "---"
                          for c in frame.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |"
            for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *body])
