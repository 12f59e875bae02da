"""Checks at the public boundary: a clear ``ValueError`` naming the parameter and its range."""

import math


def require_positive(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ``ValueError``."""
    value = _as_float(name, value)
    if not value > 0.0:
        raise ValueError(f"{name} must be > 0 (allowed range (0, inf)); got {value!r}")
    return value


def require_in_range(
    name: str, value: float, low: float, high: float, *, low_open=True, high_open=False
) -> float:
    """Return ``value`` if it lies in the interval from ``low`` to ``high``, else raise."""
    value = _as_float(name, value)
    above = value > low if low_open else value >= low
    below = value < high if high_open else value <= high
    if not (above and below):
        lb = "(" if low_open else "["
        rb = ")" if high_open else "]"
        raise ValueError(f"{name} must lie in {lb}{low}, {high}{rb}; got {value!r}")
    return value


def require_count(name: str, value: int, minimum: int = 1) -> int:
    """Return ``value`` if it is an integer >= ``minimum``, else raise ``ValueError``."""
    try:
        integral = not isinstance(value, bool) and int(value) == value
    except (TypeError, ValueError, OverflowError):
        integral = False
    if not integral:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def _as_float(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return value


def require_stress_array(name: str, value, n_min: int = 1):
    """Return ``value`` as a float array of shape (..., 2, n), n >= ``n_min``, all finite.

    Axis -2 is the stress component s (0: normal, 1: tangential), axis -1 the sensor index j.
    """
    import numpy as np

    arr = np.asarray(value, dtype=float)
    if arr.ndim < 2 or arr.shape[-2] != 2:
        raise ValueError(
            f"{name} must have shape (..., 2, n) (normal and tangential component of n "
            f"sensors); got shape {arr.shape}"
        )
    if arr.shape[-1] < n_min:
        raise ValueError(f"{name} needs n >= {n_min} sensors; got n = {arr.shape[-1]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr
