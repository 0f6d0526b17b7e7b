"""The Koopman-Hill projection: a monodromy matrix from the Hill matrix, with no selection.

With ``y(t) = sum_k c_k(t) exp(i k omega t)`` the coefficients of the
first-order system ``y' = A(t) y`` obey ``c' = H c``, ``H_{km} = A_{k-m} -
i k omega delta_{km}`` (the Hill matrix), and the start ``c(0) = e_0 (x) y0``
reproduces ``y(0) = y0``.  At ``t = T`` every ``exp(i k omega T)`` is one, so

    Phi(T) = [I ... I] exp(H T) (e_0 (x) I),

exactly for the infinite ``H`` and to the truncation error for ``H`` cut at
``N`` harmonics (Bayer and Leine, the Koopman-Hill projection).  The
exponents are ``log(eig Phi) / T``: no eigenvector of ``H`` is sorted, so it
cross-checks the centroid-window selection of :mod:`hill.selection`.  The
matrix exponential is dense (``scipy.linalg.expm``), so this is a reference,
not a fast path.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .hill_matrix import pencil_matrices
from .result import canonical_exponents
from .system import PeriodicSystem

__all__ = ["monodromy", "exponents"]


def monodromy(system: PeriodicSystem, harmonics: int) -> np.ndarray:
    """Monodromy matrix of the first-order state by the Koopman-Hill projection.

    Parameters
    ----------
    system : PeriodicSystem
    harmonics : int
        Truncation ``N`` of the Hill matrix (positive).

    Returns
    -------
    ndarray, shape (s, s)
        ``Phi(T)`` for the state ``[q, q']`` (order 2) or ``x`` (order 1).

    Raises
    ------
    ValueError
        If ``harmonics`` is not a positive integer.
    """
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
        raise ValueError(f"harmonics must be a positive integer, got {harmonics!r}")
    N = int(harmonics)
    s = system.state_dim
    P0, B = pencil_matrices(system, N)
    H = P0 if B is None else np.linalg.solve(B, P0)
    K = 2 * N + 1
    E = scipy.linalg.expm(H * system.period)[:, N * s : (N + 1) * s]  # exp(H T) (e_0 (x) I)
    Phi = E.reshape(K, s, s).sum(axis=0)  # [I ... I] @
    return Phi.real if system.is_real else Phi


def exponents(system: PeriodicSystem, harmonics: int) -> np.ndarray:
    """Floquet exponents ``log(eig Phi) / T`` of :func:`monodromy`, on the canonical strip.

    Parameters
    ----------
    system : PeriodicSystem
    harmonics : int

    Returns
    -------
    ndarray of complex, shape (s,)
    """
    mu = np.linalg.eigvals(monodromy(system, harmonics)).astype(complex)
    return canonical_exponents(np.log(mu) / system.period, system.omega)
