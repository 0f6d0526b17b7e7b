"""What charts and the tracer ask of a two-parameter family: the factory protocol."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from ..system import PeriodicSystem

__all__ = ["Factory"]


@runtime_checkable
class Factory(Protocol):
    """A two-parameter family of periodic systems, as charts and the tracer use it.

    Only the call is required.  It must be picklable to run on a process
    pool (a module-level function, or a small frozen dataclass with
    ``__call__``; not a lambda).  The optional members are looked up with
    ``getattr`` and used when present:

    * ``axes`` -- ``(x_name, y_name)``, the default axis names;
    * ``fixed`` -- a mapping of every parameter held fixed, recorded with
      charts;
    * ``label(boundary) -> str`` -- the zone name of a traced
      :class:`~hill.trace.Boundary`;
    * ``hints(x_range, y_range) -> list of (x, y)`` -- predicted zone points,
      sampled by the tracer for zones narrower than its scan.

    The shipped factories (:mod:`hill.models`) all give ``axes`` and
    ``fixed``; the driveline's and ``TwoDofFactory`` give ``hints``, the
    driveline's ``label``.  Generic modules (:mod:`hill.chart`,
    :mod:`hill.trace`) import no model code.

    Parameters
    ----------
    *args, **kwargs
        None: a protocol is not instantiated; ``isinstance(f, Factory)``
        checks that ``f`` is callable.
    """

    def __call__(self, x: float, y: float) -> PeriodicSystem:
        """The system at the chart point ``(x, y)``."""
        ...
