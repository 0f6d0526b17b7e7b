"""Nominal (time-invariant) analysis of the driveline, Eq. 18a, with python-control.

With no misalignment and no load torque the driveline is the linear
time-invariant system ``M eta'' + (G + Csd + Caux) eta' + (K + Krd) eta = 0``.
This module gives its state-space model, its modes (labelled by family and
whirl direction), the whirl speeds of Eq. 24 found by root finding, and
Campbell-diagram data.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from ..system import companion_matrix
from .driveline import BENDING_1, BENDING_2, N_DOF, TORSION, VW_PAIRS, Driveline, _check_f0

if TYPE_CHECKING:  # python-control takes 0.7 s to import: only the functions that use it do
    import control

__all__ = [
    "ModeFamily",
    "Whirl",
    "NominalModes",
    "Campbell",
    "WhirlSpeeds",
    "nominal_ss",
    "nominal_state_matrix",
    "nominal_modes",
    "whirl_speeds",
    "campbell",
]

#: Lowest speed of the whirl-speed search (the system is stable at rest).
F0_SEARCH_MIN = 1e-3

#: Number of points of the uniform bracketing scan per unit of f0 up to
#: ``F0_SCAN_UNIFORM_TO * f2``; beyond, the scan is geometric.
SCAN_POINTS_PER_UNIT = 20

#: The uniform scan covers ``[F0_SEARCH_MIN, F0_SCAN_UNIFORM_TO * f2]``.
F0_SCAN_UNIFORM_TO = 1.5

#: Highest speed searched for a whirl speed; beyond it the speed is reported as inf.
F0_SEARCH_MAX = 1e4

#: Points of the geometric part of the scan.
SCAN_POINTS_GEOMETRIC = 80

#: Absolute tolerance of the whirl-speed root (brentq ``xtol``).
WHIRL_XTOL = 1e-12

#: A whirl rotation sense ``|sum Im(v conj(w))|`` below this fraction of the
#: bending amplitude squared is called no whirl (planar or torsional motion).
WHIRL_SENSE_TOL = 1e-6


class ModeFamily(str, enum.Enum):
    """Which modal coordinates dominate a nominal mode."""

    BENDING_1 = "bending-1"
    BENDING_2 = "bending-2"
    TORSION = "torsion"


class Whirl(str, enum.Enum):
    """Whirl direction of a mode relative to the shaft spin."""

    FORWARD = "forward"
    BACKWARD = "backward"
    NONE = "none"


_FAMILY_COORDS = {
    ModeFamily.BENDING_1: list(BENDING_1),
    ModeFamily.BENDING_2: list(BENDING_2),
    ModeFamily.TORSION: [TORSION],
}


def nominal_state_matrix(driveline: Driveline, f0: float) -> np.ndarray:
    """State matrix of Eq. 18a for ``x = [eta, eta']``.

    Parameters
    ----------
    driveline : Driveline
    f0 : float
        ND shaft speed (> 0).

    Returns
    -------
    ndarray, shape (18, 18)

    Raises
    ------
    ValueError
        If ``f0`` is not a positive finite number.
    """
    return companion_matrix(*driveline.nominal_matrices(f0))


def nominal_ss(driveline: Driveline, f0: float) -> control.StateSpace:
    """Eq. 18a as a state-space model.

    State ``x = [eta, eta']`` (18), input the generalised modal forces (9)
    entering as ``M eta'' + ... = u``, output ``eta`` (9).

    Parameters
    ----------
    driveline : Driveline
    f0 : float
        ND shaft speed (> 0).

    Returns
    -------
    control.StateSpace

    Raises
    ------
    ValueError
        If ``f0`` is not a positive finite number.
    """
    f0 = _check_f0(f0)
    M, _, _ = driveline.nominal_matrices(f0)
    n = N_DOF
    A = nominal_state_matrix(driveline, f0)
    B = np.vstack([np.zeros((n, n)), np.linalg.inv(M)])
    Cout = np.hstack([np.eye(n), np.zeros((n, n))])
    D = np.zeros((n, n))
    import control

    return control.ss(A, B, Cout, D)


def _family(vec: np.ndarray) -> ModeFamily:
    """Family of a mode from the share of |eta|^2 in each coordinate group."""
    eta = vec[:N_DOF]
    shares = {fam: float(np.sum(np.abs(eta[idx]) ** 2)) for fam, idx in _FAMILY_COORDS.items()}
    return max(shares, key=shares.get)


def _whirl(vec: np.ndarray, eigenvalue: complex) -> Whirl:
    """Whirl sense from the rotation of (v, w) in each segment.

    For ``v = Re(a e^{i w t})``, ``w = Re(b e^{i w t})`` the mean of
    ``v w' - w v'`` is ``w Im(a conj(b))``: positive when the deflection
    rotates from m2 towards m3, the sense of the shaft spin (the sense that
    the gyroscopic matrix G stiffens and the internal damping destabilises).
    """
    eta = vec[:N_DOF]
    sense = sum(float(np.imag(eta[i] * np.conj(eta[j]))) for i, j in VW_PAIRS)
    scale = sum(float(np.abs(eta[i]) ** 2 + np.abs(eta[j]) ** 2) for i, j in VW_PAIRS)
    sense *= eigenvalue.imag
    if scale == 0.0 or abs(sense) <= WHIRL_SENSE_TOL * scale * abs(eigenvalue):
        return Whirl.NONE
    return Whirl.FORWARD if sense > 0 else Whirl.BACKWARD


@dataclass(frozen=True, eq=False)
class NominalModes:
    """Modes of the nominal system at one speed, one per conjugate pair.

    Attributes
    ----------
    f0 : float
        Shaft speed.
    poles : ndarray of complex, shape (m,)
        Eigenvalues with ``Im >= 0`` (real poles included once each),
        sorted by natural frequency.
    wn : ndarray, shape (m,)
        Natural frequencies ``|pole|`` (from ``control.damp``).
    zeta : ndarray, shape (m,)
        Damping ratios ``-Re(pole) / |pole|`` (from ``control.damp``).
    family : tuple of ModeFamily
    whirl : tuple of Whirl
    """

    f0: float
    poles: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray
    family: tuple
    whirl: tuple

    @property
    def frequency(self) -> np.ndarray:
        """Damped frequencies ``Im(pole)``."""
        return self.poles.imag

    @property
    def growth_rate(self) -> float:
        """Largest real part of the poles."""
        return float(np.max(self.poles.real))

    def family_growth_rate(self, family: ModeFamily) -> float:
        """Largest real part among the poles of one family.

        Parameters
        ----------
        family : ModeFamily

        Returns
        -------
        float
        """
        mask = np.array([f == family for f in self.family])
        return float(np.max(self.poles.real[mask]))


def _eig_labelled(driveline: Driveline, f0: float):
    A = nominal_state_matrix(driveline, f0)
    lam, vecs = np.linalg.eig(A)
    keep = lam.imag >= 0
    lam, vecs = lam[keep], vecs[:, keep]
    fam = [_family(vecs[:, k]) for k in range(lam.size)]
    whirl = [_whirl(vecs[:, k], lam[k]) if fam[k] != ModeFamily.TORSION else Whirl.NONE
             for k in range(lam.size)]
    return lam, fam, whirl


def nominal_modes(driveline: Driveline, f0: float) -> NominalModes:
    """Natural frequencies, damping ratios and labels of the nominal modes.

    Frequencies and damping ratios come from ``control.damp`` of
    :func:`nominal_ss`; the labels from the eigenvectors of the state matrix.

    Parameters
    ----------
    driveline : Driveline
    f0 : float
        ND shaft speed (> 0).

    Returns
    -------
    NominalModes

    Raises
    ------
    ValueError
        If ``f0`` is not a positive finite number.
    """
    f0 = _check_f0(f0)
    import control

    wn_all, zeta_all, poles_all = control.damp(nominal_ss(driveline, f0), doprint=False)
    lam, fam, whirl = _eig_labelled(driveline, f0)
    # Attach control.damp's wn and zeta to our poles (same eigenvalues).
    wn = np.empty(lam.size)
    zeta = np.empty(lam.size)
    for k, pole in enumerate(lam):
        j = int(np.argmin(np.abs(poles_all - pole)))
        wn[k], zeta[k] = wn_all[j], zeta_all[j]
    order = np.argsort(wn, kind="stable")
    return NominalModes(
        f0=f0,
        poles=lam[order],
        wn=wn[order],
        zeta=zeta[order],
        family=tuple(fam[k] for k in order),
        whirl=tuple(whirl[k] for k in order),
    )


def _family_growth(driveline: Driveline, f0: float, family: ModeFamily) -> float:
    lam, fam, _ = _eig_labelled(driveline, f0)
    return float(max(l.real for l, f in zip(lam, fam) if f == family))


@dataclass(frozen=True)
class WhirlSpeeds:
    """Nominal whirl speeds (Eq. 24), found numerically.

    Attributes
    ----------
    f_w1 : float
        First speed at which a first-bending-family pole has positive real
        part (inf if none up to ``F0_SEARCH_MAX``).
    f_w2 : float
        Same for the second bending family.
    f_w : float
        ``min(f_w1, f_w2)``.
    """

    f_w1: float
    f_w2: float

    @property
    def f_w(self) -> float:
        """Overall whirl speed ``min(f_w1, f_w2)``."""
        return min(self.f_w1, self.f_w2)

    def __iter__(self):
        return iter((self.f_w1, self.f_w2, self.f_w))


def _scan_grid(driveline: Driveline, f0_max: float) -> np.ndarray:
    top = min(f0_max, F0_SCAN_UNIFORM_TO * driveline.f2)
    uniform = np.linspace(F0_SEARCH_MIN, top, max(2, int(SCAN_POINTS_PER_UNIT * top)))
    if f0_max <= top:
        return uniform
    return np.concatenate([uniform, np.geomspace(top, f0_max, SCAN_POINTS_GEOMETRIC)[1:]])


def _onset(driveline: Driveline, family: ModeFamily, f0_max: float) -> float:
    if driveline.xi_v == 0.0:
        return math.inf  # no internal damping: no whirl instability
    grid = _scan_grid(driveline, f0_max)
    prev_f, prev_g = grid[0], _family_growth(driveline, grid[0], family)
    if prev_g > 0:
        return float(prev_f)
    for f in grid[1:]:
        g = _family_growth(driveline, f, family)
        if g > 0:
            return float(brentq(lambda x: _family_growth(driveline, x, family),
                                prev_f, f, xtol=WHIRL_XTOL))
        prev_f, prev_g = f, g
    return math.inf


def whirl_speeds(driveline: Driveline, f0_max: float = F0_SEARCH_MAX) -> WhirlSpeeds:
    """Whirl speeds of the nominal system, by bracketing and ``brentq``.

    The i-th whirl speed is the first ``f0`` at which a pole of the i-th
    bending family gets a positive real part (Sec. 4.1).  Only the nominal
    matrices are used, so misalignment and torque are ignored.

    Parameters
    ----------
    driveline : Driveline
    f0_max : float, optional
        Highest speed searched.

    Returns
    -------
    WhirlSpeeds
        Unpacks as ``(f_w1, f_w2, f_w)``; a speed is inf if the family stays
        stable up to ``f0_max`` (always so when ``xi_v = 0``).

    Raises
    ------
    ValueError
        If ``f0_max`` is not a positive finite number.
    """
    f0_max = _check_f0(f0_max)
    return WhirlSpeeds(
        f_w1=_onset(driveline, ModeFamily.BENDING_1, f0_max),
        f_w2=_onset(driveline, ModeFamily.BENDING_2, f0_max),
    )


@dataclass(frozen=True, eq=False)
class Campbell:
    """Nominal frequencies against speed (Campbell diagram data).

    Attributes
    ----------
    f0 : ndarray, shape (p,)
        Shaft speeds.
    frequency : ndarray, shape (p, b)
        Damped frequency ``Im(pole)`` of each branch at each speed.
    growth : ndarray, shape (p, b)
        Real part of the pole of each branch.
    family : tuple of ModeFamily, length b
    whirl : tuple of Whirl, length b
        Branch labels; within a (family, whirl) group branches are ordered by
        frequency.  The two shaft segments are identical, so bending branches
        come in equal pairs.
    """

    f0: np.ndarray
    frequency: np.ndarray
    growth: np.ndarray
    family: tuple
    whirl: tuple

    def branch(self, family: ModeFamily, whirl: Whirl) -> np.ndarray:
        """Columns of the branches with the given labels.

        Parameters
        ----------
        family : ModeFamily
        whirl : Whirl

        Returns
        -------
        ndarray of int
        """
        return np.array([k for k, (f, w) in enumerate(zip(self.family, self.whirl))
                         if f == family and w == whirl], dtype=int)


_BRANCH_ORDER = (
    (ModeFamily.TORSION, Whirl.NONE),
    (ModeFamily.BENDING_1, Whirl.BACKWARD),
    (ModeFamily.BENDING_1, Whirl.FORWARD),
    (ModeFamily.BENDING_2, Whirl.BACKWARD),
    (ModeFamily.BENDING_2, Whirl.FORWARD),
)


def campbell(driveline: Driveline, f0_values) -> Campbell:
    """Campbell-diagram data: nominal frequencies against ``f0``.

    Parameters
    ----------
    driveline : Driveline
    f0_values : array_like of float
        Positive shaft speeds.

    Returns
    -------
    Campbell

    Raises
    ------
    ValueError
        If a speed is not positive and finite, or the mode labels change in
        number along the sweep (e.g. an overdamped mode appears).
    """
    speeds = np.atleast_1d(np.asarray(f0_values, dtype=float))
    if speeds.ndim != 1 or speeds.size == 0:
        raise ValueError("f0_values must be a non-empty 1-D sequence of speeds")
    rows_f, rows_g, labels = [], [], None
    for f0 in speeds:
        lam, fam, whirl = _eig_labelled(driveline, _check_f0(f0))
        cols_f, cols_g, lab = [], [], []
        for key in _BRANCH_ORDER:
            sel = sorted((l for l, f, w in zip(lam, fam, whirl) if (f, w) == key),
                         key=lambda l: l.imag)
            cols_f += [l.imag for l in sel]
            cols_g += [l.real for l in sel]
            lab += [key] * len(sel)
        if labels is None:
            labels = lab
        elif lab != labels:
            raise ValueError(
                f"mode labels change along the sweep at f0 = {f0:g}; split the sweep"
            )
        rows_f.append(cols_f)
        rows_g.append(cols_g)
    return Campbell(
        f0=speeds,
        frequency=np.array(rows_f),
        growth=np.array(rows_g),
        family=tuple(k[0] for k in labels),
        whirl=tuple(k[1] for k in labels),
    )
