"""Front end: the monodromy matrix and the Floquet exponents read from it.

:func:`monodromy` integrates ``Phi' = A(t) Phi`` over one period with one of
the integrators in :data:`floquet_ref.integrators.INTEGRATORS`;
:func:`analyze` turns ``Phi(T)`` into a :class:`hill.FloquetResult`, with an
error estimate from a second, cheaper run of the same method.
"""

from __future__ import annotations

import numbers
import time
import warnings

import numpy as np
from scipy.optimize import linear_sum_assignment

from hill.result import ConvergenceWarning, FloquetResult, canonical_exponents
from hill.system import PeriodicSystem

from .integrators import INTEGRATORS
from .state_matrix import StateMatrix

__all__ = ["monodromy", "analyze"]

#: Exponents whose real parts differ by at most this fraction of omega count
#: as tied when sorting (complex-conjugate pairs agree to rounding, ~1e-15
#: omega; 1e-10 leaves ample margin yet splits any physical difference).
SORT_TIE_TOL = 1e-10

#: Rounding floor of the exponent error estimate: LAPACK's eig returns the
#: eigenvalues of ``Phi + E`` with ``|E| = c eps |Phi|``, c a modest function
#: of the size that in practice is about 1 (LAPACK Users' Guide, Sec. 4.8).
ROUNDOFF_FLOOR_FACTOR = 1.0

#: If the displacement part of an eigenvector holds less than this fraction
#: of its squared norm (a Floquet solution whose q vanishes at t0), the
#: participation is read from the velocity part instead; sqrt(eps) marks
#: where the displacement part is rounding noise.
DISPLACEMENT_SHARE_MIN = np.sqrt(np.finfo(float).eps)


# ----------------------------------------------------------------- validation
def _check_system(system) -> PeriodicSystem:
    if not isinstance(system, PeriodicSystem):
        raise TypeError(
            f"system must be a hill.PeriodicSystem, got {type(system).__name__}; "
            "build one with PeriodicSystem.from_fourier or PeriodicSystem.first_order"
        )
    return system


def _check_positive(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _check_steps(steps):
    if steps is None:
        return None
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral):
        raise ValueError(f"steps must be a positive integer or None, got {steps!r}")
    if steps < 1:
        raise ValueError(f"steps must be at least 1, got {steps}")
    return int(steps)


def _check_t0(t0) -> float:
    if isinstance(t0, bool) or not isinstance(t0, numbers.Real) or not np.isfinite(t0):
        raise ValueError(f"t0 must be a finite real number, got {t0!r}")
    return float(t0)


def _integrator(system, method, rtol, atol, steps):
    """Validate the options and build the integrator."""
    _check_system(system)
    if not isinstance(method, str) or method not in INTEGRATORS:
        raise ValueError(
            f"method must be one of {sorted(INTEGRATORS)}, got {method!r}"
        )
    rtol = _check_positive(rtol, "rtol")
    atol = _check_positive(atol, "atol")
    steps = _check_steps(steps)
    return INTEGRATORS[method].from_options(system, rtol, atol, steps)


# ----------------------------------------------------------------- public API
def monodromy(system, method="dop853", rtol=1e-12, atol=1e-14, steps=None, t0=0.0):
    """Monodromy matrix ``Phi(t0 + T, t0)`` of a periodic system.

    Integrates ``Phi' = A(t) Phi`` from ``Phi(t0) = I`` over one period
    ``T = 2 pi / omega``, i.e. the ``state_dim`` unit initial conditions at
    once.  For a second-order system the state is ``x = [q, q']``.

    Parameters
    ----------
    system : hill.PeriodicSystem
        The system.
    method : {"dop853", "gauss"}
        ``"dop853"``: scipy's adaptive 8th-order Dormand-Prince
        (``solve_ivp``) with tolerances ``rtol`` and ``atol``.
        ``"gauss"``: fixed-step two-stage Gauss-Legendre collocation
        (order 4, symplectic) with ``steps`` steps.
    rtol, atol : float
        Tolerances of ``"dop853"`` (ignored by ``"gauss"``); ``rtol`` must be
        at least ``100 eps`` (about 2.2e-14).
    steps : int, optional
        Steps per period of ``"gauss"`` (ignored by ``"dop853"``); default
        ``max(200, 32 * bandwidth)``.
    t0 : float
        Start of the period.

    Returns
    -------
    ndarray, shape (state_dim, state_dim)
        Real for a real system, complex otherwise.

    Raises
    ------
    TypeError
        If ``system`` is not a :class:`hill.PeriodicSystem`.
    ValueError
        On an unknown method, non-positive ``rtol`` or ``atol``, an ``rtol``
        below ``100 eps``, ``steps`` not a positive integer, a non-finite
        ``t0``, or a period more than :data:`MAX_PERIOD_WORK` times the
        fastest time scale of the system.
    RuntimeError
        If the DOP853 integration fails.
    """
    integrator = _integrator(system, method, rtol, atol, steps)
    t0 = _check_t0(t0)
    _check_work(system)
    run = integrator.propagate(StateMatrix(system), t0, system.period, system.bandwidth)
    return run.matrix


#: Largest period accepted, in units of the fastest time scale ``1 / |A(t)|``:
#: an explicit integrator needs at least a few steps per unit, so a million
#: units are already minutes of DOP853 on a 9-DOF system, and more would not
#: finish in any useful time.
MAX_PERIOD_WORK = 1e6


def _check_work(system) -> None:
    """Refuse a period that no time integration can cover (``T |A|`` too large)."""
    T = system.period
    samples = np.linspace(0.0, T, 17)[:-1]
    with np.errstate(all="ignore"):
        rate = max(float(np.abs(system.state_matrix(t)).sum(axis=0).max()) for t in samples)
    work = T * rate
    if not work <= MAX_PERIOD_WORK:  # also NaN
        raise ValueError(
            f"the period {T:.3g} is {work:.3g} times the fastest time scale of the system "
            f"(more than {MAX_PERIOD_WORK:g}): a time integration over it would not finish"
        )


def analyze(
    system, method="dop853", rtol=1e-12, atol=1e-14, steps=None, tol=1e-8, t0=0.0
):
    """Floquet exponents of a periodic system from its monodromy matrix.

    The multipliers are the eigenvalues of ``Phi(T)`` and the exponents
    ``log(multiplier) / T``, folded onto ``-omega/2 < Im <= omega/2`` and
    sorted by decreasing real part (ties, such as conjugate pairs, by
    increasing imaginary part).

    Parameters
    ----------
    system : hill.PeriodicSystem
        The system.
    method : {"dop853", "gauss"}
        Integrator, as in :func:`monodromy`.
    rtol, atol : float
        Tolerances of ``"dop853"``.
    steps : int, optional
        Steps per period of ``"gauss"``.
    tol : float
        Requested absolute accuracy of the exponents; ``converged`` is
        ``error_estimate <= tol``.
    t0 : float
        Start of the period (the exponents do not depend on it, the
        eigenvectors and participation do).

    Returns
    -------
    hill.FloquetResult
        ``method`` is ``"monodromy-dop853"`` or ``"monodromy-gauss"``,
        ``harmonics`` and ``harmonic_content`` are None, ``participation``
        has shape ``(state_dim, n)``: the normalised ``|v_j|^2`` of the
        displacement part ``v = x[:n]`` of each multiplier's eigenvector
        (all of ``x`` for a first-order system).  ``info`` holds
        ``monodromy``, ``multipliers``, ``exponent_errors`` (per exponent),
        ``liouville_residual`` (``|Re(sum exponents - mean_trace)|`` combined
        with the imaginary part's difference modulo ``omega``),
        ``nfev``, ``steps``, ``elapsed`` (seconds, main run),
        ``elapsed_total``, the settings of both runs and ``t0``.

    Raises
    ------
    TypeError
        If ``system`` is not a :class:`hill.PeriodicSystem`.
    ValueError
        On invalid options, as in :func:`monodromy`, or a non-positive
        ``tol``.
    RuntimeError
        If an integration fails.

    Warns
    -----
    hill.ConvergenceWarning
        If ``error_estimate > tol``.

    Notes
    -----
    *Error estimate.*
    The integration is repeated with a cheaper setting of the same method and
    the exponents of the two runs are paired (by an optimal assignment of the
    multipliers).  For each exponent the difference ``|log(mu'/mu)| / T`` is
    scaled into an error estimate of the main run:

    * ``"gauss"``: Richardson with half the steps, error = diff / 15
      (the scheme is of order 4);
    * ``"dop853"``: rtol and atol 100 times looser; DOP853's global error is
      roughly proportional to its tolerance, so the error is taken as
      ``10 * (rtol / rtol') * diff`` = diff / 10, a safety factor of 10 on
      exact proportionality (it is only approximate).  For rtol > 1e-8 the
      comparison run is 100 times tighter instead and the error is diff.

    A rounding floor ``eps |Phi|_2 / (|mu| T)`` (the backward error of
    ``eig``) is added.  ``error_estimate`` is the largest over exponents.

    *Accuracy limits.* Near a Jordan block -- on a stability transition curve, where two
    multipliers meet at +1 or -1 -- the exponents are determined only to about
    ``sqrt(eps |Phi|) / T``, whatever the integrator; that loss is inherent in
    reading exponents from a defective matrix, and the scaled difference may
    then underestimate it.  Test stability there through ``trace(Phi)``
    instead.  Strongly decaying exponents (tiny multipliers next to large
    ones) are likewise poorly determined by ``Phi``, which the rounding floor
    reports.
    """
    start = time.perf_counter()
    integrator = _integrator(system, method, rtol, atol, steps)
    _check_work(system)
    tol = _check_positive(tol, "tol")
    t0 = _check_t0(t0)
    A = StateMatrix(system)
    T, omega, bw = system.period, system.omega, system.bandwidth

    main = integrator.propagate(A, t0, T, bw)
    other_integrator = integrator.comparison()
    other = other_integrator.propagate(A, t0, T, bw)

    mu, vectors = np.linalg.eig(main.matrix)
    mu_other = np.linalg.eigvals(other.matrix)
    errors = _exponent_errors(mu, mu_other, main.matrix, T, integrator.error_factor(other_integrator))

    exponents = canonical_exponents(np.log(mu.astype(complex)) / T, omega)
    order = _sort_order(exponents, omega)
    exponents, mu, vectors, errors = exponents[order], mu[order], vectors[:, order], errors[order]
    error_estimate = float(np.max(errors))
    converged = bool(error_estimate <= tol)

    info = {
        "monodromy": main.matrix,
        "multipliers": mu,
        "exponent_errors": errors,
        "liouville_residual": _liouville_residual(exponents, system),
        "nfev": main.nfev,
        "steps": main.steps,
        "elapsed": main.elapsed,
        "settings": integrator.settings(),
        "comparison": {
            **other_integrator.settings(),
            "nfev": other.nfev,
            "steps": other.steps,
            "elapsed": other.elapsed,
            "error_factor": integrator.error_factor(other_integrator),
        },
        "t0": t0,
    }
    result_method = f"monodromy-{integrator.name}"
    if not converged:
        warnings.warn(
            f"{result_method}: estimated exponent error {error_estimate:.3g} exceeds "
            f"tol={tol:.3g} (settings {integrator.settings()}); "
            + (
                "increase steps"
                if integrator.name == "gauss"
                else "tighten rtol/atol, or the exponents are ill-determined by the monodromy"
            ),
            ConvergenceWarning,
            stacklevel=2,
        )
    info["elapsed_total"] = time.perf_counter() - start
    return FloquetResult(
        exponents=exponents,
        omega=omega,
        method=result_method,
        harmonics=None,
        error_estimate=error_estimate,
        converged=converged,
        tol=tol,
        harmonic_content=None,
        participation=_participation(vectors, system),
        info=info,
    )


# -------------------------------------------------------------------- helpers
def _exponent_errors(mu, mu_other, matrix, period, factor) -> np.ndarray:
    """Per-exponent error estimate (see :func:`analyze`), in the order of ``mu``."""
    rows, cols = linear_sum_assignment(np.abs(mu[:, None] - mu_other[None, :]))
    paired = np.empty_like(mu)
    paired[rows] = mu_other[cols]
    tiny = np.finfo(float).tiny
    size = np.maximum(np.abs(mu), tiny)
    diff = np.abs(np.log(np.maximum(np.abs(paired), tiny) / size) + 1j * np.angle(paired / mu))
    floor = ROUNDOFF_FLOOR_FACTOR * np.finfo(float).eps * np.linalg.norm(matrix, 2) / size
    return (factor * diff + floor) / period


def _sort_order(exponents: np.ndarray, omega: float) -> np.ndarray:
    """Indices sorting by decreasing real part, ties by increasing imaginary part."""
    order = np.argsort(-exponents.real, kind="stable")
    result = []
    group = [order[0]]
    for i in order[1:]:
        if exponents.real[group[-1]] - exponents.real[i] <= SORT_TIE_TOL * omega:
            group.append(i)
        else:
            result.extend(sorted(group, key=lambda j: exponents.imag[j]))
            group = [i]
    result.extend(sorted(group, key=lambda j: exponents.imag[j]))
    return np.array(result, dtype=int)


def _liouville_residual(exponents: np.ndarray, system: PeriodicSystem) -> float:
    """``|sum(exponents) - mean_trace|``, the imaginary part taken modulo omega."""
    diff = np.sum(exponents) - system.mean_trace()
    omega = system.omega
    im = diff.imag - omega * np.round(diff.imag / omega)
    return float(np.hypot(diff.real, im))


def _participation(vectors: np.ndarray, system: PeriodicSystem) -> np.ndarray:
    """Per-coordinate share of each eigenvector, shape (state_dim, n)."""
    n = system.n
    energy = np.abs(vectors.T) ** 2  # (exponent, component)
    if system.order == 1:
        return energy / energy.sum(axis=1, keepdims=True)
    disp, vel = energy[:, :n], energy[:, n:]
    total = energy.sum(axis=1, keepdims=True)
    use_vel = disp.sum(axis=1, keepdims=True) < DISPLACEMENT_SHARE_MIN * total
    share = np.where(use_vel, vel, disp)
    return share / share.sum(axis=1, keepdims=True)
