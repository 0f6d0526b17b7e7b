"""The truncated Hill operator ``T(lam)`` in polynomial form, and its bordered solve.

For ``M q'' + C q' + K q = 0`` (or ``x' = A x``) and a Floquet solution
``q(t) = exp(lam t) sum_m q_m exp(i nu_m omega t)``, the harmonic balance is
``sum_m T_km(lam) q_m = 0`` with

    T_km(lam) = sum_p (lam + i nu_m omega)^p X^(p)_{k-m},

``X = (K, C, M)`` (or ``(A, -I)``).  The harmonic labels are
``nu_m = m`` for ``m = -N..N`` or, with ``half=True``, ``nu_m = m + 1/2`` for
``m = -N-1..N``: the two sets are symmetric about zero, so that for a real
system ``conj(T(lam)) = J T(conj lam) J`` with ``J`` the reversal of the
harmonic blocks.  At ``lam = 0`` the first set holds the solutions with a
multiplier ``+1`` and the second those with ``-1``.

A boundary point of a stability chart is a parameter where ``T`` is singular
at ``lam = 0`` (multiplier ``+1``), at ``lam = 0`` with half harmonics
(``-1``), or at ``lam = i theta`` (a complex pair on the unit circle).  The
*bordered* solve

    [T  b] [x]   [0]
    [c^H 0] [g] = [1]

gives a scalar ``g`` that is analytic in the parameters and vanishes exactly
where ``T`` is singular, including where two exponents meet at ``lam``
(the undamped case, where the growth rate alone is one-sided): it is
``det T / det [[T, b], [c^H, 0]]``, and the bordered matrix stays regular
while the null space of ``T`` is one-dimensional.  With the left solution
``y`` (``T^H y = -conj(eta) c``, ``b^H y = 1``) its derivative along any
change ``dT`` is ``dg = -y^H dT x``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..system import PeriodicSystem

__all__ = ["HillOperator", "bordered_solve", "symmetrize"]


class HillOperator:
    """``T(lam)`` of one system on one harmonic set, as a dense matrix.

    Parameters
    ----------
    system : PeriodicSystem
    N : int
        Harmonics each side (``2N+1`` blocks, or ``2N+2`` with ``half``).
    half : bool
        Half-integer harmonic labels (solutions with multiplier ``-1`` at
        ``lam = 0``).

    Notes
    -----
    The matrix has ``(2N+1) n`` rows for ``n`` degrees of freedom (half the
    first-order Hill matrix of a second-order system); its LU factorisation
    costs a fraction of a millisecond for the paper's 9-DOF driveline.
    """

    def __init__(self, system: PeriodicSystem, N: int, half: bool = False):
        self.system, self.N, self.half = system, int(N), bool(half)
        H = system.bandwidth
        if system.order == 2:
            coef = [system.fourier(name, H) for name in ("K", "C", "M")]
        else:
            A = system.fourier("A", H)
            minus_i = np.zeros_like(A)
            minus_i[H] = -np.eye(A.shape[1])
            coef = [A, minus_i]
        coef = np.stack(coef)  # (P, 2H+1, n, n)
        self.P, self.n = coef.shape[0], coef.shape[2]
        m = np.arange(-N - 1 if half else -N, N + 1)
        self.nu = m + (0.5 if half else 0.0)
        K, n = m.size, self.n
        # block-Toeplitz: block (i, j) holds X^(p)_{i-j}, written one block
        # diagonal at a time (2H+1 of them) into the zero matrix
        X = np.zeros((self.P, K, n, K, n), complex)
        for h in range(-min(H, K - 1), min(H, K - 1) + 1):
            i = np.arange(max(h, 0), K + min(h, 0))
            X[:, i, :, i - h, :] = coef[:, h + H][None]  # advanced indices first: (len(i), P, n, n)
        #: block-Toeplitz coefficient matrices X^(p), (P, R, R)
        self.X = X.reshape(self.P, K * n, K * n)
        self.rows = K * self.n
        self._freq = 1j * system.omega * np.repeat(self.nu, self.n)  # i nu omega per column

    def _powers(self, lam: complex, derivative: bool = False) -> np.ndarray:
        mu = lam + self._freq
        out = np.empty((self.P, mu.size), complex)
        if derivative:
            out[0] = 0.0
            acc = np.ones_like(mu)
            for p in range(1, self.P):
                out[p] = p * acc
                acc = acc * mu
        else:
            out[0] = 1.0
            for p in range(1, self.P):
                out[p] = out[p - 1] * mu
        return out

    def matrix(self, lam: complex) -> np.ndarray:
        """``T(lam)``, shape ``(R, R)``."""
        d = self._powers(lam)
        return np.einsum("prc,pc->rc", self.X, d)

    def derivative(self, lam: complex) -> np.ndarray:
        """``dT/dlam`` at ``lam``."""
        d = self._powers(lam, derivative=True)
        return np.einsum("prc,pc->rc", self.X, d)

    def reverse(self, v: np.ndarray) -> np.ndarray:
        """``J v``: the harmonic blocks of ``v`` in reverse order."""
        return v.reshape(-1, self.n)[::-1].reshape(-1)

    def embed(self, Q: np.ndarray, shift: int) -> np.ndarray:
        """A Hill result's displacement harmonics ``Q`` (2N0+1, n) as a vector on this set.

        ``shift`` adds to each harmonic label (the unfolding of the
        exponent relative to the point ``lam`` of this operator).
        """
        N0 = (Q.shape[0] - 1) // 2
        labels = np.arange(-N0, N0 + 1) + shift
        first = int(round(self.nu[0] - (0.5 if self.half else 0.0)))
        out = np.zeros((self.nu.size, self.n), complex)
        keep = (labels >= first) & (labels < first + self.nu.size)
        out[labels[keep] - first] = Q[keep]
        return out.reshape(-1)


def symmetrize(op: HillOperator, v: np.ndarray) -> np.ndarray:
    """The unit vector nearest ``v`` (up to a phase) with ``conj(v) = J v``.

    Bordering vectors with this symmetry make ``g`` real for a real system
    at real ``lam``.
    """
    Jc = op.reverse(np.conj(v))
    s = np.vdot(v, Jc)  # e^{2 i phi} |v|^2 when v is a rotated symmetric vector
    if abs(s) > 0:
        v = v * np.exp(0.5j * np.angle(s))
    w = 0.5 * (v + op.reverse(np.conj(v)))
    norm = np.linalg.norm(w)
    if norm < 1e-3 * np.linalg.norm(v):  # purely antisymmetric: i v is symmetric
        w = 0.5 * (1j * v + op.reverse(np.conj(1j * v)))
        norm = np.linalg.norm(w)
    return w / norm


def bordered_solve(lu, b: np.ndarray, c: np.ndarray):
    """``g``, right ``x`` and left ``y`` of the bordered system (see the module notes).

    Parameters
    ----------
    lu : tuple
        LU factors of ``T`` (:func:`scipy.linalg.lu_factor`).
    b, c : ndarray
        Bordering vectors.

    Returns
    -------
    g : complex
    x, y : ndarray
        ``T x = -g b``, ``c^H x = 1``; ``T^H y`` parallel to ``c``, ``b^H y = 1``.
    """
    u = scipy.linalg.lu_solve(lu, b, check_finite=False)
    z = scipy.linalg.lu_solve(lu, c, trans=2, check_finite=False)
    g = -1.0 / np.vdot(c, u)
    return g, -g * u, z / np.vdot(b, z)
