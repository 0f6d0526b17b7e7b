"""The periodic system: coefficient matrices as finite Fourier series.

A :class:`PeriodicSystem` describes either the second-order system

    M(t) q'' + C(t) q' + K(t) q = 0

or the first-order system ``x' = A(t) x``, with every coefficient periodic of
period ``T = 2 pi / omega`` and given as a finite Fourier series.  The
coefficients are stored as complex exponential Fourier coefficients

    X(t) = sum_{h=-H..H} X_h exp(i h omega t),

in arrays of shape ``(2H+1, n, n)`` whose first axis runs over ``h = -H..H``
(index ``h + H``).  That is the form the Hill matrix is assembled from.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Mapping

import math

import numpy as np

__all__ = ["PeriodicSystem", "companion_matrix"]

#: Largest condition number of M(t) accepted at construction.  Beyond about
#: 1/sqrt(machine epsilon) the accelerations M^-1 (C q' + K q) lose more than
#: half of their digits, so results would not be trustworthy.
MAX_MASS_CONDITION = 1e8

#: Samples per highest harmonic used first to check that M(t) is nonsingular
#: over a period (at least 16 samples); the intervals where the bounds
#: between the samples do not decide are bisected (see
#: ``PeriodicSystem._check_mass``) ...
MASS_SAMPLES_PER_HARMONIC = 8

#: ... down to ``period / MASS_MAX_SAMPLES``.
MASS_MAX_SAMPLES = 1 << 16

#: The Cholesky floor test certifies condition bounds up to this only (its
#: ``s^2`` stays 1e4 above the rounding of ``M^H M``); worse goes to the SVDs.
FLOOR_MAX_CONDITION = 1e6

#: Floors tried by the Cholesky test, as fractions of the mean mass's
#: smallest singular value (largest first: fewest samples).  The driveline at
#: 10 deg offset and half the maximum torque dips to a quarter of the mean's
#: (sigma_min 0.10 against 0.42), where one half failed and the sampled SVDs
#: took 1 ms a system, a third of a traced Fig. 5 panel; an eighth certifies
#: it with a Cholesky factorisation at 64 samples.
FLOOR_FRACTIONS = (0.5, 0.125)

#: Mass coefficients already certified (the condition over a period does not
#: depend on omega: a chart over speed builds the same M(t) again and again),
#: oldest first, at most this many.
_CERTIFIED_MASSES: dict = {}
_CERTIFIED_MASSES_MAX = 512

#: Only masses this small are remembered (the driveline's are 3.9 kB).
_CERTIFIED_MASS_BYTES = 1 << 16

#: Trapezoidal samples per harmonic of the first rule of ``mean_trace``, the
#: most per harmonic it doubles to, and the agreement of two successive
#: rules (relative to the largest sampled trace) at which it stops.  The
#: driveline stops at 64 samples, against the fixed 128 of before (agreeing
#: with 8192 samples to 1e-16 even at tau = tau_max, 8 deg, where the 128
#: were 2e-15 off); the rounding of the mean itself is ~1e-16.
MEAN_TRACE_START = 16
MEAN_TRACE_MAX = 4096
MEAN_TRACE_TOL = 1e-13


#: Masses certified by the full check, newest last, at most this many, as
#: ``(coefficients, floor, upper)`` with ``upper = sum_h |M_h|_F >= sigma_max(M(t))``.
_MASS_ANCHORS: list = []
_MASS_ANCHORS_MAX = 8

#: A mass is certified from an anchor only when its distance ``e`` (below) is
#: at most this fraction of the anchor's floor, so that derived floors stay
#: within a factor 4/3 of a fully checked one (the floor feeds analyze's
#: overflow check); farther masses get the full check and become anchors.
ANCHOR_FRACTION = 0.25


def _frobenius_sum(D: np.ndarray) -> float:
    """``sum_h |D_h|_F``, without underflow of tiny entries.

    The moduli are squared as they are when the largest lies within
    ``1e+-100`` (what a square then loses to underflow is below ``1e-150``
    times the largest, far under its rounding); otherwise they are scaled
    by the largest first.
    """
    if D.size == 0:
        return 0.0
    a = np.abs(D)
    scale = float(a.max())
    if not (scale > 0 and math.isfinite(scale)):
        return scale  # 0.0 (identical), or inf / nan (no certificate)
    if not 1e-100 <= scale <= 1e100:
        a = a / scale
        return scale * float(np.sqrt((a * a).sum(axis=(1, 2))).sum())
    return float(np.sqrt((a * a).sum(axis=(1, 2))).sum())


def _floor_from_anchors(Mc: np.ndarray) -> float:
    """A certified floor of ``sigma_min(M(t))`` from a nearby anchor, or 0.0.

    With ``e = sum_h |M_h - A_h|_F >= max_t |M(t) - A(t)|_2`` (the phases
    have modulus one), Weyl's inequality gives ``sigma_min(M(t)) >=
    floor_A - e`` and ``sigma_max(M(t)) <= upper_A + e`` for every ``t``.
    The mass is certified when ``e <= ANCHOR_FRACTION floor_A`` and the ratio
    of the two bounds is within ``MAX_MASS_CONDITION``.
    """
    for A, floor, upper in reversed(_MASS_ANCHORS):
        if A.shape != Mc.shape:
            continue
        e = _frobenius_sum(Mc - A)
        if not (e <= ANCHOR_FRACTION * floor):
            continue
        lower = floor - e
        if lower > 0 and (upper + e) / lower <= MAX_MASS_CONDITION:
            return lower
    return 0.0


def _refuse_beyond_condition(ts: np.ndarray, smax: np.ndarray, smin: np.ndarray) -> None:
    """Raise at the first sample ``ts`` whose ``M(t)`` exceeds :data:`MAX_MASS_CONDITION`."""
    with np.errstate(all="ignore"):
        cond = smax / smin
    bad = np.flatnonzero(~np.isfinite(cond) | (cond > MAX_MASS_CONDITION))
    if bad.size:
        raise ValueError(
            f"M(t) is singular or nearly so at t = {ts[bad[0]]:.6g} "
            f"(condition number {cond[bad[0]]:.3g} > {MAX_MASS_CONDITION:.0e})"
        )


def _add_anchor(Mc: np.ndarray, floor: float) -> None:
    if not floor > 0:
        return
    if len(_MASS_ANCHORS) >= _MASS_ANCHORS_MAX:
        _MASS_ANCHORS.pop(0)
    _MASS_ANCHORS.append((Mc, float(floor), _frobenius_sum(Mc)))


def _as_matrix(value, name: str, key) -> np.ndarray:
    """``value`` as a finite square float or complex matrix (not copied when it already is one)."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise ValueError(f"{name}[{key!r}] is not an array: {exc}") from None
    kind = arr.dtype.kind
    if kind not in "biufc":
        raise ValueError(f"{name}[{key!r}] must be a numeric matrix, got dtype {arr.dtype}")
    if arr.dtype != complex and arr.dtype != float:
        arr = arr.astype(complex if kind == "c" else float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name}[{key!r}] must be a square matrix, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}[{key!r}] has non-finite entries (NaN or inf)")
    return arr


def _fourier_to_exponential(spec, name: str) -> tuple[np.ndarray, int]:
    """Convert ``{0: X0, k: (Xc_k, Xs_k)}`` (or a plain matrix) to ``(2H+1, n, n)``.

    Returns the exponential-coefficient array and the matrix size ``n``.
    """
    if not isinstance(spec, Mapping):
        spec = {0: spec}
    if len(spec) == 0:
        raise ValueError(f"{name} is empty; give at least the mean term {{0: X0}}")
    terms: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
    for key, value in spec.items():
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or key < 0:
            raise ValueError(
                f"{name} has key {key!r}; keys must be harmonic numbers 0, 1, 2, ..."
            )
        key = int(key)
        if key == 0:
            if isinstance(value, tuple):
                raise ValueError(f"{name}[0] must be a single matrix (the mean), not a tuple")
            terms[0] = (_as_matrix(value, name, 0), None)
        else:
            if not (isinstance(value, (tuple, list)) and len(value) == 2):
                raise ValueError(
                    f"{name}[{key}] must be a pair (X_cos, X_sin) of matrices"
                )
            xc = _as_matrix(value[0], name, key)
            xs = _as_matrix(value[1], name, key)
            if xc.shape != xs.shape:
                raise ValueError(
                    f"{name}[{key}] cosine and sine matrices differ in shape: "
                    f"{xc.shape} and {xs.shape}"
                )
            terms[key] = (xc, xs)
    sizes = {t[0].shape[0] for t in terms.values()}
    if len(sizes) != 1:
        raise ValueError(f"{name} has terms of different sizes: {sorted(sizes)}")
    n = sizes.pop()
    H = max(terms)
    out = np.zeros((2 * H + 1, n, n), dtype=complex)
    for k, (xc, xs) in terms.items():  # each harmonic once (dict keys)
        if k == 0:
            out[H] = xc
        elif xc.dtype == float and xs.dtype == float:
            _write_real_harmonic(out, H, k, xc, xs)
        else:
            out[H + k] = 0.5 * (xc - 1j * xs)
            out[H - k] = 0.5 * (xc + 1j * xs)
    return out, n


def _write_real_harmonic(out: np.ndarray, H: int, k: int, xc: np.ndarray, xs: np.ndarray) -> None:
    """``out[H +- k] = (xc -+ i xs) / 2`` for real ``xc, xs``: the parts written in place, no complex temporaries."""
    out[H + k].real = out[H - k].real = 0.5 * xc
    half_s = 0.5 * xs
    out[H + k].imag, out[H - k].imag = -half_s, half_s


def _pad(coef: np.ndarray, H: int) -> np.ndarray:
    h0 = (coef.shape[0] - 1) // 2
    if h0 == H:
        return coef
    out = np.zeros((2 * H + 1,) + coef.shape[1:], dtype=complex)
    out[H - h0 : H + h0 + 1] = coef
    return out


def _trim(coef: np.ndarray) -> np.ndarray:
    """Drop outer harmonics that are exactly zero."""
    H = (coef.shape[0] - 1) // 2
    while H > 0 and not (coef[0].any() or coef[-1].any()):
        coef = coef[1:-1]
        H -= 1
    return coef


def _evaluate(coef: np.ndarray, omega: float, t: float) -> np.ndarray:
    H = (coef.shape[0] - 1) // 2
    phase = np.exp(1j * omega * t * np.arange(-H, H + 1))
    return np.tensordot(phase, coef, axes=(0, 0))


def _evaluate_many(coef: np.ndarray, omega: float, ts: np.ndarray) -> np.ndarray:
    H = (coef.shape[0] - 1) // 2
    phase = np.exp(1j * omega * np.outer(ts, np.arange(-H, H + 1)))
    return np.tensordot(phase, coef, axes=(1, 0))


def _is_exactly_real(coef: np.ndarray) -> bool:
    """True if ``X_{-h}`` is exactly ``conj(X_h)`` (so ``X(t)`` is real, with no rounding to bound)."""
    return bool(np.array_equal(coef, np.conj(coef[::-1])))


def _evaluate_many_real(coef: np.ndarray, omega: float, ts: np.ndarray) -> np.ndarray:
    """``X(t)`` at ``ts`` for coefficients with :func:`_is_exactly_real`, in real arithmetic.

    ``X(t) = X_0 + sum_{h > 0} 2 (Re X_h cos h omega t - Im X_h sin h omega t)``.
    """
    H = (coef.shape[0] - 1) // 2
    h = np.arange(1, H + 1)
    angle = omega * np.outer(ts, h)
    basis = np.concatenate([np.ones((len(ts), 1)), 2.0 * np.cos(angle), -2.0 * np.sin(angle)], axis=1)
    terms = np.concatenate([coef[H:H + 1].real, coef[H + 1:].real, coef[H + 1:].imag])
    return np.tensordot(basis, terms, axes=(1, 0))


def companion_matrix(M, C, K) -> np.ndarray:
    """First-order matrix ``[[0, I], [-M^-1 K, -M^-1 C]]`` of ``M q'' + C q' + K q``.

    Parameters
    ----------
    M, C, K : array_like, shape (n, n)

    Returns
    -------
    ndarray, shape (2n, 2n)
        For the state ``x = [q, q']``.
    """
    M, C, K = (np.asarray(x) for x in (M, C, K))
    n = M.shape[0]
    A = np.zeros((2 * n, 2 * n), dtype=np.result_type(M, C, K, float))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -np.linalg.solve(M, K)
    A[n:, n:] = -np.linalg.solve(M, C)
    return A


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PeriodicSystem:
    """A linear system with coefficients periodic in time, as finite Fourier series.

    Build one with :meth:`from_fourier` (second order) or :meth:`first_order`;
    the constructor itself takes already-converted arrays and is not meant to
    be called directly.

    Attributes
    ----------
    omega : float
        Fundamental angular frequency of the coefficients; the period is
        ``2 pi / omega``.
    order : int
        2 for ``M q'' + C q' + K q = 0``, 1 for ``x' = A x``.
    coefficients : dict of str to ndarray, shape (2H+1, n, n)
        Complex exponential Fourier coefficients, keyed ``"M", "C", "K"``
        (order 2) or ``"A"`` (order 1); index ``h + H`` holds harmonic ``h``.
    """

    omega: float
    order: int
    coefficients: Mapping[str, np.ndarray]

    # ------------------------------------------------------------------ build
    @classmethod
    def from_fourier(cls, omega, M, C=None, K=None) -> "PeriodicSystem":
        """Second-order system ``M(t) q'' + C(t) q' + K(t) q = 0``.

        Parameters
        ----------
        omega : float
            Fundamental angular frequency of the coefficients (> 0).
        M, C, K : dict or array_like
            Each a dict ``{0: X0, k: (Xc_k, Xs_k), ...}`` meaning
            ``X(t) = X0 + sum_k Xc_k cos(k omega t) + Xs_k sin(k omega t)``,
            with square matrices of one size ``n``; a plain matrix means a
            constant coefficient.  ``C=None`` means no damping; ``K`` is
            required.  Real or complex entries.

        Returns
        -------
        PeriodicSystem

        Raises
        ------
        ValueError
            If omega is not a positive finite number, a matrix is not square,
            sizes differ, an entry is not finite, or ``M(t)`` is singular (or
            worse conditioned than ``MAX_MASS_CONDITION``) somewhere on a
            sampling of one period.
        """
        omega = cls._check_omega(omega)
        if K is None:
            raise ValueError("K is required: give the stiffness as {0: K0, k: (Kc, Ks), ...}")
        Mc, n = _fourier_to_exponential(M, "M")
        Kc, nK = _fourier_to_exponential(K, "K")
        if C is None:
            Cc, nC = np.zeros((1, n, n), dtype=complex), n
        else:
            Cc, nC = _fourier_to_exponential(C, "C")
        for name, size in (("C", nC), ("K", nK)):
            if size != n:
                raise ValueError(f"{name} is {size}x{size} but M is {n}x{n}")
        return cls._from_exponential(omega, {"M": Mc, "C": Cc, "K": Kc})

    @classmethod
    def _from_exponential(cls, omega: float, coefs: dict) -> "PeriodicSystem":
        """Second-order system from checked exponential coefficients: trimmed, kept read-only, mass certified.

        ``coefs`` maps ``"M", "C", "K"`` to finite complex arrays ``(2H+1, n,
        n)`` of one ``n`` and a checked ``omega`` (what :meth:`from_fourier`
        makes of its input, or a model's own already-validated matrices).
        """
        system = cls(omega, 2, {k: _readonly(_trim(coefs[k])) for k in ("M", "C", "K")})
        system._check_mass()
        return system

    @classmethod
    def first_order(cls, omega, A) -> "PeriodicSystem":
        """First-order system ``x' = A(t) x``.

        Parameters
        ----------
        omega : float
            Fundamental angular frequency of the coefficients (> 0).
        A : dict or array_like
            ``{0: A0, k: (Ac_k, As_k), ...}`` as in :meth:`from_fourier`, or a
            constant matrix.

        Returns
        -------
        PeriodicSystem

        Raises
        ------
        ValueError
            On a non-positive omega, a non-square or non-finite matrix, or
            terms of different sizes.
        """
        omega = cls._check_omega(omega)
        Ac, _ = _fourier_to_exponential(A, "A")
        return cls(omega, 1, {"A": _readonly(_trim(Ac))})

    @staticmethod
    def _check_omega(omega) -> float:
        from ._checks import real_number

        return real_number(omega, "omega", positive=True)

    def _check_mass(self) -> None:
        """Certify ``cond M(t) <= MAX_MASS_CONDITION`` over the whole period.

        Between samples ``a`` and ``b``, ``h`` apart, ``sigma_min(M(t)) >=
        (sigma_min(M(a)) + sigma_min(M(b)) - L h) / 2`` for every ``t``
        (singular values move by at most the change of the matrix), with
        ``L = omega sum |h| |M_h|_2`` bounding ``|M'(t)|``; likewise
        ``sigma_max <= (sigma_max(M(a)) + sigma_max(M(b)) + L h) / 2``.
        From uniform samples, only the intervals whose bound fails are
        bisected, until the bounds certify the limit or show it broken at a
        sample, down to intervals of ``period / MASS_MAX_SAMPLES``; a mass
        that stays undecided is refused as possibly singular.  (Bisecting
        where the smallest singular value dips, instead of doubling every
        sample, took the refusal of the driveline's nearly singular mass at
        tau = tau_max, 9 deg, from 1.4 s to milliseconds.)  (A check of the condition number at the samples
        alone misses a mass singular between them, and a 1 x 1 mass always
        has condition 1.)  The bounds do not depend on ``omega`` (``L dt``
        does not), so small masses certified once are remembered by their
        coefficients: a chart over speed builds the same ``M(t)`` again.
        A small mass near one that the full check certified recently is
        certified from it by Weyl's inequality (:func:`_floor_from_anchors`):
        a tracer's corrector and finite differences build masses 1e-7 to
        1e-3 apart.
        """
        Mc = self.coefficients["M"]
        H = (Mc.shape[0] - 1) // 2
        small = Mc.nbytes <= _CERTIFIED_MASS_BYTES
        key = (Mc.shape, Mc.tobytes()) if small else None
        if small and key in _CERTIFIED_MASSES:  # the same M(t) certified before
            floor = _CERTIFIED_MASSES[key]
        else:
            floor = _floor_from_anchors(Mc) if small else 0.0
            if not floor:
                floor = self._check_mass_samples(Mc, H)
                if small:
                    _add_anchor(Mc, floor)
        # the certified floor of sigma_min(M(t)), kept for analyze's overflow check
        object.__setattr__(self, "_mass_floor", floor)
        if small and key not in _CERTIFIED_MASSES:
            if len(_CERTIFIED_MASSES) >= _CERTIFIED_MASSES_MAX:
                _CERTIFIED_MASSES.pop(next(iter(_CERTIFIED_MASSES)))
            _CERTIFIED_MASSES[key] = floor

    def _check_mass_samples(self, Mc: np.ndarray, H: int) -> float:
        """The check itself: the one-SVD mean bound, a Cholesky-certified floor, else the bisected samples.

        Returns the lower bound on ``sigma_min(M(t))`` over the period that
        certified the mass.

        All three run on ``M / max |M_h|``: condition numbers do not change,
        and norms and squares of tiny masses no longer underflow (a mass of
        size 1e-293, ``m (1 + cos t)``, had its modulation's norm round to
        zero and passed the mean test although singular at ``t = pi``).
        """
        scale = float(np.max(np.abs(Mc)))
        if not (scale > 0 and math.isfinite(scale)):
            raise ValueError("M(t) is singular or nearly so: its coefficients are all zero")
        Mc = Mc / scale
        with np.errstate(all="ignore"):
            sv = np.linalg.svd(Mc, compute_uv=False)  # every harmonic at once, shared by the three tests
        if H:
            floor = self._mass_certified_by_mean(Mc, sv) or self._mass_certified_by_floor(Mc, sv)
            if floor:
                return scale * floor
        harmonics = np.abs(np.arange(Mc.shape[0]) - H)
        L = self.omega * float(harmonics @ sv[:, 0])
        L2 = self.omega * self.omega * float(harmonics ** 2 @ sv[:, 0])  # bounds |M''(t)| (inf, not an error, past 1e154)
        samples = max(16, MASS_SAMPLES_PER_HARMONIC * (H + 1)) if H else 1
        T = self.period
        # uniform samples, then bisection of only the intervals whose bound
        # fails: between samples a and b, h apart, sigma_min >= (s_a + s_b - L h) / 2
        # and sigma_max <= (S_a + S_b + L h) / 2 (the two slopes-L cones meet);
        # an interval the second-order bound at its midpoint certifies is done
        ts = np.arange(samples + 1) * T / samples  # t = T closes the period (the same M as t = 0)
        smax, smin = self._mass_singular_values(Mc, ts)
        done = np.zeros(samples, bool)  # interval certified by the second-order bound
        floors = np.full(samples, np.inf)  # ... to this floor
        while True:
            h = np.diff(ts)
            lower = np.where(done, floors, 0.5 * (smin[:-1] + smin[1:] - L * h))
            upper = float(np.max(0.5 * (smax[:-1] + smax[1:] + L * h)))
            limit = upper / MAX_MASS_CONDITION
            weak = np.flatnonzero(lower <= limit)
            if weak.size == 0:
                return scale * float(lower.min())
            if h[weak].min() <= T / MASS_MAX_SAMPLES:
                raise ValueError(
                    f"M(t) may be singular between its samples: over the period its smallest singular "
                    f"value is only bounded below by {scale * float(lower.min()):.3g} (largest {scale * upper:.3g}); "
                    f"condition not certified below {MAX_MASS_CONDITION:.0e}"
                )
            mid = ts[weak] + 0.5 * h[weak]
            mx, mn, second = self._mass_midpoints(Mc, mid, 0.5 * h[weak], L, L2)
            ok = second > limit
            if ok.any():
                done[weak[ok]], floors[weak[ok]] = True, second[ok]
            split = weak[~ok]
            if split.size:
                ts = np.insert(ts, split + 1, mid[~ok])
                smax = np.insert(smax, split + 1, mx[~ok])
                smin = np.insert(smin, split + 1, mn[~ok])
                done = np.insert(done, split + 1, False)
                floors = np.insert(floors, split + 1, np.inf)

    def _mass_midpoints(self, Mc: np.ndarray, ts: np.ndarray, r: np.ndarray, L: float, L2: float):
        """Singular values of ``M(t)`` at interval midpoints ``ts``, and second-order floors over ``ts +- r``.

        In the singular vectors of ``M(c)``, ``c`` a midpoint, write ``M(t)
        = U (Sigma + F) V^H`` with the last singular value ``sigma_n``
        split off: ``[[A, b], [c^H, d]]``.  With ``eps >= |F| = |M(t) -
        M(c)|`` over the interval (``min(L r, |M'(c)|_F r + L2 r^2 / 2)``),
        ``sigma_min(A) >= sigma_{n-1} - eps = a``, and the block LDU
        factorisation gives ``sigma_min(M(t)) >= min(a, |s|) / (1 + eps /
        a)^2`` with the Schur complement ``|s| >= sigma_n - r |u_n^H M'(c)
        v_n| - L2 r^2 / 2 - eps^2 / a``.  At the bottom of a dip, where the
        smallest singular value is flat, this certifies intervals of about
        ``sqrt(sigma_n)`` where the cone bound needs ``sigma_n / L``: the
        driveline at tau = tau_max, 8 deg (``sigma_min`` 1e-2 at its dip),
        was bisected into about 300 samples for a floor of 1.7e-4, and is
        now certified from about 100 midpoints to 3e-4.  Returns ``(sigma_max,
        sigma_min, floors)``; a floor of 0 decides nothing.
        """
        H = (Mc.shape[0] - 1) // 2
        k = np.arange(-H, H + 1)
        phase = np.exp(1j * self.omega * np.outer(ts, k))
        D = np.tensordot(phase * (1j * self.omega * k), Mc, axes=(1, 0))  # M'(t)
        if self._exactly_real["M"]:  # Mc is the mass scaled by a real number: real SVDs
            Mt, D = _evaluate_many_real(Mc, self.omega, ts), D.real
        else:
            Mt = np.tensordot(phase, Mc, axes=(1, 0))
        with np.errstate(all="ignore"):
            U, sv, Vh = np.linalg.svd(Mt)
        smax, smin = sv[:, 0], sv[:, -1]
        _refuse_beyond_condition(ts, smax, smin)
        u, v = U[:, :, -1], Vh[:, -1, :].conj()
        slope = np.abs(np.einsum("mi,mij,mj->m", u.conj(), D, v))  # d sigma_n / dt at c, to first order
        quad = 0.5 * L2 * r ** 2
        if Mc.shape[1] == 1:
            return smax, smin, np.maximum(smin - r * slope - quad, 0.0)
        eps = np.minimum(L * r, np.sqrt(np.sum(np.abs(D) ** 2, axis=(1, 2))) * r + quad)
        with np.errstate(all="ignore"):
            a = sv[:, -2] - eps
            schur = smin - r * slope - quad - eps ** 2 / a
            floor = np.minimum(a, schur) / (1 + eps / a) ** 2
        return smax, smin, np.where((a > 0) & (schur > 0), floor, 0.0)

    def _mass_singular_values(self, Mc: np.ndarray, ts: np.ndarray):
        """Largest and smallest singular values of ``M(t)`` at ``ts``; raises at a sample beyond the condition limit."""
        evaluate = _evaluate_many_real if self._exactly_real["M"] else _evaluate_many
        with np.errstate(all="ignore"):
            sv = np.linalg.svd(evaluate(Mc, self.omega, ts), compute_uv=False)
        smax, smin = sv[:, 0], sv[:, -1]
        _refuse_beyond_condition(ts, smax, smin)
        return smax, smin

    def _mass_certified_by_floor(self, Mc: np.ndarray, sv: np.ndarray | None = None) -> float:
        """Sufficient test: ``sigma_min(M(t)) >= s / 2`` for all ``t`` from Cholesky factors at samples.

        With ``s`` a fraction (:data:`FLOOR_FRACTIONS`, largest first) of the
        mean's smallest singular value, ``M(t_i)^H
        M(t_i) - s^2 I`` is Cholesky-factorised at samples of spacing ``dt``
        chosen so that ``L dt / 2 <= s / 2`` (``L = omega sum |h| |M_h|_2``
        bounds ``|M'(t)|``): every factorisation succeeding proves
        ``sigma_min(M(t_i)) > s``, hence ``sigma_min(M(t)) >= s / 2``
        between the samples, and ``sigma_max(M(t)) <= max |M(t_i)|_F + s /
        2``.  A factorisation per sample instead of a singular value
        decomposition; any failure leaves the decision to the sampled SVDs.
        ``Mc`` is this system's mass, possibly scaled by a real number (its
        conjugate symmetry, and so the choice of real arithmetic, is the
        system's).  Returns the certified floor ``s / 2`` (0.0, false, if not
        certified).
        """
        H = (Mc.shape[0] - 1) // 2
        if sv is None:
            sv = np.linalg.svd(Mc, compute_uv=False)  # every harmonic's singular values, (2H+1, n)
        L = self.omega * float(sum(abs(k - H) * sv[k, 0] for k in range(Mc.shape[0])))
        real = self._exactly_real["M"]  # Mc is the mass scaled by a real number: the same symmetry
        diag = np.arange(Mc.shape[1])
        for fraction in FLOOR_FRACTIONS:
            s = fraction * float(sv[H, -1])
            if not (s > 0 and math.isfinite(L)):
                return False
            need = L * self.period / s  # L (T / samples) / 2 <= s / 2
            samples = max(16, 1 << max(0, math.ceil(math.log2(max(need, 1.0)))))
            if samples > MASS_MAX_SAMPLES:
                return False
            ts = np.arange(samples) * self.period / samples
            # a real M(t) (every real system's) in real arithmetic: a quarter of the flops
            M = _evaluate_many_real(Mc, self.omega, ts) if real else _evaluate_many(Mc, self.omega, ts)
            G = np.conj(np.swapaxes(M, 1, 2)) @ M
            # |M(t_i)|_F^2 = trace(M^H M), before the floor is taken off the diagonal
            frobenius = float(np.sqrt(np.max(np.trace(G, axis1=1, axis2=2).real)))
            G[:, diag, diag] -= s * s
            try:
                np.linalg.cholesky(G)
            except np.linalg.LinAlgError:
                continue
            upper = frobenius + 0.5 * s
            # kept well above rounding: s^2 against eps |M|^2 in forming M^H M
            return 0.5 * s if upper / (0.5 * s) <= min(MAX_MASS_CONDITION, FLOOR_MAX_CONDITION) else 0.0
        return 0.0

    @staticmethod
    def _mass_certified_by_mean(Mc: np.ndarray, sv: np.ndarray | None = None) -> float:
        """One-SVD sufficient test: ``M(t) = M_0 + E(t)`` with ``|E(t)|_2 <= e``.

        ``e = sum_{h != 0} |M_h|_2`` bounds the modulation at every ``t``
        (``|e^{i h omega t}| = 1``), so the singular values of ``M(t)`` stay
        within ``e`` of those of the mean ``M_0`` (Weyl).  The 2-norms are
        the largest singular values of the harmonics, which the check has
        already computed.  If ``(sigma_max(M_0) + e) / (sigma_min(M_0) -
        e)`` is below the limit, the condition is certified for the whole
        period; otherwise the sampled check decides.  Masses modulated by a
        small fraction of their mean (misalignment, small asymmetry) pass
        with one SVD.  Returns the certified floor ``sigma_min(M_0) - e``
        (0.0, false, if not certified).
        """
        H = (Mc.shape[0] - 1) // 2
        scale = float(np.max(np.abs(Mc)))
        if not (scale > 0 and math.isfinite(scale)):
            return False
        if sv is None:
            with np.errstate(all="ignore"):
                sv = np.linalg.svd(Mc / scale, compute_uv=False)
        else:
            scale = 1.0  # sv given: of the coefficients as passed
        e = scale * float(sum(sv[k, 0] for k in range(Mc.shape[0]) if k != H))
        lower, upper = scale * float(sv[H, -1]) - e, scale * float(sv[H, 0]) + e
        return lower if (np.isfinite(upper) and lower > 0 and upper / lower <= MAX_MASS_CONDITION) else 0.0

    # ------------------------------------------------------------- properties
    # n, state_dim and bandwidth are read in every inner loop of the solvers:
    # kept once computed (the coefficients are read-only)
    @cached_property
    def n(self) -> int:
        """Degrees of freedom (second order) or state dimension (first order)."""
        return next(iter(self.coefficients.values())).shape[1]

    @cached_property
    def state_dim(self) -> int:
        """Dimension of the first-order state: ``2n`` or ``n``."""
        return 2 * self.n if self.order == 2 else self.n

    @property
    def period(self) -> float:
        """Period ``T = 2 pi / omega`` of the coefficients."""
        return 2.0 * np.pi / self.omega

    @cached_property
    def bandwidth(self) -> int:
        """Highest harmonic present in any coefficient."""
        return max((c.shape[0] - 1) // 2 for c in self.coefficients.values())

    @cached_property
    def _cache(self) -> dict:
        """Derived arrays of this (immutable) system, computed once on demand."""
        return {}

    @cached_property
    def _exactly_real(self) -> dict:
        """``{name: coefficient exactly conjugate-symmetric}`` (real ``X(t)`` with no rounding to bound)."""
        return {k: _is_exactly_real(c) for k, c in self.coefficients.items()}

    @cached_property
    def is_real(self) -> bool:
        """True if every coefficient is real for real ``t``."""
        # exact conjugate symmetry (the common case: real input) is checked first, cheaply
        return all(
            self._exactly_real[k]
            or np.allclose(c, np.conj(c[::-1]), rtol=0, atol=1e-14 * max(1.0, np.abs(c).max()))
            for k, c in self.coefficients.items()
        )

    @property
    def mass_is_constant(self) -> bool:
        """True for order 1, or if ``M`` has no harmonics."""
        return self.order == 1 or self.coefficients["M"].shape[0] == 1

    def fourier(self, name: str, harmonics: int | None = None) -> np.ndarray:
        """Exponential Fourier coefficients of one coefficient matrix.

        Parameters
        ----------
        name : {"M", "C", "K", "A"}
            Which coefficient.
        harmonics : int, optional
            Pad (with zeros) to this many harmonics each side; default: the
            coefficient's own.

        Returns
        -------
        ndarray, shape (2H+1, n, n)
            Index ``h + H`` holds harmonic ``h``.
        """
        if name not in self.coefficients:
            raise ValueError(
                f"no coefficient {name!r}; this system has {sorted(self.coefficients)}"
            )
        c = self.coefficients[name]
        return c if harmonics is None else _pad(c, max(harmonics, (c.shape[0] - 1) // 2))

    # ------------------------------------------------------------- evaluation
    def at(self, t: float):
        """Coefficient matrices at time ``t``.

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        tuple of ndarray or ndarray
            ``(M, C, K)`` for a second-order system, ``A`` for a first-order
            one; real arrays when the system is real.
        """
        vals = [_evaluate(self.coefficients[k], self.omega, t) for k in self._names]
        if self.is_real:
            vals = [v.real for v in vals]
        return tuple(vals) if self.order == 2 else vals[0]

    def state_matrix(self, t: float) -> np.ndarray:
        """First-order state matrix ``A(t)`` (for order 2, of ``x = [q, q']``).

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        ndarray, shape (state_dim, state_dim)
        """
        if self.order == 1:
            return self.at(t)
        return companion_matrix(*self.at(t))

    def mean_trace(self) -> complex:
        """Mean over one period of ``trace(A(t))`` (Liouville's formula).

        The sum of the Floquet exponents equals this value modulo
        ``i omega``.  For a constant mass matrix it is exact from the mean
        coefficients; otherwise it is evaluated by the trapezoidal rule,
        which is spectrally accurate for a smooth periodic integrand, on
        ``16 (H + 1)`` points doubled until two successive rules agree to
        ``MEAN_TRACE_TOL`` of the largest sampled trace (at most ``4096 (H +
        1)`` points).  Computed once per system.

        Returns
        -------
        complex
        """
        return self._mean_trace

    @cached_property
    def _mean_trace(self) -> complex:
        if self.order == 1:
            return complex(np.trace(self.fourier("A")[self.bandwidth_of("A")]))
        if self.mass_is_constant:
            M0 = self.coefficients["M"][0]
            C0 = self.coefficients["C"][self.bandwidth_of("C")]
            return complex(-np.trace(np.linalg.solve(M0, C0)))
        Mc, Cc = self.coefficients["M"], self.coefficients["C"]
        real = self._exactly_real["M"] and self._exactly_real["C"]  # real M(t), C(t): real solves, half the work
        evaluate = _evaluate_many_real if real else _evaluate_many

        def traces(ts):
            return -np.trace(np.linalg.solve(evaluate(Mc, self.omega, ts), evaluate(Cc, self.omega, ts)),
                             axis1=1, axis2=2)

        # trapezoidal rule, doubled (the new points are the old ones' midpoints)
        # until two rules agree: for this analytic periodic integrand the error
        # falls geometrically, so the finer rule is far more accurate than their
        # difference; a nearly singular M(t) (poles near the real axis) needs more
        m = MEAN_TRACE_START * (self.bandwidth + 1)
        values = traces(np.arange(m) * self.period / m)
        coarse = values.mean()
        while True:
            values = np.concatenate([values, traces((np.arange(m) + 0.5) * self.period / m)])
            m *= 2
            fine = values.mean()
            scale = float(np.abs(values).max())
            if abs(fine - coarse) <= MEAN_TRACE_TOL * scale or m >= MEAN_TRACE_MAX * (self.bandwidth + 1):
                return complex(fine)
            coarse = fine

    def bandwidth_of(self, name: str) -> int:
        """Highest harmonic of one coefficient (its centre index).

        Parameters
        ----------
        name : {"M", "C", "K", "A"}
            Which coefficient: ``"M"``, ``"C"`` or ``"K"`` of a second-order
            system, ``"A"`` of a first-order one.

        Returns
        -------
        int
            ``H`` of that coefficient's ``(2H+1, n, n)`` array, so that
            ``coefficients[name][H]`` is its mean term; it can be smaller
            than :attr:`bandwidth`, the largest over all coefficients.

        Raises
        ------
        ValueError
            If the system has no such coefficient.
        """
        return (self.fourier(name).shape[0] - 1) // 2

    def shifted(self, t0: float) -> "PeriodicSystem":
        """The same system with its time origin moved: coefficients ``X(t + t0)``.

        Parameters
        ----------
        t0 : float
            Time shift.

        Returns
        -------
        PeriodicSystem
        """
        new = {}
        for key, c in self.coefficients.items():
            H = (c.shape[0] - 1) // 2
            phase = np.exp(1j * self.omega * t0 * np.arange(-H, H + 1))
            new[key] = _readonly(c * phase[:, None, None])
        return PeriodicSystem(self.omega, self.order, new)

    @property
    def _names(self) -> tuple[str, ...]:
        return ("M", "C", "K") if self.order == 2 else ("A",)

    def __repr__(self) -> str:
        kind = "M q'' + C q' + K q = 0" if self.order == 2 else "x' = A x"
        return (
            f"PeriodicSystem({kind}, n={self.n}, omega={self.omega:.6g}, "
            f"harmonics={self.bandwidth})"
        )
