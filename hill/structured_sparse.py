"""Structured Hill solver for large sparse models: Newton with a sparse LU per exponent.

Finite-element models have sparse (banded) coefficient matrices.  The
polynomial Hill problem of :mod:`hill.structured`,

    T(lam) = C0 + lam C1 + lam^2 C2,
    T_km(lam) = (lam + i m omega)^2 M_{k-m} + (lam + i m omega) C_{k-m} + K_{k-m},

is then sparse too: ``(2N+1) n`` rows with, per row, the coordinate band of
the model times ``2H + 1`` harmonics.  Ordered coordinate by coordinate
(harmonics innermost) its band is ``(2N+1)`` times the model's, and a sparse
LU of ``T(lam)`` costs ``O(N n b^2)`` (``b`` the model's band) instead of the
``O(N n^3)`` of the dense chain factorisation in :class:`hill.structured.Chain`
(30 ms against about 2 ms at 200 coordinates, ``N = 3``).

Each wanted exponent is refined by the same Newton iteration as the dense
chain solver (nonlinear inverse iteration on the whole truncated vector,
with the same stopping rules and remainder bound), its left vector by
inverse iteration with the transposed factors, and its truncation
correction from a sparse solve with the first block outside the truncation.
:class:`SparseChain` offers what :mod:`hill.solver` uses of a
:class:`~hill.structured.Chain`; the class check and the fallbacks there are
unchanged.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .structured import (LEFT_STEPS, MAX_ITERATIONS, QUADRATIC_RATIO, REMAINDER_FRACTION, STEP_EPS_FACTOR,
                         StructuredSolution, _first_order_vectors, fit_harmonics)
from ._threads import blas_thread_limit
from .system import PeriodicSystem

__all__ = ["SparseChain", "SPARSE_MAX_DENSITY"]

#: Column ordering of the sparse LU.  The coordinate-major Hill matrix of a
#: chain model is already banded, so the natural order keeps the fill in the
#: band: at 200 coordinates, N = 3 (1400 rows) 4.0 ms a factorisation
#: against 6.8 ms with SuperLU's default COLAMD (benchmarks/bench_large.py).
PERMC_SPEC = "NATURAL"

#: Threshold partial pivoting: a diagonal pivot is kept while it is at least
#: this fraction of the largest in its column.  Less row interchange keeps the
#: factors in the band (111 against 135 thousand entries at 200 coordinates,
#: N = 3) and cut a factorisation from 5.8 to 3.6 ms; the growth factor stays
#: below 1/0.1 per step, the same bound threshold pivoting gives everywhere,
#: and the Newton steps converge as before (their residual is at rounding).
DIAG_PIVOT_THRESH = 0.1

#: A model counts as sparse when at most this share of the entries of its
#: mean coefficients (all of M, C, K together) is nonzero.  Beam models with
#: 4 coordinates a node have about 12/n of them (0.19 at 52 coordinates, 0.06
#: at 200); a dense model's LU would fill in completely and lose to the dense
#: chain.
SPARSE_MAX_DENSITY = 0.2


#: Newton steps that fall by less than this factor while below the
#: sensitivity of a 2 x 2 Jordan block, ``sqrt(eps)`` times the pencil scale
#: (the cap of the rounding estimate in :mod:`hill.solver`), have reached the
#: eigenvalue's rounding noise: the iteration stops there and reports the
#: step as its remainder, which enters the error estimate.  Measured on beam
#: rotors: at 52 coordinates a mode's steps went 2e-11, 1e-12, 5e-13, 7e-13,
#: 7e-13 ... with a residual of 3e-16 throughout (floor 4e-13); at 200, one
#: went 2e-9, 7e-10, 5e-10, 6e-10 next to another eigenvalue of the
#: truncation (condition 1e16 of the LU).
STAGNATION_RATIO = 0.5


#: A Newton step with frozen factors is accepted as the last one when it is
#: at most this fraction of the step before (then its geometric tail bounds
#: the error left).  Measured at 100 coordinates: 60 of the 74 exponents that
#: needed a second step stopped after a frozen one (a LU saved each), with
#: the same exponents to 2e-12.
FROZEN_MAX_RATE = 0.1

#: ... and only after a step below this fraction of the pencil scale
#: ``|lam| + N omega + 1``: the left vector is then computed with factors at a
#: point that far from the eigenvalue, and inverse iteration damps the other
#: left eigenvectors by that distance over theirs.  Without this bound a
#: warm start 5% away in speed (first steps of 1e-3) stopped after a frozen
#: step with a left vector so poor that an exponent's condition read 4e12
#: (4 on a cold start), and the truncation grew from call to call.
FROZEN_MAX_SHIFT = 1e-6

#: Exponents refined per thread pool task at least: each exponent's Newton run
#: is independent (its own LU factors), and SuperLU releases the GIL, so the
#: runs go to as many threads as BLAS may use here (one inside a sweep's
#: worker or a tracer, where the cores are already taken).  Measured at 200
#: coordinates on 2 cores (the chain rotor of benchmarks/bench_large.py, both
#: orders in one process, twice): the Newton levels took 3.5-3.7 s serial and
#: 2.4 s on 2 threads, the whole analysis 4.4-4.7 s and 3.3-3.4 s, with
#: bitwise the same exponents and error estimate (each run is the same
#: computation wherever it runs).
MIN_RUNS_PER_THREAD = 8


def _newton_threads(m: int) -> int:
    """Threads for ``m`` independent Newton runs: BLAS's current thread limit, at most one per 8 runs."""
    return max(1, min(blas_thread_limit(), os.cpu_count() or 1, m // MIN_RUNS_PER_THREAD))


class SparseChain:
    """Sparse polynomial Hill problem of a system with one harmonic, for any truncation.

    Parameters
    ----------
    system : PeriodicSystem
        A second-order system with ``bandwidth <= 1``.

    Notes
    -----
    Vectors are ordered coordinate-major: entry ``i (2N+1) + (k + N)`` holds
    coordinate ``i`` of harmonic ``k``.  Public arrays use the harmonic-major
    ``(2N+1, n, m)`` layout of :mod:`hill.structured`.
    """

    def __init__(self, system: PeriodicSystem):
        if system.order != 2 or system.bandwidth > 1:
            raise ValueError("the sparse chain needs a second-order system with bandwidth <= 1")
        self.system = system
        self.omega = system.omega
        self.n = system.n
        #: coefficient X_h as sparse matrices, h = -1, 0, 1
        self._coef = {name: [sp.csr_matrix(X) for X in system.fourier(name, 1)] for name in ("M", "C", "K")}
        self._levels: dict = {}

    @staticmethod
    def density(system: PeriodicSystem) -> float:
        """Share of nonzero entries in the mean ``M``, ``C``, ``K`` together.

        Parameters
        ----------
        system : PeriodicSystem

        Returns
        -------
        float
        """
        nz = np.zeros((system.n, system.n), dtype=bool)
        for name in system.coefficients:
            nz |= np.any(system.coefficients[name] != 0, axis=0)
        return float(nz.mean())

    # ------------------------------------------------------------ matrices
    def _pencil(self, N: int):
        """``(C0, C1, C2)`` data on one common CSC pattern, with the pattern."""
        if N in self._levels:
            return self._levels[N]
        K = 2 * N + 1
        m = np.arange(-N, N + 1)
        D = sp.diags(1j * m * self.omega)
        mats = [sp.csc_matrix((K * self.n, K * self.n), dtype=complex) for _ in range(3)]
        for h in (-1, 0, 1):
            S = sp.eye(K, K, k=-h, format="csr")  # row k, column m = k - h
            SD, SD2 = S @ D, S @ D @ D
            Mh, Ch, Kh = (self._coef[x][h + 1] for x in ("M", "C", "K"))
            mats[2] = mats[2] + sp.kron(Mh, S)
            mats[1] = mats[1] + sp.kron(Ch, S) + 2 * sp.kron(Mh, SD)
            mats[0] = mats[0] + sp.kron(Kh, S) + sp.kron(Ch, SD) + sp.kron(Mh, SD2)
        pattern = (abs(mats[0]) + abs(mats[1]) + abs(mats[2])).tocsc()
        pattern.sort_indices()
        rows = pattern.shape[0]
        cols = np.repeat(np.arange(rows), np.diff(pattern.indptr))
        keys = cols * rows + pattern.indices  # ascending: column-major order of CSC
        data = []
        for X in mats:
            X = X.tocoo()
            d = np.zeros(keys.size, dtype=complex)
            np.add.at(d, np.searchsorted(keys, X.col * rows + X.row), X.data)
            data.append(d)
        out = (pattern.indices.copy(), pattern.indptr.copy(), data, (K * self.n, K * self.n))
        self._levels[N] = out
        return out

    def _matrix(self, N: int, lam: complex, derivative: bool = False):
        indices, indptr, (d0, d1, d2), shape = self._pencil(N)
        data = d1 + (2 * lam) * d2 if derivative else d0 + lam * d1 + (lam * lam) * d2
        return sp.csc_matrix((data, indices, indptr), shape=shape)

    def _to_internal(self, Q):
        """(2N+1, n, m) harmonic-major -> (n (2N+1), m) coordinate-major."""
        return np.transpose(Q, (1, 0, 2)).reshape(-1, Q.shape[2])

    def _to_public(self, x, N):
        return np.transpose(x.reshape(self.n, 2 * N + 1, -1), (1, 0, 2))

    # ------------------------------------------------------------ Newton
    def newton(self, N: int, lam0, Q0, tol: float = 0.0) -> StructuredSolution:
        """Refine eigenpairs of the truncation ``N`` from starts, one sparse LU per step.

        Same contract as :func:`hill.structured.solve_structured`.

        Parameters
        ----------
        N : int
            Truncation.
        lam0 : array_like of complex, shape (m,)
            Start eigenvalues (unfolded: near the central copy).
        Q0 : array_like, shape (2N0+1, n, m)
            Start eigenvectors of any truncation ``N0``.
        tol : float, optional
            Accuracy wanted (see :func:`hill.structured.solve_structured`).

        Returns
        -------
        StructuredSolution
        """
        lam0 = np.array(lam0, dtype=complex)
        Y = self._to_internal(fit_harmonics(np.asarray(Q0, complex), N))
        m = lam0.size
        lam = lam0.copy()
        Z = np.zeros_like(Y)
        done = np.zeros(m, dtype=bool)
        remainder = np.zeros(m)
        iterations = 0
        eps = np.finfo(float).eps
        self._pencil(N)  # built once, before the threads read it

        def run(j):
            with np.errstate(all="ignore"):  # per thread: errstate is not inherited
                return self._one(N, lam0[j], Y[:, j], tol, eps)

        threads = _newton_threads(m)
        if threads > 1:
            with ThreadPoolExecutor(threads) as pool:
                runs = list(pool.map(run, range(m)))
        else:
            runs = [run(j) for j in range(m)]
        for j, (lam_j, y_j, z_j, done_j, rem_j, it) in enumerate(runs):
            lam[j], Y[:, j], Z[:, j], done[j], remainder[j] = lam_j, y_j, z_j, done_j, rem_j
            iterations = max(iterations, it)
        Q, Zq = self._to_public(Y, N), self._to_public(Z, N)
        V, W = _first_order_vectors(self, N, lam, Q, Zq)
        finite = np.all(np.isfinite(V.reshape(-1, m)), axis=0) & np.all(np.isfinite(W.reshape(-1, m)), axis=0)
        return StructuredSolution(lam, V, W, Q, Zq, done & finite & np.isfinite(lam), remainder, iterations)

    def _one(self, N, lam, y, tol, eps):
        y = y / np.linalg.norm(y)
        last = np.inf
        lu = None
        rem = 0.0
        ok = False
        it = 0
        for it in range(1, MAX_ITERATIONS + 1):
            try:
                lu = splu(self._matrix(N, lam), permc_spec=PERMC_SPEC, diag_pivot_thresh=DIAG_PIVOT_THRESH)
            except RuntimeError:  # exactly singular: lam is an eigenvalue to rounding
                lu = splu(self._matrix(N, lam * (1 + eps) + eps), permc_spec=PERMC_SPEC,
                          diag_pivot_thresh=DIAG_PIVOT_THRESH)
            x = lu.solve(self._matrix(N, lam, derivative=True) @ y)
            dot = np.vdot(y, x)
            step = -1.0 / dot
            if not np.isfinite(step):
                break
            scale = abs(lam) + N * self.omega + 1.0
            floor = STEP_EPS_FACTOR * eps * scale
            lam = lam + step
            nx = np.linalg.norm(x)
            if nx > 0 and np.isfinite(nx):
                y = x / nx
            a = abs(step)
            predicted = a * a / last if (np.isfinite(last) and a <= QUADRATIC_RATIO * last) else np.inf
            rem = 0.0 if a <= floor else min(predicted, a)
            # steps that stopped shrinking near the floor are the rounding
            # noise of an ill-conditioned eigenvalue: converged, with the
            # step itself as the remainder
            stagnant = np.isfinite(last) and a > STAGNATION_RATIO * last and a <= np.sqrt(eps) * scale
            last = a
            if a <= floor or predicted <= max(floor, REMAINDER_FRACTION * tol) or stagnant:
                ok = True
                break
            # one more step with the same factors before a new LU, when the
            # factors stay close enough to lam for the left vector below
            if a > FROZEN_MAX_SHIFT * scale:
                continue
            frozen = self._frozen_step(N, lu, lam, y, a, floor, tol)
            if frozen is None:
                continue
            lam, y, a2, bound = frozen
            last = a2
            if bound is not None:
                rem, ok = bound, True
                break
        z = np.conj(y)
        if lu is not None:
            for _ in range(LEFT_STEPS):
                z = lu.solve(z, trans="H")
                z = z / np.linalg.norm(z)
        return lam, y, z, ok and np.isfinite(lam), rem, it

    def _frozen_step(self, N, lu, lam, y, a, floor, tol):
        """A simplified Newton step with the factors of ``T(sigma)``, ``sigma`` the last point.

        ``lam <- lam - (y^H T(sigma)^-1 T(lam) y) / (y^H T(sigma)^-1 T'(lam) y)``,
        ``y <- T(sigma)^-1 T'(lam) y`` normalised: Newton's step with the
        derivative frozen, linear at the rate ``|lam - sigma|`` over the
        distance to the other eigenvalues.  Returns ``(lam, y, step, bound)``
        with ``bound`` the remainder when the iteration may stop (the step at
        the rounding floor, or a rate below :data:`FROZEN_MAX_RATE` whose
        geometric tail is below ``REMAINDER_FRACTION * tol``), else None; or
        None for a step that is not finite.
        """
        x = lu.solve(self._matrix(N, lam, derivative=True) @ y)
        d = lu.solve(self._matrix(N, lam) @ y)
        step = -np.vdot(y, d) / np.vdot(y, x)
        nx = np.linalg.norm(x)
        if not (np.isfinite(step) and np.isfinite(nx) and nx > 0):
            return None
        a2 = abs(step)
        rate = a2 / a
        tail = a2 * rate / (1.0 - rate) if rate < 1.0 else np.inf
        if a2 <= floor:
            bound = 0.0
        elif rate <= FROZEN_MAX_RATE and tail <= max(floor, REMAINDER_FRACTION * tol):
            bound = tail
        else:
            bound = None
        return lam + step, x / nx, a2, bound

    def eigenvector(self, N: int, lam: complex, steps: int = 2, seed: int = 0):
        """Right eigenvector near ``lam`` of the truncation ``N`` by inverse iteration.

        Parameters
        ----------
        N : int
        lam : complex
            An eigenvalue of the truncation (to rounding).
        steps : int, optional
            Inverse-iteration steps from a fixed random vector.
        seed : int, optional

        Returns
        -------
        ndarray, shape (2N+1, n)
            Harmonic-major, unit norm.
        """
        eps = np.finfo(float).eps
        shift = lam + 1e3 * eps * (abs(lam) + N * self.omega + 1.0)  # off the eigenvalue, inside its basin
        lu = splu(self._matrix(N, shift), permc_spec=PERMC_SPEC, diag_pivot_thresh=DIAG_PIVOT_THRESH)
        rng = np.random.default_rng(seed)
        y = rng.standard_normal(self.n * (2 * N + 1)) + 0j
        for _ in range(steps):
            y = lu.solve(y)
            y = y / np.linalg.norm(y)
        return self._to_public(y[:, None], N)[:, :, 0]

    # ------------------------------------------------------------ correction
    def _apply_block(self, mu, h, q):
        """``T_h(mu) q = mu^2 M_h q + mu C_h q + K_h q`` with the sparse coefficients."""
        M, C, K = (self._coef[x][h + 1] for x in ("M", "C", "K"))
        return (mu * mu) * (M @ q) + mu * (C @ q) + K @ q

    def _centre_lu(self, mu):
        """Sparse LU of ``T_0(mu)``, on the common pattern of ``M_0, C_0, K_0``."""
        if "centre" not in self._levels:
            M, C, K = (self._coef[x][1] for x in ("M", "C", "K"))
            pattern = (abs(M) + abs(C) + abs(K)).tocsc()
            pattern.sort_indices()
            rows = pattern.shape[0]
            keys = np.repeat(np.arange(rows), np.diff(pattern.indptr)) * rows + pattern.indices
            data = []
            for X in (M, C, K):
                X = X.tocoo()
                d = np.zeros(keys.size, dtype=complex)
                np.add.at(d, np.searchsorted(keys, X.col * rows + X.row), X.data)
                data.append(d)
            self._levels["centre"] = (pattern.indices, pattern.indptr, data, pattern.shape)
        indices, indptr, (dM, dC, dK), shape = self._levels["centre"]
        return splu(sp.csc_matrix(((mu * mu) * dM + mu * dC + dK, indices, indptr), shape=shape),
                    permc_spec=PERMC_SPEC)

    def truncation_correction(self, lam, Q, Z, denom, N: int) -> np.ndarray:
        """First-order truncation corrections; see :meth:`hill.structured.Chain.truncation_correction`.

        Parameters
        ----------
        lam : ndarray, shape (m,)
        Q, Z : ndarray, shape (2N+1, n, m)
            Right and left polynomial-form eigenvectors.
        denom : ndarray, shape (m,)
            The first-order ``w^H B v``.
        N : int

        Returns
        -------
        ndarray, shape (m,)
        """
        out = np.zeros(lam.size, dtype=complex)
        for j, l in enumerate(lam):
            total = 0.0
            for side, e_idx in ((1, -1), (-1, 0)):
                mu_O = l + 1j * self.omega * (N + 1) * side
                mu_e = l + 1j * self.omega * N * side
                q_e, z_e = Q[e_idx, :, j], Z[e_idx, :, j]
                rhs = self._apply_block(mu_e, side, q_e)
                try:
                    q_O = -self._centre_lu(mu_O).solve(rhs)
                except RuntimeError:
                    total = np.inf
                    break
                total = total + np.vdot(z_e, self._apply_block(mu_O, -side, q_O))
            out[j] = -total / denom[j]
        return out
