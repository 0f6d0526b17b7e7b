"""Candidate parametric-resonance parameters from natural frequencies (Eq. 28).

For a system whose coefficients vary at the modulation frequency ``W(p)`` of
a parameter ``p`` (``W = 2 f0`` for the driveline), first-order theory puts
parametric instability near

    W(p) = |w_i +- w_j| / k,        i <= j,  k = 1, 2, ...

(principal zones for ``i = j`` with the plus sign, sum and difference
combinations otherwise; Eq. 28 of the paper with ``W = 2 f0``).  The natural
frequencies are those of the time-invariant (nominal) system.

When they depend on ``p`` (gyroscopic splitting in the driveline), each
candidate is the fixed point ``p = W^-1(S(p) / k)`` of the combination
``S`` of the nominal frequencies *at that p*, found by iteration from the
frequencies the modes were given with.  A mode family whose frequency splits
(forward and backward whirl) enters with the mean of its split frequencies;
the half-range of the candidate over all choices of split frequencies is
reported as the row's ``spread``, the uncertainty of the prediction that
comes from the splitting.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
from scipy.optimize import brentq

from ..system import companion_matrix
from .labels import Kind, Mode, combination_formula, families_label
from .table import ResonanceRow, ResonanceTable

__all__ = ["predict", "predict_from_frequencies", "merge_degenerate", "driveline_modes"]

#: Modes of one family whose frequencies agree to this relative tolerance are
#: one degenerate mode (rows are per distinct frequency combination).
DEGENERACY_RTOL = 1e-9

#: Difference combinations smaller than this fraction of the larger frequency
#: are dropped: they are zero (a mode with itself) up to splitting.
MIN_DIFFERENCE = 1e-6

#: Fixed-point iteration on the parameter: stop when a step is below this
#: relative size, or after ``FIXED_POINT_MAXITER`` steps.
FIXED_POINT_RTOL = 1e-13
FIXED_POINT_MAXITER = 50


def merge_degenerate(modes: Iterable[Mode]) -> tuple[Mode, ...]:
    """Merge modes of one family with equal frequencies into one mode.

    Parameters
    ----------
    modes : iterable of Mode

    Returns
    -------
    tuple of Mode
        Sorted by frequency; a merged mode is named ``"a/b"`` and holds the
        union of the coordinates.
    """
    out: list[Mode] = []
    for m in sorted(modes, key=lambda m: m.frequency):
        for i, o in enumerate(out):
            if o.family == m.family and math.isclose(o.frequency, m.frequency, rel_tol=DEGENERACY_RTOL):
                coords = tuple(sorted(set(o.coordinates) | set(m.coordinates)))
                out[i] = Mode(f"{o.name}/{m.name}", o.family, o.frequency, coords)
                break
        else:
            out.append(m)
    names = [m.name for m in out]
    if len(set(names)) != len(names):
        raise ValueError(f"mode names must be distinct, got {names}")
    return tuple(out)


def _modulation_inverse(modulation, p_range) -> Callable[[float], float | None]:
    """``W -> p`` for ``W = a p`` or a monotone callable ``W(p)`` on ``p_range``."""
    if not callable(modulation):
        a = float(modulation)
        if not (math.isfinite(a) and a > 0):
            raise ValueError(f"modulation must be a positive number or a callable, got {modulation!r}")
        return lambda W: W / a
    lo, hi = p_range
    lo = max(lo, 1e-12 * max(1.0, abs(hi)))

    def inverse(W):
        f_lo, f_hi = modulation(lo) - W, modulation(hi) - W
        if f_lo * f_hi > 0:
            return None
        return brentq(lambda p: modulation(p) - W, lo, hi, xtol=1e-14, rtol=1e-14)

    return inverse


def _combination(kind: Kind, wi, wj):
    if kind is Kind.PRINCIPAL:
        return 2.0 * wi
    if kind is Kind.SUM:
        return wi + wj
    return abs(wj - wi)


def predict_from_frequencies(
    modes: Sequence[Mode],
    f0_range: tuple[float, float],
    k_max: int = 2,
    *,
    modulation=1.0,
    frequencies_at: Callable[[float], Mapping[str, Sequence[float]]] | None = None,
    info: Mapping | None = None,
) -> ResonanceTable:
    """Candidate resonance parameters for any family of periodic systems.

    Parameters
    ----------
    modes : sequence of Mode
        Natural frequencies of the nominal system with names, families and
        coordinates.  Modes of one family with equal frequencies are merged
        (:func:`merge_degenerate`).
    f0_range : (float, float)
        Parameter interval ``(lo, hi]``; candidates outside are dropped.
    k_max : int, optional
        Largest order ``k`` (default 2).
    modulation : float or callable, optional
        Modulation frequency: ``a`` in ``W = a p`` (default 1, the parameter
        *is* ``W``; the driveline has 2), or a monotone increasing callable
        ``W(p)``.
    frequencies_at : callable, optional
        ``p -> {mode name: frequencies}``: the nominal frequencies of each
        mode at ``p`` (several values if the mode splits).  If given, each
        candidate is iterated to its fixed point and its ``spread``
        recorded; if None the modes' own frequencies are used, spread 0.
    info : mapping, optional
        Stored in the table (how the frequencies were obtained).

    Returns
    -------
    ResonanceTable
        One row per distinct (mode pair, kind, order), sorted by parameter.

    Raises
    ------
    ValueError
        On an empty mode list, a bad range, ``k_max < 1`` or a bad modulation.
    """
    modes = merge_degenerate(modes)
    if not modes:
        raise ValueError("need at least one mode")
    lo, hi = (float(x) for x in f0_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise ValueError(f"f0_range must be (lo, hi) with 0 <= lo < hi, got {f0_range!r}")
    if isinstance(k_max, bool) or not isinstance(k_max, (int, np.integer)) or k_max < 1:
        raise ValueError(f"k_max must be a positive integer, got {k_max!r}")
    inverse = _modulation_inverse(modulation, (lo, hi))

    rows = []
    for i, mi in enumerate(modes):
        for mj in modes[i:]:
            kinds = (Kind.PRINCIPAL,) if mi is mj else (Kind.SUM, Kind.DIFFERENCE)
            for kind in kinds:
                for k in range(1, int(k_max) + 1):
                    row = _candidate(kind, mi, mj, k, modulation, inverse, frequencies_at, (lo, hi))
                    if row is not None:
                        rows.append(row)
    meta = {"modulation": modulation if not callable(modulation) else "callable",
            "fixed_point": frequencies_at is not None}
    meta.update(info or {})
    return ResonanceTable(rows=tuple(rows), modes=modes, f0_range=(lo, hi), k_max=int(k_max),
                          modulation=modulation, info=meta)


def _candidate(kind, mi, mj, k, modulation, inverse, frequencies_at, p_range):
    lo, hi = p_range
    S = _combination(kind, mi.frequency, mj.frequency)
    if kind is Kind.DIFFERENCE and S < MIN_DIFFERENCE * mj.frequency:
        return None
    p = inverse(S / k)
    if p is None or not (lo < p <= hi):
        return None
    spread = 0.0
    if frequencies_at is not None:
        for _ in range(FIXED_POINT_MAXITER):
            freqs = frequencies_at(p)
            wi, wj = np.mean(freqs[mi.name]), np.mean(freqs[mj.name])
            p_new = inverse(_combination(kind, wi, wj) / k)
            if p_new is None:
                return None
            step = abs(p_new - p)
            p = p_new
            if step <= FIXED_POINT_RTOL * max(abs(p), 1.0):
                break
        if not (lo < p <= hi):
            return None
        freqs = frequencies_at(p)
        values = [inverse(_combination(kind, a, b) / k)
                  for a in np.atleast_1d(freqs[mi.name]) for b in np.atleast_1d(freqs[mj.name])]
        values = [v for v in values if v is not None]
        spread = 0.5 * (max(values) - min(values)) if values else 0.0
    low, high = (mi, mj) if mi.frequency <= mj.frequency else (mj, mi)
    return ResonanceRow(
        f0=float(p),
        formula=combination_formula(kind, low, high, k, modulation),
        kind=kind,
        families=families_label(mi.family, mj.family),
        order=k,
        modes=(low.name,) if kind is Kind.PRINCIPAL else (low.name, high.name),
        spread=float(spread),
    )


# --------------------------------------------------------------- driveline
def driveline_modes(model) -> tuple[Mode, ...]:
    """The three mode families of the driveline at ``f0 -> 0`` (Eq. 21).

    ``f1`` (first bending, coordinates 0-3), ``f2`` (second bending, 4-7) and
    ``f_phi`` (torsion, 8), with the model's frequencies.
    """
    from ..models.driveline import BENDING_1, BENDING_2, TORSION as TORSION_COORD
    from .labels import BENDING, TORSION

    return (
        Mode("f_phi", TORSION, model.f_phi, (TORSION_COORD,)),
        Mode("f1", BENDING, model.f1, BENDING_1),
        Mode("f2", BENDING, model.f2, BENDING_2),
    )


def nominal_frequencies(M, C, K, modes: Sequence[Mode]) -> dict[str, np.ndarray]:
    """Damped natural frequencies of ``M q'' + C q' + K q = 0``, grouped by mode.

    Each eigenvalue with positive imaginary part is given to the mode whose
    coordinates hold most of its eigenvector's displacement.

    Parameters
    ----------
    M, C, K : ndarray, shape (n, n)
    modes : sequence of Mode

    Returns
    -------
    dict of str to ndarray
        ``Im(eigenvalue)`` values of each mode (one per coordinate, if the
        mode's coordinates are all eigen-directions).
    """
    n = M.shape[0]
    lam, V = np.linalg.eig(companion_matrix(M, C, K))
    out: dict[str, list[float]] = {m.name: [] for m in modes}
    for l, v in zip(lam, V.T):
        if l.imag <= 0:
            continue
        e = np.abs(v[:n]) ** 2
        shares = [e[list(m.coordinates)].sum() for m in modes]
        out[modes[int(np.argmax(shares))].name].append(l.imag)
    for m in modes:
        if not out[m.name]:
            raise ValueError(f"no nominal eigenvalue found for mode {m.name}")
    return {k: np.array(v) for k, v in out.items()}


def predict(model, f0_range=(0.0, 4.0), k_max: int = 2) -> ResonanceTable:
    """Candidate parametric-resonance speeds of a driveline (Eq. 28).

    The parameter variation frequency is ``2 f0``, so the candidates are
    ``f0 = |w_i +- w_j| / (2k)`` over the families ``f1``, ``f2``, ``f_phi``.
    The frequencies are the damped nominal (Eq. 18a) ones at the candidate
    speed itself (fixed-point iteration); the gyroscopic splitting of the
    bending families (about ``eps^2 pi^2 f0 / 8`` per family) is reported as
    ``spread``.  Misalignment and torque do not enter the prediction.

    Parameters
    ----------
    model : hill.models.Driveline
    f0_range : (float, float), optional
        Speed interval ``(lo, hi]``, default ``(0, 4)``.
    k_max : int, optional
        Largest ``k``, default 2.

    Returns
    -------
    ResonanceTable

    Raises
    ------
    TypeError
        If ``model`` is not a :class:`hill.models.Driveline`.
    """
    from ..models.driveline import Driveline

    if not isinstance(model, Driveline):
        raise TypeError(
            f"predict() takes a hill.models.Driveline, got {type(model).__name__}; "
            "use predict_from_frequencies() for other systems"
        )
    modes = driveline_modes(model)

    def frequencies_at(f0):
        return nominal_frequencies(*model.nominal_matrices(f0), modes)

    return predict_from_frequencies(
        modes, f0_range, k_max, modulation=2.0, frequencies_at=frequencies_at,
        info={"model": repr(model), "frequencies": "nominal Eq. 18a at the candidate speed"},
    )
