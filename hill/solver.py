"""``hill.analyze``: Floquet exponents by Hill's method, with adaptive truncation."""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.optimize import linear_sum_assignment

from .hill_matrix import hill_spectrum
from .result import ConvergenceWarning, FloquetResult, canonical_exponents
from .selection import select_exponents
from .system import PeriodicSystem

__all__ = ["analyze", "DEFAULT_MAX_SIZE"]

#: Largest Hill matrix (rows) the adaptive truncation will build by default:
#: a dense eigen-decomposition of this size takes tens of seconds on a
#: 2-core machine, beyond any interactive use.
DEFAULT_MAX_SIZE = 2400

#: Successive truncation changes shrinking by less than this ratio are taken
#: as geometric convergence (the Hill truncation error of finite Fourier
#: coefficients decays faster than geometrically), which allows the tail
#: estimate in :func:`_truncation_error`; 0.3 keeps the tail sum within 1.5x
#: of its first term.
GEOMETRIC_RATIO_MAX = 0.3

#: A truncation change at most this fraction of omega means the coarser
#: truncation already had about four correct digits: its eigenvectors are
#: resolved and the changes that follow decay at the asymptotic rate.  Larger
#: changes (a selection that still moves between truncations) never feed the
#: geometric tail estimate.
ASYMPTOTIC_CHANGE = 1e-4

#: Smallest truncation tried first by the adaptive scheme.
MIN_HARMONICS = 2


def _wrapped_distance(a: np.ndarray, b: np.ndarray, omega: float) -> np.ndarray:
    """|a - b| with the imaginary difference taken modulo omega (matrix)."""
    d = a[:, None] - b[None, :]
    im = d.imag - omega * np.round(d.imag / omega)
    return np.hypot(d.real, im)


def _match_error(a: np.ndarray, b: np.ndarray, omega: float) -> float:
    """Largest distance between two exponent sets after optimal matching."""
    cost = _wrapped_distance(a, b, omega)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def _sort_key(lam: np.ndarray) -> np.ndarray:
    # decreasing real part, ties (to rounding) by increasing imaginary part
    return np.lexsort((lam.imag, -np.round(lam.real, 12)))


def _solve(system: PeriodicSystem, N: int):
    spec = hill_spectrum(system, N)
    sel = select_exponents(spec, system.state_dim, system.n if system.order == 2 else system.n, system.omega)
    raw = spec.eigenvalues[sel.index]
    lam = canonical_exponents(raw, system.omega)
    shift = np.round((raw.imag - lam.imag) / system.omega).astype(int)
    order = _sort_key(lam)
    return {
        "N": N,
        "exponents": lam[order],
        "shift": shift[order],
        "energy": sel.energy[sel.index][order],
        "centroid": sel.centroid[sel.index][order],
        "rule": sel.rule,
        "solver": spec.solver,
        "count": sel.index.size,
    }


def _truncation_error(changes: list[float], omega: float) -> float:
    """Error estimate of the finest truncation from the successive changes.

    With one change, the change itself (the coarser result's error bounds the
    finer one's when convergence is monotone).  With two or more, if the
    previous change was already in the asymptotic regime (at most
    ``ASYMPTOTIC_CHANGE * omega``) and the last two changes shrink by a ratio
    ``r < GEOMETRIC_RATIO_MAX``, the remaining error of the finest result is
    that of a geometric tail, ``d_last r / (1 - r)``; otherwise the last
    change.
    """
    if not changes:
        return np.inf
    d = changes[-1]
    if len(changes) >= 2 and 0 < changes[-2] <= ASYMPTOTIC_CHANGE * omega:
        r = d / changes[-2]
        if r < GEOMETRIC_RATIO_MAX:
            return d * r / (1.0 - r)
    return d


def _liouville(run, system: PeriodicSystem) -> float:
    """|sum of Re(exponents) - mean trace|: zero for the true exponents."""
    return abs(run["exponents"].real.sum() - system.mean_trace().real)


def _next_harmonics(N: int, bandwidth: int) -> int:
    return N + max(bandwidth, N // 2, 1)


def analyze(
    system: PeriodicSystem,
    harmonics: int | None = None,
    tol: float = 1e-10,
    *,
    max_harmonics: int | None = None,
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
        Largest truncation the adaptive scheme may use; default: the largest
        whose Hill matrix has at most :data:`DEFAULT_MAX_SIZE` rows.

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
        If ``system`` is not a :class:`PeriodicSystem`, ``harmonics`` is not
        a positive integer, or ``tol`` is not positive.

    Warns
    -----
    ConvergenceWarning
        If the error estimate exceeds ``tol``.  Exponents at a transition
        curve (a Jordan block of the monodromy matrix) are only determined to
        about the square root of machine precision, by any method.
    """
    if not isinstance(system, PeriodicSystem):
        raise ValueError(f"system must be a hill.PeriodicSystem, got {type(system).__name__}")
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise ValueError(f"tol must be a positive number, got {tol!r}") from None
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a positive number, got {tol!r}")
    s = system.state_dim
    H = system.bandwidth
    if max_harmonics is None:
        max_harmonics = max(MIN_HARMONICS + H, (DEFAULT_MAX_SIZE // s - 1) // 2)
    elif isinstance(max_harmonics, bool) or not isinstance(max_harmonics, (int, np.integer)) or max_harmonics < 1:
        raise ValueError(f"max_harmonics must be a positive integer, got {max_harmonics!r}")

    t_start = time.perf_counter()
    omega = system.omega
    if harmonics is not None:
        if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
            raise ValueError(f"harmonics must be a positive integer, got {harmonics!r}")
        N_coarse = int(harmonics) - max(1, H)
        runs = ([_solve(system, N_coarse)] if N_coarse >= 1 else []) + [_solve(system, int(harmonics))]
        changes = [_match_error(b["exponents"], a["exponents"], omega) for a, b in zip(runs, runs[1:])]
        trunc_err = _truncation_error(changes, omega)
    else:
        N = max(MIN_HARMONICS, 2 * H)
        runs = [_solve(system, N)]
        changes = []
        while True:
            N_next = min(_next_harmonics(runs[-1]["N"], H), max_harmonics)
            if N_next <= runs[-1]["N"]:
                break
            runs.append(_solve(system, N_next))
            changes.append(_match_error(runs[-1]["exponents"], runs[-2]["exponents"], omega))
            if max(_truncation_error(changes, omega), _liouville(runs[-1], system)) <= tol:
                break
        trunc_err = _truncation_error(changes, omega)
    history = [(b["N"], d) for b, d in zip(runs[1:], changes)]
    final = runs[-1]
    lam = final["exponents"]
    liouville = _liouville(final, system)
    error = max(trunc_err, liouville)
    converged = bool(error <= tol)
    elapsed = time.perf_counter() - t_start
    energy = final["energy"]
    result = FloquetResult(
        exponents=lam,
        omega=system.omega,
        method="hill",
        harmonics=final["N"],
        error_estimate=float(error),
        converged=converged,
        tol=tol,
        harmonic_content=energy,
        participation=energy.sum(axis=1),
        info={
            "selection": final["rule"],
            "eigensolver": final["solver"],
            "history": history,
            "harmonic_shift": final["shift"],
            "centroid": final["centroid"],
            "liouville_residual": float(liouville),
            "truncation_change": float(trunc_err),
            "matrix_size": s * (2 * final["N"] + 1),
            "time": elapsed,
        },
    )
    if not converged:
        warnings.warn(
            f"Hill's method did not reach tol={tol:.1e}: error estimate "
            f"{error:.2e} at {final['N']} harmonics (matrix size "
            f"{s * (2 * final['N'] + 1)}); raise max_harmonics or loosen tol",
            ConvergenceWarning,
            stacklevel=2,
        )
    return result
