"""Validation of scalar inputs shared by the models and the solver."""

from __future__ import annotations

import math
import numbers

import numpy as np


def real_number(value, name: str, *, positive: bool = False) -> float:
    """``value`` as a finite float, or a ValueError naming ``name``.

    Refuses bools, non-numbers, complex values with a nonzero imaginary
    part (a complex with an exactly zero one is taken as real), NaN and
    infinities, and with ``positive`` anything not above zero.
    """
    if type(value) is float and math.isfinite(value) and (value > 0.0 or not positive):
        return value  # the common case, checked in a fraction of the general path's time
    kind = "a positive" if positive else "a real"
    numeric = isinstance(value, numbers.Number) or (
        isinstance(value, (np.generic, np.ndarray)) and np.ndim(value) == 0 and np.issubdtype(np.asarray(value).dtype, np.number)
    )
    if isinstance(value, (bool, np.bool_)) or not numeric:
        raise ValueError(f"{name} must be {kind} number, got {value!r}")
    if np.iscomplexobj(value):
        if complex(value).imag != 0.0:
            raise ValueError(f"{name} must be real, got the complex {value!r}")
        value = complex(value).real
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be {kind} number, got {value!r}") from None
    if not math.isfinite(out) or (positive and out <= 0.0):
        raise ValueError(f"{name} must be {kind} finite number, got {value!r}")
    return out


def positive_float(value, name: str) -> float:
    """``float(value)``, or a ValueError naming ``name`` unless it is finite and above zero.

    Looser than :func:`real_number`: anything ``float`` takes (a numeric
    string included) is accepted, as ``tol`` always has been.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return x
