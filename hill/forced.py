"""Forced periodic response by harmonic balance.

For the forced second-order system

    M(t) q'' + C(t) q' + K(t) q = f(t),

with coefficients and forcing periodic of period ``T = 2 pi / omega``, the
steady-state periodic response ``q(t) = sum_{k=-N..N} Q_k exp(i k omega t)``
satisfies, harmonic by harmonic,

    sum_m [ -(m omega)^2 M_{k-m} + i m omega C_{k-m} + K_{k-m} ] Q_m = F_k,
    k = -N..N,

a block-Toeplitz linear system (the second-order Hill operator at exponent
``lambda = 0``).  For a first-order system ``x' = A(t) x + f(t)`` the system
is ``sum_m [ i m omega delta_{km} I - A_{k-m} ] X_m = F_k``.  The mass matrix
stays in the operator: no Fourier series of ``M(t)^-1`` is formed.

A periodic response exists and is unique exactly when no Floquet multiplier
equals one, i.e. when no Floquet exponent is congruent to zero modulo
``i omega``.  The distance of the spectrum from that condition, measured with
:func:`hill.analyze`, decides whether the response is near a resonance; see
:func:`forced_response`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Mapping

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from ._checks import positive_float
from .hill_matrix import block_toeplitz
from .result import ConvergenceWarning, FloquetResult
from .solver import analyze
from .system import PeriodicSystem

__all__ = [
    "ForcedResponse",
    "ResonanceWarning",
    "forced_response",
    "driveline_forced_response",
    "harmonic_balance_matrix",
    "RESONANCE_MARGIN",
]

#: Default resonance margin, as a fraction of ``omega``: a forced response is
#: called near-resonant when some Floquet exponent lies within this distance
#: of ``i k omega``.  Near a simple exponent the response amplitude grows like
#: 1/distance, so at 1% of the harmonic spacing one mode already dominates the
#: response by two orders of magnitude over an off-resonant harmonic and the
#: amplitude changes by order one when the speed changes by about 1%.
RESONANCE_MARGIN = 1e-2

#: Tolerance (fraction of ``omega``) to which the Floquet exponents used for
#: the resonance test are computed: the test compares distances of order
#: ``RESONANCE_MARGIN * omega``, so eight digits are far more than enough and
#: keep :func:`hill.analyze` at a small truncation.
RESONANCE_EXPONENT_TOL = 1e-8

#: Largest harmonic-balance matrix (rows) the adaptive truncation builds by
#: default; the final singular-value decomposition at this size takes a few
#: seconds on a 2-core machine.
DEFAULT_MAX_SIZE = 2400

#: Smallest truncation tried first by the adaptive scheme (as in hill.analyze).
MIN_HARMONICS = 2

#: Reciprocal condition number (LAPACK 1-norm estimate) below which the
#: harmonic-balance matrix is taken as singular: at machine epsilon a solve
#: has no correct digit left, so there is no periodic response to report.
SINGULAR_RCOND = np.finfo(float).eps

#: Samples per period per retained harmonic used to bracket the peak of
#: ``|q_j(t)|`` in :attr:`ForcedResponse.max_amplitude` before it is refined
#: by a bounded scalar minimisation; eight per harmonic bracket every local
#: maximum of a trigonometric polynomial of that degree.
PEAK_SAMPLES_PER_HARMONIC = 8

#: Relative imaginary part (rounding of the exponential-basis solve) below
#: which the response of a real system to a real forcing is taken as real.
REAL_RESPONSE_TOL = 1e-12


class ResonanceWarning(UserWarning):
    """A forced response is near a resonance (or does not exist)."""


# --------------------------------------------------------------- validation
def _as_vector(value, n: int, key) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise ValueError(f"forcing[{key!r}] is not an array: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ValueError(f"forcing[{key!r}] must be a numeric vector, got dtype {arr.dtype}")
    arr = arr.astype(complex if np.iscomplexobj(arr) else float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(
            f"forcing[{key!r}] must be a vector of length n = {n} (the system's "
            f"size), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"forcing[{key!r}] has non-finite entries (NaN or inf)")
    return arr


def _forcing_to_exponential(forcing, n: int) -> np.ndarray:
    """Convert ``{0: f0, k: (fc_k, fs_k)}`` (or a plain vector) to ``(2P+1, n)``."""
    if not isinstance(forcing, Mapping):
        forcing = {0: forcing}
    if len(forcing) == 0:
        raise ValueError("forcing is empty; give at least one term, e.g. {1: (f_cos, f_sin)}")
    terms: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
    for key, value in forcing.items():
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or key < 0:
            raise ValueError(
                f"forcing has key {key!r}; keys must be harmonic numbers 0, 1, 2, ... "
                "of the system's omega"
            )
        key = int(key)
        if key == 0:
            if isinstance(value, tuple):
                raise ValueError("forcing[0] must be a single vector (the mean), not a tuple")
            terms[0] = (_as_vector(value, n, 0), None)
        else:
            if not (isinstance(value, (tuple, list)) and len(value) == 2):
                raise ValueError(f"forcing[{key}] must be a pair (f_cos, f_sin) of vectors")
            terms[key] = (_as_vector(value[0], n, key), _as_vector(value[1], n, key))
    P = max(terms)
    out = np.zeros((2 * P + 1, n), dtype=complex)
    for k, (fc, fs) in terms.items():
        if k == 0:
            out[P] += fc
        else:
            out[P + k] += 0.5 * (fc - 1j * fs)
            out[P - k] += 0.5 * (fc + 1j * fs)
    return out


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _pad_rows(X: np.ndarray, N: int) -> np.ndarray:
    """Zero-pad ``(2P+1, n)`` harmonic coefficients to ``(2N+1, n)``, ``N >= P``."""
    P = (X.shape[0] - 1) // 2
    out = np.zeros((2 * N + 1, X.shape[1]), dtype=complex)
    out[N - P : N + P + 1] = X
    return out


# ----------------------------------------------------------- harmonic balance
def harmonic_balance_matrix(system: PeriodicSystem, N: int) -> np.ndarray:
    """The harmonic-balance matrix of ``system`` truncated at ``N`` harmonics.

    Parameters
    ----------
    system : PeriodicSystem
    N : int
        Harmonics each side (``k = -N..N``).

    Returns
    -------
    ndarray, shape (n(2N+1), n(2N+1))
        Block ``(k, m)`` is ``-(m omega)^2 M_{k-m} + i m omega C_{k-m} +
        K_{k-m}`` (order 2) or ``i m omega delta_{km} I - A_{k-m}`` (order 1);
        blocks ordered ``k = -N..N``.
    """
    n = system.n
    D = np.kron(1j * system.omega * np.arange(-N, N + 1), np.ones(n))
    if system.order == 1:
        Z = -block_toeplitz(system.fourier("A"), N)
        Z[np.diag_indices_from(Z)] += D
        return Z
    Z = block_toeplitz(system.fourier("K"), N)
    Z = Z + block_toeplitz(system.fourier("C"), N) * D[None, :]
    Z = Z + block_toeplitz(system.fourier("M"), N) * (D * D)[None, :]
    return Z


def _solve(system: PeriodicSystem, F: np.ndarray, N: int):
    """Response harmonics at truncation ``N``; NaN if the matrix is singular."""
    n = system.n
    Z = harmonic_balance_matrix(system, N)
    rhs = _pad_rows(F, N).ravel()
    with warnings.catch_warnings():
        # an exactly singular matrix is detected from rcond below
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu, piv = scipy.linalg.lu_factor(Z, check_finite=False)
    anorm = float(np.abs(Z).sum(axis=0).max())
    rcond, _ = scipy.linalg.lapack.zgecon(lu, anorm, norm="1")
    if not rcond > SINGULAR_RCOND:
        return np.full((2 * N + 1, n), np.nan + 0j), Z, float(rcond)
    Q = scipy.linalg.lu_solve((lu, piv), rhs, check_finite=False)
    return Q.reshape(2 * N + 1, n), Z, float(rcond)


def _relative_change(Q: np.ndarray, Q_prev: np.ndarray) -> float:
    N = (Q.shape[0] - 1) // 2
    diff = np.linalg.norm(Q - _pad_rows(Q_prev, N))
    scale = np.linalg.norm(Q)
    if not np.isfinite(diff):
        return np.inf
    return float(diff / scale) if scale > 0 else float(diff)


def _next_harmonics(N: int, bandwidth: int) -> int:
    return N + max(bandwidth, N // 2, 1)


# ---------------------------------------------------------------- resonance
@dataclass(frozen=True)
class _Resonance:
    harmonic: int
    exponent: complex
    distance: float


def _nearest_resonance(floquet: FloquetResult, harmonics=None) -> _Resonance:
    """The exponent closest to some ``i k omega``, written at its own harmonic.

    Each exponent is taken in the representative whose Hill eigenvector is
    centred on harmonic zero (the canonical exponent plus ``i shift omega``),
    i.e. at the frequency at which the mode actually oscillates; ``k`` is the
    harmonic nearest to that frequency.  With ``harmonics`` (a set of
    non-negative integers) only exponents nearest to ``+-k`` for ``k`` in the
    set are considered.
    """
    omega = floquet.omega
    shift = np.asarray(floquet.info.get("harmonic_shift", np.zeros(floquet.exponents.size)))
    lam = floquet.exponents + 1j * omega * shift
    k = np.round(lam.imag / omega).astype(int)
    dist = np.abs(lam - 1j * omega * k)
    if harmonics is not None:
        dist = np.where(np.isin(np.abs(k), list(harmonics)), dist, np.inf)
    # among (near-)ties prefer the exponent at the lowest non-negative harmonic
    j = int(np.lexsort((np.abs(k), k < 0, np.round(dist / omega, 12)))[0])
    return _Resonance(int(k[j]), complex(lam[j]), float(dist[j]))


# ------------------------------------------------------------------- result
def _frozen(a):
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ForcedResponse:
    """Steady-state periodic response of a forced periodic system.

    ``q(t) = sum_{k=-N..N} Q_k exp(i k omega t)`` (``x(t)`` for a first-order
    system).  Build with :func:`forced_response`.

    Attributes
    ----------
    coefficients : ndarray of complex, shape (2N+1, n)
        Exponential Fourier coefficients ``Q_k``, index ``k + N``.  All NaN if
        no periodic response exists (singular harmonic-balance matrix).
    omega : float
        Fundamental frequency of the system and forcing.
    order : int
        Order of the system (2: ``q`` are displacements; 1: ``x`` is the state).
    harmonics : int
        Truncation ``N`` used.
    error_estimate : float
        Relative change of the response harmonics (2-norm over all harmonics
        and coordinates, relative to the response norm) from the previous
        truncation.
    converged : bool
        Whether ``error_estimate <= tol``.
    tol : float
        Requested relative tolerance.
    condition : float
        2-norm condition number of the harmonic-balance matrix (ratio of its
        largest to smallest singular value; inf if singular).
    near_resonance : bool
        True if a Floquet exponent lies within ``resonance_margin * omega`` of
        some ``i k omega`` (a multiplier close to 1), or the harmonic-balance
        matrix is singular.
    nearest_exponent : complex
        The Floquet exponent closest to any ``i k omega``, in the
        representative at the frequency where the mode oscillates.
    resonance_harmonic : int
        The harmonic ``k`` that exponent is closest to.
    resonance_distance : float
        ``|nearest_exponent - i k omega|``.
    stable : bool
        Whether the unforced system is asymptotically stable (Floquet growth
        rate <= ``hill.STABILITY_TOL * omega``).  If False the periodic
        response still solves the equations, but a time simulation does not
        converge to it: the free solution grows without bound.
    growth_rate : float
        Largest real part of the Floquet exponents.
    floquet : FloquetResult
        The Floquet analysis used for the resonance and stability test.
    info : mapping
        Truncation history ``[(N, change), ...]``, the forcing harmonics,
        the system's bandwidth, the resonance margin, the LAPACK reciprocal-condition estimate,
        matrix size and timing.
    """

    coefficients: np.ndarray
    omega: float
    order: int
    harmonics: int
    error_estimate: float
    converged: bool
    tol: float
    condition: float
    near_resonance: bool
    nearest_exponent: complex
    resonance_harmonic: int
    resonance_distance: float
    stable: bool
    growth_rate: float
    floquet: FloquetResult
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "coefficients", _frozen(self.coefficients))
        object.__setattr__(self, "info", dict(self.info))

    # ------------------------------------------------------------ properties
    @property
    def n(self) -> int:
        """Number of response coordinates."""
        return self.coefficients.shape[1]

    @property
    def period(self) -> float:
        """Period ``2 pi / omega``."""
        return 2.0 * np.pi / self.omega

    @property
    def exists(self) -> bool:
        """False if the harmonic-balance matrix was singular (no periodic response)."""
        return bool(np.all(np.isfinite(self.coefficients)))

    @cached_property
    def is_real(self) -> bool:
        """True if ``q(t)`` is real for real ``t`` (``Q_{-k} = conj(Q_k)``)."""
        Q = self.coefficients
        scale = max(float(np.abs(Q).max()), np.finfo(float).tiny) if self.exists else 1.0
        return bool(np.all(np.abs(Q - np.conj(Q[::-1])) <= REAL_RESPONSE_TOL * scale))

    @cached_property
    def amplitudes(self) -> np.ndarray:
        """Cosine/sine amplitudes per harmonic and coordinate.

        ``q(t) = a_0 + sum_{k>=1} a_k cos(k omega t) + b_k sin(k omega t)``.

        Returns
        -------
        ndarray, shape (N+1, 2, n)
            ``[k, 0, :] = a_k``, ``[k, 1, :] = b_k``; ``[0, 0, :]`` is the mean
            and ``[0, 1, :]`` is zero.  Real when :attr:`is_real`, otherwise
            complex.
        """
        Q = self.coefficients
        N = self.harmonics
        pos, neg = Q[N:], Q[N::-1]
        out = np.empty((N + 1, 2, self.n), dtype=complex)
        out[:, 0] = pos + neg
        out[:, 1] = 1j * (pos - neg)
        out[0, 0] = Q[N]
        out[0, 1] = 0.0
        return _frozen(out.real if self.is_real else out)

    @cached_property
    def magnitudes(self) -> np.ndarray:
        """Amplitude of each harmonic per coordinate, ``sqrt(|a_k|^2 + |b_k|^2)``.

        Returns
        -------
        ndarray, shape (N+1, n)
            Row 0 is ``|mean|``.
        """
        a = self.amplitudes
        return _frozen(np.sqrt(np.abs(a[:, 0]) ** 2 + np.abs(a[:, 1]) ** 2))

    def at(self, t):
        """Evaluate the response at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Times.

        Returns
        -------
        ndarray, shape (n,) or (m, n)
            ``q(t)``; real when :attr:`is_real`.
        """
        ts = np.asarray(t, dtype=float)
        N = self.harmonics
        phase = np.exp(1j * self.omega * np.multiply.outer(ts, np.arange(-N, N + 1)))
        q = phase @ self.coefficients
        return q.real if self.is_real else q

    @cached_property
    def max_amplitude(self) -> float:
        """Largest ``|q_j(t)|`` over all coordinates and one period (mean included).

        Found on a grid of ``PEAK_SAMPLES_PER_HARMONIC * (N + 1)`` samples and
        refined around the best sample by bounded scalar minimisation, to
        about 1e-10 of the period in time.
        """
        if not self.exists:
            return float("nan")
        samples = PEAK_SAMPLES_PER_HARMONIC * (self.harmonics + 1)
        dt = self.period / samples
        ts = np.arange(samples) * dt
        mag = np.abs(self.at(ts))
        best = 0.0
        for j in range(self.n):
            i = int(np.argmax(mag[:, j]))
            res = minimize_scalar(
                lambda s: -abs(self.at(s)[j]),
                bounds=(ts[i] - dt, ts[i] + dt),
                method="bounded",
                options={"xatol": 1e-10 * self.period},
            )
            best = max(best, float(mag[i, j]), float(-res.fun))
        return best

    def __repr__(self) -> str:
        return (
            f"ForcedResponse(n={self.n}, harmonics={self.harmonics}, "
            f"max_amplitude={self.max_amplitude:.6g}, near_resonance={self.near_resonance}, "
            f"stable={self.stable}, condition={self.condition:.3g}, "
            f"error_estimate={self.error_estimate:.2g}, converged={self.converged})"
        )


# ---------------------------------------------------------------- front end
def forced_response(
    system: PeriodicSystem,
    forcing,
    harmonics: int | None = None,
    tol: float = 1e-10,
    *,
    resonance_margin: float = RESONANCE_MARGIN,
    max_harmonics: int | None = None,
    floquet: FloquetResult | None = None,
) -> ForcedResponse:
    """Steady-state periodic response by harmonic balance.

    Solves ``M(t) q'' + C(t) q' + K(t) q = f(t)`` (or ``x' = A(t) x + f(t)``
    for a first-order system) for the periodic solution
    ``q(t) = sum_{k=-N..N} Q_k exp(i k omega t)`` from the block-Toeplitz
    system ``sum_m [-(m omega)^2 M_{k-m} + i m omega C_{k-m} + K_{k-m}] Q_m =
    F_k``.  The mass matrix stays in the operator (never inverted as a
    series).

    The periodic solution exists and is unique when no Floquet multiplier
    equals one.  Whether it is what a time simulation settles to is a
    different question: only if the unforced system is stable.  For an
    unstable system (``result.stable`` False) the periodic solution is
    returned all the same, but every other solution departs from it
    exponentially.

    Parameters
    ----------
    system : PeriodicSystem
        Second- or first-order system; its ``omega`` is the fundamental
        frequency of the forcing too.
    forcing : dict or array_like
        ``{0: f_mean, k: (f_cos_k, f_sin_k), ...}`` meaning ``f(t) = f_mean +
        sum_k f_cos_k cos(k omega t) + f_sin_k sin(k omega t)``, vectors of
        length ``n`` (a plain vector: constant forcing).  Real or complex.
    harmonics : int, optional
        Fixed truncation ``N`` (at least the highest forcing harmonic); the
        error estimate is then the change from ``N - max(1, bandwidth)``.
        With None (default) ``N`` grows from ``max(2, 2 * bandwidth, highest
        forcing harmonic + bandwidth)`` until two successive truncations
        agree to ``tol``.
    tol : float, optional
        Relative tolerance on the response harmonics, default 1e-10.
    resonance_margin : float, optional
        Near-resonance threshold as a fraction of ``omega``, default
        :data:`RESONANCE_MARGIN`.
    max_harmonics : int, optional
        Largest truncation of the adaptive scheme; default: the largest with
        at most :data:`DEFAULT_MAX_SIZE` rows.
    floquet : FloquetResult, optional
        Floquet exponents of ``system`` from :func:`hill.analyze`, to reuse
        (e.g. in a forcing sweep); by default they are computed.

    Returns
    -------
    ForcedResponse
        Harmonics, amplitudes, truncation, error estimate, condition number
        and the resonance and stability verdict.

    Raises
    ------
    ValueError
        If ``system`` is not a :class:`PeriodicSystem`; a forcing key is not
        a non-negative integer, a forcing vector does not have length ``n``,
        is not numeric or not finite; ``harmonics`` is below the highest
        forcing harmonic; ``tol`` or ``resonance_margin`` is not positive.

    Warns
    -----
    ResonanceWarning
        If the response is near a resonance: the message names the harmonic,
        the exponent, its distance and the condition number.  If the matrix
        is singular there is no periodic response; the coefficients are NaN.
    ConvergenceWarning
        If the error estimate exceeds ``tol`` (not issued when no periodic
        response exists: the ResonanceWarning says why).
    """
    t_start = time.perf_counter()
    if not isinstance(system, PeriodicSystem):
        raise ValueError(f"system must be a hill.PeriodicSystem, got {type(system).__name__}")
    tol = positive_float(tol, "tol")
    resonance_margin = positive_float(resonance_margin, "resonance_margin")
    if floquet is not None and not isinstance(floquet, FloquetResult):
        raise ValueError(f"floquet must be a hill.FloquetResult, got {type(floquet).__name__}")
    n = system.n
    F = _forcing_to_exponential(forcing, n)
    P = (F.shape[0] - 1) // 2
    H = system.bandwidth
    if max_harmonics is None:
        max_harmonics = max(MIN_HARMONICS + H + P, (DEFAULT_MAX_SIZE // n - 1) // 2)
    else:
        max_harmonics = _positive_int(max_harmonics, "max_harmonics")

    runs = []  # (N, Q, rcond); only the last matrix is kept (it can be large)

    def run(Nk):
        Qk, Zk, rc = _solve(system, F, Nk)
        runs.append((Nk, Qk, rc))
        return Zk

    if harmonics is not None:
        N = _positive_int(harmonics, "harmonics")
        if N < P:
            raise ValueError(
                f"harmonics={N} is below the highest forcing harmonic {P}"
            )
        N_coarse = N - max(1, H)
        if N_coarse >= P and N_coarse >= 1:
            run(N_coarse)
        Z = run(N)
    else:
        Z = run(max(MIN_HARMONICS, 2 * H, P + H))
        while True:
            N_next = min(_next_harmonics(runs[-1][0], H), max_harmonics)
            if N_next <= runs[-1][0]:
                break
            Z = run(N_next)
            change = _relative_change(runs[-1][1], runs[-2][1])
            if change <= tol or not np.isfinite(change):
                break
    history = [(b[0], _relative_change(b[1], a[1])) for a, b in zip(runs, runs[1:])]
    N, Q, rcond = runs[-1]
    singular = not np.all(np.isfinite(Q))
    error = history[-1][1] if history else np.inf
    if singular:
        error = np.inf
    converged = bool(error <= tol)

    if singular:
        condition = np.inf
    else:
        sv = np.linalg.svd(Z, compute_uv=False)
        condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf

    if floquet is None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            floquet = analyze(system, tol=RESONANCE_EXPONENT_TOL * system.omega)
        floquet_warnings = [str(w.message) for w in caught]
    else:
        floquet_warnings = []
    forced_harmonics = sorted({abs(k - P) for k in range(F.shape[0]) if np.any(F[k] != 0)})
    # In a time-invariant system harmonic k of the response is driven by
    # harmonic k of the forcing alone, so only forced harmonics can resonate;
    # any modulation couples every harmonic to every other.
    # (If no exponent sits at a forced harmonic, the nearest one overall is
    # reported, and cannot resonate.)
    res = _nearest_resonance(floquet, forced_harmonics if H == 0 and not singular else None)
    near = bool(singular or res.distance <= resonance_margin * system.omega)
    if not np.isfinite(res.distance):
        res = _nearest_resonance(floquet)
    result = ForcedResponse(
        coefficients=Q,
        omega=system.omega,
        order=system.order,
        harmonics=N,
        error_estimate=float(error),
        converged=converged,
        tol=tol,
        condition=condition,
        near_resonance=near,
        nearest_exponent=res.exponent,
        resonance_harmonic=res.harmonic,
        resonance_distance=res.distance,
        stable=floquet.stable,
        growth_rate=floquet.growth_rate,
        floquet=floquet,
        info={
            "history": history,
            "forcing_harmonics": forced_harmonics,
            "bandwidth": H,
            "resonance_margin": resonance_margin,
            "rcond_estimate": rcond,
            "matrix_size": n * (2 * N + 1),
            "floquet_warnings": floquet_warnings,
            "time": time.perf_counter() - t_start,
        },
    )
    if near:
        warnings.warn(_resonance_message(result, singular), ResonanceWarning, stacklevel=2)
    if not converged and not singular:
        warnings.warn(
            f"harmonic balance did not reach tol={tol:.1e}: relative change "
            f"{error:.2e} at {N} harmonics (matrix size {n * (2 * N + 1)}, "
            f"condition number {condition:.2e}); raise max_harmonics or loosen tol",
            ConvergenceWarning,
            stacklevel=2,
        )
    return result


def _resonance_message(r: ForcedResponse, singular: bool) -> str:
    k = r.resonance_harmonic
    lam = r.nearest_exponent
    if abs(k) in r.info["forcing_harmonics"]:
        how = "a forcing harmonic"
    elif r.info["bandwidth"] == 0:
        how = "not forced; a free periodic oscillation exists there"
    else:
        how = "not forced directly; reached through the coefficient modulation"
    head = (
        f"harmonic {k} (frequency {k * r.omega:.6g}, {how}) is within "
        f"{r.resonance_distance:.3g} (margin {r.info['resonance_margin'] * r.omega:.3g}) "
        f"of the Floquet exponent {lam.real:.6g}{lam.imag:+.6g}j"
    )
    if singular:
        return (
            f"no periodic response: the harmonic-balance matrix is singular "
            f"(LAPACK rcond {r.info['rcond_estimate']:.2g}); {head}, a Floquet "
            "multiplier equals 1; coefficients are NaN"
        )
    tail = "" if r.stable else "; the system is also unstable, so a simulation does not settle to it"
    return (
        f"forced response near resonance: {head}; condition number of the "
        f"harmonic-balance matrix {r.condition:.3g}, max amplitude "
        f"{r.max_amplitude:.4g}{tail}"
    )


def driveline_forced_response(driveline, f0, **kw) -> ForcedResponse:
    """Forced response of a driveline model to its own load forcing (Eq. 18b).

    Builds ``f(t) = F0 + Fc2 cos(2 f0 t) + Fs2 sin(2 f0 t)``, harmonic 1 of
    the system's ``omega = 2 f0``, and calls :func:`forced_response`.

    Parameters
    ----------
    driveline : object
        Anything with ``system(f0) -> PeriodicSystem`` (with ``omega = 2 f0``)
        and ``matrices(f0) -> dict`` holding vectors ``"F0"``, ``"Fc2"``,
        ``"Fs2"``, such as :class:`hill.models.Driveline`.
    f0 : float
        ND shaft speed.
    **kw
        Passed to :func:`forced_response` (``harmonics``, ``tol``,
        ``resonance_margin``, ``max_harmonics``, ``floquet``).

    Returns
    -------
    ForcedResponse

    Raises
    ------
    ValueError
        If ``driveline`` lacks ``system`` or ``matrices``, the forcing
        vectors are missing, or :func:`forced_response` rejects the input.
    """
    for name in ("system", "matrices"):
        if not callable(getattr(driveline, name, None)):
            raise ValueError(
                f"driveline must have a {name}(f0) method (like hill.models.Driveline), "
                f"got {type(driveline).__name__}"
            )
    system = driveline.system(f0)
    mats = driveline.matrices(f0)
    missing = [k for k in ("F0", "Fc2", "Fs2") if k not in mats]
    if missing:
        raise ValueError(f"driveline.matrices(f0) lacks the forcing vectors {missing}")
    forcing = {0: mats["F0"], 1: (mats["Fc2"], mats["Fs2"])}
    return forced_response(system, forcing, **kw)
