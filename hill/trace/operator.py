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
from scipy.linalg.lapack import zgbtrf as _gbtrf, zgbtrs as _gbtrs

from ..system import PeriodicSystem

__all__ = ["BandedLU", "HillOperator", "bordered_solve", "symmetrize"]


class HillOperator:
    """``T(lam)`` of one system on one harmonic set, kept as its coefficient blocks.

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
    ``T`` has ``(2N+1) n`` rows for ``n`` degrees of freedom (half the
    first-order Hill matrix of a second-order system) and is block-banded
    with ``H`` block diagonals each side for coefficients with ``H``
    harmonics.  It is factorised in LAPACK band storage (``zgbtrf``:
    ``O(N H^2 n^3)`` work instead of ``O(N^3 n^3)``), and its bilinear forms
    ``y^H T x`` are summed block by block; the dense matrix is formed only
    on request (:meth:`matrix`).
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
        m = np.arange(-N - 1 if half else -N, N + 1)
        self.nu = m + (0.5 if half else 0.0)
        self.blocks = m.size
        # harmonics beyond the block count never reach the matrix
        Hc = min(H, self.blocks - 1)
        #: coefficient blocks X^(p)_h, shape (P, 2Hc+1, n, n); index h + Hc holds harmonic h
        self.coef = np.stack(coef)[:, H - Hc:H + Hc + 1]
        self.H = Hc
        self.P, self.n = self.coef.shape[0], self.coef.shape[2]
        self.rows = self.blocks * self.n
        self._freq = 1j * system.omega * np.repeat(self.nu, self.n)  # i nu omega per column

    def _powers(self, lam: complex, derivative: bool = False) -> np.ndarray:
        """``(lam + i nu omega)^p`` (or its ``lam`` derivative) per column, shape ``(P, R)``."""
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

    def _blocks_at(self, d: np.ndarray, coef=None) -> np.ndarray:
        """Blocks ``B[h, j] = sum_p X^(p)_h d_p(j)`` (column scaling per block column), ``(2H+1, K, n, n)``."""
        coef = self.coef if coef is None else coef
        dj = d.reshape(self.P, self.blocks, self.n)
        return np.einsum("phab,pjb->hjab", coef, dj)

    def matrix(self, lam: complex) -> np.ndarray:
        """``T(lam)`` as a dense matrix, shape ``(R, R)``."""
        return self._dense(self._blocks_at(self._powers(lam)))

    def derivative(self, lam: complex) -> np.ndarray:
        """``dT/dlam`` at ``lam`` as a dense matrix."""
        return self._dense(self._blocks_at(self._powers(lam, derivative=True)))

    def _dense(self, B: np.ndarray) -> np.ndarray:
        K, n = self.blocks, self.n
        T = np.zeros((K, n, K, n), complex)
        for h in range(-self.H, self.H + 1):
            j = np.arange(max(-h, 0), K - max(h, 0))
            T[j + h, :, j, :] = B[h + self.H, j]
        return T.reshape(K * n, K * n)

    def factor(self, lam: complex) -> "BandedLU":
        """LU factors of ``T(lam)`` in band storage."""
        K, n, H = self.blocks, self.n, self.H
        B = self._blocks_at(self._powers(lam))
        kl = ku = (H + 1) * n - 1
        # band storage: entry (r, c) of T at ab[kl + ku + r - c, c]
        ab = np.zeros((2 * kl + ku + 1, K, n), complex)
        a = np.arange(n)
        for h in range(-H, H + 1):
            j = np.arange(max(-h, 0), K - max(h, 0))
            # row r = (j + h) n + a, column c = j n + b: offset r - c = h n + a - b
            off = kl + ku + h * n + a[:, None] - a[None, :]  # (a, b)
            ab[off[None, :, :], j[:, None, None], a[None, None, :]] = B[h + H, j]
        return BandedLU(ab.reshape(ab.shape[0], K * n), kl, ku)

    def form(self, y: np.ndarray, x: np.ndarray, lam: complex, *, derivative: bool = False,
             coef=None, powers=None) -> complex:
        """``y^H T(lam) x`` (or ``y^H T'(lam) x``) summed block by block.

        ``coef`` replaces the coefficient blocks (for a difference of two
        operators on one harmonic set) and ``powers`` the column factors.
        """
        d = self._powers(lam, derivative) if powers is None else powers
        coef = self.coef if coef is None else coef
        K, n, H = self.blocks, self.n, self.H
        P = self.P
        # columns scaled by their powers, (K, P n): block j's entries p, b
        xs = (d * x[None, :]).reshape(P, K, n).transpose(1, 0, 2).reshape(K, P * n)
        ys = np.asarray(y).reshape(K, n)
        total = 0j
        for h in range(-H, H + 1):
            lo, hi = max(-h, 0), K - max(h, 0)
            # sum_p X^(p)_h times block j's scaled columns, as one product: (j, a)
            Xh = coef[:, h + H].transpose(1, 0, 2).reshape(n, P * n)
            total += np.vdot(ys[lo + h:hi + h], xs[lo:hi] @ Xh.T)  # y^H (...)
        return complex(total)

    def layout(self) -> "HillOperator":
        """This operator's harmonic set without its coefficients (for :meth:`reverse` and :meth:`embed`)."""
        out = object.__new__(HillOperator)
        out.__dict__.update({k: v for k, v in self.__dict__.items() if k not in ("coef", "system")})
        out.coef, out.system = None, None
        return out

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


class BandedLU:
    """LU factors of a band matrix (LAPACK ``zgbtrf``) and its solves.

    Parameters
    ----------
    ab : ndarray, shape (2 kl + ku + 1, R)
        The matrix in LAPACK band storage (rows ``kl..`` hold the band).
    kl, ku : int
        Sub- and superdiagonals.
    """

    def __init__(self, ab: np.ndarray, kl: int, ku: int):
        self.kl, self.ku = kl, ku
        self.lu, self.ipiv, info = _gbtrf(ab, kl, ku, overwrite_ab=1)
        if info < 0:
            raise ValueError(f"zgbtrf: illegal argument {-info}")
        #: an exactly zero pivot (the matrix is singular to working precision)
        self.singular = info > 0

    def solve(self, rhs: np.ndarray, conjugate_transpose: bool = False) -> np.ndarray:
        """``T^{-1} rhs`` or ``T^{-H} rhs``."""
        x, info = _gbtrs(self.lu, self.kl, self.ku, rhs, self.ipiv, trans=2 if conjugate_transpose else 0)
        if info != 0:
            raise ValueError(f"zgbtrs: illegal argument {-info}")
        return x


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
    lu : BandedLU
        Factors of ``T`` (:meth:`HillOperator.factor`).
    b, c : ndarray
        Bordering vectors.

    Returns
    -------
    g : complex
    x, y : ndarray
        ``T x = -g b``, ``c^H x = 1``; ``T^H y`` parallel to ``c``, ``b^H y = 1``.
    """
    u = lu.solve(b)
    z = lu.solve(c, conjugate_transpose=True)
    g = -1.0 / np.vdot(c, u)
    return g, -g * u, z / np.vdot(b, z)
