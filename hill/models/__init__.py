"""Models of physical systems built on :class:`hill.PeriodicSystem`.

:class:`Driveline` is the segmented triple-U-joint driveline of DeSmidt et
al. (Eq. 18 of the paper in ``docs/model.md``); :mod:`hill.models.nominal`
holds its time-invariant (nominal) analysis with python-control.

:mod:`hill.models.factories` holds the picklable ``factory(x, y)`` callables
that charts and tracers evaluate: :func:`driveline_factory` /
:class:`DrivelineFactory` (with :data:`DRIVELINE_PARAMETERS`),
:class:`MathieuFactory` and :class:`TwoDofFactory`.
"""

from .driveline import FORCE_NAMES, MATRIX_NAMES, N_DOF, Driveline, ValidityWarning
from .factories import DRIVELINE_PARAMETERS, DrivelineFactory, MathieuFactory, TwoDofFactory, driveline_factory

__all__ = ["Driveline", "ValidityWarning", "MATRIX_NAMES", "FORCE_NAMES", "N_DOF", "DrivelineFactory",
           "driveline_factory", "MathieuFactory", "TwoDofFactory", "DRIVELINE_PARAMETERS"]
