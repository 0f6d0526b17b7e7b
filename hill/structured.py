"""Structured Hill solver: the wanted exponents by Newton on the matrix continued fraction.

Writing the Floquet solution as ``q(t) = exp(lam t) sum_k q_k exp(i k omega t)``,
``k = -N..N``, turns the system into the block-banded *polynomial* eigenproblem

    sum_m T_{km}(lam) q_m = 0,
    T_{km}(lam) = sum_p (lam + i m omega)^p X^(p)_{k-m},

with ``X = (K, C, M)`` for ``M q'' + C q' + K q = 0`` (``n`` rows a harmonic,
half the first-order state) and ``X = (A, -I)`` for ``x' = A x``.  It has
exactly the eigenvalues of the truncated first-order Hill pencil (the
velocity harmonics are ``(lam + i k omega) q_k`` in every truncated block).

Harmonics are grouped ``{0}, {1..H}, {H+1..2H}, ...`` on each side (``H`` the
bandwidth), which makes ``T`` block-tridiagonal.  The two chains of groups
are eliminated from the edges inward (the *matrix continued fraction*),

    E_J = T_JJ,  E_j = T_jj - T_{j,j+1} E_{j+1}^-1 T_{j+1,j},
    S(lam) = T_00 - sum_{sides} T_{0,1} E_1^-1 T_{1,0},

leaving the ``n x n`` nonlinear eigenproblem ``S(lam) v = 0`` of the central
harmonic.  Its derivative applied to a vector, ``S'(lam) v``, is the
two-sided extension of ``T'(lam)`` (``S' = Wx^H T' Vx`` with ``Vx``, ``Wx``
the chain extensions), which costs only matrix-vector products.  Each wanted
exponent is refined from its own start by nonlinear inverse iteration (Newton
on ``S(lam) v = 0, v^H v = 1``), all of them batched: ``O(N n^3)`` work per
step instead of the ``O((N n)^3)`` of a dense eigen-decomposition.

The result is verified, never assumed: the exponents are accepted only when
every iteration converged and the ``s`` eigenpairs are distinct classes
(no two are copies of one another) whose eigenvector centroids all lie in one
unit window around harmonic zero, the centroid-window rule of
:mod:`hill.selection`.  Otherwise the caller falls back to the dense path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .system import PeriodicSystem

__all__ = ["Chain", "StructuredSolution", "mean_start", "null_vector", "solve_structured"]

#: Newton iterations allowed per exponent before the structured solve gives
#: up (and the caller falls back to the dense path).  From a start 1% away
#: the iteration converges quadratically in 3-4 steps; 12 leaves room for
#: cold starts from the mean system at a few per cent modulation.
MAX_ITERATIONS = 12

#: An exponent has converged when its Newton step is below this many machine
#: epsilons times the pencil scale ``|lam| + N omega`` (the rounding level of
#: the eigenvalue itself; one more step at that level changes nothing).
STEP_EPS_FACTOR = 64.0

#: A step at most this fraction of the one before is in the fast regime,
#: where the next step is bounded by ``e_k^2 / e_{k-1}``; when that bound is
#: below the rounding level the iteration stops without taking the step (and
#: the bound is reported as the remainder).
QUADRATIC_RATIO = 1e-2


class Chain:
    """The block-tridiagonal polynomial Hill problem of a one-harmonic system.

    Parameters
    ----------
    system : PeriodicSystem
        A system whose coefficients carry at most one harmonic
        (``bandwidth <= 1``): then harmonic ``k`` couples only to ``k - 1``,
        ``k`` and ``k + 1`` and the two chains ``k > 0`` and ``k < 0`` meet
        only at ``k = 0``.  (With more harmonics the chains couple across
        zero, ``1`` to ``-1`` for a bandwidth of 2, and the central block
        would have to hold ``bandwidth`` harmonics; such systems take the
        dense path.)

    Notes
    -----
    Levels ``j = 1..N`` of both sides are evaluated at once for a batch of
    eigenvalue estimates; only the elimination itself runs level by level.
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
        # X^(p)_h as (P, 3, n, n), index h + 1
        self.coef = np.stack(coef)
        self.P = len(coef)

    def truncation_correction(self, lam, Q, Z, denom, N: int) -> np.ndarray:
        """First-order truncation corrections of eigenpairs of the truncation ``N``.

        The same quantity as :func:`hill.correction.truncation_corrections`
        (the outer harmonics ``+-(N+1)`` eliminated to first order), in the
        ``n x n`` polynomial form: with ``O = +-(N+1)`` and ``e = +-N``,
        ``q_O = -T_00(mu_O)^-1 T_{O-e}(mu_e) q_e`` and
        ``dlam = -+sum_sides z_e^H T_{e-O}(mu_O) q_O / denom`` (minus for
        second order, whose pencil rows are ``-T``).  (The velocity
        harmonics of the first-order form are ``mu q`` exactly, so both forms
        give the same numbers; ``denom`` is the first-order ``w^H B v``.)

        Parameters
        ----------
        lam : ndarray, shape (m,)
        Q, Z : ndarray, shape (2N+1, n, m)
            Right and left polynomial-form eigenvectors.
        denom : ndarray, shape (m,)
        N : int

        Returns
        -------
        ndarray, shape (m,)
        """
        side = np.array([1, -1])
        mu_O = lam[None, :] + (1j * self.omega * (N + 1)) * side[:, None]  # (2, m)
        mu_e = lam[None, :] + (1j * self.omega * N) * side[:, None]
        # row O, column e: harmonic +-1; row e, column O: harmonic -+1
        T_out = self._at(mu_e, side)  # (2, m, n, n)
        T_oo = self._at(mu_O, np.zeros(2, dtype=int))
        T_in = self._at(mu_O, -side)
        q_e = np.stack([Q[-1], Q[0]]).transpose(0, 2, 1)  # (2, m, n)
        z_e = np.stack([Z[-1], Z[0]]).transpose(0, 2, 1)
        g = np.matmul(T_out, q_e[..., None])
        q_O = -np.linalg.solve(T_oo, g)
        num = np.matmul(z_e.conj()[..., None, :], np.matmul(T_in, q_O))[..., 0, 0]
        # the first-order pencil's rows are -T (velocity rows, order 2) or T
        # (order 1), and denom is that pencil's w^H B v
        sign = -1.0 if self.system.order == 2 else 1.0
        return sign * num.sum(axis=0) / denom

    def _at(self, mu, h):
        """``T_h(mu)`` for ``mu`` of shape (2, m) and a harmonic per side ``h`` (2,)."""
        n, P = self.n, self.P
        pw = mu[..., None] ** np.arange(P)  # (2, m, P)
        X = self.coef[:, np.asarray(h) + 1].reshape(P, 2, n * n).transpose(1, 0, 2)  # (2, P, n n)
        return np.matmul(pw, X).reshape(mu.shape + (n, n))

    def eliminate(self, lam: np.ndarray, N: int):
        """Chains at ``lam`` (shape (b,)): ``S`` (b, n, n) and the data of the extensions.

        Level ``j`` (index ``j - 1``) of side ``+`` holds harmonic ``j``, of
        side ``-`` harmonic ``-j``; ``D_j = T_0(mu_{+-j})`` (row and column
        ``+-j``), ``L_j = T_{+-1}(mu_{+-(j-1)})`` (row ``+-j``, column
        ``+-(j-1)``), ``U_j = T_{-+1}(mu_{+-j})`` (row ``+-(j-1)``, column ``+-j``).
        """
        n, P = self.n, self.P
        j = np.arange(0, N + 1)[:, None] * np.array([1, -1])[None, :]  # (N+1, 2): harmonic j, -j
        mu = lam[None, None, :] + (1j * self.omega) * j[:, :, None]  # (N+1, 2, b)
        pw = np.empty(mu.shape + (P,), dtype=complex)
        dpw = np.empty_like(pw)
        pw[..., 0] = 1.0
        dpw[..., 0] = 0.0
        for p in range(1, P):
            pw[..., p] = pw[..., p - 1] * mu
            dpw[..., p] = p * pw[..., p - 1]
        X0 = self.coef[:, 1].reshape(P, n * n)
        Xl = self.coef[:, [2, 0]].reshape(P, 2, n * n).transpose(1, 0, 2)[None]  # h = +1 / -1 per side
        Xu = self.coef[:, [0, 2]].reshape(P, 2, n * n).transpose(1, 0, 2)[None]  # h = -1 / +1
        shape = (N, 2, lam.size, n, n)
        D = (pw[1:] @ X0).reshape(shape)
        L = np.matmul(pw[:-1], Xl).reshape(shape)
        U = np.matmul(pw[1:], Xu).reshape(shape)
        out = {
            "dD": (dpw[1:] @ X0).reshape(shape),
            "dL": np.matmul(dpw[:-1], Xl).reshape(shape),
            "dU": np.matmul(dpw[1:], Xu).reshape(shape),
            "d00": (dpw[0, 0] @ X0).reshape(lam.size, n, n),
        }
        X = np.empty_like(D)
        G = np.empty_like(D)
        below = None
        for i in range(N - 1, -1, -1):
            E = D[i] if below is None else D[i] - below
            Einv = np.linalg.inv(E)
            X[i] = Einv @ L[i]
            G[i] = U[i] @ Einv
            below = G[i] @ L[i]
        S = (pw[0, 0] @ X0).reshape(lam.size, n, n)
        if N:
            S = S - below[0] - below[1]
        out["X"], out["G"] = X, G
        return S, out

    def extend_right(self, chain, v):
        """Right extension ``y_j = -X_j y_{j-1}``: (J, 2, b, n)."""
        X = chain["X"]
        ys = []
        y = np.broadcast_to(v[None], (2,) + v.shape)
        for i in range(X.shape[0]):
            y = -np.matmul(X[i], y[..., None])[..., 0]
            ys.append(y)
        return np.stack(ys) if ys else np.zeros((0, 2) + v.shape, dtype=complex)

    def extend_left(self, chain, z):
        """Left extension ``z_j^H = -z_{j-1}^H U_j E_j^-1``: (J, 2, b, n)."""
        G = chain["G"]
        zs = []
        w = np.broadcast_to(z.conj()[None], (2,) + z.shape)
        for i in range(G.shape[0]):
            w = -np.matmul(w[..., None, :], G[i])[..., 0, :]
            zs.append(w.conj())
        return np.stack(zs) if zs else np.zeros((0, 2) + z.shape, dtype=complex)

    def derivative_times(self, chain, v, ys):
        """``S'(lam) v``: ``u = T'(lam) y`` reduced through the chains."""
        u0 = np.matmul(chain["d00"], v[..., None])[..., 0]
        J = ys.shape[0]
        if J == 0:
            return u0
        v2 = np.broadcast_to(v[None, None], (1, 2) + v.shape)
        y_in = np.concatenate([v2, ys[:-1]], axis=0)
        mv = lambda A, x: np.matmul(A, x[..., None])[..., 0]
        u = mv(chain["dD"], ys) + mv(chain["dL"], y_in)
        up = mv(chain["dU"], ys)  # into the row of the inner neighbour
        u0 = u0 + up[0, 0] + up[0, 1]
        u[:-1] += up[1:]
        G = chain["G"]
        r = u[J - 1]
        for i in range(J - 2, -1, -1):
            r = u[i] - mv(G[i + 1], r)
        red = mv(G[0], r)
        return u0 - red[0] - red[1]


@dataclass(frozen=True)
class StructuredSolution:
    """Converged eigenpairs of the truncated problem from :func:`solve_structured`.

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
        Estimated error left by the last Newton step (a bound on the next
        step, from the quadratic convergence measured on the last two).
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
                # exactly singular: b's component along the null space is
                # what inverse iteration wants; perturb by rounding
                Ai = A[i] + np.eye(A.shape[1]) * (np.finfo(float).eps * max(1.0, np.abs(A[i]).max()))
                out[i] = np.linalg.solve(Ai, b[i])
        return out


def mean_start(system: PeriodicSystem):
    """Eigenpairs of the mean (time-averaged) system: cold starts.

    Returns
    -------
    lam : ndarray, shape (s,)
    v : ndarray, shape (s, n)
        Displacement (second order) or state (first order) part of each
        eigenvector, unit norm.
    """
    if system.order == 2:
        H = system.bandwidth
        n = system.n
        M0, C0, K0 = (system.fourier(x, H)[H] for x in ("M", "C", "K"))
        A = np.zeros((2 * n, 2 * n), dtype=complex)
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -np.linalg.solve(M0, K0)
        A[n:, n:] = -np.linalg.solve(M0, C0)
        lam, Z = np.linalg.eig(A)
        v = Z[:n].T
    else:
        H = system.bandwidth
        lam, Z = np.linalg.eig(system.fourier("A", H)[H])
        v = Z.T
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return lam, v


def solve_structured(chain: Chain, N: int, lam0, v0) -> StructuredSolution:
    """Refine eigenpairs of the truncation ``N`` from starts ``(lam0, v0)``.

    Parameters
    ----------
    chain : Chain
    N : int
        Truncation.
    lam0 : array_like of complex, shape (m,)
        Start eigenvalues (unfolded: near the central copy).
    v0 : array_like, shape (m, n)
        Start central-harmonic vectors.

    Returns
    -------
    StructuredSolution
    """
    with np.errstate(all="ignore"):  # a diverging start ends as not converged, silently
        return _solve_structured(chain, N, lam0, v0)


def _solve_structured(chain: Chain, N: int, lam0, v0) -> StructuredSolution:
    omega = chain.omega
    lam = np.array(lam0, dtype=complex)
    v = np.array(v0, dtype=complex)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    m = lam.size
    done = np.zeros(m, dtype=bool)
    last = np.full(m, np.inf)
    remainder = np.zeros(m)
    eps = np.finfo(float).eps
    it = 0
    active = np.arange(m)
    n = chain.n
    S_fin = np.zeros((m, n, n), dtype=complex)
    X_fin = np.zeros((N, 2, m, n, n), dtype=complex)
    G_fin = np.zeros_like(X_fin)
    while active.size and it < MAX_ITERATIONS:
        it += 1
        la, va = lam[active], v[active]
        S, ch = chain.eliminate(la, N)
        ys = chain.extend_right(ch, va)
        dv = chain.derivative_times(ch, va, ys)
        x = _safe_solve(S, dv)
        with np.errstate(all="ignore"):
            denom = np.einsum("bi,bi->b", va.conj(), x)
            step = -1.0 / denom
        ok = np.isfinite(step)
        step = np.where(ok, step, 0.0)
        lam[active] = la + step
        nx = np.linalg.norm(x, axis=1, keepdims=True)
        vn = np.where((nx > 0) & np.isfinite(nx), x / np.where(nx > 0, nx, 1.0), va)
        v[active] = vn
        scale = np.abs(la) + N * omega + 1.0
        a = np.abs(step)
        prev = last[active]
        # the next step, bounded by the last reduction ratio applied once more,
        # e_k^2 / e_{k-1} (an over-estimate while convergence is quadratic)
        with np.errstate(all="ignore"):
            predicted = np.where(np.isfinite(prev) & (a <= QUADRATIC_RATIO * prev), a**2 / prev, np.inf)
        floor = STEP_EPS_FACTOR * eps * scale
        fin = (a <= floor) | (predicted <= floor) | ~ok
        remainder[active] = np.where(a <= floor, 0.0, np.minimum(predicted, a))
        last[active] = a
        # the chains of the last step serve the extensions: lam moved by a
        # rounding-level step since, which changes them at that level only
        idx = active[fin]
        S_fin[idx] = S[fin]
        X_fin[:, :, idx] = ch["X"][:, :, fin]
        G_fin[:, :, idx] = ch["G"][:, :, fin]
        done[active[fin & ok]] = True
        active = active[~fin]
    if active.size:  # not converged: keep the last chains for a consistent shape
        S_fin[active] = S[~fin]
        X_fin[:, :, active] = ch["X"][:, :, ~fin]
        G_fin[:, :, active] = ch["G"][:, :, ~fin]
    ch = {"X": X_fin, "G": G_fin}
    S = S_fin
    ys = chain.extend_right(ch, v)
    # left null vector of S: two steps of inverse iteration on S^H
    z = np.conj(v)
    for _ in range(2):
        z = _safe_solve(np.conj(np.swapaxes(S, 1, 2)), z)
        z = z / np.linalg.norm(z, axis=1, keepdims=True)
    zs = chain.extend_left(ch, z)
    Q, Z = _assemble(N, v, ys), _assemble(N, z, zs)
    V, W = _first_order_vectors(chain, N, lam, Q, Z)
    finite = np.all(np.isfinite(V.reshape(-1, m)), axis=0) & np.all(np.isfinite(W.reshape(-1, m)), axis=0)
    return StructuredSolution(lam, V, W, Q, Z, done & finite & np.isfinite(lam), remainder, it)


def _assemble(N: int, center, ext):
    """Harmonic-ordered blocks (2N+1, n, b) from the center (b, n) and extensions (J, 2, b, n)."""
    out = np.empty((2 * N + 1,) + center.shape[::-1], dtype=complex)
    out[N] = center.T
    if N:
        out[N + 1 :] = np.transpose(ext[:, 0], (0, 2, 1))
        out[N - 1 :: -1] = np.transpose(ext[:, 1], (0, 2, 1))
    return out


def _first_order_vectors(chain: Chain, N: int, lam, Q, Z):
    """First-order right and left eigenvectors of the dense pencil's convention."""
    system = chain.system
    if system.order == 1:
        return Q, Z
    omega = system.omega
    n = system.n
    K = 2 * N + 1
    k = np.arange(-N, N + 1)
    mu = lam[None, :] + 1j * omega * k[:, None]  # (K, b)
    V = np.concatenate([Q, Q * mu[:, None, :]], axis=1)
    # left vector of the unfolded pencil: w_v = z, w_q,m = sum_k (C + mu_m M)_{k-m}^H z_k
    H = system.bandwidth
    Cf, Mf = system.fourier("C", H), system.fourier("M", H)
    wq = np.zeros_like(Z)
    for h in range(-H, H + 1):
        # k - m = h  ->  m = k - h
        lo, hi = max(-N, -N + h), min(N, N + h)  # range of k
        if lo > hi:
            continue
        ks = np.arange(lo, hi + 1)
        ms = ks - h
        G = Cf[h + H][None, None] + mu[ms + N][:, :, None, None] * Mf[h + H][None, None]  # (len, b, n, n)
        wq[ms + N] += np.einsum("lbji,ljb->lib", G.conj(), Z[ks + N])
    wv = Z
    if system.mass_is_constant:
        # the dense path folds M0^-1 into the velocity rows: w_v = M0^H z
        wv = np.einsum("ji,kjb->kib", Mf[H].conj(), Z)
    W = np.concatenate([wq, wv], axis=1)
    return V, W


def null_vector(chain: Chain, N: int, lam: complex) -> np.ndarray:
    """Right null vector of ``S(lam)`` by two steps of inverse iteration (unit norm)."""
    S, _ = chain.eliminate(np.array([lam]), N)
    v = np.ones((1, chain.n), dtype=complex) / np.sqrt(chain.n)
    for _ in range(2):
        v = _safe_solve(S, v)
        v = v / np.linalg.norm(v)
    return v[0]
