"""Assembly of the truncated Hill matrix and its eigen-decomposition.

With the Floquet ansatz ``y(t) = exp(lam t) sum_k Y_k exp(i k omega t)``,
``k = -N..N``, the first-order form ``B(t) y' = A(t) y`` of the system
becomes the generalized (pencil) eigenproblem

    sum_m [A_{k-m} - i m omega B_{k-m}] Y_m = lam sum_m B_{k-m} Y_m,

with ``A_h``, ``B_h`` the exponential Fourier coefficients.  For a
second-order system the state is ``y = [q, q']`` and

    A(t) = [[0, I], [-K(t), -C(t)]],   B(t) = [[I, 0], [0, M(t)]],

so a time-varying mass matrix stays in the pencil ``(A - B D, B)``: no
Fourier series of ``M(t)^-1`` is ever formed.  The truncated pencil is
reduced to a standard eigenproblem by an LU solve with the block-Toeplitz
matrix ``B`` (exactly the same eigenvalues as the pencil) when that matrix is
well conditioned, and handed to the QZ algorithm otherwise.

For a real system the matrix is transformed to the real cosine/sine basis
(a unitary similarity), where it is real and the eigen-decomposition is
several times cheaper; eigenvectors are returned in the exponential basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ._threads import blas_threads_for
from .system import PeriodicSystem

__all__ = ["HillSpectrum", "hill_spectrum", "block_toeplitz"]

#: Condition number of the block-Toeplitz mass operator above which the pencil
#: goes to QZ instead of an LU reduction: past 1/sqrt(eps) the reduction would
#: lose more than half the digits of the eigenvalues.
PENCIL_LU_MAX_CONDITION = 1e8

#: Relative size of the imaginary part tolerated when the real-basis Hill
#: matrix of a real system is taken as real (rounding of the transform).
REAL_BASIS_IMAG_TOL = 1e-10


@dataclass(frozen=True)
class HillSpectrum:
    """Eigenvalues and eigenvectors of one truncated Hill problem.

    Attributes
    ----------
    eigenvalues : ndarray, shape (s(2N+1),)
    eigenvectors : ndarray, shape (2N+1, s, s(2N+1))
        Column ``i`` of the last axis is the eigenvector of eigenvalue ``i``,
        in the exponential basis, blocks ordered ``k = -N..N``.
    harmonics : int
        Truncation ``N``.
    solver : str
        ``"eig-real"``, ``"eig-complex"``, ``"lu-eig-real"``,
        ``"lu-eig-complex"`` or ``"qz"``.
    left : callable
        Maps eigenvalue indices to their left eigenvectors (computed on
        demand: only the selected ones are needed); see
        :meth:`left_eigenvectors`.
    """

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    harmonics: int
    solver: str
    left: object = None

    def left_eigenvectors(self, index) -> np.ndarray:
        """Left (pencil) eigenvectors of the eigenvalues ``index``.

        Parameters
        ----------
        index : array_like of int

        Returns
        -------
        ndarray, shape (2N+1, s, len(index))
            ``w`` with ``w^H P0 = lam w^H B``, exponential basis.
        """
        return self.left(np.asarray(index))


def block_toeplitz(coef: np.ndarray, N: int) -> np.ndarray:
    """Block-Toeplitz matrix ``T[k, m] = X_{k-m}`` for ``k, m = -N..N``.

    Parameters
    ----------
    coef : ndarray, shape (..., 2H+1, a, b)
        Exponential Fourier coefficients, index ``h + H`` for harmonic ``h``;
        leading axes (a batch of systems) are kept.
    N : int
        Truncation.

    Returns
    -------
    ndarray, shape (..., (2N+1) a, (2N+1) b)
    """
    H = (coef.shape[-3] - 1) // 2
    a, b = coef.shape[-2:]
    lead = coef.shape[:-3]
    K = 2 * N + 1
    out = np.zeros(lead + (K, a, K, b), dtype=coef.dtype)
    for h in range(-min(H, 2 * N), min(H, 2 * N) + 1):
        k = np.arange(max(0, h), min(K, K + h))
        out[..., k, :, k - h, :] = coef[..., h + H, :, :]  # advanced axes first: (len(k), ..., a, b)
    return out.reshape(lead + (K * a, K * b))


def _state_coefficients(system: PeriodicSystem):
    """Exponential coefficients of ``A(t)`` and ``B(t)`` (None if ``B = I``)."""
    if system.order == 1:
        return system.fourier("A"), None
    n = system.n
    H = system.bandwidth
    M = system.fourier("M", H)
    C = system.fourier("C", H)
    K = system.fourier("K", H)
    A = np.zeros((2 * H + 1, 2 * n, 2 * n), dtype=complex)
    A[H, :n, n:] = np.eye(n)
    A[:, n:, :n] = -K
    A[:, n:, n:] = -C
    if system.mass_is_constant:
        # constant B: fold B0^-1 into A (an exact n x n solve, not a series)
        Minv = np.linalg.inv(M[H])
        A[:, n:, :] = np.einsum("ij,hjk->hik", Minv, A[:, n:, :])
        return A, None
    Bm = np.zeros((2 * H + 1, 2 * n, 2 * n), dtype=complex)
    Bm[H, :n, :n] = np.eye(n)
    Bm[:, n:, n:] = M
    return A, Bm


def _real_rows(X: np.ndarray, N: int, s: int) -> np.ndarray:
    """``(T^H (x) I_s) @ X``: exponential row blocks ``k = -N..N`` to real ones.

    Real block order ``[0, c_1, s_1, c_2, s_2, ...]``: ``c_k = (Y_k + Y_-k) / sqrt 2``,
    ``s_k = i (Y_k - Y_-k) / sqrt 2``.  ``T`` is the unitary matrix with
    exponential coordinates = ``T`` @ real coordinates; a real signal
    (``Y_-k = conj(Y_k)``) has real coordinates.  ``X`` has shape
    ``(..., s(2N+1), c)``: leading axes are a batch.
    """
    X3 = X.reshape(X.shape[:-2] + (2 * N + 1, s, X.shape[-1]))
    k = np.arange(1, N + 1)
    plus, minus = X3[..., N + k, :, :], X3[..., N - k, :, :]
    out = np.empty_like(X3, dtype=complex)
    out[..., 0, :, :] = X3[..., N, :, :]
    out[..., 2 * k - 1, :, :] = (plus + minus) / np.sqrt(2.0)
    out[..., 2 * k, :, :] = 1j * (plus - minus) / np.sqrt(2.0)
    return out.reshape(X.shape)


def _real_cols(X: np.ndarray, N: int, s: int) -> np.ndarray:
    """``X @ (T (x) I_s)``: exponential column blocks to real ones (leading axes a batch)."""
    X3 = X.reshape(X.shape[:-1] + (2 * N + 1, s))
    k = np.arange(1, N + 1)
    plus, minus = X3[..., N + k, :], X3[..., N - k, :]
    out = np.empty_like(X3, dtype=complex)
    out[..., 0, :] = X3[..., N, :]
    out[..., 2 * k - 1, :] = (plus + minus) / np.sqrt(2.0)
    out[..., 2 * k, :] = -1j * (plus - minus) / np.sqrt(2.0)
    return out.reshape(X.shape)


def _exponential_rows(Y: np.ndarray, N: int, s: int) -> np.ndarray:
    """``(T (x) I_s) @ Y``: real row blocks back to exponential ones (leading axes a batch)."""
    Y3 = Y.reshape(Y.shape[:-2] + (2 * N + 1, s, Y.shape[-1]))
    k = np.arange(1, N + 1)
    c, sn = Y3[..., 2 * k - 1, :, :], Y3[..., 2 * k, :, :]
    out = np.empty(Y3.shape, dtype=complex)
    out[..., N, :, :] = Y3[..., 0, :, :]
    out[..., N + k, :, :] = (c - 1j * sn) / np.sqrt(2.0)
    out[..., N - k, :, :] = (c + 1j * sn) / np.sqrt(2.0)
    return out.reshape(Y.shape)


def pencil_matrices(system: PeriodicSystem, N: int):
    """Truncated Hill pencil ``(P0, B)`` with ``P0 = A - B D``.

    The eigenproblem is ``P0 Y = lam B Y``.  ``B`` is None when it is the
    identity (constant mass; then ``P0`` already includes ``M0^-1``).

    Parameters
    ----------
    system : PeriodicSystem
    N : int
        Harmonics each side.

    Returns
    -------
    P0 : ndarray, shape (s(2N+1), s(2N+1))
    B : ndarray or None
    """
    s = system.state_dim
    A, B = _state_coefficients(system)
    D = np.kron(np.arange(-N, N + 1) * (1j * system.omega), np.ones(s))
    P0 = block_toeplitz(A, N)
    if B is None:
        P0[np.diag_indices_from(P0)] -= D
        return P0, None
    Bh = block_toeplitz(B, N)
    P0 -= Bh * D[None, :]
    return P0, Bh


def _real_basis(X: np.ndarray, N: int, s: int):
    """The stacked ``T^H X T`` (X of shape (P, R, R)) as real arrays, and which of them are real to rounding."""
    Xr = _real_rows(_real_cols(X, N, s), N, s)
    scale = np.maximum(1.0, np.abs(Xr).max(axis=(1, 2)))
    fine = np.abs(Xr.imag).max(axis=(1, 2)) <= REAL_BASIS_IMAG_TOL * scale
    return np.ascontiguousarray(Xr.real), fine


def _real_or_none(X: np.ndarray, N: int, s: int):
    """``T^H X T`` as a real array, or None if it is not real to rounding."""
    Xr, fine = _real_basis(X[None], N, s)
    return Xr[0] if fine[0] else None


def hill_spectrum(system: PeriodicSystem, N: int) -> HillSpectrum:
    """Eigen-decomposition of the Hill problem truncated at ``N`` harmonics.

    Parameters
    ----------
    system : PeriodicSystem
    N : int
        Harmonics each side (``k = -N..N``).

    Returns
    -------
    HillSpectrum
    """
    with blas_threads_for(system.state_dim * (2 * N + 1)):
        return _hill_spectrum(system, N)


def _hill_spectrum(system: PeriodicSystem, N: int) -> HillSpectrum:
    s = system.state_dim
    K = 2 * N + 1
    P0, B = pencil_matrices(system, N)
    real = False
    if system.is_real:
        P0r = _real_or_none(P0, N, s)
        Br = None if B is None else _real_or_none(B, N, s)
        if P0r is not None and (B is None or Br is not None):
            P0, B, real = P0r, Br, True
    solver = "eig-real" if real else "eig-complex"
    lu = None
    rows = None
    if B is not None:
        # B = [[I, 0], [0, M]] in every harmonic block: only the velocity rows
        # need the solve, with the block-Toeplitz matrix of M alone
        n = system.n
        rows = (np.arange(K)[:, None] * s + n + np.arange(n)[None, :]).ravel()
        Bm = B[np.ix_(rows, rows)]
        lu = scipy.linalg.lu_factor(Bm)
        anorm = float(np.abs(Bm).sum(axis=0).max())
        gecon = scipy.linalg.lapack.dgecon if real else scipy.linalg.lapack.zgecon
        rcond, _ = gecon(lu[0], anorm, norm="1")
        if rcond * PENCIL_LU_MAX_CONDITION >= 1.0:
            H = P0.copy()
            H[rows] = scipy.linalg.lu_solve(lu, P0[rows])
            solver = "lu-" + solver
        else:
            lam, W, V = scipy.linalg.eig(P0, B, left=True, right=True)
            ok = np.isfinite(lam)
            return _spectrum(lam[ok], V[:, ok], W[:, ok], real, N, s, "qz")
    else:
        H = P0
    lam, W, V = scipy.linalg.eig(H, left=True, right=True, check_finite=False, overwrite_a=True)
    return _spectrum(lam, V, W, real, N, s, solver, lu, rows)


def _spectrum(lam, V, W, real, N, s, solver, lu=None, rows=None) -> HillSpectrum:
    K = 2 * N + 1
    if real:
        V = _exponential_rows(V, N, s)

    def left(index):
        Wi = W[:, index].astype(complex)
        if lu is not None:
            # left eigenvectors of B^-1 P0 are u; those of the pencil are
            # B^-H u, which changes only the velocity rows
            trans = 2 if np.iscomplexobj(lu[0]) else 1
            u = Wi[rows]
            Wi[rows] = scipy.linalg.lu_solve(lu, u.real, trans=trans) + 1j * scipy.linalg.lu_solve(
                lu, u.imag, trans=trans
            )
        if real:
            Wi = _exponential_rows(Wi, N, s)
        return Wi.reshape(K, s, -1)

    return HillSpectrum(lam, V.reshape(K, s, -1), N, solver, left)
