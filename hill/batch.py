"""Many small systems at once: :func:`analyze_many`, the dense Hill path batched over systems.

For a system of two or three states (Mathieu's equation, a Jeffcott rotor
in one plane) :func:`hill.analyze` takes its dense path, and most of its
time is not the eigen-decomposition: of 1.1 ms a Mathieu point (tol 1e-10,
warm-started along a sweep), the 26-row LAPACK ``geev`` is about 0.15 ms;
the rest is assembling the matrix, the selection and the truncation
correction, each a few dozen small NumPy calls.  Here every such call runs
once for a whole batch of systems (the matrices stacked along a leading
axis), so their overhead is shared, while each system still goes through
its own adaptive truncation scheme (the same coroutine as
:func:`hill.analyze`, :func:`hill.solver._adaptive`): the systems that ask
for the same truncation in one round are solved together.

The arithmetic is that of the dense path, with two differences, both
within rounding: the stacked ``geev`` computes right eigenvectors only, and
the left eigenvector of each selected eigenvalue is one step of inverse
iteration on the transposed matrix (exact to rounding for a simple
eigenvalue, as accurate as ``geev``'s near a Jordan block, where both are
only good to ``sqrt(eps)``); and the mass operator's conditioning is
measured exactly (``numpy.linalg.cond``) instead of by LAPACK's estimate.
A system whose level needs anything else (the greedy selection, the QZ
algorithm for a nearly singular mass, a complex real-basis matrix) is
handed to :func:`hill.analyze` whole, so that every result is one
:func:`hill.analyze` would accept.
"""

from __future__ import annotations

import time
import warnings
from collections import defaultdict
from types import SimpleNamespace

import numpy as np

from ._checks import positive_float
from ._threads import blas_threads_for
from .correction import full_coefficients
from .hill_matrix import PENCIL_LU_MAX_CONDITION, _exponential_rows, _real_basis, block_toeplitz
from .result import ConvergenceWarning
from .selection import CENTRAL_RADIUS, _greedy, harmonic_energy
from .solver import (BALANCE_MIN_DOF, MIN_HARMONICS, STRUCTURED_MIN_STATE, _adaptive, _check_scale, _tick,
                     _finish_many, _max_harmonics, _result, _unconverged_message, _warm_start,
                     analyze)
from .system import PeriodicSystem

__all__ = ["analyze_many", "BATCH_MAX_ROWS", "BATCH_MAX_BYTES"]

#: Largest Hill matrix (rows) solved in a batch.  Past a few hundred rows a
#: matrix's own eigen-decomposition (milliseconds) dwarfs the per-call
#: overhead that batching shares, and a stack of them would only hold
#: memory; larger levels are solved by :func:`hill.analyze`.
BATCH_MAX_ROWS = 400

#: Largest working array of one stack (bytes): the shifted matrices of the
#: left-vector solves, ``16 s m^2`` bytes a system of ``s`` states and ``m``
#: rows.  Larger batches are solved in several stacks.
BATCH_MAX_BYTES = 64 * 2**20

#: The shift of the left-vector inverse iteration is moved off the computed
#: eigenvalue by this many machine epsilons times the matrix's norm: below
#: the eigenvalue's own rounding error, so the vector is as accurate as one
#: at the exact shift, and never an exactly singular pivot.
LEFT_SHIFT_EPS = 4.0


def analyze_many(systems, tol: float = 1e-10, *, guess=None, max_harmonics: int | None = None) -> tuple:
    """Floquet exponents of many systems by Hill's method, batched.

    The same results as ``[hill.analyze(s, tol=tol, guess=g) for s, g in
    zip(systems, guess)]``, to rounding, in a fraction of the time for
    systems of a few states: those whose :func:`hill.analyze` takes the
    dense path (a state of fewer than ``STRUCTURED_MIN_STATE`` components,
    or coefficients with more than one harmonic) are solved level by level
    in stacks (see :mod:`hill.batch`).  Every other system is passed to
    :func:`hill.analyze` as it is.

    Parameters
    ----------
    systems : iterable of PeriodicSystem
        The systems; they may differ in everything, including size.
    tol : float, optional
        Absolute tolerance on the exponents (units of ``omega``), default
        1e-10, as in :func:`hill.analyze`.
    guess : sequence, optional
        One warm start per system (``None``, an int truncation, or a
        :class:`hill.FloquetResult` of a nearby system), as the ``guess`` of
        :func:`hill.analyze`.  In a sweep, pass the previous column's
        results to solve the next column (see the example).
    max_harmonics : int, optional
        Largest truncation, as in :func:`hill.analyze`.
    Returns
    -------
    tuple of FloquetResult
        In the order of ``systems``.  A batched result's ``info["batch"]``
        is the number of systems it was solved with at its last level, and
        its ``info["time"]`` and ``info["timings"]`` are its share of the
        batches' times (the batch's time over its size).

    Raises
    ------
    ValueError
        If an element of ``systems`` is not a :class:`PeriodicSystem` (its
        index is named), ``guess`` is not a sequence of the same length, or
        an argument is invalid for :func:`hill.analyze`.

    Warns
    -----
    ConvergenceWarning
        Once, if any result's error estimate exceeds ``tol``: how many, and
        the first of them.

    Examples
    --------
    A Mathieu chart, column by column, each warm-started from the last:

    >>> import numpy as np, hill
    >>> from hill.examples import mathieu
    >>> A = np.linspace(-2.0, 10.0, 5)
    >>> prev = None
    >>> for q in (0.5, 1.0, 1.5):
    ...     prev = hill.analyze_many([mathieu(a, q) for a in A], guess=prev)
    >>> [r.stable for r in prev]
    [False, False, False, True, True]

    The exact Ince-Strutt chart (stable between ``a_m`` and ``b_(m+1)``) agrees:

    >>> from scipy.special import mathieu_a, mathieu_b
    >>> [any(mathieu_a(m, 1.5) < a < mathieu_b(m + 1, 1.5) for m in range(4)) for a in A]
    [False, False, False, True, True]
    """
    systems = list(systems)
    for i, s in enumerate(systems):
        if not isinstance(s, PeriodicSystem):
            raise ValueError(f"systems[{i}] must be a hill.PeriodicSystem, got {type(s).__name__}")
    tol = positive_float(tol, "tol")
    if guess is None:
        guess = [None] * len(systems)
    else:
        try:
            guess = list(guess)
        except TypeError:
            raise ValueError(f"guess must be a sequence with one warm start per system, got {guess!r}") from None
        if len(guess) != len(systems):
            raise ValueError(f"guess has {len(guess)} entries for {len(systems)} systems")
    results: list = [None] * len(systems)
    alone, plans = [], {}
    for i, (s, g) in enumerate(zip(systems, guess)):
        if not _batchable(s):
            alone.append(i)
            continue
        Nmax = _max_harmonics(max_harmonics, s.state_dim)
        _check_scale(s, Nmax)
        _, N0 = _warm_start(g, s, tol, Nmax)
        first = N0 if N0 is not None else min(max(MIN_HARMONICS, 2 * s.bandwidth), Nmax)
        plans[i] = _Plan(_adaptive(s, first, N0 is not None, tol, Nmax), N0)
    _run_plans(systems, plans, tol)
    for i, plan in plans.items():
        if plan.result is None:
            alone.append(i)
        else:
            results[i] = plan.result
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        for i in sorted(alone):
            results[i] = analyze(systems[i], tol=tol, guess=guess[i], max_harmonics=max_harmonics)
    missed = [i for i, r in enumerate(results) if not r.converged]
    if missed:
        warnings.warn(f"{len(missed)} of {len(systems)} systems missed tol; systems[{missed[0]}]: "
                      + _unconverged_message(results[missed[0]]), ConvergenceWarning, stacklevel=2)
    return tuple(results)


def _batchable(system: PeriodicSystem) -> bool:
    """Does :func:`hill.analyze` take its dense path for this system, unbalanced and adaptive?"""
    H, s = system.bandwidth, system.state_dim
    structured = H == 1 and s >= STRUCTURED_MIN_STATE
    balanced = system.order == 2 and system.n >= BALANCE_MIN_DOF
    return H >= 1 and not structured and not balanced and s * (2 * MIN_HARMONICS + 1) <= BATCH_MAX_ROWS


class _Plan:
    """One system's truncation scheme in progress."""

    def __init__(self, coroutine, guess):
        self.coroutine = coroutine
        self.guess = guess
        self.request = next(coroutine)  # (N, previous level)
        self.result = None
        self.elapsed = 0.0
        self.timings: dict[str, float] = {}
        self.batch = None


def _run_plans(systems, plans: dict, tol: float) -> None:
    """Drive every plan to its end, solving each round's requests in stacks of equal shape and truncation."""
    active = dict(plans)
    while active:
        groups = defaultdict(list)
        for i, plan in active.items():
            s, N = systems[i], plan.request[0]
            key = (N, s.state_dim, s.n, s.order, s.bandwidth, s.is_real, s.mass_is_constant)
            groups[key if s.state_dim * (2 * N + 1) <= BATCH_MAX_ROWS else None].append(i)
        for i in groups.pop(None, []):
            del active[i]  # its level is too large for a stack: hill.analyze solves it whole
        stacks = []
        for key, members in groups.items():
            m = key[1] * (2 * key[0] + 1)
            size = max(1, BATCH_MAX_BYTES // (16 * key[1] * m * m))
            stacks += [(key[0], members[j:j + size]) for j in range(0, len(members), size)]
        for N, members in stacks:
            t0 = time.perf_counter()
            timings: dict[str, float] = {}
            runs = _dense_levels([systems[i] for i in members], N, timings)
            share = (time.perf_counter() - t0) / len(members)
            for i, run in zip(members, runs):
                plan = active[i]
                if run is None:
                    del active[i]  # a level the stack cannot take: hill.analyze solves it whole
                    continue
                plan.elapsed += share
                for k, v in timings.items():
                    plan.timings[k] = plan.timings.get(k, 0.0) + v / len(members)
                plan.batch = len(members)
                try:
                    plan.request = plan.coroutine.send(run)
                except StopIteration as stop:
                    del active[i]
                    runs_, history, consistent, single, stalled = stop.value
                    plan.result = _result(systems[i], runs_, history, consistent, single, stalled, tol=tol,
                                          d=None, select=None, guess=plan.guess, elapsed=plan.elapsed,
                                          timings=plan.timings, batch=plan.batch)


def _dense_levels(systems, N: int, timings) -> list:
    """The dense level ``N`` of systems of equal shape: one level record each, or None where it fails."""
    P = len(systems)
    s0 = systems[0]
    s, n = s0.state_dim, s0.n
    K = 2 * N + 1
    m = s * K
    with blas_threads_for(m):
        t0 = time.perf_counter()
        coef = [full_coefficients(x) for x in systems]
        A, Bf, H = np.stack([c[0] for c in coef]), np.stack([c[1] for c in coef]), coef[0][2]
        omega = np.array([x.omega for x in systems])
        D = np.repeat(np.arange(-N, N + 1)[None, :] * (1j * omega[:, None]), s, axis=1)  # (P, m)
        P0 = block_toeplitz(A, N)
        ok = np.ones(P, dtype=bool)
        rows = None
        if s0.mass_is_constant:
            P0[:, np.arange(m), np.arange(m)] -= D
            B = None
        else:
            B = block_toeplitz(Bf, N)
            P0 -= B * D[:, None, :]
        real = s0.is_real
        if real:
            P0, fine = _real_basis(P0, N, s)
            ok &= fine
            if B is not None:
                B, fine = _real_basis(B, N, s)
                ok &= fine
        if B is not None:
            # B = [[I, 0], [0, M]] in every harmonic block: only the velocity rows need the solve
            rows = (np.arange(K)[:, None] * s + n + np.arange(n)[None, :]).ravel()
            Bm = B[:, rows][:, :, rows]
            with np.errstate(all="ignore"):
                cond = np.linalg.cond(Bm, 1)
            Bm[~(np.isfinite(cond) & (cond < PENCIL_LU_MAX_CONDITION))] = np.eye(rows.size)  # QZ, by hill.analyze
            P0[:, rows] = np.linalg.solve(Bm, P0[:, rows])
        try:
            lam, Vb = np.linalg.eig(P0)
        except np.linalg.LinAlgError:
            return [None] * P
        Vb = Vb.astype(complex, copy=False)
        lam = lam.astype(complex, copy=False)
        V = (_exponential_rows(Vb, N, s) if real else Vb).reshape(P, K, s, m)
        _tick(timings, "dense-eig", t0)

        t0 = time.perf_counter()
        energy = harmonic_energy(V, n)  # (P, m, K, n)
        centroid = energy.sum(axis=-1) @ np.arange(-N, N + 1)  # (P, m)
        index, found = _windows(centroid, s)
        greedy = ~found
        for p in np.flatnonzero(greedy):
            # the greedy fallback of hill.selection (a badly under-resolved truncation)
            chosen = _greedy(SimpleNamespace(eigenvalues=lam[p], eigenvectors=V[p]), centroid[p], s, omega[p])
            if chosen.size == s:
                index[p] = chosen
            else:
                ok[p] = False  # classes not told apart: hill.analyze says so
        raw = np.take_along_axis(lam, index, axis=1)  # (P, s)
        # left eigenvectors: one step of inverse iteration on the transposed
        # matrix from the right eigenvector, shifted off the eigenvalue by
        # the rounding level of the matrix (an exactly singular shift, which
        # floating point meets, stops the LU)
        Ht = np.conj(np.swapaxes(P0, 1, 2)).astype(complex)
        nudge = LEFT_SHIFT_EPS * np.finfo(float).eps * np.abs(P0).sum(axis=1).max(axis=1)  # (P,)
        sigma = np.conj(raw) + (1 + 1j) * nudge[:, None]
        shifted = Ht[:, None, :, :] - sigma[:, :, None, None] * np.eye(m)
        rhs = np.swapaxes(np.take_along_axis(Vb, index[:, None, :], axis=2), 1, 2)[..., None]  # (P, s, m, 1)
        u = _solve_each(shifted, rhs)[..., 0]  # (P, s, m); NaN where singular
        u = np.swapaxes(u, 1, 2)  # (P, m, s)
        if rows is not None:
            # left eigenvectors of B^-1 P0 are u; those of the pencil are B^-H u (velocity rows)
            u[:, rows] = np.linalg.solve(np.conj(np.swapaxes(Bm, 1, 2)), u[:, rows])
        with np.errstate(all="ignore"):
            u = u / np.linalg.norm(u, axis=1, keepdims=True)
        W = (_exponential_rows(u, N, s) if real else u).reshape(P, K, s, s)
        Vs = np.take_along_axis(V, index[:, None, None, :], axis=3)
        dist = np.abs(lam[:, None, :] - raw[:, :, None])  # (P, s, m)
        np.put_along_axis(dist, index[:, :, None], np.inf, axis=2)
        gap = dist.min(axis=2)
        ok &= np.all(np.isfinite(u), axis=(1, 2)) & np.all(np.isfinite(lam), axis=1)
        if rows is not None:
            ok &= np.isfinite(cond) & (cond < PENCIL_LU_MAX_CONDITION)
        energy_s = np.take_along_axis(energy, index[:, :, None, None], axis=1)
        centroid_s = np.take_along_axis(centroid, index, axis=1)
        _tick(timings, "selection", t0)
        solver = ("lu-" if rows is not None else "") + ("eig-real" if real else "eig-complex")
        out: list = [None] * P
        for rule, subset in (("centroid-window", ok & ~greedy), ("greedy", ok & greedy)):
            keep = np.flatnonzero(subset)
            if keep.size:
                done = _finish_many([systems[p] for p in keep], N, raw[keep], Vs[keep], W[keep], energy_s[keep],
                                    centroid_s[keep], gap[keep], rule, solver, timings=timings,
                                    coefficients=(A[keep], Bf[keep], H))
                for p, run in zip(keep, done):
                    out[p] = run
    return out


def _windows(centroid, s: int):
    """:func:`hill.selection._window`'s choice for each row of ``centroid`` (P, m), vectorised.

    Returns the chosen indices (P, s) and whether the window held exactly
    ``s`` eigenvalues (where it did not, the row of indices is meaningless).
    """
    central = np.abs(centroid) <= CENTRAL_RADIUS
    frac = np.where(central, np.mod(centroid, 1.0), np.inf)
    frac.sort(axis=1)
    count = central.sum(axis=1)
    P, m = centroid.shape
    rows = np.arange(P)
    # gaps between sorted fractions, the last one wrapping around to frac[0] + 1
    nxt = np.concatenate([frac[:, 1:], np.full((P, 1), np.inf)], axis=1)
    last = np.maximum(count - 1, 0)
    nxt[rows, last] = frac[:, 0] + 1.0
    with np.errstate(invalid="ignore"):  # inf - inf past each row's count (and rows of none), masked out
        gaps = np.where(np.arange(m)[None, :] < count[:, None], nxt - frac, -np.inf)
        g = np.argmax(gaps, axis=1)
        edge = np.where(count > 0, np.mod(frac[rows, g] + 0.5 * gaps[rows, g], 1.0), 0.5)
    inside = (centroid >= (edge - 1.0)[:, None]) & (centroid < edge[:, None])
    found = inside.sum(axis=1) == s
    index = np.argsort(~inside, axis=1, kind="stable")[:, :s]
    return index, found


def _solve_each(A, b):
    """Stacked ``numpy.linalg.solve``; a singular matrix gives NaN in its own solution only."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        out = np.full(np.broadcast_shapes(A.shape[:-1], b.shape[:-2] + (A.shape[-1],)) + b.shape[-1:], np.nan,
                      dtype=np.result_type(A, b))
        for idx in np.ndindex(A.shape[:-2]):
            try:
                out[idx] = np.linalg.solve(A[idx], b[idx])
            except np.linalg.LinAlgError:
                pass
        return out
