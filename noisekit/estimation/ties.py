"""Decisions on near ties: an explicit tolerance and a fixed tie-break.

An estimator decides between candidates by comparing numbers: two lobes of an interpolated
pattern, the two signs of an extreme, the two sides of the robot, the starts of a fit. Where
the candidates are equal in exact arithmetic the comparison is decided by rounding, and so
by the BLAS kernel that formed the readings or the order of a sum,
not by the readings. Such ties are structural here: a window-averaged pattern keeps the
flow's mirror symmetry about the wall direction (the average over the turn is a symmetric
box filter), so when its extreme splits into two mirror lobes those lobes are equal.

The rule: candidates within ``TIE_RTOL`` times the scale of the compared numbers of the
best are tied, and the first of them in the candidates' stated order wins. The scale is
the size of the quantity the values are computed from (for a trigonometric polynomial
sum_k |b_k|, its largest possible value), so that the band covers the rounding of that
computation, a few eps of the scale, with a margin of 1e5, and is far below any
difference that the readings make: at the sweep's highest SNR the noise of a pattern's
value is 1e-5 of its scale or more.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TIE_RTOL", "beats", "first_best"]

#: Relative width of the tie band (see the module docstring).
TIE_RTOL = 1e-10


def beats(challenger, incumbent, scale):
    """True where ``challenger`` exceeds ``incumbent`` by more than ``TIE_RTOL * scale``:
    a tie keeps the incumbent (elementwise, broadcasting)."""
    return np.asarray(challenger) > np.asarray(incumbent) + TIE_RTOL * np.asarray(scale)


def first_best(values, scale=None, axis: int = -1) -> np.ndarray:
    """Index along ``axis`` of the first of ``values`` within ``TIE_RTOL * scale`` of their
    maximum (``scale``: broadcastable to the other axes; default the largest |value|)."""
    v = np.asarray(values)
    top = np.max(v, axis=axis, keepdims=True)
    if scale is None:
        scale = np.max(np.abs(v), axis=axis, keepdims=True)
    else:
        scale = np.expand_dims(np.asarray(scale), axis)
    return np.argmax(v >= top - TIE_RTOL * scale, axis=axis)
