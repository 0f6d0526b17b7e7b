"""Stability boundaries of two-parameter families, traced along the critical Floquet exponent.

:func:`trace_boundaries` is the entry point and :class:`TraceSettings` what
a user may tune; :class:`Boundary` and :class:`BoundaryList` are the
results; :class:`Factory` is the protocol of the families it traces.  Inside: :mod:`.operator` holds the truncated Hill operator
``T(lam)`` (block-banded, factorised in band storage) and its bordered
solve, whose scalar vanishes exactly where a Floquet multiplier sits on the
unit circle; :mod:`.curve` follows that zero set by predictor-corrector
continuation; :mod:`.probe` keeps the full analyses that seed and certify
the points; :mod:`.tracer` is the driver (scan, seeds, hints,
certification, cut at corners); :mod:`.hints` the mean-system resonance
predictor for factories without hints of their own; :mod:`.results` the result types and the
point classifier.
"""

from .factory import Factory
from .results import Boundary, BoundaryList, crossings_parity_mask
from .tracer import TraceSettings, trace_boundaries

__all__ = ["Boundary", "BoundaryList", "Factory", "TraceSettings", "crossings_parity_mask", "trace_boundaries"]
