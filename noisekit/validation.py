"""Checks at the public boundary: a clear ``ValueError`` naming the parameter and its range.

Foundation module (imports nothing of noisekit). ``PHYSICAL_RANGES`` states the values that
the sensor model accepts (SI units): outside them a number is refused as non-physical or as
beyond what double precision represents faithfully in the formulas (e.g. a 1e-30 m sensor or
a 1e300 s average), never passed on to give NaN.
"""

import math

#: Accepted closed interval of each physical quantity, SI units.
PHYSICAL_RANGES = {
    "time": (1e-12, 1e6),  # s: averaging time, from 1 ps to about 12 days
    "temperature": (1e-3, 1e4),  # K
    "viscosity": (1e-6, 1e3),  # Pa s: from a dilute gas to a heavy syrup
    "size": (1e-10, 1e-2),  # m: sensor size s
    "robot_radius": (1e-9, 1e-2),  # m
    "density": (1.0, 1e5),  # kg/m^3
    "stiffness": (1e-12, 1e6),  # N/m
    "shape": (0.1, 1e3),  # drag shape factor g (F = g eta s v): 3 pi for a sphere, 8 a disk
    "stress": (-1e9, 1e9),  # Pa: applied stress p (signed)
    "interval": (1e-12, 1e6),  # s: between window starts
    "speed_scale": (1e-6, 1e3),  # multiple of the stored flow speeds (stresses scale with it)
}


def require_physical(name: str, value: float, quantity: str | None = None) -> float:
    """Return ``value`` as a float if it lies in ``PHYSICAL_RANGES[quantity or name]``."""
    low, high = PHYSICAL_RANGES[quantity or name]
    value = _as_float(name, value)
    if not low <= value <= high:
        raise ValueError(f"{name} must lie in [{low:g}, {high:g}] (physical range); "
                         f"got {value!r}")
    return value


def _is_bool(value) -> bool:
    """True for a Python or numpy bool (numpy.bool_ is named "bool" since numpy 2)."""
    kind = type(value)
    return isinstance(value, bool) or (kind.__module__ == "numpy"
                                       and kind.__name__ in ("bool_", "bool"))


def require_bool(name: str, value) -> bool:
    """Return ``value`` if it is a bool (numpy bools too); strings and numbers are refused."""
    if _is_bool(value):
        return bool(value)
    raise ValueError(f"{name} must be True or False; got {value!r}")


def require_seed(name: str, value) -> int:
    """Return ``value`` if it is an integer seed in [0, 2**63)."""
    value = require_count(name, value, 0)
    if value >= 2**63:
        raise ValueError(f"{name} must be an integer in [0, 2**63); got {value!r}")
    return value


def require_random_state(name: str, value, generator: bool = True):
    """Return ``value`` if it is None, an integer seed in [0, 2**63), a numpy SeedSequence or
    (``generator``) a numpy Generator; booleans, fractions and strings are refused."""
    import numpy as np

    kinds = (np.random.SeedSequence, np.random.Generator) if generator else \
        (np.random.SeedSequence,)
    if value is None or isinstance(value, kinds):
        return value
    return require_seed(name, value)


def require_positive(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ``ValueError``."""
    value = _as_float(name, value)
    if not value > 0.0:
        raise ValueError(f"{name} must be > 0 (allowed range (0, inf)); got {value!r}")
    return value


def require_axis_pair(name: str, value, what: str):
    """``value`` as a float array (2,) of positive finite numbers, one per sensor axis
    (normal, tangential), else ``ValueError`` saying ``name`` must be two positive numbers
    ``what`` (e.g. "(normal, tangential), Pa")."""
    import numpy as np

    try:
        pair = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        pair = np.full(0, np.nan)
    if pair.shape != (2,) or not np.all(np.isfinite(pair)) or np.any(pair <= 0):
        raise ValueError(f"{name} must be two positive numbers {what}; got {value!r}")
    return pair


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
        integral = (not isinstance(value, (str, bytes)) and not _is_bool(value)
                    and int(value) == value)
    except (TypeError, ValueError, OverflowError):
        integral = False
    if not integral:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def _as_float(name: str, value: float) -> float:
    if isinstance(value, (str, bytes)) or _is_bool(value) or value is None:
        raise ValueError(f"{name} must be a real number; got {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return value


def require_real_array(name: str, value):
    """Return ``value`` as a float array if it holds real numbers (integers or floats);
    strings, booleans, complex numbers, ragged lists and other objects are refused."""
    return require_numeric_array(name, value, complex_ok=False).astype(float, copy=False)


def require_numeric_array(name: str, value, complex_ok: bool = True):
    """Return ``value`` as an array if it holds numbers (integers, floats and, with
    ``complex_ok``, complex numbers); strings, booleans, ragged lists and other objects are
    refused, naming ``name``."""
    import numpy as np

    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # a ragged nesting
        arr = None
    if arr is None or arr.dtype.kind not in ("iufc" if complex_ok else "iuf"):
        what = "a ragged sequence" if arr is None else f"{type(value).__name__} of {arr.dtype}"
        kind = "numbers" if complex_ok else "real numbers"
        raise ValueError(f"{name} must be an array of {kind}; got {what}")
    return arr


def require_stress_array(name: str, value, n_min: int = 1):
    """Return ``value`` as a float array of shape (..., 2, n), n >= ``n_min``, all finite and
    within ``PHYSICAL_RANGES["stress"]`` (Pa).

    Axis -2 is the stress component s (0: normal, 1: tangential), axis -1 the sensor index j.
    """
    import numpy as np

    arr = require_real_array(name, value)
    if arr.ndim < 2 or arr.shape[-2] != 2:
        raise ValueError(
            f"{name} must have shape (..., 2, n) (normal and tangential component of n "
            f"sensors); got shape {arr.shape}"
        )
    if arr.shape[-1] < n_min:
        raise ValueError(f"{name} needs n >= {n_min} sensors; got n = {arr.shape[-1]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    low, high = PHYSICAL_RANGES["stress"]
    if arr.size and not (low <= arr.min() and arr.max() <= high):
        raise ValueError(f"{name} must lie in [{low:g}, {high:g}] Pa (physical range); got "
                         f"values from {arr.min():g} to {arr.max():g}")
    return arr
