"""Periodic terms of rotor models, and their assembly into a :class:`hill.PeriodicSystem`.

A rotor turning at the speed ``Omega`` has coefficients that repeat with the
shaft: a term of the stiffness (or damping, or mass) is

    X(t) = X_0 + sum_k Xc_k cos(k Omega t) + Xs_k sin(k Omega t),

with ``k`` counted in multiples of the *speed* (``k = 2`` for an asymmetric
shaft seen from the fixed frame).  :class:`PeriodicTerm` holds one such term
as full ``n x n`` matrices in the model's coordinates; :func:`assemble` adds
terms to a constant ``M, C, K`` and builds the system with
``omega = g Omega``, ``g`` the greatest common divisor of the harmonics
present, so that a system with only ``2 Omega`` terms has one harmonic (and
the structured solver applies).

The derivations are in ``docs/rotors.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .._checks import real_number
from ..system import PeriodicSystem

__all__ = ["PeriodicTerm", "rotating_term", "periodic_support", "assemble"]

#: Coupling between rotating pairs and non-rotating coordinates below this
#: fraction of the largest entry of a rotating-frame matrix counts as zero;
#: above it the fixed-frame term would have odd harmonics of the speed, which
#: :func:`rotating_term` does not model.
COUPLING_TOL = 1e-12


@dataclass(frozen=True)
class PeriodicTerm:
    """One additive periodic term of a coefficient, in multiples of the shaft speed.

    Attributes
    ----------
    coefficient : {"M", "C", "K"}
        The coefficient the term adds to.
    mean : ndarray, shape (n, n)
        Constant part ``X_0``.
    harmonics : dict of int to (ndarray, ndarray)
        ``{k: (Xc_k, Xs_k)}``: cosine and sine parts of ``cos(k Omega t)``,
        ``sin(k Omega t)``, ``k >= 1`` a multiple of the speed.
    """

    coefficient: str
    mean: np.ndarray
    harmonics: Mapping[int, tuple] = field(default_factory=dict)

    def __post_init__(self):
        if self.coefficient not in ("M", "C", "K"):
            raise ValueError(f"coefficient must be 'M', 'C' or 'K', got {self.coefficient!r}")
        mean = np.asarray(self.mean, dtype=float)
        if mean.ndim != 2 or mean.shape[0] != mean.shape[1] or not np.all(np.isfinite(mean)):
            raise ValueError(f"mean must be a finite square matrix, got shape {mean.shape}")
        for k, pair in self.harmonics.items():
            if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
                raise ValueError(f"harmonics keys must be positive integers (multiples of the speed), got {k!r}")
            if len(pair) != 2 or any(np.shape(x) != mean.shape for x in pair):
                raise ValueError(f"harmonic {k} must be a pair of {mean.shape} matrices")
            if not all(np.all(np.isfinite(x)) for x in pair):
                raise ValueError(f"harmonic {k} has non-finite entries")

    @property
    def n(self) -> int:
        """Size of the matrices."""
        return np.shape(self.mean)[0]


def _rotation(n: int, pairs, angle: float) -> np.ndarray:
    R = np.eye(n)
    c, s = math.cos(angle), math.sin(angle)
    for i, j in pairs:
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _check_pairs(pairs, n: int) -> list[tuple[int, int]]:
    out = []
    for p in pairs:
        if len(p) != 2:
            raise ValueError(f"each pair must be two coordinate indices, got {p!r}")
        out.append((int(p[0]), int(p[1])))
    flat = [i for p in out for i in p]
    if len(set(flat)) != len(flat) or any(not 0 <= i < n for i in flat):
        raise ValueError(f"pairs must be distinct coordinate indices in 0..{n - 1}")
    return out


def rotating_term(X_rot, pairs: Sequence[tuple[int, int]], coefficient: str = "K") -> PeriodicTerm:
    """Fixed-frame term of a matrix given in the frame that turns with the shaft.

    With ``R(theta)`` the rotation by ``theta`` of every pair ``(i, j)`` of
    transverse coordinates (``(x, y)`` and the tilts ``(alpha, beta)`` of
    each node), a matrix ``X_r`` of the rotating frame acts in the fixed
    frame as ``R(Omega t) X_r R(Omega t)^T``.  Its entries are products of
    ``cos`` and ``sin`` of ``Omega t``, so it holds the harmonics 0 and
    ``2 Omega`` only, and three samples give them exactly:
    ``X_0 = (X(0) + X(pi/2)) / 2``, ``Xc_2 = (X(0) - X(pi/2)) / 2``,
    ``Xs_2 = X(pi/4) - X_0``.

    Parameters
    ----------
    X_rot : array_like, shape (n, n)
        The matrix in the rotating frame, which coincides with the fixed
        frame at ``t = 0``.
    pairs : sequence of (int, int)
        Coordinates that turn with the shaft, as (first, second) index
        pairs, the second 90 degrees ahead of the first in the direction of
        rotation.  Coordinates in no pair (axial, torsion) do not turn and
        must not be coupled to those that do.
    coefficient : {"M", "C", "K"}, optional
        Which coefficient the term adds to (default ``"K"``).

    Returns
    -------
    PeriodicTerm
        With the mean and the harmonic ``k = 2``.

    Raises
    ------
    ValueError
        If ``X_rot`` is not a finite square matrix, the pairs are not
        distinct valid indices, or turning and non-turning coordinates are
        coupled.
    """
    X = np.asarray(X_rot, dtype=float)
    if X.ndim != 2 or X.shape[0] != X.shape[1] or not np.all(np.isfinite(X)):
        raise ValueError(f"X_rot must be a finite square matrix, got shape {X.shape}")
    n = X.shape[0]
    pairs = _check_pairs(pairs, n)
    turning = np.zeros(n, dtype=bool)
    turning[[i for p in pairs for i in p]] = True
    scale = max(np.abs(X).max(), np.finfo(float).tiny)
    if np.abs(X[np.ix_(turning, ~turning)]).max(initial=0) > COUPLING_TOL * scale or \
            np.abs(X[np.ix_(~turning, turning)]).max(initial=0) > COUPLING_TOL * scale:
        raise ValueError("X_rot couples coordinates that turn with the shaft to coordinates that do not")
    at = {a: _rotation(n, pairs, a) @ X @ _rotation(n, pairs, a).T for a in (0.0, 0.25 * np.pi, 0.5 * np.pi)}
    mean = 0.5 * (at[0.0] + at[0.5 * np.pi])
    cos2 = 0.5 * (at[0.0] - at[0.5 * np.pi])
    sin2 = at[0.25 * np.pi] - mean
    return PeriodicTerm(coefficient, mean, {2: (cos2, sin2)})


def periodic_support(n: int, dofs: Sequence[int], amplitude, harmonic: int, phase: float = 0.0,
                     coefficient: str = "K") -> PeriodicTerm:
    """A support stiffness (or damping) that varies as ``cos(k Omega t + phase)``.

    Models a bearing or pedestal whose stiffness is modulated once or
    several times a revolution (rolling elements passing, an oval bore
    turning with the shaft, a pulsating support).  The term is
    ``A cos(k Omega t + phase)`` on the coordinates ``dofs``, where ``A`` is
    the given amplitude matrix; it has no mean (add the mean stiffness to the
    constant model).

    Parameters
    ----------
    n : int
        Size of the model.
    dofs : sequence of int
        Coordinates the support acts on.
    amplitude : float or array_like, shape (len(dofs), len(dofs))
        Amplitude of the modulation: a number for the same amplitude on each
        coordinate of ``dofs`` (a diagonal matrix), or a matrix.
    harmonic : int
        ``k``: cycles of the modulation per revolution (>= 1).
    phase : float, optional
        Phase angle, radians (default 0).
    coefficient : {"K", "C"}, optional
        Stiffness (default) or damping.

    Returns
    -------
    PeriodicTerm

    Raises
    ------
    ValueError
        On an invalid size, index, amplitude, harmonic or coefficient.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if isinstance(harmonic, bool) or not isinstance(harmonic, (int, np.integer)) or harmonic < 1:
        raise ValueError(f"harmonic must be a positive integer, got {harmonic!r}")
    if coefficient not in ("K", "C"):
        raise ValueError(f"coefficient must be 'K' or 'C', got {coefficient!r}")
    dofs = [int(d) for d in dofs]
    if not dofs or len(set(dofs)) != len(dofs) or any(not 0 <= d < n for d in dofs):
        raise ValueError(f"dofs must be distinct indices in 0..{n - 1}, got {dofs!r}")
    phase = real_number(phase, "phase")
    A = np.asarray(amplitude, dtype=float)
    if A.ndim == 0:
        A = float(A) * np.eye(len(dofs))
    if A.shape != (len(dofs), len(dofs)) or not np.all(np.isfinite(A)):
        raise ValueError(f"amplitude must be a number or a finite {len(dofs)}x{len(dofs)} matrix, got shape {A.shape}")
    full = np.zeros((n, n))
    full[np.ix_(dofs, dofs)] = A
    # A cos(k W t + p) = A cos p cos(k W t) - A sin p sin(k W t)
    return PeriodicTerm(coefficient, np.zeros((n, n)), {int(harmonic): (math.cos(phase) * full, -math.sin(phase) * full)})


def assemble(speed: float, M, C, K, terms: Sequence[PeriodicTerm] = ()) -> PeriodicSystem:
    """The periodic system ``M(t) q'' + C(t) q' + K(t) q = 0`` of a rotor at one speed.

    Parameters
    ----------
    speed : float
        Shaft speed ``Omega``, rad/s (> 0).
    M, C, K : array_like, shape (n, n)
        Constant mass, damping (gyroscopic ``Omega G`` included) and
        stiffness matrices.
    terms : sequence of PeriodicTerm, optional
        Periodic terms, harmonics in multiples of ``speed``.

    Returns
    -------
    PeriodicSystem
        With ``omega = g * speed``, ``g`` the greatest common divisor of the
        harmonics present (``omega = speed`` without any).

    Raises
    ------
    ValueError
        If ``speed`` is not positive, a matrix is not ``n x n``, or a term is
        not a :class:`PeriodicTerm` of size ``n``.
    """
    speed = real_number(speed, "speed", positive=True)
    mats = {}
    for name, X in (("M", M), ("C", C), ("K", K)):
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] != X.shape[1]:
            raise ValueError(f"{name} must be a square matrix, got shape {X.shape}")
        mats[name] = X
    n = mats["M"].shape[0]
    if any(X.shape != (n, n) for X in mats.values()):
        raise ValueError(f"M, C and K must have one size; got {[X.shape for X in mats.values()]}")
    series = {name: {0: X.copy()} for name, X in mats.items()}
    for term in terms:
        if not isinstance(term, PeriodicTerm):
            raise ValueError(f"terms must be PeriodicTerm objects, got {type(term).__name__}")
        if term.n != n:
            raise ValueError(f"a {term.coefficient} term is {term.n}x{term.n} but the model is {n}x{n}")
        s = series[term.coefficient]
        s[0] = s[0] + np.asarray(term.mean, dtype=float)
        for k, (xc, xs) in term.harmonics.items():
            old = s.get(int(k), (np.zeros((n, n)), np.zeros((n, n))))
            s[int(k)] = (old[0] + np.asarray(xc, float), old[1] + np.asarray(xs, float))
    keys = [k for s in series.values() for k, v in s.items() if k and (np.any(v[0]) or np.any(v[1]))]
    g = math.gcd(*keys) if keys else 1
    fourier = {name: {0: s[0], **{k // g: v for k, v in s.items() if k and (np.any(v[0]) or np.any(v[1]))}}
               for name, s in series.items()}
    return PeriodicSystem.from_fourier(g * speed, M=fourier["M"], C=fourier["C"], K=fourier["K"])
