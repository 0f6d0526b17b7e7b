"""Vocabulary of the resonance tables: kinds, mode families, formulas.

A *mode* here is one natural frequency of the time-invariant (nominal)
system together with the coordinates that carry it; modes of one physical
kind share a *family* (``"bending"``, ``"torsion"``).  A resonance row names
a pair of modes, and its ``families`` label is the pair of their families.
Kinds form a closed set (:class:`Kind`); families are open (any string), with
constants for the ones the driveline uses.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from fractions import Fraction

__all__ = [
    "Kind",
    "Mode",
    "BENDING",
    "TORSION",
    "BENDING_BENDING",
    "TORSION_BENDING",
    "TORSION_TORSION",
    "families_label",
    "combination_formula",
]


class Kind(str, enum.Enum):
    """What a row of a resonance table describes."""

    #: ``2 w_i / k``: one mode with itself (Mathieu-type tongue).
    PRINCIPAL = "principal"
    #: ``(w_i + w_j) / k``: sum-type combination of two modes.
    SUM = "sum"
    #: ``|w_i - w_j| / k``: difference-type combination of two modes.
    DIFFERENCE = "difference"
    #: Self-excited instability already present in the nominal system
    #: (internal-damping whirl); not a parametric zone.
    WHIRL = "whirl"
    #: An unstable interval found by verification that no predicted zone
    #: explains.
    UNPREDICTED = "unpredicted"

    def __str__(self) -> str:  # "sum", not "Kind.SUM", in tables
        return self.value


#: Family of bending modes.
BENDING = "bending"
#: Family of torsion modes.
TORSION = "torsion"

#: Pair labels of the driveline (what :func:`families_label` returns).
BENDING_BENDING = "bending-bending"
TORSION_BENDING = "torsion-bending"
TORSION_TORSION = "torsion-torsion"


def families_label(a: str, b: str) -> str:
    """Label of a pair of mode families, order-independent.

    The two names are joined by ``-`` in reverse alphabetical order, which
    gives the paper's ``"torsion-bending"`` (not ``"bending-torsion"``).

    Parameters
    ----------
    a, b : str
        Family names.

    Returns
    -------
    str
    """
    first, second = sorted((str(a), str(b)), reverse=True)
    return f"{first}-{second}"


@dataclass(frozen=True)
class Mode:
    """One natural frequency of the nominal system and the coordinates carrying it.

    Attributes
    ----------
    name : str
        Symbol used in formulas, e.g. ``"f1"`` or ``"f_phi"``.
    family : str
        Mode family, e.g. :data:`BENDING` or :data:`TORSION`.
    frequency : float
        Natural frequency (angular, in the units of the system's time), > 0.
    coordinates : tuple of int
        Indices of the generalised coordinates that carry this mode; used to
        sum an eigenvector's participation over the mode.  Empty if unknown.
    """

    name: str
    family: str
    frequency: float
    coordinates: tuple[int, ...] = ()

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"mode name must be a non-empty string, got {self.name!r}")
        if any(ch in self.name for ch in ";=,"):
            raise ValueError(f"mode name {self.name!r} may not contain ';', '=' or ','")
        if not isinstance(self.family, str) or not self.family:
            raise ValueError(f"mode family must be a non-empty string, got {self.family!r}")
        try:
            w = float(self.frequency)
        except (TypeError, ValueError):
            raise ValueError(f"mode {self.name}: frequency must be a number") from None
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"mode {self.name}: frequency must be positive and finite, got {w!r}")
        object.__setattr__(self, "frequency", w)
        coords = tuple(int(c) for c in self.coordinates)
        if any(c < 0 for c in coords) or len(set(coords)) != len(coords):
            raise ValueError(f"mode {self.name}: coordinates must be distinct non-negative integers")
        object.__setattr__(self, "coordinates", coords)


#: Largest denominator tried when writing a modulation factor as a fraction.
_MAX_DENOMINATOR = 12


def _as_fraction(x: float) -> Fraction | None:
    """``x`` as a small fraction (2.0 -> 2, 1.5 -> 3/2); None if it is not one."""
    frac = Fraction(x).limit_denominator(_MAX_DENOMINATOR)
    if abs(float(frac) - x) > 1e-12 * max(1.0, abs(x)):
        return None
    return frac


def _scaled(coef: Fraction, term: str, compound: bool) -> str:
    """``coef * term`` as text; ``compound`` terms get parentheses when scaled."""
    if coef == 1:
        return term
    t = f"({term})" if compound else term
    if coef.numerator == 1:
        return f"{t}/{coef.denominator}"
    if coef.denominator == 1:
        return f"{coef.numerator}*{t}"
    return f"{coef.numerator}*{t}/{coef.denominator}"


def combination_formula(kind: Kind, low: Mode, high: Mode, order: int, modulation) -> str:
    """The candidate parameter value of a combination as text.

    The candidate is ``W(p) = S / k`` with ``S = 2 w_i`` (principal),
    ``w_i + w_j`` (sum) or ``w_j - w_i`` (difference).  With a linear
    modulation ``W = a p`` the text gives ``p = S / (k a)``; with a callable
    modulation it gives ``W``.

    Parameters
    ----------
    kind : Kind
        ``PRINCIPAL``, ``SUM`` or ``DIFFERENCE``.
    low, high : Mode
        The two modes, lower frequency first (the same mode twice for
        ``PRINCIPAL``).
    order : int
        ``k`` of Eq. 28.
    modulation : float or callable
        ``a`` of ``W = a p``, or a callable ``W(p)``.

    Returns
    -------
    str
        E.g. ``"(f_phi+f1)/2"``, ``"f1"``, ``"(f2-f1)/4"`` for the driveline
        (``W = 2 f0``); ``"W=(w1+w2)/2"`` for a callable modulation.
    """
    if kind is Kind.PRINCIPAL:
        term, numerator, compound = low.name, 2, False
    elif kind is Kind.SUM:
        term, numerator, compound = f"{low.name}+{high.name}", 1, True
    elif kind is Kind.DIFFERENCE:
        term, numerator, compound = f"{high.name}-{low.name}", 1, True
    else:
        raise ValueError(f"no formula for kind {kind}")
    if callable(modulation):
        return "W=" + _scaled(Fraction(numerator, order), term, compound)
    a = _as_fraction(float(modulation))
    if a is None:
        t = f"({term})" if compound else term
        lead = "" if numerator == 1 else f"{numerator}*"
        return f"{lead}{t}/{order * float(modulation):.6g}"
    return _scaled(Fraction(numerator) / (order * a), term, compound)
