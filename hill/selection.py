"""Choosing the true Floquet exponents out of a truncated Hill spectrum.

The untruncated Hill operator has, with every eigenpair ``(lam, {Y_k})``, the
copies ``(lam + i m omega, {Y_{k+m}})`` for every integer ``m``: the same
Floquet solution written with another split between the exponent and the
periodic factor.  A truncated spectrum holds ``2N+1`` approximate copies of
each of the ``s`` Floquet classes, the copies whose eigenvectors sit near the
middle of the harmonic range being the accurate ones.

Rule used here (the *centroid window*): let ``c`` be the centroid of an
eigenvector's harmonic energy, ``sum_k k |Y_k|^2 / sum_k |Y_k|^2``.  A copy
shifted by ``m`` harmonics has centroid ``c - m``, so the fractional part of
``c`` is a property of the class, and in any half-open window of length one
every class has exactly one copy.  The window is placed so that its edge lies
in the middle of the largest gap between the fractional centroids of the
central eigenvectors, and so that it contains ``c = 0``'s neighbourhood; the
eigenvalues whose centroid falls in it are the selected exponents.

Why this and not the published rules:

* *smallest |Im lam|* picks, for a mode of natural frequency ``w >> omega``,
  a far copy whose eigenvector lives at harmonic ``-w/omega``, outside any
  affordable truncation: wrong digits or a wrong class.
* *centroid nearest zero with a fixed window* ``(-1/2, 1/2]``: at a negative
  real multiplier (the odd tongues of Mathieu's equation) the eigenvector is
  symmetric about ``-1/2``, so its copies have centroids exactly ``-1/2`` and
  ``+1/2`` and rounding decides whether a class is taken twice or not at
  all.  Moving the window edge into the largest gap of fractional centroids
  removes that tie for any number of classes.
* near-degenerate exponents (two classes almost equal, as just inside a
  tongue) share their copies' positions, so rules that discard "duplicates"
  by closeness of the folded exponent throw away a true class; counting in a
  window never compares exponents with one another.

If the window does not hold exactly ``s`` eigenvalues (strongly distorted
eigenvectors of a badly under-resolved truncation), a greedy fallback takes
the most central eigenvectors first and skips the ones that are shifted
copies of one already taken (same folded exponent and overlapping shifted
eigenvectors); the result records which rule was used.
"""

from __future__ import annotations

import numpy as np

from .hill_matrix import HillSpectrum

__all__ = ["select_exponents", "central_classes", "harmonic_energy", "shifted_copy", "Selection"]

#: Eigenvectors whose centroid is within this many harmonics of zero are the
#: "central" ones used to locate the gap in fractional centroids; each class
#: has at least one copy there (two, usually).
CENTRAL_RADIUS = 1.0

#: Fallback duplicate test: two eigenvectors are copies of one class when their
#: folded exponents agree to this fraction of omega and ...
DUPLICATE_EXPONENT_TOL = 1e-6
#: ... the shifted eigenvectors overlap (|cosine|) at least this much.
DUPLICATE_OVERLAP = 0.9


class Selection:
    """Indices of the chosen eigenvalues and the harmonic data to report."""

    def __init__(self, index, rule, energy, centroid):
        self.index = np.asarray(index, dtype=int)
        self.rule = rule
        self.energy = energy
        self.centroid = centroid


def harmonic_energy(V: np.ndarray, n_dof: int) -> np.ndarray:
    """Per-eigenvector energy in each harmonic and coordinate, normalised.

    Parameters
    ----------
    V : ndarray, shape (..., 2N+1, s, m)
        Eigenvectors, harmonic blocks ``k = -N..N``; leading axes are a batch.
    n_dof : int
        Number of displacement coordinates (the first state components used).

    Returns
    -------
    ndarray, shape (..., m, 2N+1, n_dof)
    """
    e = np.abs(V[..., :n_dof, :]) ** 2
    e = np.moveaxis(e, -1, -3)
    tot = e.sum(axis=(-2, -1), keepdims=True)
    tot[tot == 0] = 1.0
    return e / tot


def select_exponents(spec: HillSpectrum, s: int, n_dof: int, omega: float) -> Selection:
    """Pick ``s`` eigenvalues of ``spec``, one per Floquet class.

    Parameters
    ----------
    spec : HillSpectrum
        Truncated Hill spectrum.
    s : int
        Number of Floquet classes (the state dimension).
    n_dof : int
        Number of displacement coordinates (used for the harmonic energy).
    omega : float
        Fundamental frequency.

    Returns
    -------
    Selection
    """
    N = spec.harmonics
    energy = harmonic_energy(spec.eigenvectors, n_dof)
    k = np.arange(-N, N + 1)
    centroid = energy.sum(axis=2) @ k
    lo, hi = _window(centroid)
    chosen = np.flatnonzero((centroid >= lo) & (centroid < hi))
    if chosen.size == s:
        return Selection(chosen, "centroid-window", energy, centroid)
    return Selection(_greedy(spec, centroid, s, omega), "greedy", energy, centroid)


def _is_copy(lam_i, V_i, lam_j, V_j, omega: float) -> bool:
    """Is eigenpair ``i`` a shifted copy of eigenpair ``j`` (the same class)?

    Copies have folded exponents equal to ``DUPLICATE_EXPONENT_TOL * omega``
    and eigenvectors that overlap by at least ``DUPLICATE_OVERLAP`` once
    shifted by the harmonic offset ``m`` between them (``Y'_k = Y_{k+m}``).
    """
    m = int(np.round((lam_i.imag - lam_j.imag) / omega))
    if abs(lam_i - lam_j - 1j * m * omega) > DUPLICATE_EXPONENT_TOL * omega:
        return False
    if abs(m) >= V_j.shape[0]:
        return False
    shifted = shifted_copy(V_j, m)
    num = abs(np.vdot(shifted.ravel(), V_i.ravel()))
    den = np.linalg.norm(shifted) * np.linalg.norm(V_i)
    return bool(den > 0 and num / den >= DUPLICATE_OVERLAP)


def shifted_copy(Y: np.ndarray, m: int) -> np.ndarray:
    """Harmonic blocks of the copy ``(lam + i m omega, Y_{k+m})`` of an eigenvector.

    Parameters
    ----------
    Y : ndarray, shape (2N+1, ...)
        Harmonic blocks ``k = -N..N`` (first axis).
    m : int
        Shift; blocks moved past the truncation are dropped, new ones zero.

    Returns
    -------
    ndarray, same shape as ``Y``
    """
    out = np.zeros_like(Y)
    K = Y.shape[0]
    if abs(m) >= K:
        return out
    if m >= 0:
        out[: K - m] = Y[m:]
    else:
        out[-m:] = Y[: K + m]
    return out


def _window(centroid: np.ndarray) -> tuple[float, float]:
    """The centroid window ``[edge - 1, edge)``, edge in the largest gap of fractional centroids."""
    central = np.abs(centroid) <= CENTRAL_RADIUS
    frac = np.sort(np.mod(centroid[central], 1.0))
    if frac.size:
        gaps = np.diff(np.concatenate([frac, [frac[0] + 1.0]]))
        g = int(np.argmax(gaps))
        edge = np.mod(frac[g] + 0.5 * gaps[g], 1.0)
    else:
        edge = 0.5
    return edge - 1.0, edge


def central_classes(lam, V, centroid, omega: float) -> bool:
    """Are these eigenpairs one central copy of each of distinct Floquet classes?

    True when every centroid lies within one harmonic of zero, all of them
    within one half-open unit window (``max - min < 1``), and no pair is a
    shifted copy of one another (:func:`_is_copy`).  Copies of one class
    have centroids an integer apart, so ``len(lam)`` distinct, non-copy
    eigenpairs spread over less than one harmonic are one per class: with
    ``len(lam)`` the state dimension, what the centroid-window rule selects
    (the rule places its window in the largest gap because it must choose
    among all copies; a check of given eigenpairs needs only the spread,
    which also accepts the +-1/2 ties of negative multipliers).

    Parameters
    ----------
    lam : ndarray of complex, shape (m,)
        Unfolded eigenvalues.
    V : ndarray, shape (2N+1, s, m)
        Their eigenvectors.
    centroid : ndarray, shape (m,)
    omega : float

    Returns
    -------
    bool
    """
    if not (np.all(np.abs(centroid) < 1.0) and centroid.max() - centroid.min() < 1.0):
        return False
    # only pairs whose folded exponents agree can be copies
    d = lam[:, None] - lam[None, :]
    d = np.abs(d - 1j * omega * np.round(d.imag / omega))
    close = np.argwhere(np.tril(d <= DUPLICATE_EXPONENT_TOL * omega, -1))
    return not any(_is_copy(lam[i], V[:, :, i], lam[j], V[:, :, j], omega) for i, j in close)


def _greedy(spec: HillSpectrum, centroid: np.ndarray, s: int, omega: float) -> np.ndarray:
    lam = spec.eigenvalues
    V = spec.eigenvectors
    order = np.argsort(np.abs(centroid), kind="stable")
    taken: list[int] = []
    for i in order:
        if len(taken) == s:
            break
        if not any(_is_copy(lam[i], V[:, :, i], lam[j], V[:, :, j], omega) for j in taken):
            taken.append(int(i))
    return np.array(taken, dtype=int)
