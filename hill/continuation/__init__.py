"""Stability boundaries by continuation of the bordered Hill operator (``algorithm="critical"``).

:mod:`.operator` holds the truncated Hill operator ``T(lam)`` in polynomial
form and its bordered solve, whose scalar vanishes exactly where a Floquet
multiplier sits on the unit circle; :mod:`.curve` follows that zero set by
predictor-corrector continuation; :mod:`.probe` keeps the full analyses that
certify the points; :mod:`.tracer` is the driver (scan, seeds, certification,
cut at corners); :mod:`.results` the result types shared by every tracer.
"""

from .results import Boundary, BoundaryList, crossings_parity_mask
from .tracer import TraceSettings, trace_boundaries

__all__ = ["Boundary", "BoundaryList", "TraceSettings", "crossings_parity_mask", "trace_boundaries"]
