"""Floquet results shared by the Hill solver and the time-domain reference."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

__all__ = [
    "FloquetResult",
    "ConvergenceWarning",
    "canonical_exponents",
    "exponent_distance",
    "STABILITY_TOL",
]

#: A system is called stable when its growth rate is at most
#: ``STABILITY_TOL * omega``.  Marginally stable (conservative) systems have a
#: growth rate that is zero up to rounding, about 1e-13 omega for the Hill
#: eigenproblem; 1e-9 omega leaves four decades above that and sits far below
#: any growth rate of engineering interest.
STABILITY_TOL = 1e-9

#: Exponents whose imaginary part is within this fraction of ``omega`` of the
#: lower strip edge ``-omega/2`` are put on the upper edge ``+omega/2``, so that
#: a real negative multiplier always has ``Im = +omega/2``.  It is
#: ``sqrt(machine epsilon)``, the accuracy of a defective (Jordan-block)
#: exponent, which is what the edge exponents of a real system are at a
#: transition curve.
EDGE_SNAP = 1.5e-8


class ConvergenceWarning(UserWarning):
    """A Floquet computation did not reach the requested tolerance."""


def canonical_exponents(exponents, omega: float) -> np.ndarray:
    """Fold exponents onto the strip ``-omega/2 < Im <= omega/2``.

    Parameters
    ----------
    exponents : array_like of complex
        Floquet exponents, defined modulo ``i omega``.
    omega : float
        Fundamental frequency.

    Returns
    -------
    ndarray of complex
        The representatives on the canonical branch.
    """
    lam = np.asarray(exponents, dtype=complex)
    im = lam.imag - omega * np.round(lam.imag / omega)
    im = np.where(im <= -0.5 * omega * (1 - EDGE_SNAP), im + omega, im)
    im = np.where(im > 0.5 * omega * (1 + EDGE_SNAP), im - omega, im)
    return lam.real + 1j * im


def exponent_distance(a, b, omega: float) -> float:
    """Largest distance between two sets of exponents, matched one to one.

    Imaginary differences are taken modulo ``omega`` (exponents are defined
    modulo ``i omega``); the matching minimises the total distance
    (``scipy.optimize.linear_sum_assignment``).

    Parameters
    ----------
    a, b : array_like of complex, shape (m,)
        The two sets.
    omega : float
        Fundamental frequency.

    Returns
    -------
    float
    """
    from scipy.optimize import linear_sum_assignment

    d = np.asarray(a, dtype=complex)[:, None] - np.asarray(b, dtype=complex)[None, :]
    im = d.imag - omega * np.round(d.imag / omega)
    cost = np.hypot(d.real, im)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def _frozen(a):
    if a is None:
        return None
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class FloquetResult:
    """Floquet exponents of a periodic system and how they were obtained.

    Attributes
    ----------
    exponents : ndarray of complex, shape (m,)
        One exponent per Floquet class (``m = 2n`` for a second-order system
        of ``n`` degrees of freedom, ``n`` for a first-order one), on the
        branch ``-omega/2 < Im <= omega/2``, sorted by decreasing real part.
    omega : float
        Fundamental frequency of the system's coefficients.
    method : str
        ``"hill"``, ``"monodromy-dop853"`` or ``"monodromy-gauss"``.
    harmonics : int or None
        Hill truncation (harmonics each side) used; None for the time domain.
    error_estimate : float
        Estimated absolute error of the exponents.
    converged : bool
        Whether ``error_estimate`` met the requested tolerance.
    tol : float
        The requested tolerance.
    harmonic_content : ndarray, shape (m, 2N+1, n_dof) or None
        For each exponent, the normalised energy ``|Q_{k,j}|^2`` of its
        eigenvector in harmonic ``k = -N..N`` and coordinate ``j`` (Hill
        only); sums to one per exponent.
    participation : ndarray, shape (m, n_dof) or None
        For each exponent, the share of each coordinate in its eigenvector
        (harmonic content summed over harmonics); sums to one per exponent.
    info : mapping
        Further settings and diagnostics (timings, steps, Liouville residual).
    """

    exponents: np.ndarray
    omega: float
    method: str
    harmonics: int | None
    error_estimate: float
    converged: bool
    tol: float
    harmonic_content: np.ndarray | None = None
    participation: np.ndarray | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "exponents", _frozen(self.exponents))
        object.__setattr__(self, "harmonic_content", _frozen(self.harmonic_content))
        object.__setattr__(self, "participation", _frozen(self.participation))
        object.__setattr__(self, "info", dict(self.info))

    @property
    def period(self) -> float:
        """Period ``2 pi / omega``."""
        return 2.0 * np.pi / self.omega

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers ``exp(exponents * T)``."""
        return np.exp(self.exponents * self.period)

    @property
    def growth_rate(self) -> float:
        """Largest real part of the exponents."""
        return float(np.max(self.exponents.real))

    @property
    def stable(self) -> bool:
        """``growth_rate <= STABILITY_TOL * omega`` (see :data:`STABILITY_TOL`)."""
        return self.growth_rate <= STABILITY_TOL * self.omega

    @property
    def dominant(self) -> int:
        """Index of the exponent with the largest real part."""
        return int(np.argmax(self.exponents.real))

    @property
    def crossing(self) -> str:
        """How the dominant multiplier sits: ``"+1"``, ``"-1"`` or ``"complex"``.

        Read from the dominant exponent's imaginary part: within 1e-6 omega
        of 0 is ``"+1"`` (real positive multiplier), of ``omega/2`` is
        ``"-1"``, otherwise a complex pair ``exp(+-i theta)``.
        """
        theta = self.theta
        if abs(theta) < 1e-6 * 2 * np.pi:
            return "+1"
        if abs(abs(theta) - np.pi) < 1e-6 * 2 * np.pi:
            return "-1"
        return "complex"

    @property
    def theta(self) -> float:
        """Angle of the dominant multiplier, ``Im(exponent) * T`` in (-pi, pi]."""
        return float(self.exponents[self.dominant].imag * self.period)

    def __repr__(self) -> str:
        return (
            f"FloquetResult(method={self.method!r}, growth_rate={self.growth_rate:.6g}, "
            f"stable={self.stable}, harmonics={self.harmonics}, "
            f"error_estimate={self.error_estimate:.2g}, converged={self.converged})"
        )
