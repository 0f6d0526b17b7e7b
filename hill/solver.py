"""``hill.analyze``: Floquet exponents by Hill's method, with adaptive truncation."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import scipy.linalg

from .correction import (conditions_many, corrections_many, denominators_many, full_coefficients,
                         pencil_denominators)
from ._checks import positive_float
from ._threads import blas_threads_for
from .hill_matrix import hill_spectrum
from .result import ConvergenceWarning, FloquetResult, canonical_exponents, exponent_distance
from .selection import central_classes, harmonic_energy, select_exponents, shifted_copy
from .selection import DUPLICATE_EXPONENT_TOL as DUPLICATE_TOL
from .structured import CLUSTER_SAFE_STEP, Chain, _centroids, fit_harmonics, mean_start, ritz_pairs, solve_structured
from .structured_sparse import SPARSE_MAX_DENSITY, SparseChain
from .system import PeriodicSystem, _readonly

__all__ = ["analyze", "DEFAULT_MAX_SIZE"]

#: Largest Hill matrix (rows) the adaptive truncation will build by default:
#: a dense eigen-decomposition of this size takes tens of seconds on a
#: 2-core machine, beyond any interactive use.
DEFAULT_MAX_SIZE = 2400

#: Largest entry scale of a Hill matrix accepted (``|A| + N omega |B|``):
#: LAPACK squares entries in its norms and rotations, and 1e150 squared is
#: still below the largest double.
MAX_PENCIL_SCALE = 1e150

#: Largest Hill matrix (rows) accepted even with an explicit ``harmonics``:
#: 20000 complex rows take 6.4 GB, a dense eigen-decomposition of them hours.
MAX_ROWS = 20000

#: Two successive truncations are consistent when their corrected exponents
#: differ by at most this factor times the sum of their error estimates.
#: The estimate |dlam| measured against the converged answer tracks the true
#: error of the uncorrected eigenvalue to within a few per cent (see the
#: tests), and the corrected value is more accurate than that, so 3 only
#: absorbs rounding and the second-order remainder.
CONSISTENCY_FACTOR = 3.0

#: The next truncation is chosen so that the extrapolated correction falls to
#: this fraction of tol (a margin for the decay not being exactly geometric).
TARGET_MARGIN = 0.1

#: A warm start's truncation is lowered to the smallest one at which its
#: eigenvectors' energy fraction at the edge harmonic, times the pencil
#: scale, is below ``TARGET_MARGIN * tol`` (:func:`_resolved_harmonics`).
#: Measured on the driveline at eight points (f0 0.25-3.9, 2-10 deg), the
#: first-order correction at a truncation ``N`` was between 4e-7 and 0.9
#: times that edge fraction of the vectors of ``N = 10``, and the pencil
#: scale is 22-253 there: the rule keeps the correction one to three orders
#: below the target, and chose 5-7 harmonics where a cold analysis took 3-6.
#: A level that still misses ``tol`` continues upward as any other.
RESOLVED_EDGE_FACTOR = 1.0

#: Rounding estimate of an eigenvalue: this factor times machine epsilon times
#: the pencil norm times the eigenvalue's condition number (the first-order
#: effect of a backward error eps |A|).  Measured: next to Mathieu's a_0 curve
#: at q = 5 (condition 1.6e3) the exponents of truncations N = 10..20 spread
#: by 3e-12, and this estimate gives 1.2e-11.
ROUNDING_FACTOR = 1.0

#: Floor of the rounding estimate: this many machine epsilons times the
#: exponent's own magnitude, the rounding any two computations of a fast
#: mode differ by whatever its condition.  Measured on a 52-DOF beam rotor
#: (|lam| up to 4e4): the dense and sparse structured exponents differed by
#: 5.2e-11 = 6 eps |lam|, where eps |P| kappa gave 2.4e-11.
MAGNITUDE_ROUNDING = 16.0

#: The first-order correction is used only while it is below this fraction
#: of the distance to the nearest other eigenvalue of the truncation; past
#: that (near a Jordan block) the perturbation series is not valid.
PERTURBATIVE_FRACTION = 0.5

#: The adaptive loop gives up (not converged, with a warning) when each of
#: the last STALL_LEVELS truncation changes is above STALL_RATIO times the
#: smallest change seen before them: no progress over two levels.
#: Only changes above STALL_MIN_CHANGE * omega count: smaller ones that grow
#: are a weak resonance coming inside the truncation (Mathieu's narrow
#: tongue 4 at q = 0.5: changes 1e-8, 3e-8, 3e-6 as N goes 3, 4, 8), which
#: more harmonics do resolve.
STALL_LEVELS = 2
STALL_RATIO = 0.5
STALL_MIN_CHANGE = 1e-2

#: ... unless the eigenvectors' edge decay ratio still falls by this factor
#: a level (see :func:`_still_resolving`).
STALL_DECAY_FALL = 0.5

#: Smallest truncation tried first by the adaptive scheme.
MIN_HARMONICS = 2

#: Real systems: a start whose folded exponent lies within this fraction of
#: omega of the real axis or of the strip edge is solved together with its
#: conjugate partner instead of being mirrored from it, since a real
#: multiplier (its own conjugate) may form there.  Only speed depends on it:
#: a wrong mirror fails the class check and the dense path decides.
SELF_CONJUGATE_BAND = 0.05

#: Smallest state dimension that takes the structured solver by default.
#: Below it the whole Hill matrix has a few dozen rows, and its dense
#: eigen-decomposition costs less than the Python overhead of the Newton
#: iteration (measured by benchmarks/bench_core.py: Mathieu, s = 2, dense
#: 2.7 ms a point against 2.5-6 ms structured; 9-DOF, s = 18, dense 16 ms
#: against 3.5-8 ms).
STRUCTURED_MIN_STATE = 4

#: A cold start (no ``guess``) solves its first truncation densely, and so
#: takes its classes from the centroid-window rule, when that Hill matrix
#: has at most this many rows; larger ones start from the mean system's
#: eigenpairs.  Measured (benchmarks/bench_core.py): at 90 rows (9 DOF,
#: N = 2) the dense level costs what a Newton run from the mean system costs
#: when that succeeds, and a third of the mean-system starts on the Fig. 4(d)
#: chart end in a collision that the dense level then has to settle anyway.
COLD_DENSE_MAX_ROWS = 200

#: Second-order systems with one harmonic, at least this many coordinates and
#: sparse mean coefficients (:data:`hill.structured_sparse.SPARSE_MAX_DENSITY`)
#: take the sparse structured solver (a sparse LU per Newton step) instead of
#: the dense chain.  Measured on the beam rotor of benchmarks/bench_large.py
#: (best of 3, cold, tol 1e-8), dense chain against sparse: 20 DOF 36 / 57 ms,
#: 28 DOF 147 / 92 ms, 36 DOF 344 / 138 ms, 44 DOF 1041 / 195 ms (there the
#: dense chain's classes failed the check and the dense path decided).
#: Warm-started sweeps are even below that (28 DOF in 5% steps: 100 ms a
#: point either way), so the threshold stays where the beam rotors and the
#: tests put the sparse path first, leaving the paper's models, the test
#: suite's reference systems and small ROSS rotors on the dense chain.
SPARSE_MIN_DOF = 40

#: The sparse solver's cold start: the classes of the dense truncation at this
#: many harmonics (centroid-window rule, no corrections).  One harmonic holds
#: the two harmonics an asymmetric shaft's fast modes live on, which the mean
#: system (isotropic, its modes far from the split ones) does not.
SPARSE_START_HARMONICS = 1

#: Rounds of start repair (a non-central copy moved to the centre, a
#: duplicated class sent to another root) before the dense path decides.
REPAIR_ROUNDS = 1

#: Shift-and-invert steps that grow the subspace of a collision repair from
#: its two vectors (to 2 (1 + steps) columns): enough to hold the missed
#: eigenvector next to the found one.
RITZ_STEPS = 3

#: Starts (with every class's copies) closer than this fraction of omega are
#: solved as one cluster (:func:`_clusters`).  Newton's basin around an
#: eigenvalue is about half the distance to the next one, and starts from a
#: neighbouring point or a coarser level are off by up to a few hundredths
#: of omega (the driveline's N = 2 -> 4 change at f0 = 1 is 1.4e-3 omega; a
#: step of 0.1 in f0 on the Fig. 4(d) chart moves its exponents by up to
#: 2e-2 omega).  Only speed depends on it; measured on that chart, 200
#: points warm-started along rows (2-10 deg): structured attempts failing
#: the class check 34 / 14 / 14 / 12 at 0.02 / 0.04 / 0.06 / 0.1, the
#: 9-DOF and driveline benchmarks unchanged (a cluster whose Newton steps
#: are already small is skipped, see
#: :data:`hill.structured.CLUSTER_SAFE_STEP`).
CLUSTER_RADIUS = 0.06

#: ... and whose start vectors' centroids differ by less than this many
#: harmonics.  Inverse iteration tells apart eigenvectors that live on
#: different harmonics from their starts alone: the 9-DOF random systems'
#: modes at 2 and 4 with omega = 2 fold onto their conjugates' copies two
#: and four harmonics away, and separate Newton runs found every class there
#: in 2-3 steps.  The crowded clusters of the driveline (modes of similar
#: segments; a mode and its conjugate's copy one harmonic away at the strip
#: edge) stay within it.
CLUSTER_CENTROID_GAP = 1.5

#: Largest cluster solved jointly (points); larger ones are left to Newton.
CLUSTER_MAX_SIZE = 48


#: ``balance=None`` balances the coordinates of second-order systems with at
#: least this many of them (finite-element models, whose coordinates mix
#: displacements and tilts in physical units).  The reference systems of the
#: test suite and the paper's driveline have at most 9 and are solved as
#: given, as before.  Measured on a 52-coordinate beam rotor: the rounding
#: estimate fell from 8.5e-7 to 3.1e-11 (the exponents agree to 1e-13).
BALANCE_MIN_DOF = 12


def _balancing(system: PeriodicSystem):
    """Coordinate scales ``d`` (powers of two) of a second-order system, or None.

    ``q = diag(d) q~`` with ``d_i = 1 / sqrt(max(|K_ii|, omega |C_ii|,
    omega^2 |M_ii|))`` of the mean coefficients, rounded to a power of two
    (so that scaling is exact), makes every diagonal of the scaled
    coefficients at most 1.  The exponents do not change; the rounding
    estimate ``eps |P| kappa``, which depends on the coordinates, then
    measures the problem rather than its units.
    """
    if system.order != 2:
        return None
    w = system.omega
    diag = [np.abs(np.diagonal(system.coefficients[k][system.bandwidth_of(k)])) * f
            for k, f in (("K", 1.0), ("C", w), ("M", w * w))]
    size = np.maximum.reduce(diag)
    if not np.all(np.isfinite(size)) or np.any(size <= 0):
        return None
    d = np.exp2(np.round(-0.5 * np.log2(size)))
    return None if np.all(d == 1.0) else d


def _scaled(system: PeriodicSystem, d) -> PeriodicSystem:
    """The system in the coordinates ``q~ = q / d``: ``X~ = diag(d) X diag(d)``."""
    coef = {k: v * d[None, :, None] * d[None, None, :] for k, v in system.coefficients.items()}
    scaled = PeriodicSystem(system.omega, system.order, {k: _readonly(v) for k, v in coef.items()})
    floor = getattr(system, "_mass_floor", None)
    if floor is not None:
        # sigma_min(D M(t) D) >= min(d)^2 sigma_min(M(t)): the certified floor carries over
        # (sampling the scaled M(t) instead took 70 ms at 200 coordinates)
        object.__setattr__(scaled, "_mass_floor", float(floor) * float(np.min(d)) ** 2)
    return scaled


def _sort_key(lam: np.ndarray) -> np.ndarray:
    # decreasing real part, ties (to rounding) by increasing imaginary part (along the last axis)
    return np.lexsort((lam.imag, -np.round(lam.real, 12)), axis=-1)


def _state_scale(system: PeriodicSystem) -> float:
    """Bound on the first-order matrix ``M(t)^-1 (K, C)`` of a second-order system (1 for first order).

    ``|K| + |C|`` over the floor of ``sigma_min(M(t))`` that the mass check
    certified when the system was built (sampled here for a system built
    without it).

    The Hill pencil's eigenvalues are of its size's square root, and their
    vectors' velocity parts of its size: a mass of 1e-293 against a unit
    stiffness (found by the fuzz test) passed the pencil-entry check and
    overflowed in the condition numbers.
    """
    if system.order == 1:
        return 1.0
    s_min = getattr(system, "_mass_floor", None)  # certified when the system was built
    if s_min is None:  # built without the check (e.g. balanced coordinates): sample M(t) itself
        from .system import _evaluate_many

        samples = 16 if system.coefficients["M"].shape[0] > 1 else 1  # a constant M: one sample is exact
        ts = np.arange(samples) * system.period / samples
        s_min = float(np.linalg.svd(_evaluate_many(system.coefficients["M"], system.omega, ts),
                                    compute_uv=False)[:, -1].min())
    c = _coefficient_norms(system)
    return (c["K"] + c["C"]) / s_min if s_min > 0 else math.inf


def _coefficient_norms(system: PeriodicSystem) -> dict:
    """``{name: largest column sum of |X_h| over the harmonics}`` of each coefficient, cached on the system."""
    c = system._cache.get("coefficient_norms")
    if c is None:
        c = system._cache["coefficient_norms"] = {k: float(np.abs(v).sum(axis=0).max())
                                                  for k, v in system.coefficients.items()}
    return c


def _pencil_scale(system: PeriodicSystem, N: int) -> float:
    """Norm estimate of the truncated Hill pencil: |A| + N omega |B|."""
    c = _coefficient_norms(system)
    if system.order == 1:
        return c["A"] + N * system.omega
    return 1.0 + c["K"] + c["C"] + N * system.omega * max(1.0, c["M"])


def _solve(system: PeriodicSystem, N: int, start=None, chain=None, timings=None, tol: float = 0.0, pick=None,
           retry: bool = True):
    """One truncation: selected, corrected exponents and their data.

    With a ``start`` (unfolded exponents and eigenvectors of a nearby
    solution) and a structured ``chain``, the wanted eigenpairs are refined
    by :mod:`hill.structured` and verified.  If that does not yield one
    central eigenpair per Floquet class, the classes are taken afresh from
    the dense eigen-decomposition of the smallest truncation
    (``MIN_HARMONICS``, cheap) and refined at ``N`` from there; if that fails
    too, the dense eigen-decomposition at ``N`` decides.  ``pick`` (from
    ``select``) chooses the exponents wanted among all classes of a dense
    level.  ``retry=False`` skips the second attempt: a start that is
    itself a dense level of this system (at ``MIN_HARMONICS`` or more) holds
    the same classes as the fresh ones, or better-resolved ones.
    """
    t0 = time.perf_counter()
    if start is not None and chain is not None:
        found = _structured_or_none(system, N, start, chain, tol)
        if found is None and N > MIN_HARMONICS and retry:
            _tick(timings, "structured-failed", t0)
            # only the classes are wanted: no left vectors, no corrections
            fresh = _picked(_dense_classes(system, MIN_HARMONICS, timings), pick)
            t0 = time.perf_counter()
            found = _structured_or_none(system, N, fresh, chain, tol)
        if found is not None:
            _tick(timings, "structured", t0)
            return _finish(system, N, *found, timings=timings)
        _tick(timings, "structured-failed", t0)
    return _dense(system, N, timings, pick)


def _structured_or_none(system, N, start, chain, tol):
    """:func:`_structured_eigenpairs`, with a singular block (an exactly singular chain) as a failure.

    A chain block is exactly singular where the structured elimination
    meets a zero pivot (seen with a mass whose mean is zero, ``M(t)`` a
    rotation): the dense path then decides, as for any failed check.
    """
    try:
        return _structured_eigenpairs(system, N, start, chain, tol)
    except np.linalg.LinAlgError:
        return None


def _picked(start, pick):
    """The wanted part of a start ``(lam, Q)`` of all classes."""
    if pick is None or start is None:
        return start
    idx = pick(start[0])
    return start[0][idx], start[1][:, :, idx]


def _dense_classes(system: PeriodicSystem, N: int, timings=None):
    """Start ``(lam, Q)``: the classes of the dense truncation ``N``, without corrections.

    Falls back to the mean system's eigenpairs if the window rule cannot
    tell the classes apart at ``N``.
    """
    t0 = time.perf_counter()
    spec = hill_spectrum(system, N)
    sel = select_exponents(spec, system.state_dim, system.n, system.omega)
    _tick(timings, "start", t0)
    if sel.index.size != system.state_dim:
        return mean_start(system)
    nq = system.n if system.order == 2 else system.state_dim
    lam, Q = spec.eigenvalues[sel.index], np.ascontiguousarray(spec.eigenvectors[:, :nq, sel.index])
    if system.is_real:
        lam, Q = _symmetric_window(lam, Q, sel.centroid[sel.index], system.omega)
    return lam, Q


def _symmetric_shift(centroid) -> np.ndarray:
    """Harmonic shifts ``m`` that bring centroids into a real system's window ``[-1/2, 1/2)`` (``c - m``)."""
    return np.floor(np.asarray(centroid) + 0.5).astype(int)


def _symmetric_window(lam, Q, centroid, omega: float):
    """A real system's classes as the copies whose centroids lie in ``[-1/2, 1/2)``.

    The window rule places its unit window in the largest gap of all
    centroids, so a class at centroid ``c`` can come with its conjugate's
    copy at ``1 - c`` instead of the mirror at ``-c``; the structured solver
    then pairs no conjugates and solves both (at 200 DOF, 398 of 400
    exponents, hill/structured_sparse.py).  In the symmetric window every
    class but one exactly at ``-1/2`` has its mirror beside it.  A copy is
    the start ``(lam + i m omega, Q_{k+m})``, with one harmonic of room
    added on each side so that no block is dropped.
    """
    N = (Q.shape[0] - 1) // 2
    m = _symmetric_shift(centroid)
    if not m.any():
        return lam, Q
    reach = int(np.abs(m).max())
    Qp = fit_harmonics(Q, N + reach)
    out = np.stack([shifted_copy(Qp[:, :, j], int(m[j])) for j in range(lam.size)], axis=2)
    return lam + 1j * omega * m, out


def _selected_classes(system: PeriodicSystem, chain: SparseChain, select, pick, timings=None):
    """Start ``(lam, Q)`` of the selected classes only, from the eigenvalues of the truncation ``N = 1``.

    The eigenvalues of the dense truncation (no eigenvectors: about 60% of
    the full eigen-decomposition) hold ``2N + 1`` copies of every class.  The
    candidates that can be the central copy of a wanted class (the largest
    real parts for ``least_damped``, frequencies within ``N omega`` of the band
    for ``band``) get their eigenvectors by sparse inverse iteration; copies
    of one class (eigenvalues ``i m omega`` apart) keep the one whose
    centroid is nearest zero, and ``pick`` chooses among those.  None when
    this does not give a consistent set (the caller takes all classes).
    """
    from .hill_matrix import _real_or_none, block_toeplitz

    if not system.mass_is_constant:
        return None
    t0 = time.perf_counter()
    N, s, omega = SPARSE_START_HARMONICS, system.state_dim, system.omega
    # the pencil P0 = A - D with M0^-1 folded into A (as hill.hill_matrix
    # builds it), from the state coefficients the later corrections use too
    A = full_coefficients(system)[0]
    P0 = block_toeplitz(A, N)
    P0[np.diag_indices_from(P0)] -= np.kron(np.arange(-N, N + 1) * (1j * omega), np.ones(s))
    Pr = _real_or_none(P0, N, s) if system.is_real else None
    with blas_threads_for(P0.shape[0]):
        lam = scipy.linalg.eigvals(P0 if Pr is None else Pr, check_finite=False)
    copies = 2 * N + 1
    if select[0] == "least_damped":
        cand = np.argsort(-lam.real, kind="stable")[: copies * (int(select[1]) + 1)]
    else:
        lo, hi = float(select[1]) - N * omega, float(select[2]) + N * omega
        cand = np.flatnonzero((np.abs(lam.imag) >= lo) & (np.abs(lam.imag) <= hi))
    Q = np.stack([chain.eigenvector(N, lam[i]) for i in cand], axis=2) if cand.size else np.zeros((copies, system.n, 0))
    e = np.abs(Q) ** 2
    centroid = np.einsum("k,kim->m", np.arange(-N, N + 1), e) / e.sum(axis=(0, 1))
    kept = []
    for j in np.argsort(np.abs(centroid), kind="stable"):
        d = lam[cand[j]] - lam[cand[kept]] if kept else np.zeros(0)
        m = np.round(d.imag / omega)
        same = (m != 0) & (np.abs(d - 1j * m * omega) <= DUPLICATE_TOL * omega)
        if not same.any() and abs(centroid[j]) < 1.0:
            kept.append(int(j))
    kept = np.array(kept, dtype=int)
    _tick(timings, "start", t0)
    if kept.size == 0:
        return None
    idx = kept[pick(lam[cand[kept]])]
    if select[0] == "least_damped" and idx.size != int(select[1]):
        return None
    return lam[cand[idx]], Q[:, :, idx]


def _dense(system: PeriodicSystem, N: int, timings=None, pick=None):
    """One truncation by the dense eigen-decomposition and the centroid-window selection."""
    t0 = time.perf_counter()
    spec = hill_spectrum(system, N)
    _tick(timings, "dense-eig", t0)
    t0 = time.perf_counter()
    sel = select_exponents(spec, system.state_dim, system.n, system.omega)
    if sel.index.size != system.state_dim:
        # even the greedy rule found fewer classes than there are: the
        # copies i m omega apart are not told apart in floating point
        raise ValueError(
            f"Hill's method cannot tell the {system.state_dim} Floquet classes apart at N = {N}: "
            f"found {sel.index.size} (omega = {system.omega:.3g} against a Hill matrix of scale "
            f"{_pencil_scale(system, N):.3g}: its copies differ by less than rounding); rescale time"
        )
    index = sel.index if pick is None else sel.index[pick(spec.eigenvalues[sel.index])]
    raw = spec.eigenvalues[index]
    V = spec.eigenvectors[:, :, index]
    W = spec.left_eigenvectors(index)
    # distance to the nearest other eigenvalue of the truncation
    dist = np.abs(spec.eigenvalues[None, :] - raw[:, None])
    dist[np.arange(raw.size), index] = np.inf
    _tick(timings, "selection", t0)
    energy = sel.energy[index]
    return _finish(system, N, raw, V, W, energy, sel.centroid[index], dist.min(axis=1), sel.rule, spec.solver, timings=timings)


def _tick(timings, key, t0):
    if timings is not None:
        timings[key] = timings.get(key, 0.0) + time.perf_counter() - t0


def _structured_eigenpairs(system, N, start, chain, tol=0.0):
    """Verified central eigenpairs by the structured solver, or None.

    Starts that broke the class check are repaired (:func:`_repair_starts`)
    and solved again.  At most ``REPAIR_ROUNDS`` such
    rounds; what still fails the class check goes to the dense path.
    """
    lam0, Q0 = start
    s = lam0.size  # the state dimension, or fewer with ``select``
    omega = system.omega
    solve, partner = _conjugate_plan(lam0, omega) if system.is_real else (np.arange(lam0.size), np.zeros(0, int))
    starts_l = lam0[solve].astype(complex)
    starts_v = fit_harmonics(Q0[:, :, solve].astype(complex), N)
    clusters = [] if isinstance(chain, SparseChain) else _cluster_plan(N, lam0, Q0, solve, starts_l, omega)
    pairs = [] if isinstance(chain, SparseChain) or not system.is_real else _solved_pairs(starts_l)
    sol = solve_structured(chain, N, starts_l, starts_v, tol, clusters=clusters, pairs=pairs)
    def classes(sol):  # every class's eigenpair, energies and centroids, and whether they pass the check
        raw, V, W = _with_partners(sol, partner)
        energy = harmonic_energy(V, system.n)
        centroid = energy.sum(axis=2) @ np.arange(-N, N + 1)
        return (raw, V, W, energy, centroid), central_classes(raw, V, centroid, omega)

    for round_ in range(REPAIR_ROUNDS + 1):
        if not sol.converged.all() or sol.eigenvalues.size + partner.size != s:
            return None
        (raw, V, W, energy, centroid), ok = classes(sol)
        if ok:
            break
        mirrored = _mirrored_ties(sol, raw, centroid, solve.size, omega) if system.is_real else None
        if mirrored is not None:
            found, ok = classes(mirrored)
            if ok:
                sol, (raw, V, W, energy, centroid) = mirrored, found
                break
        new = _repair_starts(chain, N, raw, V, centroid, solve.size, partner, starts_l, starts_v, omega, system.is_real) if round_ < REPAIR_ROUNDS else None
        if new is None:
            return None
        idx = np.array(sorted(new))
        for j in idx:
            starts_l[j], starts_v[:, :, j] = new[j]
        sol = _splice(sol, idx, solve_structured(chain, N, starts_l[idx], starts_v[:, :, idx], tol))
    K = 2 * N + 1
    # gap to the nearest other eigenvalue: the other classes' copies and this
    # class's own copies (i m omega away) stand for the truncated spectrum
    m = np.arange(-K + 1, K)
    copies = raw[None, :, None] + 1j * omega * m[None, None, :]
    dist = np.abs(copies - raw[:, None, None])
    dist[np.arange(s), np.arange(s), K - 1] = np.inf
    gap = dist.reshape(s, -1).min(axis=1)
    _, Q, Z = _with_partners(sol, partner, "Q", "Z")
    denom = pencil_denominators(system, N, V, W)
    with np.errstate(all="ignore"):
        dlam = chain.truncation_correction(raw, Q, Z, denom, N)
    dlam[~np.isfinite(dlam)] = np.inf
    remainder = np.concatenate([sol.remainder, sol.remainder[partner]])
    label = "structured-sparse" if isinstance(chain, SparseChain) else "structured"
    return raw, V, W, energy, centroid, gap, "centroid-window", label, dlam, remainder, denom


#: A solved eigenpair of a real system whose centroid is this close to
#: +1/2 and whose folded exponent is this close (in omega) to the strip edge
#: may be a real negative multiplier (its own conjugate class) at the tie of
#: its two central copies (:func:`_mirrored_ties`).
TIE_CENTROID = 0.05
TIE_EDGE = 1e-6


def _mirrored_ties(sol, raw, centroid, n_solved, omega):
    """``sol`` with its solved eigenpairs at the +1/2 tie of the strip edge replaced by their mirrors, or None.

    A real negative multiplier is its own conjugate class, and its two
    central copies, at centroids ``+1/2`` and ``-1/2``, are each other's
    mirror (``conj(lam)``, ``Y'_k = conj(Y_-k)``): both exact eigenpairs of
    the truncation, which is symmetric.  Two such classes found on opposite
    sides spread the centroids over exactly one harmonic, and the class
    check refuses them; the mirror of the one at ``+1/2`` is the other copy
    of the same class, with no Newton step.  The caller accepts the result
    only if the class check then passes (a complex pair straddling the edge
    mirrors onto its partner's copy and does not).
    """
    im = np.mod(raw.imag + 0.5 * omega, omega) - 0.5 * omega  # folded into [-omega/2, omega/2)
    edge = np.abs(np.abs(im) - 0.5 * omega) <= TIE_EDGE * omega
    tie = np.flatnonzero(edge[:n_solved] & (np.abs(centroid[:n_solved] - 0.5) <= TIE_CENTROID))
    if tie.size == 0:
        return None

    def mirror(X):
        X = X.copy()
        X[:, :, tie] = X[::-1, :, tie].conj()
        return X

    lam = sol.eigenvalues.copy()
    lam[tie] = lam[tie].conj()
    return type(sol)(eigenvalues=lam, V=mirror(sol.V), W=mirror(sol.W), Q=mirror(sol.Q), Z=mirror(sol.Z),
                     converged=sol.converged, remainder=sol.remainder, iterations=sol.iterations)


def _with_partners(sol, partner, *fields):
    """Eigenvalues and vector fields of ``sol`` with the mirrored conjugate classes appended.

    The conjugate class of a real system has ``conj(lam)`` and vectors
    ``Y'_k = conj(Y_-k)``.
    """
    fields = fields or ("V", "W")
    raw = sol.eigenvalues
    out = [getattr(sol, f) for f in fields]
    if partner.size:
        raw = np.concatenate([raw, raw[partner].conj()])
        out = [np.concatenate([X, X[::-1, :, partner].conj()], axis=2) for X in out]
    return (raw, *out)


def _splice(sol, idx, part):
    """``sol`` with the eigenpairs ``idx`` replaced by those of ``part``."""
    def put(a, b, axis):
        a = a.copy()
        if axis == 0:
            a[idx] = b
        else:
            a[:, :, idx] = b
        return a

    return type(sol)(
        eigenvalues=put(sol.eigenvalues, part.eigenvalues, 0),
        V=put(sol.V, part.V, 2),
        W=put(sol.W, part.W, 2),
        Q=put(sol.Q, part.Q, 2),
        Z=put(sol.Z, part.Z, 2),
        converged=put(sol.converged, part.converged, 0),
        remainder=put(sol.remainder, part.remainder, 0),
        iterations=max(sol.iterations, part.iterations),
    )


def _repair_starts(chain, N, raw, V, centroid, n_solved, partner, starts, starts_v, omega, real=False):
    """New starts for the solved eigenpairs that broke the class check, or None.

    * Two eigenpairs that are copies of one class: the solved one restarts
      from a Ritz pair near the collision (:func:`hill.structured.ritz_pairs`
      on the two vectors involved) that is not a copy of any class found,
      which is the class the two starts both missed.
    * An eigenpair outside the centroid window: it restarts from its copy
      shifted into the window.

    A mirrored conjugate follows its original; what cannot be repaired
    returns None (the dense path decides).
    """
    from .selection import _is_copy, _window

    nq = chain.n
    new = {}
    d = raw[:, None] - raw[None, :]
    d = np.abs(d - 1j * omega * np.round(d.imag / omega))
    pairs = {
        (int(i), int(j))
        for i, j in np.argwhere(np.tril(d <= DUPLICATE_TOL * omega, -1))
        if _is_copy(raw[i], V[:, :, i], raw[j], V[:, :, j], omega)
    }
    if pairs and isinstance(chain, SparseChain):
        return None  # no Ritz subspace on the sparse chain: the dense path decides
    mirror_of = {int(b): n_solved + p for p, b in enumerate(partner)}  # solved index -> its mirror's

    def moved(x):  # how far a solved eigenpair went from its start (folded)
        dx = raw[x] - starts[x]
        return abs(dx - 1j * omega * np.round(dx.imag / omega))

    events = set()
    for i, j in sorted(pairs):
        k = i if i < n_solved else (j if j < n_solved else None)
        if k is None:
            # two mirrors: they follow if their originals collided too
            a, b = int(partner[i - n_solved]), int(partner[j - n_solved])
            if (max(a, b), min(a, b)) in pairs:
                continue
            return None
        keep = j if k == i else i
        if keep >= n_solved:
            # k met the mirror of b: the same event as b meeting k's mirror (conjugation);
            # only one of the two restarts, the one that went farther from its start
            # (else both move, to the one class they missed and its mirror, and a class is
            # lost again: the driveline's f1 cluster at f0 = 0.5625 warm-started from 1% away)
            b = int(partner[keep - n_solved])
            event = (min(k, b), max(k, b))
            if event in events:
                continue
            events.add(event)
            if b != k and k in mirror_of and moved(b) > moved(k):
                k, keep = b, mirror_of[k]
        if k in new:
            continue
        m = int(np.round((raw[keep] - starts[k]).imag / omega))
        s_lam, s_vec = starts[k] + 1j * m * omega, shifted_copy(starts_v[:, :, k], m)
        gap = abs(raw[keep] - s_lam)
        sigma = 0.5 * (raw[keep] + s_lam) if gap > 1e-6 * omega else raw[keep] + 1e-3 * omega * (1 + 1j)
        theta, Y = ritz_pairs(chain, N, sigma, np.stack([V[:, :nq, keep], s_vec], axis=2), steps=RITZ_STEPS)
        for t, y in zip(theta, np.moveaxis(Y, 2, 0)):
            dt = t - raw
            if np.abs(dt - 1j * omega * np.round(dt.imag / omega)).min() > DUPLICATE_TOL * omega:
                if real:
                    # restart from the copy whose vector is central (the window [-1/2, 1/2)
                    # below): a Ritz pair found off centre would fail the check once more
                    m = int(_symmetric_shift(_centroids(y[:, :, None], np.arange(-N, N + 1)))[0])
                    if m and abs(m) <= N:
                        t, y = t + 1j * m * omega, shifted_copy(y, m)
                new[k] = (t, y)
                break
        else:
            return None
    if real:
        # a real system's classes come with their conjugates (centroid -c):
        # the window that holds both members of every pair is [-1/2, 1/2)
        # (the largest-gap window of the rest, taken otherwise, put the edge
        # on either side of such pairs on a third of the warm-started Fig.
        # 4(d) points that failed the check, and its shifts broke it again)
        lo, hi = -0.5, 0.5
    else:
        lo, hi = _window(np.delete(centroid, list(new)))
    out = (centroid < lo) | (centroid >= hi)
    for j in np.flatnonzero(out):
        if j in new:
            continue
        if j >= n_solved:
            # a mirrored conjugate follows its original's shift
            if out[partner[j - n_solved]]:
                continue
            return None
        m = int(np.floor(centroid[j] - lo))
        if abs(m) > N:
            return None
        new[int(j)] = (raw[j] + 1j * m * omega, shifted_copy(V[:, :nq, j], m))
    return new or None


def _cluster_plan(N, lam0, Q0, solve, starts_l, omega):
    """The clusters of :func:`_clusters` as a plan for the first Newton steps, or ``[]``.

    The links are computed at once (a few array operations); the groups,
    their hosts and vectors only when a solved start's first Newton step is
    at least ``CLUSTER_SAFE_STEP`` of its distance to the nearest point it
    is linked with, the case where the joint step can be taken at all.
    """
    links = _links(N, lam0, Q0, omega)
    if links is None:
        return []
    D, link, Q = links
    zero = min(2, N)  # the position of the shift 0 among -2..2 (or -N..N)
    first = np.asarray(solve, dtype=int) * (2 * zero + 1) + zero
    near = np.where(link[first], D[first], np.inf).min(axis=1)
    if not np.isfinite(near).any():
        return []

    def plan(step):
        if np.all(step < CLUSTER_SAFE_STEP * near):
            return []
        return _clusters(N, lam0, Q0, solve, starts_l, omega, links)

    return plan


def _links(N, lam0, Q0, omega):
    """Distances and links of every start's copies ``m = -2..2`` (``None`` if no two are linked)."""
    shifts = np.arange(-min(2, N), min(2, N) + 1)
    pts = (lam0[:, None] + 1j * omega * shifts[None, :]).ravel()
    Q = fit_harmonics(Q0.astype(complex), N)
    e = np.abs(Q) ** 2
    with np.errstate(all="ignore"):
        c0 = np.arange(-N, N + 1) @ e.sum(axis=1) / e.sum(axis=(0, 1))
    cen = (c0[:, None] - shifts[None, :]).ravel()  # a copy shifted by m has its centroid moved by -m
    D = np.abs(pts[:, None] - pts[None, :])
    link = (D < CLUSTER_RADIUS * omega) & (np.abs(cen[:, None] - cen[None, :]) < CLUSTER_CENTROID_GAP)
    np.fill_diagonal(link, False)
    np.fill_diagonal(D, np.inf)
    return None if not link.any() else (D, link, Q)


def _clusters(N, lam0, Q0, solve, starts_l, omega, links=None):
    """Crowded groups of starts, to be solved jointly (``clusters`` of :func:`hill.structured.solve_structured`).

    Separate Newton runs from starts that lie closer together than their
    error (modulo ``i omega``, counting every class's copies) may converge
    to one eigenpair, or not at all: the driveline at ``f0 = 1`` has eight
    exponents within ``0.005 omega`` of the real axis and eight more at the
    strip edge, where separate runs from the previous level collided or
    stalled and the dense path decided.  The points (every class shifted by
    ``m = -2..2`` harmonics, ``(lam + i m omega, Y_{k+m})``) are grouped by
    links shorter than ``CLUSTER_RADIUS * omega`` between points whose
    start centroids differ by less than ``CLUSTER_CENTROID_GAP``; a group holding a solved
    start and at least one other point is a cluster: its solved starts are
    its members, the other points its extra vectors, each iterated with the
    factors of its nearest member.

    Parameters
    ----------
    N : int
    lam0, Q0 : ndarray
        Every start (all classes, mirrored ones included).
    solve : ndarray of int
        Indices of ``lam0`` that are solved.
    starts_l : ndarray
        The solved starts (positions are the members' indices).
    omega : float

    Returns
    -------
    list of list
        ``[members, lam_x, Q_x, hosts, near]`` each, ``Q_x`` a callable
        (the vectors are built only if the joint step is taken), ``near``
        each member's distance to the group's nearest other point.
    """
    s = lam0.size
    shifts = np.arange(-min(2, N), min(2, N) + 1)
    pts = (lam0[:, None] + 1j * omega * shifts[None, :]).ravel()
    if links is None:
        links = _links(N, lam0, Q0, omega)
    if links is None:  # nothing crowded
        return []
    D, link, Q = links
    link = link | np.eye(pts.size, dtype=bool)  # every point is its own neighbour below
    M = shifts.size
    cls = np.repeat(np.arange(s), M)
    sh = np.tile(shifts, s)
    # connected components: every point takes the smallest label among its
    # neighbours until none changes (a few rounds: clusters are small; the
    # validation of a sparse-graph routine cost more than this)
    label = np.arange(pts.size)
    while True:
        nxt = np.where(link, label[None, :], pts.size).min(axis=1)
        if np.array_equal(nxt, label):
            break
        label = nxt
    sizes = np.bincount(label, minlength=pts.size)
    first = np.asarray(solve, dtype=int) * M + int(np.flatnonzero(shifts == 0)[0])
    labs = np.unique(label[first][sizes[label[first]] >= 2])
    # a class twice in one group is a chain through a whole period, and a
    # group too large costs more than it saves: both are left to Newton
    idx = np.flatnonzero(np.isin(label, labs))
    key, count = np.unique(label[idx] * s + cls[idx], return_counts=True)
    labs = np.setdiff1d(labs, np.concatenate([key[count > 1] // s, labs[sizes[labs] > CLUSTER_MAX_SIZE]]))
    solved = np.zeros(s, dtype=bool)
    solved[solve] = True
    position = np.full(s, -1)
    position[solve] = np.arange(len(solve))
    is_member = (sh == 0) & solved[cls]
    out = []
    for L in labs:
        comp = np.flatnonzero(label == L)
        mp, ep = comp[is_member[comp]], comp[~is_member[comp]]
        members = position[cls[mp]]
        hosts = members[np.argmin(D[np.ix_(ep, mp)], axis=1)] if ep.size else members[:0]
        near = np.where(link[np.ix_(mp, comp)] & (D[np.ix_(mp, comp)] < np.inf), D[np.ix_(mp, comp)], np.inf).min(axis=1)  # to the points it is linked with
        # the extra vectors are built only if the joint step is taken
        out.append([members, pts[ep].copy(), _copies(Q, cls[ep], sh[ep]), hosts, near])
    return out


def _copies(Q, cls, sh):
    """A callable giving the unit copies ``Y_{k+m}`` of the classes ``cls`` shifted by ``sh``."""
    def make():
        K = Q.shape[0]
        if cls.size == 0:
            return np.zeros(Q.shape[:2] + (0,), complex)
        pad = np.zeros((K + 4,) + Q.shape[1:], complex)
        pad[2 : K + 2] = Q
        X = pad[np.arange(K)[:, None] + 2 + sh[None, :], :, cls[None, :]]  # (K, e, n)
        X = np.ascontiguousarray(np.transpose(X, (0, 2, 1)))
        return X / np.linalg.norm(X.reshape(-1, X.shape[2]), axis=0)
    return make


def _conjugate_plan(lam0, omega):
    """Which starts to solve for a real system, and whose conjugate to add.

    Starts come in conjugate pairs; one of a pair is solved and the other is
    its conjugate, except where the folded exponent is within
    ``SELF_CONJUGATE_BAND * omega`` of the real axis or the strip edge: a real
    multiplier may form there, which is its own conjugate, so both members
    are solved.  Returns (indices to solve, positions among those whose
    conjugates are added).
    """
    lam0 = np.asarray(lam0)
    im = np.mod(lam0.imag + 0.5 * omega, omega) - 0.5 * omega
    near = (np.abs(im) < SELF_CONJUGATE_BAND * omega) | (0.5 * omega - np.abs(im) < SELF_CONJUGATE_BAND * omega)
    # each upper start's nearest conjugate: a partner when it is the mirror
    # to rounding, lies below the axis, is not near, and no other start claims it
    pairs = _exact_mirrors(lam0, ~near)
    mirrored = np.zeros(lam0.size, dtype=bool)
    mirrored[[j for _, j in pairs]] = True
    solve = np.flatnonzero(~mirrored)
    has = np.zeros(lam0.size, dtype=bool)
    has[[i for i, _ in pairs]] = True
    return solve, np.flatnonzero(has[solve])


def _exact_mirrors(lam, allowed) -> list:
    """Pairs ``(i, j)``: an upper start ``i`` and its conjugate ``j``, both ``allowed``.

    ``j`` is the start nearest ``conj(lam[i])`` (``i`` itself left out), a
    partner when it is that mirror to rounding and lies below the axis; a
    start claimed by an earlier ``i`` is not claimed again.
    """
    lam = np.asarray(lam)
    upper = np.flatnonzero(allowed & (lam.imag > 0))
    d = np.abs(lam[None, :] - lam[upper].conj()[:, None])
    d[np.arange(upper.size), upper] = np.inf
    j = np.argmin(d, axis=1) if lam.size else np.zeros(0, int)
    ok = (d[np.arange(upper.size), j] <= 1e-8 * (1.0 + np.abs(lam[upper]))) & allowed[j] & (lam[j].imag < 0)
    pairs, seen = [], set()
    for i, jj in zip(upper[ok], j[ok]):
        if int(jj) not in seen:
            pairs.append((int(i), int(jj)))
            seen.add(int(jj))
    return pairs


def _solved_pairs(lam) -> list:
    """Positions ``(i, j)`` of solved starts that are each other's exact conjugates (upper member first).

    These are the pairs :func:`_conjugate_plan` solves both (near the real
    axis or the strip edge); :func:`hill.structured.solve_structured` may
    split them after its first step.
    """
    return _exact_mirrors(lam, np.ones(np.shape(lam), dtype=bool))


def _finish(system, N, raw, V, W, energy, centroid, gap, rule, solver, dlam=None, remainder=None, denom=None,
            timings=None):
    """Truncation correction, rounding and reporting data of selected eigenpairs (see :func:`_finish_many`)."""
    one = (lambda x: None if x is None else np.asarray(x)[None])
    return _finish_many([system], N, raw[None], V[None], W[None], energy[None], centroid[None], gap[None], rule,
                        solver, one(dlam), one(remainder), one(denom), timings)[0]


def _finish_many(systems, N, raw, V, W, energy, centroid, gap, rule, solver, dlam=None, remainder=None, denom=None,
                 timings=None, coefficients=None) -> list:
    """Truncation correction, rounding and reporting data of the selected eigenpairs of a batch.

    ``systems`` share their shapes (state, order, bandwidth); every array
    has a leading axis over them: ``raw``, ``centroid``, ``gap`` (P, m),
    ``V``, ``W`` (P, 2N+1, s, m), ``energy`` (P, m, 2N+1, n).
    ``coefficients``, if given, is ``(A, B, H)`` of
    :func:`hill.correction.full_coefficients` stacked over the systems.
    Returns one level record (a dict) per system.
    """
    t0 = time.perf_counter()
    system = systems[0]
    omega = np.array([x.omega for x in systems])
    if (denom is None or dlam is None) and coefficients is None:
        coef = [full_coefficients(x) for x in systems]
        coefficients = np.stack([c[0] for c in coef]), np.stack([c[1] for c in coef]), coef[0][2]
    if denom is None or dlam is None:
        A, Bf, H = coefficients
        if denom is None:
            denom = denominators_many(Bf, H, N, V, W)
        if dlam is None:
            dlam = (np.zeros(raw.shape, dtype=complex) if H == 0
                    else corrections_many(A, Bf, H, N, omega, raw, V, W, denom))
    # rounding: eps * |pencil| * condition number of each eigenvalue, at most
    # the sqrt(eps) sensitivity of a (2x2) Jordan block
    eps = np.finfo(float).eps
    scale = np.array([_pencil_scale(x, N) for x in systems])[:, None]
    kappa = conditions_many(V, W, denom)
    with np.errstate(invalid="ignore", over="ignore"):
        rounding = np.minimum(ROUNDING_FACTOR * eps * scale * kappa, np.sqrt(eps) * scale)
        # at least the rounding of the exponent's own magnitude (fast modes)
        rounding = np.maximum(rounding, MAGNITUDE_ROUNDING * eps * np.abs(raw))
    if remainder is not None:
        rounding = rounding + remainder  # what the structured solver's last Newton step left
    # first-order perturbation holds while the correction is small next to
    # the distance to the nearest other eigenvalue of the truncation
    valid = np.isfinite(dlam) & (np.abs(dlam) <= PERTURBATIVE_FRACTION * gap)
    corrected = raw + np.where(valid, dlam, 0)
    lam = canonical_exponents(corrected, omega[:, None])
    with np.errstate(invalid="ignore"):
        turns = np.round((corrected.imag - lam.imag) / omega[:, None])
    shift = np.clip(np.where(np.isfinite(turns), turns, 0), -(2**62), 2**62).astype(int)
    # per-harmonic decay of the eigenvectors at the truncation edge
    e = energy.sum(axis=-1)  # (P, m, 2N+1)
    edge = np.maximum(e[..., 0], e[..., -1])
    inner = np.maximum(e[..., 1], e[..., -2]) if N >= 1 else edge
    with np.errstate(all="ignore"):
        decay = np.max(np.where(inner > 0, edge / inner, 1.0), axis=1)
    nq = system.n if system.order == 2 else system.state_dim
    orders = _sort_key(lam)
    out = []
    for p, order in enumerate(orders):
        out.append({
            "N": N,
            "exponents": lam[p][order],
            # estimated error of the reported exponents (see hill.correction)
            "correction": float(np.max(np.abs(dlam[p][valid[p]]), initial=0.0)),
            "perturbative": bool(valid[p].all()),
            "rounding": float(np.max(rounding[p])),
            "condition": kappa[p][order],
            "decay": float(decay[p]),
            "shift": shift[p][order],
            "energy": energy[p][order],
            "centroid": centroid[p][order],
            "rule": rule,
            "solver": solver,
            # start of a neighbouring solve: unfolded corrected exponents and
            # the central harmonic of their eigenvectors
            "start": (corrected[p][order], np.ascontiguousarray(V[p][:, :nq, :][:, :, order])),
        })
    _tick(timings, "correction", t0)
    return out


def _truncation_estimate(run, change) -> float:
    """Truncation error of a level: the perturbative estimate, or, for
    exponents where perturbation theory does not hold (near a Jordan block),
    the change from the previous level."""
    if run["perturbative"]:
        return run["correction"]
    return max(run["correction"], np.inf if change is None else change)


def _stalled(history, omega: float) -> bool:
    """True when the last STALL_LEVELS changes all exceed STALL_RATIO times
    the smallest change before them, and STALL_MIN_CHANGE * omega.

    The truncation error of a resolved system falls much faster than that
    while N grows by half or more per level, so such a run is not
    converging (typically a nearly singular M(t), whose fast modes no
    affordable truncation resolves); growing N to the limit would only cost
    time.
    """
    if len(history) < STALL_LEVELS + 1:
        return False
    changes = [c for _, c in history]
    best = min(changes[:-STALL_LEVELS])
    return all(c > max(STALL_RATIO * best, STALL_MIN_CHANGE * omega) for c in changes[-STALL_LEVELS:])


def _still_resolving(runs) -> bool:
    """Is the truncation still resolving the eigenvectors (their edge decay falling fast)?

    The changes between levels of a system whose modulation spreads the
    eigenvectors over more harmonics than the first levels hold grow at
    first (x'' + 0.01 x' + 40000 (1 + 0.1 cos t) x = 0: changes 2e-3, 2e-2,
    7e-2 at N = 3, 6, 12, then 1e-9 at N = 20) while the ratio of the edge
    harmonic's energy to the next one falls (6.2, 2.8, 0.7, 0.18); a
    nearly singular mass, which no truncation resolves, has that ratio
    rising instead (0.07 ... 0.24).  No stall is declared while it falls by
    at least ``STALL_DECAY_FALL`` a level.
    """
    return len(runs) >= 2 and runs[-1]["decay"] < STALL_DECAY_FALL * runs[-2]["decay"]


def _consistent(prev, cur, change: float, tol: float) -> bool:
    """Did the coarser level's estimate account for the change to this one?

    The corrected exponents of two truncations may differ by at most the sum
    of their estimated errors (times ``CONSISTENCY_FACTOR``); a larger change
    means a coarser selection or estimate was not yet trustworthy.
    """
    return change <= CONSISTENCY_FACTOR * (prev["correction"] + cur["correction"]) + tol


def _predict_harmonics(runs, tol: float, H: int, N_max: int) -> int:
    """Next truncation, from the decay of the error estimate.

    With two truncations the decay rate is measured between them; with one it
    is taken from the eigenvectors' energy ratio between the last two
    harmonics at the edge (the error falls by about that factor per extra
    harmonic).  The step aims at ``TARGET_MARGIN * tol`` and lies between one
    harmonic and ``max(H, N)``.
    """
    last = runs[-1]
    N = last["N"]
    step_max = max(H, N, 1)
    d1 = last["correction"]
    rate = None
    if len(runs) >= 2:
        d0 = runs[-2]["correction"]
        if 0 < d1 < d0 < np.inf:
            rate = np.log(d1 / d0) / (N - runs[-2]["N"])
    elif 0 < last["decay"] < 1:
        rate = np.log(last["decay"])
    if rate is None or not np.isfinite(d1) or d1 <= 0:
        step = max(H, N // 2, 1)
    elif d1 <= tol:
        step = 1
    else:
        step = int(np.clip(np.ceil(np.log(TARGET_MARGIN * tol / d1) / rate), 1, step_max))
    return min(N + step, N_max)


def _single_level_ok(run, system: PeriodicSystem, tol: float) -> bool:
    """May a warm-start truncation be accepted without a second level?

    Only when perturbation theory holds for every selected exponent (so that
    the first-order correction is an estimate of the truncation error, not
    just a number), the truncation error and rounding together are within
    ``tol``, and the exponents satisfy Liouville's formula
    (:func:`_liouville_ok`).  This is stricter than the adaptive loop's stop,
    which has the change from a coarser level to go on and accepts a
    truncation error at the rounding floor.
    """
    return run["perturbative"] and run["correction"] + run["rounding"] <= tol and _liouville_ok(run, system, tol)


def _liouville_ok(run, system: PeriodicSystem, tol: float) -> bool:
    """Liouville residual within ``tol``, or within the rounding of the ``state_dim`` exponents summed."""
    return _liouville(run, system) <= max(tol, system.state_dim * run["rounding"])


def _liouville(run, system: PeriodicSystem) -> float:
    """|sum of Re(exponents) - mean trace|: zero for the true exponents.

    Zero (not available) when only some exponents were computed (``select``).
    """
    if run["exponents"].size != system.state_dim:
        return 0.0
    return abs(run["exponents"].real.sum() - system.mean_trace().real)


def analyze(
    system: PeriodicSystem,
    harmonics: int | None = None,
    tol: float = 1e-10,
    *,
    max_harmonics: int | None = None,
    guess: "int | FloquetResult | None" = None,
    solver: str = "auto",
    balance: "bool | None" = None,
    select=None,
) -> FloquetResult:
    """Floquet exponents of a periodic system by Hill's method.

    The system is expanded in ``2N+1`` Fourier harmonics of ``omega``, the
    truncated Hill eigenproblem (a generalized pencil when the mass matrix
    varies in time) is solved, and one exponent per Floquet class is chosen
    by the centroid-window rule (see :mod:`hill.selection`).

    Parameters
    ----------
    system : PeriodicSystem
        The system to analyse.
    harmonics : int, optional
        Fixed truncation ``N`` (harmonics each side).  The error estimate is
        then the change from the truncation ``N - max(1, bandwidth)``.  With
        None (default) ``N`` grows from ``max(2, 2 * bandwidth)`` until two
        successive truncations agree to ``tol``.
    tol : float, optional
        Absolute tolerance on the exponents (units of ``omega``), default
        1e-10.
    max_harmonics : int, optional
        Largest truncation the adaptive scheme may use, the first one
        included; default: the largest whose Hill matrix has at most
        :data:`DEFAULT_MAX_SIZE` rows (:data:`MAX_ROWS` on the sparse
        structured path, whose cost grows only linearly with the truncation).
    guess : int or FloquetResult, optional
        A warm start.  A ``FloquetResult`` of this function for a nearby
        system (a neighbouring point of a sweep or root search) gives its
        truncation and, to the structured solver, its exponents and
        eigenvectors as start values; an int gives a truncation only.  The
        truncation is solved first and accepted alone if it meets ``tol`` by
        its own estimate (first-order correction valid for every exponent,
        plus rounding, plus the Liouville residual); otherwise the adaptive
        scheme goes on from it.  Ignored when ``harmonics`` is given, except
        for the start values.
    solver : {"auto", "structured", "dense"}, optional
        ``"auto"`` (default): for coefficients with one harmonic
        (``bandwidth == 1``) and a state of at least
        :data:`STRUCTURED_MIN_STATE` components, the structured solver of :mod:`hill.structured`
        (Newton on the matrix continued fraction, ``O(N n^3)``), whose
        exponents are accepted only after the class check of
        :func:`hill.selection.central_classes`, and the dense
        eigen-decomposition wherever that check fails or the bandwidth is
        larger.  ``"structured"``: the same without the size threshold.
        ``"dense"``: the dense eigen-decomposition of the whole truncated
        Hill matrix at every level (the reference).
    balance : bool, optional
        Solve in balanced coordinates ``q = diag(d) q~`` (``d`` powers of two
        that bring the diagonals of the mean ``K``, ``omega C`` and
        ``omega^2 M`` to at most 1).  The exponents are the same; the
        rounding part of ``error_estimate`` then does not depend on the
        units of the coordinates.  Default None: balance second-order
        systems with at least :data:`BALANCE_MIN_DOF` coordinates
        (finite-element models).  ``harmonic_content``, ``participation``
        and the start data are always in the system's own coordinates.
    select : tuple, optional
        Compute only some exponents: ``("least_damped", k)``, the ``k`` with
        the largest real parts, or ``("band", f_lo, f_hi)``, those whose
        frequency ``|Im lam|`` (of the unfolded central copy: the frequency
        of the solution's central harmonic) lies in ``[f_lo, f_hi]``.  The
        classes are chosen once, at the first truncation, and refined
        through the levels; ``error_estimate`` and ``converged`` certify
        the selected exponents (truncation correction, rounding, change
        between levels), while the Liouville check, which needs all of
        them, is not made (``info["liouville_residual"]`` is None).
        Default None: all ``state_dim`` exponents.

    Returns
    -------
    FloquetResult
        ``exponents`` on ``-omega/2 < Im <= omega/2``, sorted by decreasing
        real part; ``harmonics`` the truncation used; ``error_estimate`` the
        largest change of any exponent between the last two truncations
        (or the Liouville residual, if larger); ``harmonic_content`` and
        ``participation`` from the eigenvectors; ``info`` with the selection
        rule, truncation history, timings and the Liouville residual.

    Raises
    ------
    ValueError
        If ``system`` is not a :class:`PeriodicSystem`, ``harmonics`` or
        ``max_harmonics`` is not a positive integer, ``guess`` is neither a
        positive integer nor a Hill result of a system of the same size,
        ``solver`` is unknown, ``select`` is malformed or selects nothing,
        or ``tol`` is not positive.

    Warns
    -----
    ConvergenceWarning
        If the error estimate exceeds ``tol``.  Exponents at a transition
        curve (a Jordan block of the monodromy matrix) are only determined to
        about the square root of machine precision, by any method.
    """
    if not isinstance(system, PeriodicSystem):
        raise ValueError(f"system must be a hill.PeriodicSystem, got {type(system).__name__}")
    tol = positive_float(tol, "tol")
    if balance is None:
        balance = system.order == 2 and system.n >= BALANCE_MIN_DOF
    elif not isinstance(balance, (bool, np.bool_)):
        raise ValueError(f"balance must be True, False or None, got {balance!r}")
    d = _balancing(system) if balance else None
    if d is not None:
        system = _scaled(system, d)
    s = system.state_dim
    pick = _picker(select, s)
    H = system.bandwidth
    if solver not in ("auto", "structured", "dense"):
        raise ValueError(f"solver must be 'auto', 'structured' or 'dense', got {solver!r}")
    structured = H == 1 and (solver == "structured" or (solver == "auto" and s >= STRUCTURED_MIN_STATE))
    sparse = (structured and system.order == 2 and system.n >= SPARSE_MIN_DOF
              and SparseChain.density(system) <= SPARSE_MAX_DENSITY)
    max_harmonics = _max_harmonics(max_harmonics, s, sparse)
    N_start = min(max(MIN_HARMONICS, 2 * H), max_harmonics)  # every truncation within max_harmonics
    if harmonics is not None:
        if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
            raise ValueError(f"harmonics must be a positive integer, got {harmonics!r}")
        harmonics = int(harmonics)
        rows = s * (2 * harmonics + 1)
        if rows > MAX_ROWS:
            raise ValueError(
                f"harmonics={harmonics} makes a Hill matrix of {rows} rows ({16e-9 * rows**2:.3g} GB), "
                f"more than the {MAX_ROWS} rows any eigensolver here can take"
            )
    _check_scale(system, max(max_harmonics, harmonics or 0))

    start, guess = _warm_start(guess, system, tol, max_harmonics, pick)
    if start is not None and d is not None:
        start = (start[0], start[1] / d[None, :, None])

    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    history, accepted_single, stalled = [], False, False
    chain = None
    if structured:
        chain = SparseChain(system) if sparse else Chain(system)
        N_first = harmonics if harmonics is not None else (guess or N_start)
        if start is None and sparse and pick is not None:
            start = _selected_classes(system, chain, select, pick, timings)
        if start is None and sparse:
            start = _dense_classes(system, SPARSE_START_HARMONICS, timings)
        elif start is None and (pick is not None or s * (2 * N_first + 1) > COLD_DENSE_MAX_ROWS):
            # too large for a dense first level: start from the mean system
            t0 = time.perf_counter()
            start = mean_start(system)
            _tick(timings, "start", t0)
    if start is not None and pick is not None and start[0].size == s:
        start = _picked(start, pick)
        if start[0].size == 0:
            raise ValueError(f"select={select!r} selects no exponent of this system")

    def level(N, start, retry=True):
        return _solve(system, N, start, chain, timings, tol, pick, retry)

    if harmonics is not None:
        runs = [level(harmonics, start)]
        consistent = True
    elif H == 0:
        # constant coefficients: every truncation is exact
        runs = [_solve(system, 1, timings=timings, pick=pick)]
        consistent = True
    else:
        def run_level(N, prev):
            # from a dense level of this system, a failed structured attempt is not
            # retried from the dense classes at MIN_HARMONICS (no better start)
            if prev is None:
                return level(N, start)
            return level(N, prev["start"], retry="structured" in prev["solver"])

        runs, history, consistent, accepted_single, stalled = _drive(
            _adaptive(system, N_start if guess is None else guess, guess is not None, tol, max_harmonics), run_level)
    result = _result(system, runs, history, consistent, accepted_single, stalled, tol=tol, d=d, select=select,
                     guess=guess, elapsed=time.perf_counter() - t_start, timings=timings)
    if not result.converged:
        warnings.warn(_unconverged_message(result), ConvergenceWarning, stacklevel=2)
    return result


def _max_harmonics(max_harmonics, s: int, sparse: bool = False) -> int:
    """The largest truncation: ``max_harmonics`` checked, or the default for a state of ``s``."""
    if max_harmonics is None:
        # the sparse solver's memory grows only linearly with the truncation
        return max(MIN_HARMONICS, ((MAX_ROWS if sparse else DEFAULT_MAX_SIZE) // s - 1) // 2)
    if isinstance(max_harmonics, bool) or not isinstance(max_harmonics, (int, np.integer)) or max_harmonics < 1:
        raise ValueError(f"max_harmonics must be a positive integer, got {max_harmonics!r}")
    return int(max_harmonics)


def _warm_start(guess, system: PeriodicSystem, tol: float, max_harmonics: int, pick=None):
    """``(start, N)`` of a ``guess``: start data (or None) and the truncation to begin at (or None)."""
    start = None
    if isinstance(guess, FloquetResult):
        start = _start_of(guess, system)
        if pick is None and start[0].size != system.state_dim:
            raise ValueError(f"guess holds {start[0].size} of the {system.state_dim} exponents (a select= result); "
                             "pass the same select, or a full result")
        guess = _resolved_harmonics(guess, system, tol)
    if guess is not None:
        if isinstance(guess, bool) or not isinstance(guess, (int, np.integer)) or guess < 1:
            raise ValueError(f"guess must be a positive integer or a FloquetResult of hill.analyze, got {guess!r}")
        guess = int(min(guess, max_harmonics))
    return start, guess


def _check_scale(system: PeriodicSystem, N: int) -> None:
    """ValueError if the Hill matrix at ``N`` harmonics is beyond what the eigensolvers take."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        scale = max(_pencil_scale(system, N), _state_scale(system))
    if not scale <= MAX_PENCIL_SCALE:
        raise ValueError(
            f"the Hill matrix of this system has entries of size {scale:.3g} (omega = {system.omega:.3g}), "
            f"beyond {MAX_PENCIL_SCALE:.0e}, where the eigensolvers overflow; rescale time or the coefficients"
        )


def _adaptive(system: PeriodicSystem, N_first: int, warm: bool, tol: float, max_harmonics: int):
    """The adaptive truncation scheme, as a coroutine.

    Yields ``(N, previous level or None)`` for each truncation it wants and
    is sent that level's record; returns ``(runs, history, consistent,
    accepted_single, stalled)``.  :func:`analyze` drives it one system at a
    time (:func:`_drive`); :func:`hill.batch.analyze_many` drives many at
    once, solving each round's levels as a batch.
    """
    omega = system.omega
    runs = [(yield N_first, None)]
    history = []
    consistent = accepted_single = stalled = False
    if warm and _single_level_ok(runs[0], system, tol):
        consistent = accepted_single = True
    while not accepted_single:
        N_next = _predict_harmonics(runs, tol, system.bandwidth, max_harmonics)
        if N_next <= runs[-1]["N"]:
            break
        runs.append((yield N_next, runs[-1]))
        change = exponent_distance(runs[-1]["exponents"], runs[-2]["exponents"], omega)
        history.append((N_next, change))
        consistent = _consistent(runs[-2], runs[-1], change, tol)
        # stop when the truncation error is below tol, or below the
        # rounding level, which more harmonics cannot improve
        floor = max(tol, runs[-1]["rounding"])
        if (
            consistent
            and _truncation_estimate(runs[-1], change) <= floor
            and _liouville_ok(runs[-1], system, tol)
        ):
            break
        if _stalled(history, omega) and not _still_resolving(runs):
            stalled = True
            break
    return runs, history, consistent, accepted_single, stalled


def _drive(plan, run_level):
    """Run an :func:`_adaptive` plan to its end, solving each level it asks for with ``run_level(N, prev)``."""
    try:
        request = next(plan)
        while True:
            request = plan.send(run_level(*request))
    except StopIteration as stop:
        return stop.value


def _result(system, runs, history, consistent, accepted_single, stalled, *, tol, d, select, guess, elapsed,
            timings, batch=None) -> FloquetResult:
    """The :class:`FloquetResult` of a finished truncation scheme (``d``: balancing scales or None)."""
    s = system.state_dim
    omega = system.omega
    final = runs[-1]
    lam = final["exponents"]
    last_change = history[-1][1] if history else None
    trunc_err = _truncation_estimate(final, last_change)
    if not consistent and last_change is not None:
        trunc_err = max(trunc_err, last_change)
    trunc_err += final["rounding"]
    liouville = _liouville(final, system)
    error = max(trunc_err, liouville)
    converged = bool(error <= tol)
    energy, start_data = final["energy"], final["start"]
    if d is not None:
        # back to the system's own coordinates
        start_data = (start_data[0], start_data[1] * d[None, :, None])
        energy = harmonic_energy(start_data[1], system.n)
    info = {
        "selection": final["rule"],
        "eigensolver": final["solver"],
        "eigensolvers": [r["solver"] for r in runs],
        "start": start_data,
        "balance": d,
        "history": history,
        "harmonic_shift": final["shift"],
        "condition": final["condition"],
        "centroid": final["centroid"],
        "liouville_residual": None if lam.size != s else float(liouville),
        "select": select,
        "truncation_correction": float(final["correction"]),
        "consistent": consistent,
        "warm_start": guess,
        "single_level": accepted_single,
        "stalled": stalled,
        "matrix_size": s * (2 * final["N"] + 1),
        "time": elapsed,
        "timings": timings,
    }
    if batch is not None:
        info["batch"] = batch
    return FloquetResult(
        exponents=lam,
        omega=omega,
        method="hill",
        harmonics=final["N"],
        error_estimate=float(error),
        converged=converged,
        tol=tol,
        harmonic_content=energy,
        participation=energy.sum(axis=1),
        info=info,
    )


def _unconverged_message(result: FloquetResult) -> str:
    """The :class:`ConvergenceWarning` text of a result that missed its tol."""
    why = " (the truncation series is not converging)" if result.info["stalled"] else ""
    return (f"Hill's method did not reach tol={result.tol:.1e}{why}: error estimate "
            f"{result.error_estimate:.2e} at {result.harmonics} harmonics (matrix size "
            f"{result.info['matrix_size']}); raise max_harmonics or loosen tol")


def _picker(select, s: int):
    """The index rule of ``select``: exponents (unfolded) -> indices of those wanted."""
    if select is None:
        return None
    if not isinstance(select, (tuple, list)) or not select or select[0] not in ("least_damped", "band"):
        raise ValueError(f"select must be ('least_damped', k) or ('band', f_lo, f_hi), got {select!r}")
    if select[0] == "least_damped":
        k = select[1] if len(select) == 2 else None
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= s:
            raise ValueError(f"select=('least_damped', k) needs an integer k in 1..{s}, got {select!r}")
        return lambda lam: np.sort(np.argsort(-np.round(lam.real, 12), kind="stable")[: int(k)])
    if len(select) != 3:
        raise ValueError(f"select=('band', f_lo, f_hi) needs two frequencies, got {select!r}")
    from ._checks import real_number

    lo, hi = real_number(select[1], "f_lo"), real_number(select[2], "f_hi")
    if not 0 <= lo <= hi:
        raise ValueError(f"select=('band', f_lo, f_hi) needs 0 <= f_lo <= f_hi, got {select!r}")
    return lambda lam: np.flatnonzero((np.abs(lam.imag) >= lo) & (np.abs(lam.imag) <= hi))


def _resolved_harmonics(result: FloquetResult, system: PeriodicSystem, tol: float) -> int:
    """The truncation a warm start from ``result`` begins at: its own, or a smaller one it over-resolves.

    Along a sweep or a traced curve every analysis starts at its
    neighbour's truncation, so a truncation raised at one hard point (a
    near-degenerate pair whose change between levels needed many harmonics
    to settle) was carried along the rest of the chain: on the Fig. 4(d)
    trace 93 analyses ran at ``N = 10`` with first-order corrections of
    about 1e-23.  The truncation error of a level is bounded, in practice,
    by the eigenvectors' energy fraction at its edge harmonic ``+-N``
    (:data:`RESOLVED_EDGE_FACTOR`), so the start is the smallest ``N`` (at
    least :data:`MIN_HARMONICS`) from which every edge fraction of
    ``result``'s vectors, times the pencil scale, is below ``TARGET_MARGIN
    * tol``.  This only chooses where the adaptive scheme begins: a level
    that misses ``tol`` by its own estimate goes on upward.
    """
    N = int(result.harmonics)
    energy = result.harmonic_content
    if energy is None or N <= MIN_HARMONICS or energy.shape[1] != 2 * N + 1:
        return N
    e = energy.sum(axis=2)  # (m, 2N+1)
    with np.errstate(all="ignore"):
        e = e / e.sum(axis=1, keepdims=True)
    edge = np.maximum(e[:, N::-1], e[:, N:]).max(axis=0)  # edge[k]: largest fraction at harmonic -k or k
    if not np.all(np.isfinite(edge)):
        return N
    small = RESOLVED_EDGE_FACTOR * _pencil_scale(system, N) * edge <= TARGET_MARGIN * tol
    if not small[N]:
        return N
    # the smallest k from which every edge fraction out to N is small
    k = N
    while k > MIN_HARMONICS and small[k - 1]:
        k -= 1
    return k


def _start_of(result: FloquetResult, system: PeriodicSystem):
    """Start exponents and eigenvectors of a previous Hill result."""
    start = result.info.get("start") if result.method == "hill" else None
    nq = system.n if system.order == 2 else system.state_dim
    if start is None:
        raise ValueError("guess must be a FloquetResult of hill.analyze (it carries no start data)")
    lam, Q = start
    if lam.ndim != 1 or not 0 < lam.size <= system.state_dim or Q.shape[1:] != (nq, lam.size):
        raise ValueError(
            f"guess is the result of a system with {lam.size} exponents; this system has {system.state_dim}"
        )
    return lam, Q
