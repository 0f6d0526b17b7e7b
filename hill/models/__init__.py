"""Models of physical systems built on :class:`hill.PeriodicSystem`.

:class:`Driveline` is the segmented triple-U-joint driveline of DeSmidt et
al. (Eq. 18 of the paper in ``docs/model.md``); :mod:`hill.models.nominal`
holds its time-invariant (nominal) analysis with python-control.
"""

from .driveline import FORCE_NAMES, MATRIX_NAMES, N_DOF, Driveline, ValidityWarning

__all__ = ["Driveline", "ValidityWarning", "MATRIX_NAMES", "FORCE_NAMES", "N_DOF"]
