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
                         StructuredSolution, _first_order_vectors, _greedy_match, fit_harmonics)
from ._threads import blas_thread_limit, blas_threads_for
from .system import PeriodicSystem

__all__ = ["SparseChain", "SPARSE_MAX_DENSITY", "METHOD"]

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


#: How :meth:`SparseChain.newton` refines the starts: ``"newton"``, one
#: Newton run with its own sparse LU per step for each exponent, or
#: ``"block"``, :meth:`SparseChain.block_newton` (one LU per group of nearby
#: starts, shift-and-invert subspace iteration and Rayleigh-Ritz, then the
#: per-exponent stop rule).  The block method lost in time at equal
#: accuracy on the chain rotors of benchmarks/bench_large.py (docs/rotors.md,
#: "Large models"): at 52 coordinates, N = 3, from the same 99 starts and
#: serially, it took 57 LUs against 100 but 0.68-0.77 s against 0.12-0.16 s,
#: 0.56-0.64 s of it in the subspace steps, which need every member's
#: 2N + 1 harmonic copies (they lie omega apart, nearer the shift than the
#: other members) and as many steps again for the left vectors.
METHOD = "newton"

#: Block method: at most this many starts share one shift.
BLOCK_GROUP_SIZE = 4

#: Block method: starts share a shift ``sigma`` (their centre) only while
#: every eigenvalue outside the group's subspace (other starts and their
#: copies ``lam + i s omega``, the members' copies the basis does not hold)
#: is farther from ``sigma`` than the farthest member over this ratio: the
#: subspace iteration's contraction per step is about that ratio.
BLOCK_MAX_RATE = 0.3

#: Block method: basis columns per member at most (its vector and copies;
#: None: no limit).  A shift-and-invert step costs a sparse solve per column,
#: and a LU about 20-35 solves (200 coordinates, N = 3); a group of ``g``
#: saves ``g - 1`` LUs.  With 2 (and BLOCK_MAX_RATE 0.1) only starts much
#: nearer each other than omega group: 5 pairs of 99 starts at 52
#: coordinates, N = 3, in 0.16 s against the per-exponent Newton's 0.12 s.
BLOCK_COLUMNS = None

#: Block method: subspace steps at most for the right vectors; a member
#: still unsettled then takes its own Newton run (none at 52 coordinates).
BLOCK_ITERATIONS = 4

#: Block method: left-vector steps at most, and the turn ``1 - |z_old^H z|``
#: of the members' unit left vectors in a step below which they stop.  The
#: Ritz values settle long before the left vectors: after 4 steps the
#: conditions differed from the per-exponent Newton's by up to 24% at 52
#: coordinates, N = 3.
BLOCK_LEFT_ITERATIONS = 10
BLOCK_LEFT_TURN = 1e-10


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
        #: what :meth:`block_newton` did with each start ("single", "accepted"
        #: by the group's factors, or "fallback" to its own Newton run)
        self._block_stats: list = []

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
    def newton(self, N: int, lam0, Q0, tol: float = 0.0, method: str | None = None) -> StructuredSolution:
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
        method : {"newton", "block"}, optional
            Per-exponent Newton runs, or :meth:`block_newton`; default
            :data:`METHOD`.

        Returns
        -------
        StructuredSolution
        """
        method = METHOD if method is None else method
        if method == "block":
            return self.block_newton(N, lam0, Q0, tol)
        if method != "newton":
            raise ValueError(f"method must be 'newton' or 'block', not {method!r}")
        lam0 = np.array(lam0, dtype=complex)
        Y = self._to_internal(fit_harmonics(np.asarray(Q0, complex), N))
        m = lam0.size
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
        return self._solution(N, Y, runs)

    def _solution(self, N, Y, runs):
        """The :class:`StructuredSolution` of per-exponent results ``(lam, y, z, ok, remainder, steps)``."""
        m = len(runs)
        lam = np.zeros(m, dtype=complex)
        Y = Y.copy()
        Z = np.zeros_like(Y)
        done = np.zeros(m, dtype=bool)
        remainder = np.zeros(m)
        iterations = 0
        for j, (lam_j, y_j, z_j, done_j, rem_j, it) in enumerate(runs):
            lam[j], Y[:, j], Z[:, j], done[j], remainder[j] = lam_j, y_j, z_j, done_j, rem_j
            iterations = max(iterations, it)
        Q, Zq = self._to_public(Y, N), self._to_public(Z, N)
        V, W = _first_order_vectors(self, N, lam, Q, Zq)
        finite = np.all(np.isfinite(V.reshape(-1, m)), axis=0) & np.all(np.isfinite(W.reshape(-1, m)), axis=0)
        return StructuredSolution(lam, V, W, Q, Zq, done & finite & np.isfinite(lam), remainder, iterations)

    # ------------------------------------------------------------ block method
    def block_newton(self, N: int, lam0, Q0, tol: float = 0.0) -> StructuredSolution:
        """Refine eigenpairs with one sparse LU per group of nearby starts.

        Same contract as :meth:`newton`.  Starts are grouped by proximity
        (:meth:`_groups`); a group's members share the factors of
        ``T(sigma)``, ``sigma`` their centre, for a subspace shift-and-invert
        iteration on the first-order linearisation (``y <- T(sigma)^-1
        T'((sigma + theta) / 2) y`` for a Ritz pair ``(theta, y)``) over the
        members' vectors and their harmonic copies (``y'_k = y_{k+s}``, the
        copies ``lam + i s omega`` that lie near every class), with
        Rayleigh-Ritz of the quadratic problem projected on the orthonormal
        basis after each step.  Each member takes the Ritz pair nearest its
        start (centroid and value); the pair is accepted by the frozen-step
        rule of :meth:`_frozen_step` with the group's factors, else refined
        by the per-exponent Newton run.  Left vectors come from the same
        iteration with the adjoint factors and Rayleigh-Ritz of the adjoint
        problem.  Starts without a close enough neighbour take the
        per-exponent Newton run.
        """
        lam0 = np.array(lam0, dtype=complex)
        Y = self._to_internal(fit_harmonics(np.asarray(Q0, complex), N))
        m = lam0.size
        eps = np.finfo(float).eps
        self._pencil(N)
        self._coefficients(N)  # built once, before the threads read them
        groups = self._groups(N, lam0)

        def run(group):
            g, cols = group
            with np.errstate(all="ignore"):
                if len(g) > 1:
                    out = self._group(N, lam0[g], Y[:, g], cols, tol, eps)
                    if out is not None:
                        return out
                    self._block_stats.append(("fallback", len(g)))
                else:
                    self._block_stats.append(("single", 1))
                return [self._one(N, lam0[j], Y[:, j], tol, eps) for j in g]

        threads = _newton_threads(m)
        # the subspace steps' dense work (QR, Rayleigh-Ritz) is small: one
        # BLAS thread each, the runs on the threads
        with blas_threads_for(0):
            if threads > 1:
                with ThreadPoolExecutor(threads) as pool:
                    results = list(pool.map(run, groups))
            else:
                results = [run(g) for g in groups]
        runs = [None] * m
        for (g, _), res in zip(groups, results):
            for j, r in zip(g, res):
                runs[j] = r
        return self._solution(N, Y, runs)

    def _coefficients(self, N):
        """Sparse ``C0, C1, C2`` of the truncation ``N`` and their conjugate transposes."""
        key = ("coef", N)
        if key not in self._levels:
            indices, indptr, data, shape = self._pencil(N)
            C = [sp.csc_matrix((d, indices, indptr), shape=shape) for d in data]
            self._levels[key] = (C, [X.conj().T.tocsr() for X in C])
        return self._levels[key]

    def _groups(self, N, lam0):
        """Starts that share a shift, with the copies their subspace needs.

        Consecutive starts in frequency, at most :data:`BLOCK_GROUP_SIZE`,
        form a group when every copy ``lam + i s omega`` (``|s| <= N``) of
        another start is farther from their centre ``sigma`` than
        ``R = radius / BLOCK_MAX_RATE`` (``radius`` the largest distance of a
        member from ``sigma``), and the members' own copies within ``R`` (the
        subspace holds them) number at most ``(BLOCK_COLUMNS - 1)`` per
        member.  Returns ``(members, columns)`` with ``columns`` the pairs
        ``(member position, s)`` of the basis, members first.
        """
        m = lam0.size
        if m == 0:
            return []
        shifts = np.arange(-N, N + 1)
        copies = lam0[:, None] + 1j * self.omega * shifts[None, :]

        def columns(idx):
            sigma = lam0[idx].mean()
            radius = np.abs(lam0[idx] - sigma).max()
            R = radius / BLOCK_MAX_RATE
            others = np.ones(m, dtype=bool)
            others[idx] = False
            if others.any() and np.abs(copies[others] - sigma).min() <= R:
                return None
            d = np.abs(copies[idx] - sigma)
            own = [(a, int(s)) for a in range(len(idx)) for s in shifts[(d[a] <= R) & (shifts != 0)]]
            if BLOCK_COLUMNS is not None and len(own) > (BLOCK_COLUMNS - 1) * len(idx):
                return None
            return [(a, 0) for a in range(len(idx))] + own

        order = np.argsort(lam0.imag, kind="stable")
        groups, cur, cols = [], [int(order[0])], None
        for j in order[1:]:
            cand = cur + [int(j)]
            c = columns(cand) if len(cand) <= BLOCK_GROUP_SIZE else None
            if c is not None:
                cur, cols = cand, c
            else:
                groups.append((cur, cols or [(0, 0)]))
                cur, cols = [int(j)], None
        groups.append((cur, cols or [(0, 0)]))
        return groups

    def _lu(self, N, lam, eps):
        try:
            return splu(self._matrix(N, lam), permc_spec=PERMC_SPEC, diag_pivot_thresh=DIAG_PIVOT_THRESH)
        except RuntimeError:  # exactly singular: lam is an eigenvalue to rounding
            return splu(self._matrix(N, lam * (1 + eps) + eps), permc_spec=PERMC_SPEC,
                        diag_pivot_thresh=DIAG_PIVOT_THRESH)

    def _copies(self, N, Y, lam, cols):
        """Basis columns ``(member, s)``: harmonic copies ``y'_k = y_{k+s}`` of the member's vector
        (coordinate-major), with the values ``lam + i s omega``."""
        K, n = 2 * N + 1, self.n
        Yr = Y.reshape(n, K, -1)
        X = np.zeros((n, K, len(cols)), dtype=complex)
        theta = np.zeros(len(cols), dtype=complex)
        for c, (a, s) in enumerate(cols):
            if s >= 0:
                X[:, : K - s, c] = Yr[:, s:, a]
            else:
                X[:, -s:, c] = Yr[:, : K + s, a]
            theta[c] = lam[a] + 1j * self.omega * s
        return X.reshape(n * K, len(cols)), theta

    @staticmethod
    def _basis(X):
        """Orthonormal basis of the columns of ``X`` (rank-revealing QR), or None."""
        from scipy.linalg import qr

        if not np.all(np.isfinite(X)):
            return None
        Qb, R, _ = qr(X, mode="economic", pivoting=True)
        d = np.abs(np.diag(R))
        if d.size == 0 or d[0] == 0:
            return None
        return Qb[:, : int(np.sum(d > 1e-12 * d[0]))]

    @staticmethod
    def _ritz(Qb, C):
        """Eigenpairs of ``C0 + lam C1 + lam^2 C2`` projected on the orthonormal ``Qb`` (companion form)."""
        p = Qb.shape[1]
        P = [Qb.conj().T @ (X @ Qb) for X in C]
        A = np.zeros((2 * p, 2 * p), dtype=complex)
        A[:p, p:] = np.eye(p)
        A[p:, :p] = -P[0]
        A[p:, p:] = -P[1]
        A[p:] = np.linalg.solve(P[2], A[p:])
        theta, c = np.linalg.eig(A)
        V = Qb @ c[:p]
        nv = np.linalg.norm(V, axis=0)
        return theta, V / np.where(nv > 0, nv, 1.0)

    def _centroid(self, N, X):
        e = (np.abs(X) ** 2).reshape(self.n, 2 * N + 1, -1).sum(axis=0)
        return np.arange(-N, N + 1) @ e / np.maximum(e.sum(axis=0), np.finfo(float).tiny)

    def _subspace(self, N, lu, sigma, X, theta, C, lam_ref, cen_ref, adjoint=False):
        """One shift-and-invert step on the columns ``X`` (values ``theta``), then Rayleigh-Ritz.

        Returns the Ritz pairs nearest ``sigma`` (as many as the basis has
        columns) and, for each reference ``(lam_ref, cen_ref)``, the index of
        the Ritz pair matched to it; None on a breakdown.  ``adjoint``: the
        same for the left vectors (``T(lam)^H z = 0``).
        """
        mu = 0.5 * (sigma + theta)
        if adjoint:
            F = C[1] @ X + (C[2] @ X) * (2 * np.conj(mu))[None, :]
            Xn = lu.solve(np.asfortranarray(F), trans="H")
        else:
            F = C[1] @ X + (C[2] @ X) * (2 * mu)[None, :]
            Xn = lu.solve(np.asfortranarray(F))
        p = X.shape[1]
        Qb = self._basis(Xn)
        if Qb is None:
            return None
        try:
            vals, V = self._ritz(Qb, C)
        except np.linalg.LinAlgError:
            return None
        if adjoint:
            vals = np.conj(vals)  # the adjoint's eigenvalues are conj(lam)
        ok = np.flatnonzero(np.isfinite(vals))
        near = ok[np.argsort(np.abs(vals[ok] - sigma), kind="stable")[: min(p, Qb.shape[1])]]
        if near.size < lam_ref.size:
            return None
        vals, V = vals[near], V[:, near]
        cost = np.abs(vals[None, :] - lam_ref[:, None]) / self.omega
        if cen_ref is not None:
            cost = cost + np.abs(self._centroid(N, V)[None, :] - cen_ref[:, None])
        return vals, V, _greedy_match(cost)

    def _group(self, N, lam_g, Yg, cols, tol, eps):
        """Block refinement of one group (see :meth:`block_newton`); a list of per-member results, or None.

        A member's Ritz value moves from step to step like a linear
        iteration's: it is accepted under the rule of :meth:`_frozen_step`
        (a move at the rounding floor, or a rate below
        :data:`FROZEN_MAX_RATE` whose geometric tail is below
        ``REMAINDER_FRACTION * tol``, the tail being its remainder); a member
        that the subspace steps leave unsettled tries frozen steps with the
        group's factors, then its own Newton run from its Ritz pair.
        """
        g = lam_g.size
        C, CH = self._coefficients(N)
        sigma = lam_g.mean()
        lu = self._lu(N, sigma, eps)
        Yg = Yg / np.linalg.norm(Yg, axis=0)
        cen0 = self._centroid(N, Yg)
        X, theta = self._copies(N, Yg, lam_g, cols)
        lam = lam_g.copy()
        move = last = np.full(g, np.inf)
        settled = np.zeros(g, dtype=bool)
        bound = np.zeros(g)
        it = 0
        for it in range(1, BLOCK_ITERATIONS + 1):
            out = self._subspace(N, lu, sigma, X, theta, C, lam, cen0)
            if out is None:
                return None
            theta, X, match = out
            new = theta[match]
            move = np.abs(new - lam)
            lam = new
            floor = STEP_EPS_FACTOR * eps * (np.abs(lam) + N * self.omega + 1.0)
            with np.errstate(all="ignore"):
                rate = move / last
                tail = np.where(rate < 1.0, move * rate / (1.0 - rate), np.inf)
            at_floor = move <= floor
            geometric = np.isfinite(last) & (rate <= FROZEN_MAX_RATE) & (tail <= np.maximum(floor, REMAINDER_FRACTION * tol))
            now = ~settled & (at_floor | geometric)
            bound[now] = np.where(at_floor, 0.0, tail)[now]
            settled |= now
            # the first step changes the basis (copies made by shifting
            # harmonics): its move is no rate's measure
            last = move if it > 1 else np.full(g, np.inf)
            if settled.all():
                break
        Y = X[:, match]
        # left vectors: the same iteration on the adjoint, each column's step
        # taken at the right Ritz value nearest its own (the accurate ones),
        # from a fixed random block (from the conjugate right Ritz vectors the
        # conditions |z^H T' y| / (|z| |T' y|) after 4 steps were all wrong
        # at 52 coordinates), until the members' left vectors turn by less
        # than BLOCK_LEFT_TURN in a step
        rng = np.random.default_rng(0)
        Zb, thz = rng.standard_normal(X.shape) + 0j, theta.copy()
        Z = None
        for _ in range(BLOCK_LEFT_ITERATIONS):
            out = self._subspace(N, lu, sigma, Zb, thz, CH, lam, None, adjoint=True)
            if out is None:
                return None
            vals, Zb, zmatch = out
            Zn = Zb[:, zmatch] / np.linalg.norm(Zb[:, zmatch], axis=0)
            turn = 1.0 - np.abs(np.sum(Z.conj() * Zn, axis=0)) if Z is not None else np.inf
            Z = Zn
            if np.all(turn <= BLOCK_LEFT_TURN):
                break
            thz = theta[np.argmin(np.abs(vals[:, None] - theta[None, :]), axis=1)]
        results = []
        for j in range(g):
            # frozen steps only for members the subspace steps left
            # unsettled: tried on all, as a polish, they moved a settled
            # member of the slow pair at 52 coordinates (|lam| = 5, 0.03 from
            # its partner) by 6.5e-10 and accepted it with a remainder of
            # 1e-14, where the per-exponent Newton agreed with the Ritz value
            # to 5e-12: the one-sided correction of a frozen step is biased
            # when another eigenvalue is as near the shift
            lam_j, y = lam[j], Y[:, j]
            steps = 0
            if not settled[j]:
                floor = STEP_EPS_FACTOR * eps * (abs(lam_j) + N * self.omega + 1.0)
                a = max(move[j], floor)
                for steps in range(1, 3):
                    frozen = self._frozen_step(N, lu, lam_j, y, a, floor, tol)
                    if frozen is None:
                        break
                    lam_f, y_f, a, b = frozen
                    if b is not None:
                        lam_j, y, bound[j], settled[j] = lam_f, y_f, b, True
                        break
            if not settled[j]:
                # its own Newton run from the Ritz pair, left vector included
                results.append(self._one(N, lam[j], Y[:, j], tol, eps))
                self._block_stats.append(("fallback", 1))
                continue
            z = Z[:, j]
            results.append((lam_j, y, z, bool(np.isfinite(lam_j)), bound[j], it + steps))
            self._block_stats.append(("accepted", 1))
        return results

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
