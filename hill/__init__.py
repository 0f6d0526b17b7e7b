"""hill: Hill's-method Floquet analysis of linear time-periodic systems.

The main entry points are :class:`PeriodicSystem` (the system) and
:func:`analyze` (its Floquet exponents by Hill's method).  The time-domain
cross-check lives in the separate package :mod:`floquet_ref`.
"""

from .result import STABILITY_TOL, ConvergenceWarning, FloquetResult, canonical_exponents, exponent_distance
from .system import PeriodicSystem
from .solver import analyze
from .batch import analyze_many
from . import models
from .models import Driveline, ValidityWarning
from . import examples, koopman, resonance
from .forced import ForcedResponse, ResonanceWarning, driveline_forced_response, forced_response
from .chart import StabilityChart, stability_chart
from .models import driveline_factory
from .trace import Boundary, BoundaryList, TraceSettings, trace_boundaries

__all__ = [
    "PeriodicSystem",
    "analyze",
    "analyze_many",
    "FloquetResult",
    "ConvergenceWarning",
    "canonical_exponents",
    "exponent_distance",
    "examples",
    "koopman",
    "STABILITY_TOL",
    "models",
    "resonance",
    "Driveline",
    "ValidityWarning",
    "forced_response",
    "driveline_forced_response",
    "ForcedResponse",
    "ResonanceWarning",
    "stability_chart",
    "StabilityChart",
    "driveline_factory",
    "trace_boundaries",
    "Boundary",
    "BoundaryList",
    "TraceSettings",
]
__version__ = "0.1.0"
