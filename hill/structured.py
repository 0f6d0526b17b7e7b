"""Structured Hill solver: the wanted eigenpairs by Newton on the block-tridiagonal Hill problem.

Writing the Floquet solution as ``q(t) = exp(lam t) sum_k q_k exp(i k omega t)``,
``k = -N..N``, turns the system into the block-banded *polynomial* eigenproblem

    sum_m T_{km}(lam) q_m = 0,
    T_{km}(lam) = sum_p (lam + i m omega)^p X^(p)_{k-m},

with ``X = (K, C, M)`` for ``M q'' + C q' + K q = 0`` (``n`` rows a harmonic,
half the first-order state) and ``X = (A, -I)`` for ``x' = A x``.  It has
exactly the eigenvalues of the truncated first-order Hill pencil: the
velocity harmonics are ``(lam + i k omega) q_k`` in every truncated block.

For coefficients with one harmonic ``T`` is block-tridiagonal, and its two
chains ``k > 0`` and ``k < 0`` meet only at ``k = 0``.  They are eliminated
from the edges inward (the *matrix continued fraction*),

    E_N = T_NN,  E_j = T_jj - T_{j,j+1} E_{j+1}^-1 T_{j+1,j},
    S(lam) = T_00 - sum_{sides} T_{0,1} E_1^-1 T_{1,0},

which is a block LU factorisation of ``T(lam)`` in ``O(N n^3)`` work: it
solves ``T(lam) x = b`` and ``T(lam)^H z = c`` for any right-hand side.
Each wanted eigenpair is refined from its own start ``(lam, Y)`` by nonlinear
inverse iteration on the whole truncated vector,

    x = T(lam)^-1 T'(lam) Y,   lam <- lam - 1 / (Y^H x),   Y <- x / |x|,

which is Newton's method on ``T(lam) Y = 0, Y^H Y = 1``: quadratic, with a
basin set by the distance to the other eigenvalues of the truncation.  (On
the central block alone, ``S(lam) v = 0``, the same iteration is slowed by
the poles of ``S``, the eigenvalues of the chains, which sit next to the
roots at every combination resonance.)  All exponents are iterated as one
batch.  Starts crowded closer than their error (with the other classes'
copies) are solved jointly in the first iteration: the problem is projected
on the span of their Newton vectors and their neighbours' shift-and-invert
images (Rayleigh-Ritz, no further factorisation), so that two of them cannot
converge to one eigenpair (``clusters`` of :func:`solve_structured`).

The result is verified, never assumed: :mod:`hill.solver` accepts the
eigenpairs only when every iteration converged and the ``s`` eigenpairs are
distinct classes whose eigenvector centroids lie within one harmonic of zero
and spread over less than one (:func:`hill.selection.central_classes`);
otherwise it repairs the starts once (:func:`ritz_pairs` for two starts that
fell into one class) and then falls back to the dense eigen-decomposition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .selection import shifted_copy
from .system import PeriodicSystem

__all__ = ["Chain", "StructuredSolution", "fit_harmonics", "mean_start", "ritz_pairs", "solve_structured"]

#: Newton steps allowed before the structured solve gives up on an exponent
#: (the caller then falls back to the dense path).  From a neighbouring
#: point or level the iteration converges in 2-3 steps, from the mean system
#: at a few per cent modulation in 4-6.
MAX_ITERATIONS = 8

#: An exponent has converged when its Newton step is below this many machine
#: epsilons times the pencil scale ``|lam| + N omega + 1`` (the rounding level
#: of the eigenvalue itself).
STEP_EPS_FACTOR = 64.0

#: A step at most this fraction of the one before is in the fast regime,
#: where the next step is bounded by ``e_k^2 / e_{k-1}``; when that bound is
#: below the rounding level the iteration stops without taking the step (and
#: the bound is reported as the remainder).
QUADRATIC_RATIO = 1e-2

#: The iteration may stop when the bound on the step not taken is below this
#: fraction of the requested tolerance: the bound enters the error estimate,
#: where it then costs at most a thousandth of the tolerance.
REMAINDER_FRACTION = 1e-3

#: Work-array shapes a chain keeps (one per truncation and batch size met).
WORKSPACES = 16

#: Inverse-iteration steps for the left eigenvectors, with factors at an
#: eigenvalue converged to rounding or nearly: each step damps every other
#: left eigenvector by the last Newton step over its distance.  One step was
#: enough for the driveline (the tests compare the resulting corrections with
#: the dense path's to 1e-9), but not for a 28-DOF beam rotor, whose dense
#: spectrum of copies puts other eigenvalues within 1e-3 omega: there the
#: condition numbers of one step were up to 100 times the dense path's (and
#: the rounding estimate with them); three steps agree with it to 1e-6.
LEFT_STEPS = 3


#: Newton iterations in which a cluster of starts (``clusters`` of
#: :func:`solve_structured`) is solved jointly by Rayleigh-Ritz; after them
#: its members, now distinct eigenpairs to about the square of their start
#: error, go on separately.  One was enough for the driveline at f0 = 1
#: (sixteen exponents within 0.005 omega, starts from the previous level
#: 1.4e-3 omega off: 2-3 iterations in all, every class found).
CLUSTER_ITERATIONS = 1

#: A cluster is left to separate Newton runs when each member's first
#: Newton step is below this fraction of its distance to the cluster's other
#: points: Newton's basin around an eigenvalue reaches about half-way to the
#: next, and a step well inside it is in the regime of its own root (the
#: 9-DOF random systems' near-degenerate pairs at 0.004 omega, warm from 1%
#: away: steps of 1e-4 omega).  Only speed depends on it.  Measured on the
#: Fig. 4(d) row at 5 deg (400 points, warm along the row): 7.0 / 6.3 / 5.7 /
#: 5.6 ms a point at 0.1 / 0.2 / 0.3 / 0.5, 4 points with a failed
#: structured attempt at each (17 without clusters); on the coarse 40 x 5
#: rows (steps of 0.1 in f0) 14 / 15 / 15 at 0.1 / 0.3 / 0.5.
CLUSTER_SAFE_STEP = 0.3

#: A real system's conjugate pair whose members are both solved (they start
#: near the real axis or the strip edge, where a real multiplier may form,
#: ``hill.solver.SELF_CONJUGATE_BAND``) is split after the first Newton step
#: when each member's distance from that line (half the folded distance to its
#: own conjugate) exceeds this many times its step: the step is the start's
#: error to first order and the next iterate is within about its square, so
#: the eigenvalue cannot reach the line, and the second member is the mirror
#: of the first (``conj(lam)``, ``Y'_k = conj(Y_-k)``) instead of a Newton run
#: of its own.  Only speed depends on it: a wrong split fails the class check.
PAIR_SPLIT = 10.0

#: Two starts whose Newton runs crawl towards a near-double root converge
#: linearly, at about half the error a step, to the pair's midpoint instead
#: of its two roots.  This happens where a complex pair meets the real axis
#: or the strip edge (a conjugate pair left both solved iterates as an exact
#: mirror image, since Newton's method commutes with conjugation for a real
#: system, and cannot reach two distinct real multipliers) and where two
#: real multipliers are about to meet: on Fig. 4(d)'s -1 curves near f0 = 1
#: and 4, in about 25 of the tracer's 850 analyses, which then ran out of
#: iterations and went to the dense path at ten times the cost.  From the
#: third step on, two iterating starts whose steps both shrank by less than
#: this ratio, each the other's nearest (folded) within ``PAIR_REACH`` omega,
#: are solved jointly: Rayleigh-Ritz on their two Newton vectors
#: (:func:`_pair_steps`), which resolves the two roots where they are
#: distinct, or returns the conjugate pair.  (At the second step a cold start
#: from the mean system may still be finding its basin: the 9-DOF random
#: system with constant mass lost two of its eighteen exponents when paired
#: there.)  Only speed depends on it: a converging iteration contracts by
#: 1e-2 or less a step.
PAIR_STALL = 0.1

#: ... when the two starts (the second shifted next to the first) lie within
#: this fraction of omega: twice the band within which both members of a
#: conjugate pair are solved (``hill.solver.SELF_CONJUGATE_BAND``), the
#: farthest apart that the two sides of one line start.
PAIR_REACH = 0.1

#: A cluster's Ritz pairs go to its points by centroid distance plus value
#: distance over this fraction of omega: copies of one class differ by one
#: harmonic in centroid, near-degenerate classes by a few thousandths of
#: omega in value, and a start is off by up to a few hundredths.
CLUSTER_MATCH_SCALE = 0.02


class Chain:
    """Block LU factorisation of the block-tridiagonal polynomial Hill problem.

    Parameters
    ----------
    system : PeriodicSystem
        A system whose coefficients carry at most one harmonic
        (``bandwidth <= 1``).  With more harmonics the chains couple across
        zero (``1`` to ``-1`` for a bandwidth of 2) and the central block
        would have to hold ``bandwidth`` harmonics; such systems take the
        dense path.

    Notes
    -----
    Vectors are kept as a centre ``(b, n)`` (harmonic 0) and sides
    ``(N, 2, b, n)``: level ``j - 1``, side 0 harmonic ``j``, side 1
    harmonic ``-j``; ``b`` runs over the batch of exponents.
    """

    def __init__(self, system: PeriodicSystem):
        if system.bandwidth > 1:
            raise ValueError(f"the structured chain needs bandwidth <= 1, got {system.bandwidth}")
        self.system = system
        self.omega = system.omega
        if system.order == 2:
            coef = [system.fourier(name, 1) for name in ("K", "C", "M")]
            self.n = system.n
        else:
            A = system.fourier("A", 1)
            I = np.zeros_like(A)
            I[1] = -np.eye(A.shape[1])
            coef = [A, I]
            self.n = A.shape[1]
        #: X^(p)_h as (P, 3, n, n), index h + 1
        self.coef = np.stack(coef)
        self.P = len(coef)
        self._workspace: dict = {}

    # ------------------------------------------------------------ blocks
    def _at(self, mu, h):
        """``T_h(mu)`` for ``mu`` of shape (2, m) and one harmonic per side ``h`` (2,)."""
        n, P = self.n, self.P
        pw = np.ones(mu.shape + (P,), dtype=complex)  # (2, m, P)
        for p in range(1, P):
            pw[..., p] = pw[..., p - 1] * mu
        X = self.coef[:, np.asarray(h) + 1].reshape(P, 2, n * n).transpose(1, 0, 2)
        return np.matmul(pw, X).reshape(mu.shape + (n, n))

    def factor(self, lam: np.ndarray, N: int) -> dict:
        """Block LU factors of ``T(lam)`` for a batch ``lam`` (b,).

        Level ``j`` of side ``+`` holds harmonic ``j``, of side ``-``
        harmonic ``-j``: ``D_j = T_0(mu_{+-j})``, ``L_j = T_{+-1}(mu_{+-(j-1)})``
        (row ``+-j``, column ``+-(j-1)``), ``U_j = T_{-+1}(mu_{+-j})``.

        Returns
        -------
        dict
            ``S`` (b, n, n), per level ``Einv``, ``X = Einv L`` and ``U``
            (N, 2, b, n, n), and ``lam`` (for :meth:`apply_derivative`).
        """
        n, P = self.n, self.P
        b = lam.size
        j = np.arange(0, N + 1)[:, None] * np.array([1, -1])[None, :]  # (N+1, 2)
        mu = lam[None, None, :] + (1j * self.omega) * j[:, :, None]  # (N+1, 2, b)
        pw = np.empty(mu.shape + (P,), dtype=complex)
        pw[..., 0] = 1.0
        for p in range(1, P):
            pw[..., p] = pw[..., p - 1] * mu
        # every block as a plain 2-D product (BLAS), rows (level, side, b),
        # columns the n x n entries, written into work arrays kept per shape
        # (see _work); the derivative T'(lam) is never formed (apply_derivative
        # multiplies by the coefficients instead)
        coef = self.coef.reshape(P, 3, n * n)
        work = self._work(N, b)

        def blocks(out, rows, h_up, h_dn):
            flat = out.reshape(N, 2, b, n * n)
            np.matmul(rows[:, 0], coef[:, h_up], out=flat[:, 0])
            np.matmul(rows[:, 1], coef[:, h_dn], out=flat[:, 1])
            return out

        D = blocks(work["DD"], pw[1:], 1, 1)  # T_0 at harmonic +-j
        L = blocks(work["LL"], pw[:-1], 2, 0)  # T_{+-1} at harmonic +-(j-1)
        U = blocks(work["UU"], pw[1:], 0, 2)  # T_{-+1} at harmonic +-j
        S = (pw[0, 0] @ coef[:, 1]).reshape(b, n, n)
        Einv, X = work["Einv"], work["X"]
        for i in range(N - 1, -1, -1):
            E = D[i] if i == N - 1 else D[i] - below
            Einv[i] = np.linalg.inv(E)
            np.matmul(Einv[i], L[i], out=X[i])
            below = U[i] @ X[i]
        if N:
            S = S - below[0] - below[1]
        return {"S": S, "Einv": Einv, "X": X, "U": U, "N": N, "lam": lam}

    def _work(self, N: int, b: int, kind: str = "factor") -> dict:
        """Work arrays of :meth:`factor` for ``N`` levels and a batch of ``b``, kept.

        Freshly allocated arrays of a few hundred kB are mapped anew by the
        C allocator and page-faulted on every call, which measured as half
        the time of a factorisation (1.4 ms against 0.66 ms at N = 5, 14
        exponents, 9 DOF); reusing them removes that.  The factors returned
        by :meth:`factor` are therefore views, valid until the next call with
        the same ``(N, b)``.
        """
        key = (kind, N, b)
        work = self._workspace.get(key)
        if work is None:
            shape = (N, 2, b, self.n, self.n)
            names = ("Einv", "X", "DD", "LL", "UU") if kind == "factor" else ("Einv", "X", "U")
            work = {name: np.empty(shape, complex) for name in names}
            if len(self._workspace) > WORKSPACES:
                self._workspace.clear()
            self._workspace[key] = work
        return work

    # ------------------------------------------------------------ vectors
    @staticmethod
    def _mv(A, x):
        return np.matmul(A, x[..., None])[..., 0]

    def _derivative_coef(self):
        """``X^(p)_h`` for ``p >= 1`` as (3, (P-1) n, n): block ``p`` the transpose (rows of :meth:`apply_derivative`)."""
        d = self._workspace.get("dcoef")
        if d is None:
            n = self.n
            d = np.ascontiguousarray(np.transpose(self.coef[1:], (1, 0, 3, 2)).reshape(3, (self.P - 1) * n, n))
            self._workspace["dcoef"] = d
        return d

    def apply_derivative(self, f, y0, ys):
        """``T'(lam) y`` for the vector (centre ``y0``, sides ``ys``), ``lam`` of the factors ``f``.

        ``T'_{k-m}(mu_m) = sum_p p mu_m^(p-1) X^(p)_{k-m}``: the vector's
        harmonics are weighted by ``p mu_m^(p-1)`` and multiplied by the
        constant coefficients, one product per harmonic offset ``k - m``.
        """
        N, P, n = f["N"], self.P, self.n
        K = 2 * N + 1
        Y = _join(y0, ys, N).transpose(0, 2, 1)  # (K, b, n)
        mu = f["lam"][None, :] + (1j * self.omega) * np.arange(-N, N + 1)[:, None]  # (K, b)
        Yw = np.empty(Y.shape[:2] + (P - 1, n), dtype=complex)
        Yw[:, :, 0] = Y
        for p in range(2, P):
            Yw[:, :, p - 1] = (p * mu ** (p - 1))[..., None] * Y
        Yw = Yw.reshape(K, -1, (P - 1) * n)
        dcoef = self._derivative_coef()
        out = Yw @ dcoef[1]
        if N:
            out[1:] += Yw[:-1] @ dcoef[2]  # row m + 1 from column m
            out[:-1] += Yw[1:] @ dcoef[0]  # row m - 1 from column m
        return _split(out.transpose(0, 2, 1), N)

    def solve(self, f, b0, bs):
        """``x = T(lam)^-1 b`` from the factors (``S`` solved by LU)."""
        mv = self._mv
        N = f["N"]
        if N == 0:
            return _safe_solve(f["S"], b0), bs
        Einv, X, U = f["Einv"], f["X"], f["U"]
        w = np.empty_like(bs)  # Einv_i r_i, kept for the back substitution
        r = bs[N - 1]
        for i in range(N - 1, -1, -1):
            w[i] = mv(Einv[i], r)
            if i:
                r = bs[i - 1] - mv(U[i], w[i])
        red = mv(U[0], w[0])
        x0 = _safe_solve(f["S"], b0 - red[0] - red[1])
        xs = np.empty_like(bs)
        prev = np.broadcast_to(x0[None], (2,) + x0.shape)
        for i in range(N):
            xs[i] = w[i] - mv(X[i], prev)
            prev = xs[i]
        return x0, xs

    def solve_adjoint(self, f, c0, cs):
        """``z = T(lam)^-H c`` from the same factors."""
        mv = self._mv
        N = f["N"]
        # the conjugate transposes, formed once per set of factors (the left
        # vectors take several steps with the same ones)
        fh = f.get("adjoint")
        if fh is None:
            H = lambda A: np.conj(np.swapaxes(A, -1, -2))
            fh = {key: H(f[key]) for key in (("S",) if N == 0 else ("S", "X", "Einv", "U"))}
            if isinstance(f, dict):
                f["adjoint"] = fh
        SH = fh["S"]
        if N == 0:
            return _safe_solve(SH, c0), cs
        XH, EH, UH = fh["X"], fh["Einv"], fh["U"]
        t = np.empty_like(cs)
        t[N - 1] = cs[N - 1]
        for i in range(N - 2, -1, -1):
            t[i] = cs[i] - mv(XH[i + 1], t[i + 1])
        red = mv(XH[0], t[0])
        z0 = _safe_solve(SH, c0 - red[0] - red[1])
        zs = np.empty_like(cs)
        prev = np.broadcast_to(z0[None], (2,) + z0.shape)
        for i in range(N):
            zs[i] = mv(EH[i], t[i] - mv(UH[i], prev))
            prev = zs[i]
        return z0, zs

    # ------------------------------------------------------------ correction
    def truncation_correction(self, lam, Q, Z, denom, N: int) -> np.ndarray:
        """First-order truncation corrections of eigenpairs of the truncation ``N``.

        The same quantity as :func:`hill.correction.truncation_corrections`
        (the outer harmonics ``+-(N+1)`` eliminated to first order), in the
        ``n x n`` polynomial form: with ``O = +-(N+1)`` and ``e = +-N``,
        ``q_O = -T_0(mu_O)^-1 T_{O-e}(mu_e) q_e`` and
        ``dlam = -+sum_sides z_e^H T_{e-O}(mu_O) q_O / denom`` (minus for
        second order, whose first-order pencil rows are ``-T``).  The
        velocity harmonics of the first-order form are ``mu q`` exactly, so
        both forms give the same numbers.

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
        side = np.array([1, -1])
        mu_O = lam[None, :] + (1j * self.omega * (N + 1)) * side[:, None]  # (2, m)
        mu_e = lam[None, :] + (1j * self.omega * N) * side[:, None]
        T_out = self._at(mu_e, side)  # row O, column e
        T_oo = self._at(mu_O, np.zeros(2, dtype=int))
        T_in = self._at(mu_O, -side)  # row e, column O
        q_e = np.stack([Q[-1], Q[0]]).transpose(0, 2, 1)  # (2, m, n)
        z_e = np.stack([Z[-1], Z[0]]).transpose(0, 2, 1)
        q_O = -np.linalg.solve(T_oo, np.matmul(T_out, q_e[..., None]))
        num = np.matmul(z_e.conj()[..., None, :], np.matmul(T_in, q_O))[..., 0, 0]
        sign = -1.0 if self.system.order == 2 else 1.0
        return sign * num.sum(axis=0) / denom


def _split(Q, N):
    """(2N+1, n, b) harmonic-ordered blocks to a centre (b, n) and sides (N, 2, b, n)."""
    y0 = Q[N].T
    ys = np.stack([Q[N + 1 :], Q[N - 1 :: -1]], axis=1).transpose(0, 1, 3, 2) if N else np.zeros((0, 2) + y0.shape, complex)
    return np.ascontiguousarray(y0), np.ascontiguousarray(ys)


def _join(y0, ys, N):
    """Inverse of :func:`_split`."""
    out = np.empty((2 * N + 1,) + y0.shape[::-1], dtype=complex)
    out[N] = y0.T
    if N:
        out[N + 1 :] = np.transpose(ys[:, 0], (0, 2, 1))
        out[N - 1 :: -1] = np.transpose(ys[:, 1], (0, 2, 1))
    return out


def fit_harmonics(Q: np.ndarray, N: int) -> np.ndarray:
    """Harmonic blocks ``(2N0+1, n, m)`` padded with zeros, or cut, to ``(2N+1, n, m)``."""
    N0 = (Q.shape[0] - 1) // 2
    if N0 == N:
        return Q
    out = np.zeros((2 * N + 1,) + Q.shape[1:], dtype=complex)
    k = min(N0, N)
    out[N - k : N + k + 1] = Q[N0 - k : N0 + k + 1]
    return out


@dataclass(frozen=True)
class StructuredSolution:
    """Eigenpairs of the truncated problem from :func:`solve_structured`.

    Attributes
    ----------
    eigenvalues : ndarray, shape (m,)
        Unfolded eigenvalues of the truncated Hill problem.
    V, W : ndarray, shape (2N+1, s, m)
        Right and left eigenvectors of the first-order Hill pencil as the
        dense path defines them (exponential basis, ``k = -N..N``).
    Q, Z : ndarray, shape (2N+1, n, m)
        Right and left eigenvectors of the polynomial form.
    converged : ndarray of bool, shape (m,)
    remainder : ndarray, shape (m,)
        Bound on the Newton step not taken (zero if the last one was at the
        rounding level).
    iterations : int
        Newton steps taken (the largest over the exponents).
    """

    eigenvalues: np.ndarray
    V: np.ndarray
    W: np.ndarray
    Q: np.ndarray
    Z: np.ndarray
    converged: np.ndarray
    remainder: np.ndarray
    iterations: int


def _safe_solve(A, b):
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.empty_like(b)
        for i in range(A.shape[0]):
            try:
                out[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                # exactly singular (an exact eigenvalue): shift by rounding,
                # which is what inverse iteration wants
                Ai = A[i] + np.eye(A.shape[1]) * (np.finfo(float).eps * max(1.0, np.abs(A[i]).max()))
                out[i] = np.linalg.solve(Ai, b[i])
        return out


def mean_start(system: PeriodicSystem):
    """Eigenpairs of the mean (time-averaged) system: cold starts.

    Returns
    -------
    lam : ndarray, shape (s,)
    Q : ndarray, shape (1, n, s)
        Displacement (second order) or state (first order) part of each
        eigenvector, as the single harmonic 0.
    """
    H = system.bandwidth
    if system.order == 2:
        n = system.n
        M0, C0, K0 = (system.fourier(x, H)[H] for x in ("M", "C", "K"))
        A = np.zeros((2 * n, 2 * n), dtype=complex)
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -np.linalg.solve(M0, K0)
        A[n:, n:] = -np.linalg.solve(M0, C0)
        lam, Z = np.linalg.eig(A)
        v = Z[:n]
    else:
        lam, v = np.linalg.eig(system.fourier("A", H)[H])
    return lam, (v / np.linalg.norm(v, axis=0, keepdims=True))[None]


def solve_structured(chain: Chain, N: int, lam0, Q0, tol: float = 0.0, clusters=None, pairs=None) -> StructuredSolution:
    """Refine eigenpairs of the truncation ``N`` from starts ``(lam0, Q0)``.

    Parameters
    ----------
    chain : Chain or hill.structured_sparse.SparseChain
    N : int
        Truncation.
    lam0 : array_like of complex, shape (m,)
        Start eigenvalues (unfolded: near the central copy).
    Q0 : array_like, shape (2N0+1, n, m)
        Start eigenvectors of any truncation ``N0`` (padded or cut to ``N``).
    tol : float, optional
        Accuracy wanted of the exponents: the iteration may stop once the
        bound on the step not taken is below ``REMAINDER_FRACTION * tol``
        (default 0: only at the rounding level).  The bound is reported as
        ``remainder``.
    clusters : list of tuple or callable, optional
        Crowded groups of starts solved jointly (dense chain only): each
        ``(members, lam_x, Q_x, hosts[, near])`` holds the indices of its starts,
        and the values ``(e,)`` and vectors ``(2N+1, n, e)`` of the other
        points of the truncated spectrum expected near them (copies of other
        classes), each iterated with the factors of start ``hosts[i]``
        (``Q_x`` may be a callable returning them, called only when the
        joint step is taken), and optionally each member's distance to the
        nearest other point (computed from the values otherwise).  A
        callable is a plan: called once with the first Newton steps'
        moduli ``(m,)``, it returns the clusters.
        While all its members iterate, a cluster's new vectors (the members'
        Newton vectors and the extra points' shift-and-invert images) span a
        subspace on which the problem is projected (Rayleigh-Ritz); its
        members take the Ritz pairs whose centroids are nearest zero, one
        each, so that two of them cannot converge to one eigenpair.
    pairs : sequence of (int, int), optional
        Positions ``(i, j)`` of starts that are each other's conjugates (a
        real system's pair near the real axis or the strip edge, dense
        chain only): after the first Newton step ``j`` becomes the mirror of
        ``i`` when both lie far enough from that line (:data:`PAIR_SPLIT`).

    Returns
    -------
    StructuredSolution
    """
    if hasattr(chain, "newton"):  # a sparse chain (hill.structured_sparse) iterates itself
        return chain.newton(N, lam0, Q0, tol)
    with np.errstate(all="ignore"):  # a diverging start ends as not converged, silently
        if not callable(clusters):
            clusters = [list(c) for c in clusters or []]
        return _solve_structured(chain, N, np.array(lam0, dtype=complex), fit_harmonics(np.asarray(Q0, complex), N), tol,
                                 clusters, list(pairs or []))


def _split_pairs(pairs, active, fin, ok, ritz, a, lam, omega, mirror):
    """After the first Newton step: which second members of conjugate pairs become mirrors (see :data:`PAIR_SPLIT`).

    Returns ``fin`` with the new mirrors marked finished (they leave the
    iteration; their factors are kept like any finished position's, for
    the left-vector loop, whose result for them is replaced by the mirror's)
    and records them in ``mirror``.
    """
    pos = {int(g): k for k, g in enumerate(active)}
    fin = fin.copy()
    for i, j in pairs:
        if i not in pos or j not in pos:
            continue
        pi, pj = pos[i], pos[j]
        if fin[pi] or fin[pj] or not (ok[pi] and ok[pj]) or (ritz is not None and (ritz[pi] or ritz[pj])):
            continue
        # half the folded distance to its own conjugate: to the real axis or the strip edge
        line = [abs(2.0 * lam[g].imag - omega * np.round(2.0 * lam[g].imag / omega)) / 2.0 for g in (i, j)]
        if line[0] > PAIR_SPLIT * a[pi] and line[1] > PAIR_SPLIT * a[pj]:
            mirror[j] = i
            fin[pj] = True
    return fin


def _pair_steps(chain, N, active, mirror, la, x0, xs, lam, y0, ys, step, a, prev):
    """Joint steps of stalled pairs of starts (:data:`PAIR_STALL`); which positions were replaced, or None.

    The iterating starts whose steps both shrank by less than
    ``PAIR_STALL`` are paired, each with the other nearest it (folded:
    ``lam_q + i m omega``) if that one is nearest it too and lies within
    ``PAIR_REACH`` omega.  For each pair the second start's Newton vector is
    shifted next to the first (``q'_k = q_{k+m}``), the problem is projected
    on the two vectors (:func:`_rayleigh_ritz`), and the two Ritz pairs
    nearest the pair's mean go to the members, each to the nearer one (the
    second's shifted back).  Overwrites ``lam``, ``y0``, ``ys`` and ``step``
    for them.
    """
    omega, K, n = chain.omega, 2 * N + 1, chain.n
    stuck = np.flatnonzero(np.isfinite(prev) & (a > PAIR_STALL * prev)
                           & ~np.isin(active, np.fromiter(mirror, int, len(mirror))))
    if stuck.size < 2:
        return None
    diff = la[stuck][:, None] - la[stuck][None, :]
    shift = np.round(diff.imag / omega)
    dist = np.abs(diff - 1j * omega * shift)
    np.fill_diagonal(dist, np.inf)
    nearest = np.argmin(dist, axis=1)
    pairs = [(int(stuck[u]), int(stuck[v]), int(shift[u, v])) for u, v in enumerate(nearest)
             if u < v and nearest[v] == u and dist[u, v] <= PAIR_REACH * omega and abs(shift[u, v]) < K]
    if not pairs:
        return None
    X = _join(x0, xs, N)
    bases = [np.stack([X[:, :, pi], shifted_copy(X[:, :, pj], m)], axis=-1).reshape(K * n, 2)
             for pi, pj, m in pairs]
    Bs = np.stack(bases)
    if not np.all(np.isfinite(Bs)):
        return None
    Zq, _ = np.linalg.qr(Bs)
    try:
        theta, cvec = _rayleigh_ritz(chain, N, Zq)
    except np.linalg.LinAlgError:
        return None
    replaced = np.zeros(active.size, dtype=bool)
    for b, (pi, pj, m) in enumerate(pairs):
        old = np.array([la[pi], la[pj] + 1j * m * omega])
        ok = np.flatnonzero(np.isfinite(theta[b]))
        near = ok[np.argsort(np.abs(theta[b, ok] - old.mean()), kind="stable")[:2]]
        if near.size < 2:
            continue
        t = theta[b, near]
        if abs(t[1] - old[0]) + abs(t[0] - old[1]) < abs(t[0] - old[0]) + abs(t[1] - old[1]):
            near, t = near[::-1], t[::-1]
        Y = (Zq[b] @ cvec[b][:, near]).reshape(K, n, 2)
        Y = Y / np.linalg.norm(Y.reshape(K * n, 2), axis=0)
        back = shifted_copy(Y[:, :, 1], -m)  # the second vector shifted back
        back /= max(np.linalg.norm(back), np.finfo(float).tiny)
        for p, value, vec in ((pi, theta[b, near[0]], Y[:, :, 0]), (pj, theta[b, near[1]] - 1j * m * omega, back)):
            g = active[p]
            step[p] = value - la[p]
            lam[g] = value
            y0[g] = vec[N]
            ys[:, 0, g] = vec[N + 1:]
            ys[:, 1, g] = vec[N - 1::-1]
            replaced[p] = True
    return replaced if replaced.any() else None


def _gather(f, idx):
    """Factors of the batch entries ``idx`` (a new batch, copied)."""
    out = {"N": f["N"]}
    for key, val in f.items():
        if key == "N":
            continue
        out[key] = val[idx] if key in ("S", "lam") else val[:, :, idx]
    return out


def _centroids(Y, k):
    e = np.abs(Y) ** 2
    return k @ e.sum(axis=1) / e.sum(axis=(0, 1))


def _greedy_match(cost):
    """Column for each row of a square ``cost``: the cheapest remaining pair first."""
    g = cost.shape[0]
    out = np.empty(g, dtype=int)
    c = cost.astype(float).copy()
    for _ in range(g):
        a, b = np.unravel_index(np.argmin(c), c.shape)
        out[a] = b
        c[a, :] = np.inf
        c[:, b] = np.inf
    return out


def _cluster_step(chain, N, f, active, lam_old, x0, xs, clusters, lam, y0, ys, step, scale=1.0):
    """Rayleigh-Ritz on each active cluster's new subspace (see :func:`solve_structured`).

    Overwrites, for the members, the new values ``lam``, vectors ``y0, ys``
    (unit norm) and the ``step`` (positions in ``active``); updates the
    clusters' extra points.  Returns which positions were replaced.
    """
    pos = {int(g): i for i, g in enumerate(active)}
    replaced = np.zeros(active.size, dtype=bool)
    live = []
    for c in clusters:
        if not all(int(j) in pos for j in c[0]):
            continue
        p = np.array([pos[int(j)] for j in c[0]])
        if len(c) > 4:
            near = c[4]  # the members' distances to the group's other points, from the starts
        else:
            pts = np.concatenate([lam_old[p], c[1]])
            d = np.abs(pts[:, None] - pts[None, :])
            np.fill_diagonal(d, np.inf)
            near = d.min(axis=1)[: p.size]
        # members whose Newton steps are all well inside their distance to
        # the cluster's other points are converging to distinct eigenvalues
        # (the step is the start's error to first order): no joint step
        if not np.all(np.abs(step[p]) < CLUSTER_SAFE_STEP * near):
            live.append(c)
    if not live:
        return replaced
    for c in live:
        if callable(c[2]):
            c[2] = c[2]()
    hosts = np.array([pos[int(h)] for c in live for h in c[3]], dtype=int)
    Qx = np.concatenate([c[2] for c in live], axis=2)
    if hosts.size:
        e0, es = _split(Qx, N)
        fe = _gather(f, hosts)
        u0, us = chain.solve(fe, *chain.apply_derivative(fe, e0, es))
        X_ext = _join(u0, us, N)
    else:
        X_ext = Qx
    K, n = 2 * N + 1, chain.n
    k = np.arange(-N, N + 1)
    X_all = _join(x0, xs, N)
    # the bases, grouped by size so that each group is projected and solved
    # as one stack (a loop over small clusters cost as much as the Newton
    # iteration itself)
    groups: dict = {}
    at = 0
    for c in live:
        e = c[1].size
        p = np.array([pos[int(j)] for j in c[0]])
        B = np.concatenate([X_all[:, :, p], X_ext[:, :, at : at + e]], axis=2).reshape(K * n, -1)
        at += e
        if np.all(np.isfinite(B)):
            groups.setdefault(B.shape[1], []).append((c, p, B))
    for g, items in groups.items():
        Bs = np.stack([B for _, _, B in items])
        Zq, _ = np.linalg.qr(Bs)
        try:
            theta, cvec = _rayleigh_ritz(chain, N, Zq)
        except np.linalg.LinAlgError:
            continue
        for i, (c, p, B) in enumerate(items):
            if _take_ritz(c, p, B, Zq[i], theta[i], cvec[i], g, K, n, k, N, active, lam_old, lam, y0, ys, step, scale):
                replaced[p] = True
    return replaced


def _take_ritz(c, p, B, Zq, theta, cvec, g, K, n, k, N, active, lam_old, lam, y0, ys, step, scale):
    """Hand one cluster's Ritz pairs to its points (see :func:`_cluster_step`)."""
    members, lam_x = c[0], c[1]
    e = lam_x.size
    old = np.concatenate([lam_old[p], lam_x])
    sigma = old.mean()
    ok = np.flatnonzero(np.isfinite(theta))
    near = ok[np.argsort(np.abs(theta[ok] - sigma), kind="stable")[:g]]
    if near.size < g:
        return False
    Y = (Zq @ cvec[:, near]).reshape(K, n, g)
    Y = Y / np.linalg.norm(Y.reshape(K * n, g), axis=0)
    # each point (member or extra) takes the Ritz pair nearest to it in
    # centroid and value: copies of one class differ by whole harmonics
    # in centroid, so this keeps every point on its own copy (the
    # members' copies were chosen as a consistent set by the level or
    # point they come from), and near-degenerate classes apart by value
    cen = _centroids(Y, k)
    cen_old = _centroids(B.reshape(K, n, g), k)
    cost = (np.abs(cen[None, :] - cen_old[:, None])
            + np.abs(theta[near][None, :] - old[:, None]) / max(scale, np.finfo(float).tiny))
    match = _greedy_match(cost)
    for a in range(p.size):
        i, r = p[a], match[a]
        lam[active[i]] = theta[near][r]
        step[i] = theta[near][r] - lam_old[i]
        y0[active[i]] = Y[N, :, r]
        ys[:, 0, active[i]] = Y[N + 1 :, :, r]
        ys[:, 1, active[i]] = Y[N - 1 :: -1, :, r]
    for a in range(e):
        r = match[p.size + a]
        lam_x[a] = theta[near][r]
        c[2][:, :, a] = Y[:, :, r]
    return True


def _solve_structured(chain: Chain, N: int, lam, Q, tol, clusters, pairs=()) -> StructuredSolution:
    omega = chain.omega
    m = lam.size
    y0, ys = _split(Q, N)
    nrm = np.sqrt(np.sum(np.abs(y0) ** 2, axis=-1) + np.sum(np.abs(ys) ** 2, axis=(0, 1, 3)))
    y0, ys = y0 / nrm[:, None], ys / nrm[None, None, :, None]
    done = np.zeros(m, dtype=bool)
    last = np.full(m, np.inf)
    remainder = np.zeros(m)
    eps = np.finfo(float).eps
    n = chain.n
    # factors of each exponent's last step, for its left vector (work arrays
    # of the chain: every entry is written before it is read)
    fin_f = {"N": N, "S": np.zeros((m, n, n), complex)}
    for key, arr in chain._work(N, m, "fin").items():
        fin_f[key] = arr
    it = 0
    active = np.arange(m)
    mirror = {}  # position -> the position it mirrors (split pairs)
    while active.size and it < MAX_ITERATIONS:
        it += 1
        la, a0, a_s = lam[active], y0[active], ys[:, :, active]
        f = chain.factor(la, N)
        x0, xs = chain.solve(f, *chain.apply_derivative(f, a0, a_s))
        dot = np.sum(a0.conj() * x0, axis=-1) + np.sum(a_s.conj() * xs, axis=(0, 1, 3))
        step = -1.0 / dot
        ok = np.isfinite(step)
        step = np.where(ok, step, 0.0)
        lam[active] = la + step
        nx = np.sqrt(np.sum(np.abs(x0) ** 2, axis=-1) + np.sum(np.abs(xs) ** 2, axis=(0, 1, 3)))
        good = ok & (nx > 0) & np.isfinite(nx)
        scale_x = np.where(good, nx, 1.0)
        y0[active] = np.where(good[:, None], x0 / scale_x[:, None], a0)
        ys[:, :, active] = np.where(good[None, None, :, None], xs / scale_x[None, None, :, None], a_s)
        if callable(clusters):
            # a plan: the clusters, given the first Newton steps (none when
            # every step is small next to the start's distance to its
            # neighbours, at no further cost)
            clusters = [list(c) for c in clusters(np.abs(step))]
        ritz = None
        if clusters and it <= CLUSTER_ITERATIONS:
            ritz = _cluster_step(chain, N, f, active, la, x0, xs, clusters, lam, y0, ys, step,
                                 scale=CLUSTER_MATCH_SCALE * omega)
        a = np.abs(step)
        prev = last[active]
        if it >= 3:
            paired = _pair_steps(chain, N, active, mirror, la, x0, xs, lam, y0, ys, step, a, prev)
            if paired is not None:
                a = np.abs(step)
                ritz = paired if ritz is None else ritz | paired
        # the next step, bounded by the last reduction ratio applied once
        # more, e_k^2 / e_{k-1} (an over-estimate while convergence is quadratic)
        predicted = np.where(np.isfinite(prev) & (a <= QUADRATIC_RATIO * prev), a**2 / prev, np.inf)
        floor = STEP_EPS_FACTOR * eps * (np.abs(la) + N * omega + 1.0)
        fin = (a <= floor) | (predicted <= np.maximum(floor, REMAINDER_FRACTION * tol)) | ~ok
        if clusters and it < CLUSTER_ITERATIONS:
            # a cluster's members stop together (its subspace needs them all)
            pos = {int(g): i for i, g in enumerate(active)}
            for c in clusters:
                p = [pos[int(j)] for j in c[0] if int(j) in pos]
                if p and len(p) == len(c[0]) and not fin[p].all():
                    fin[p] = False
        remainder[active] = np.where(a <= floor, 0.0, np.minimum(predicted, a))
        # a Rayleigh-Ritz replacement is not a Newton step: the bound on the
        # next steps needs two Newton steps after it (measured: with the
        # replacement as e_{k-1}, the driveline warm-started at f0 = 1.5
        # stopped with an exponent 1.3e-11 off and a bound of 7e-12)
        last[active] = a if ritz is None else np.where(ritz, np.inf, a)
        if pairs and it == 1:
            fin = _split_pairs(pairs, active, fin, ok, ritz, a, lam, omega, mirror)
        keep = fin if it < MAX_ITERATIONS else np.ones_like(fin)  # the last round keeps them all
        idx = active[keep]
        fin_f["S"][idx] = f["S"][keep]
        for key in ("Einv", "X", "U"):
            fin_f[key][:, :, idx] = f[key][:, :, keep]
        done[active[fin & ok]] = True
        active = active[~fin]
    for j, i in mirror.items():
        # the mirror's Newton run stopped after one step; its eigenpair is its partner's conjugate
        lam[j], y0[j] = np.conj(lam[i]), np.conj(y0[i])
        ys[:, 0, j], ys[:, 1, j] = np.conj(ys[:, 1, i]), np.conj(ys[:, 0, i])
        done[j], remainder[j] = done[i], remainder[i]
    # left eigenvectors: inverse iteration on T^H with the factors of each
    # exponent's last step.  lam has moved by that step since (at most about
    # sqrt(REMAINDER_FRACTION tol) when the stop was predicted), so each
    # inverse-iteration step damps the other eigenvectors by the step over
    # their distance; the right vectors carry the same small first-order
    # error, which the correction and condition numbers feel only to second
    # order.
    c0, cs = y0.conj(), ys.conj()
    for _ in range(LEFT_STEPS):
        c0, cs = chain.solve_adjoint(fin_f, c0, cs)
        nz = np.sqrt(np.sum(np.abs(c0) ** 2, axis=-1) + np.sum(np.abs(cs) ** 2, axis=(0, 1, 3)))
        c0, cs = c0 / nz[:, None], cs / nz[None, None, :, None]
    for j, i in mirror.items():
        c0[j] = np.conj(c0[i])
        cs[:, 0, j], cs[:, 1, j] = np.conj(cs[:, 1, i]), np.conj(cs[:, 0, i])
    z0, zs = c0, cs
    Q, Z = _join(y0, ys, N), _join(z0, zs, N)
    V, W = _first_order_vectors(chain, N, lam, Q, Z)
    finite = np.all(np.isfinite(V.reshape(-1, m)), axis=0) & np.all(np.isfinite(W.reshape(-1, m)), axis=0)
    return StructuredSolution(lam, V, W, Q, Z, done & finite & np.isfinite(lam), remainder, it)


def _first_order_vectors(chain: Chain, N: int, lam, Q, Z):
    """First-order right and left eigenvectors in the dense pencil's convention."""
    system = chain.system
    if system.order == 1:
        return Q, Z
    k = np.arange(-N, N + 1)
    mu = lam[None, :] + 1j * system.omega * k[:, None]  # (K, b)
    V = np.concatenate([Q, Q * mu[:, None, :]], axis=1)
    # left vector of the unfolded pencil: w_v = z and
    # w_q,m = sum_k (C + mu_m M)_{k-m}^H z_k = sum_h C_h^H z_{m+h} + conj(mu_m) sum_h M_h^H z_{m+h}
    Cf, Mf = system.fourier("C", 1), system.fourier("M", 1)
    cz = np.zeros_like(Z)
    mz = np.zeros_like(Z)
    for h in (-1, 0, 1):
        lo, hi = max(-N, -N - h), min(N, N - h)  # m with m + h inside
        if lo > hi:
            continue
        sl, sh = slice(lo + N, hi + N + 1), slice(lo + h + N, hi + h + N + 1)
        # harmonics that are exactly zero (a constant M or C) are skipped:
        # at 200 coordinates these products were a tenth of the solve
        if np.any(Cf[h + 1]):
            cz[sl] += Cf[h + 1].conj().T @ Z[sh]
        if np.any(Mf[h + 1]):
            mz[sl] += Mf[h + 1].conj().T @ Z[sh]
    wq = cz + mu.conj()[:, None, :] * mz
    wv = Z
    if system.mass_is_constant:
        # the dense path folds M0^-1 into the velocity rows: w_v = M0^H z
        wv = Mf[1].conj().T @ Z
    return V, np.concatenate([wq, wv], axis=1)


def _coefficient_blocks(chain: Chain, N: int):
    """Matrix coefficients of ``T(lam) = sum_r lam^r C_r`` as banded blocks.

    ``C_r[k, m] = sum_{p >= r} binom(p, r) (i m omega)^(p - r) X^(p)_{k-m}``;
    returned as an array (R, 3, K, n, n): index ``r``, ``h + 1`` and column
    harmonic ``m + N``.
    """
    from math import comb

    P, n = chain.P, chain.n
    m = np.arange(-N, N + 1)
    out = np.zeros((P, 3, m.size, n, n), dtype=complex)
    for r in range(P):
        for p in range(r, P):
            w = comb(p, r) * (1j * m * chain.omega) ** (p - r)  # (K,)
            out[r] += w[None, :, None, None] * chain.coef[p][:, None]
    return out


def _apply_blocks(C, Y, N):
    """``C_r Y`` for every ``r``: Y (K, n, g) -> (R, K, n, g)."""
    R = C.shape[0]
    out = np.zeros((R,) + Y.shape, dtype=complex)
    for h in (-1, 0, 1):
        # row k = m + h: columns m with both inside
        lo, hi = max(-N, -N - h), min(N, N - h)
        if lo > hi:
            continue
        cols = slice(lo + N, hi + N + 1)
        rows = slice(lo + h + N, hi + h + N + 1)
        out[:, rows] += np.matmul(C[:, h + 1, cols], Y[cols][None])
    return out


def ritz_pairs(chain: Chain, N: int, sigma: complex, Y0, steps: int = 2):
    """Eigenpairs of the truncation near ``sigma`` from a small subspace.

    The subspace starts from the columns of ``Y0`` and grows by ``steps``
    applications of ``T(sigma)^-1 T'(sigma)`` (shift and invert: the
    eigenvectors of the eigenvalues nearest ``sigma`` grow fastest); the
    polynomial problem is projected on it (Rayleigh-Ritz) and solved by a
    companion linearisation.  Distinct Ritz pairs come out even when the
    eigenvalues near ``sigma`` nearly coincide, which separate Newton runs
    cannot guarantee.

    Parameters
    ----------
    chain : Chain
    N : int
    sigma : complex
        Shift (not an eigenvalue).
    Y0 : ndarray, shape (2N+1, n, g)
        Start vectors.
    steps : int, optional

    Returns
    -------
    theta : ndarray, shape (k,)
        Ritz values sorted by distance to ``sigma``.
    Y : ndarray, shape (2N+1, n, k)
        Ritz vectors (unit norm).
    """
    K, n = 2 * N + 1, chain.n
    f = chain.factor(np.array([sigma], dtype=complex), N)
    blocks = [np.asarray(Y0, complex).reshape(K * n, -1)]
    cur = blocks[0]
    with np.errstate(all="ignore"):
        for _ in range(steps):
            Yc = cur.reshape(K, n, -1)
            y0, ys = _split(Yc, N)
            # one factorisation (batch 1) serves all columns by broadcasting
            b0, bs = chain.apply_derivative(_broadcast(f, y0.shape[0]), y0, ys)
            x0, xs = chain.solve(_broadcast(f, y0.shape[0]), b0, bs)
            cur = _join(x0, xs, N).reshape(K * n, -1)
            blocks.append(cur)
        Zq, _ = np.linalg.qr(np.concatenate(blocks, axis=1))
        keep = np.all(np.isfinite(Zq), axis=0)
        Zq = Zq[:, keep]
        Z = Zq.reshape(K, n, -1)
        CZ = _apply_blocks(_coefficient_blocks(chain, N), Z, N).reshape(chain.P, K * n, -1)
        Cr = np.einsum("ai,rab->rib", Zq.conj(), CZ)  # projected C_r, (R, g, g)
        g = Cr.shape[1]
        if chain.P == 2:
            theta, c = scipy.linalg.eig(Cr[0], -Cr[1])
        else:  # quadratic: companion [[0, I], [-C0, -C1]] v = lam [[I, 0], [0, C2]] v
            A = np.block([[np.zeros((g, g)), np.eye(g)], [-Cr[0], -Cr[1]]])
            B = np.block([[np.eye(g), np.zeros((g, g))], [np.zeros((g, g)), Cr[2]]])
            theta, c = scipy.linalg.eig(A, B)
            c = c[:g]
    ok = np.isfinite(theta)
    theta, c = theta[ok], c[:, ok]
    Y = (Zq @ c).reshape(K, n, -1)
    Y = Y / np.linalg.norm(Y.reshape(K * n, -1), axis=0)
    order = np.argsort(np.abs(theta - sigma))
    return theta[order], Y[:, :, order]


def _rayleigh_ritz(chain: Chain, N: int, Zq):
    """Eigenpairs of the polynomial problem projected on orthonormal bases.

    ``Zq`` (c, K n, g): ``c`` bases of ``g`` columns; returns ``theta``
    (c, P' g) and the coefficient vectors ``c`` (c, g, P' g), ``P' = P - 1``.
    """
    K, n = 2 * N + 1, chain.n
    nb, _, g = Zq.shape
    blocks = chain._workspace.get(("coef", N))
    if blocks is None:
        blocks = chain._workspace[("coef", N)] = _coefficient_blocks(chain, N)
    Z = np.moveaxis(Zq, 0, 1).reshape(K, n, nb * g)  # every basis's columns at once
    CZ = _apply_blocks(blocks, Z, N).reshape(chain.P, K * n, nb, g)
    Cr = np.einsum("cai,racb->rcib", Zq.conj(), CZ)  # projected C_r, (R, c, g, g)
    if chain.P == 2:
        # C0 + theta C1 with C1 = Z^H (-I) Z = -I up to rounding: a standard problem
        return np.linalg.eig(np.linalg.solve(-Cr[1], Cr[0]))
    # quadratic: companion [[0, I], [-C0, -C1]] v = lam [[I, 0], [0, C2]] v; the
    # projected mass C2 is the mass harmonics seen by the basis, invertible
    # when the mass is, which turns the pencil into a standard problem (a
    # QZ of the same size costs 5-10 times more).  A singular C2 raises, and
    # the cluster is left to Newton alone; an ill-conditioned one only gives
    # poorer starts, which Newton and the class check after it judge.
    A = np.zeros((nb, 2 * g, 2 * g), complex)
    A[:, :g, g:] = np.eye(g)
    A[:, g:, :g] = -Cr[0]
    A[:, g:, g:] = -Cr[1]
    A[:, g:] = np.linalg.solve(Cr[2], A[:, g:])
    theta, c = np.linalg.eig(A)
    return theta, c[:, :g]


def _broadcast(f, b):
    """Factors of batch 1 viewed as a batch of ``b`` (for many right-hand sides)."""
    out = {"N": f["N"]}
    for key, val in f.items():
        if key == "N":
            continue
        if key in ("S", "lam"):
            out[key] = np.broadcast_to(val, (b,) + val.shape[1:])
        else:
            out[key] = np.broadcast_to(val, val.shape[:2] + (b,) + val.shape[3:])
    return out
