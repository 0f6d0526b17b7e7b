"""Validation of scalar inputs shared by the models and the solver."""

from __future__ import annotations

import math
import numbers


def real_number(value, name: str, *, positive: bool = False) -> float:
    """``value`` as a finite float, or a ValueError naming ``name``.

    Refuses bools, non-numbers, complex values with a nonzero imaginary
    part (a complex with an exactly zero one is taken as real), NaN and
    infinities, and with ``positive`` anything not above zero.
    """
    kind = "a positive" if positive else "a real"
    if isinstance(value, bool) or not isinstance(value, numbers.Number) and not _is_numpy_scalar(value):
        raise ValueError(f"{name} must be {kind} number, got {value!r}")
    if isinstance(value, numbers.Complex) and not isinstance(value, numbers.Real) or _is_complex(value):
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


def _is_numpy_scalar(value) -> bool:
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        return False
    return isinstance(value, np.generic) and np.issubdtype(np.asarray(value).dtype, np.number) or (
        isinstance(value, np.ndarray) and value.ndim == 0 and np.issubdtype(value.dtype, np.number)
    )


def _is_complex(value) -> bool:
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        return False
    return isinstance(value, (np.generic, np.ndarray)) and np.iscomplexobj(value)
