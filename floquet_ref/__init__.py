"""floquet_ref: time-domain reference Floquet analysis (monodromy matrix).

An independent cross-check of the Hill's-method solver in :mod:`hill`: the
monodromy matrix of a :class:`hill.PeriodicSystem` is integrated over one
period and its eigenvalues give the Floquet multipliers.

* :func:`monodromy` -- ``Phi(t0 + T, t0)`` by DOP853 or Gauss-Legendre;
* :func:`analyze` -- a :class:`hill.FloquetResult` with an error estimate.

Modules: :mod:`~floquet_ref.state_matrix` (fast ``A(t)``),
:mod:`~floquet_ref.integrators` (the integrators and their name table),
:mod:`~floquet_ref.monodromy` (the front end).
"""

from .integrators import INTEGRATORS
from .monodromy import analyze, monodromy

__all__ = ["monodromy", "analyze", "INTEGRATORS"]
