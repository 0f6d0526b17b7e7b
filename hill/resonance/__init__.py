"""Parametric-resonance tables: Eq. 28 predictions checked by Hill's method.

Stages, one module each:

* :mod:`~hill.resonance.labels` - kinds, mode families, formula text;
* :mod:`~hill.resonance.predict` - candidate parameters from natural
  frequencies (:func:`predict` for the driveline,
  :func:`predict_from_frequencies` for any system);
* :mod:`~hill.resonance.verify` - each zone probed with :func:`hill.analyze`;
* :mod:`~hill.resonance.table` - :class:`ResonanceTable` and its output.

See ``docs/resonance.md``.
"""

from .labels import (
    BENDING,
    BENDING_BENDING,
    TORSION,
    TORSION_BENDING,
    TORSION_TORSION,
    Kind,
    Mode,
    families_label,
)
from .predict import predict, predict_from_frequencies
from .table import ResonanceRow, ResonanceTable, Verification
from .verify import verify

__all__ = [
    "predict",
    "predict_from_frequencies",
    "verify",
    "ResonanceTable",
    "ResonanceRow",
    "Verification",
    "Mode",
    "Kind",
    "families_label",
    "BENDING",
    "TORSION",
    "BENDING_BENDING",
    "TORSION_BENDING",
    "TORSION_TORSION",
]
