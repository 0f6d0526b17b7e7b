"""Checking predicted zones with Hill's method.

Every predicted row gets a detuning window ``f0 (1 +- window)``; the windows
and an optional coarse scan of the whole range are sampled with
:func:`hill.analyze`, and consecutive unstable samples form an *unstable
interval*.  For each interval:

1. its boundaries are root-found (:func:`scipy.optimize.brentq`) on the
   stability margin ``growth_rate - STABILITY_TOL * omega`` (the test that
   :attr:`hill.FloquetResult.stable` applies), between the last stable and
   the first unstable sample;
2. its largest growth rate is found with
   :func:`scipy.optimize.minimize_scalar` (bounded) around the best sample;
3. at that point the dominant exponent's eigenvector gives each mode's
   *resonant energy share* (:func:`mode_shares`): the harmonic content
   ``|Q_kj|^2`` weighted by the squared physical frequency
   ``(Im lam + (k + shift) omega)^2`` of harmonic ``k`` and the mean mass
   ``M_jj``, summed over the mode's coordinates and the harmonics near the
   mode's own frequency.  (Plain displacement shares would hide a stiff mode
   next to a soft one: in the driveline's torsion-bending zone the bending
   displacement is a few tenths of a percent although it carries a fifth of
   the energy.  Counting off-resonant harmonics would credit the torsion
   mode in bending zones, where the torsion coordinate is merely dragged
   along at the bending frequency by the inertia coupling.)
4. it is *whirl* if the nominal system (no parametric terms) is itself
   unstable at the peak and accounts for at least ``WHIRL_FRACTION`` of the
   growth rate there; otherwise it is parametric and goes to the predicted
   row whose window it overlaps, preferring rows whose modes the
   eigenvector confirms, then free rows, then the nearest.  A row already
   holding an interval takes another only if the eigenvector confirms it (a
   zone split by a stable gap).  Parametric intervals that no window
   overlaps become ``unpredicted`` rows.

A row is *confirmed* when each of its modes has a share of at least
``PARTICIPATION_MIN`` and together they hold at least ``CONFIRM_SHARE`` of
the energy.
"""

from __future__ import annotations

import bisect
import math
import time
import warnings
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..result import STABILITY_TOL, ConvergenceWarning, FloquetResult
from ..solver import analyze
from ..system import PeriodicSystem, companion_matrix
from .labels import Kind, families_label
from .table import ResonanceRow, ResonanceTable, Verification

__all__ = [
    "verify",
    "mode_shares",
    "PARTICIPATION_MIN",
    "CONFIRM_SHARE",
    "WHIRL_FRACTION",
    "HARMONIC_MARGIN",
]

#: A mode takes part in an exponent when its resonant energy share is at
#: least this.  The driveline's weakest genuine partner (bending in the
#: torsion-bending zone at 6 degrees) holds about 0.2; a mode outside the
#: combination stays below 0.01.
PARTICIPATION_MIN = 0.05

#: Half-width of the band around a mode's natural frequency, relative to it,
#: in which its coordinates' harmonics count as resonant.  Zones at 6 degrees
#: are detuned by up to 8 % (the f2 zone reaches down to 0.92 f2); off-resonant
#: response sits at other multiples (torsion driven near 1 or 4 against
#: f_phi = 0.125).
RESONANCE_BAND = 0.25

#: A row is confirmed when its modes together hold at least this share.
CONFIRM_SHARE = 0.5

#: An unstable interval is whirl when the nominal growth rate at its peak is
#: at least this fraction of the full one (whirl slightly delayed or modified
#: by the parametric terms); a parametric zone in the whirl range has a full
#: growth rate many times the nominal one.
WHIRL_FRACTION = 0.5

#: Harmonics beyond ``w_max / omega`` used by default: the eigenvector of a
#: mode of frequency ``w`` is centred on harmonic ``-w / omega`` and, with
#: the driveline's weak (``eps``-small, one-harmonic) modulation, decays by
#: two to three decades per harmonic; four give Hill errors below 1e-9 over
#: the paper's range.  On a ConvergenceWarning the point is retried once with
#: this many more.
HARMONIC_MARGIN = 4

#: Truncation used for a system with constant coefficients (no parametric
#: terms, e.g. the driveline without misalignment or torque).
CONSTANT_HARMONICS = 2

#: With the adaptive truncation, a sample is warm-started (``analyze``'s
#: ``guess``) from the cached result nearest to it when that lies within this
#: fraction of its speed; farther away a cold start is as fast.  A window's
#: samples lie 0.8% apart, brentq's and the peak search's steps closer.
#: Only speed depends on it: a warm start is verified like a cold one.
WARM_START_RANGE = 0.02

#: Default relative half-width of the detuning window around a prediction.
DEFAULT_WINDOW = 0.05

#: Default samples per window and in the coarse scan of the whole range.
DEFAULT_POINTS = 12
DEFAULT_SCAN_POINTS = 40

#: Default relative tolerance of the boundaries (brentq ``xtol`` / f0).
DEFAULT_XTOL = 1e-9

#: Iterations of the bounded search for the largest growth rate.
PEAK_MAXITER = 20


@dataclass(frozen=True)
class _Point:
    p: float
    margin: float  # growth_rate - STABILITY_TOL * omega
    result: FloquetResult
    system: PeriodicSystem

    @property
    def unstable(self) -> bool:
        return self.margin > 0


class _Probe:
    """Cached, counted Floquet evaluations of the system family."""

    def __init__(self, system_of, tol, harmonics, w_max):
        self.system_of = system_of
        self.tol = tol
        self.harmonics = harmonics
        self.w_max = w_max
        self.cache: dict[float, _Point] = {}
        self._warm: list[float] = []  # sorted speeds whose results can warm-start a neighbour
        self.evaluations = 0
        self.warnings = 0

    def _analyze(self, system, N, guess=None):
        self.evaluations += 1
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            res = analyze(system, harmonics=N, tol=self.tol, guess=guess)
        bad = any(issubclass(w.category, ConvergenceWarning) for w in caught)
        return res, bad

    def _nearest(self, p: float):
        """The converged Hill result cached nearest to ``p``, within ``WARM_START_RANGE`` of it, or None."""
        i = bisect.bisect_left(self._warm, p)
        near = [q for q in self._warm[max(i - 1, 0):i + 1] if abs(q - p) <= WARM_START_RANGE * abs(p)]
        return self.cache[min(near, key=lambda q: abs(q - p))].result if near else None

    def __call__(self, p: float) -> _Point:
        p = float(p)
        if p in self.cache:
            return self.cache[p]
        system = self.system_of(p)
        if system.bandwidth == 0:
            # constant coefficients: the exponents are the eigenvalues, which
            # every truncation holds exactly; two harmonics give analyze its
            # error estimate (the change from one harmonic)
            res, bad = self._analyze(system, CONSTANT_HARMONICS)
        elif self.harmonics == "adaptive":
            res, bad = self._analyze(system, None, self._nearest(p))
        elif self.harmonics is None:
            N = int(math.ceil(self.w_max / system.omega)) + HARMONIC_MARGIN
            res, bad = self._analyze(system, N)
            if bad:
                res, bad = self._analyze(system, N + HARMONIC_MARGIN)
        else:
            res, bad = self._analyze(system, int(self.harmonics))
        self.warnings += int(bad)
        pt = _Point(p, res.growth_rate - STABILITY_TOL * system.omega, res, system)
        self.cache[p] = pt
        if system.bandwidth and res.method == "hill" and res.converged:
            bisect.insort(self._warm, p)  # a start for its neighbours
        return pt

    def margin(self, p: float) -> float:
        return self(p).margin


def mode_shares(result: FloquetResult, system: PeriodicSystem, modes, index: int | None = None):
    """Resonant energy share of each mode in one exponent's eigenvector.

    The energy of harmonic ``k`` of coordinate ``j`` is taken as
    ``M_jj nu_k^2 |Q_kj|^2`` (kinetic; ``nu_k = Im lam + (k + shift) omega``
    is its physical frequency).  A mode's share counts only the harmonics of
    its own coordinates whose frequency is near the mode's natural frequency,
    ``||nu_k| - w| <= min(RESONANCE_BAND w, omega / 2)``: a coordinate driven
    far off its resonance (the driveline's torsion coordinate follows the
    bending motion through the inertia coupling) moves, but its mode does not
    resonate.  Shares are normalised over the resonant energy; the fraction
    of the total energy that is off resonance is returned as ``"off"``.

    Parameters
    ----------
    result : FloquetResult
        From :func:`hill.analyze` (needs ``harmonic_content``).
    system : PeriodicSystem
        The system analysed (its mean mass weights the coordinates).
    modes : sequence of hill.resonance.labels.Mode
    index : int, optional
        Which exponent; default the dominant one.

    Returns
    -------
    tuple of (str, float)
        ``(mode name, share)`` largest first, then ``("off", fraction)``.
    """
    d = result.dominant if index is None else int(index)
    h = np.asarray(result.harmonic_content[d])  # (2N+1, n)
    N = (h.shape[0] - 1) // 2
    shift = int(np.asarray(result.info.get("harmonic_shift", np.zeros(d + 1, int)))[d])
    nu = result.exponents[d].imag + (np.arange(-N, N + 1) + shift) * result.omega
    if system.order == 2:
        mass = np.real(np.diag(system.coefficients["M"][system.bandwidth_of("M")]))
        E = nu[:, None] ** 2 * h * mass[None, :]
    else:
        E = h.copy()
    total = E.sum()
    if not total > 0:
        E, total = h, h.sum()
    res = []
    for m in modes:
        band = min(RESONANCE_BAND * m.frequency, 0.5 * result.omega)
        near = np.abs(np.abs(nu) - m.frequency) <= band
        res.append(float(E[np.ix_(near, list(m.coordinates))].sum()) if m.coordinates else 0.0)
    resonant = sum(res)
    if resonant <= 0:
        return tuple((m.name, 0.0) for m in modes) + (("off", 1.0),)
    out = sorted(((m.name, r / resonant) for m, r in zip(modes, res)), key=lambda t: -t[1])
    return tuple(out) + (("off", float(1.0 - resonant / total)),)


def _participating(shares) -> tuple[str, ...]:
    return tuple(n for n, s in shares if n != "off" and s >= PARTICIPATION_MIN)


def _confirms(row: ResonanceRow, shares) -> bool:
    d = dict(shares)
    need = set(row.modes)
    return all(d.get(m, 0.0) >= PARTICIPATION_MIN for m in need) and \
        sum(d.get(m, 0.0) for m in need) >= CONFIRM_SHARE


def _nominal_growth(nominal_of, p) -> float:
    if nominal_of is None:
        return -math.inf
    A = companion_matrix(*nominal_of(p))
    return float(np.linalg.eigvals(A).real.max())


@dataclass
class _Interval:
    lo: float
    hi: float
    open: str
    peak: _Point
    shares: tuple
    whirl: bool
    evaluations: int
    warnings: int
    first: float  # first and last unstable samples
    last: float


def _adapters(model, nominal):
    if callable(getattr(model, "system", None)):
        system_of = model.system
        if nominal is None and callable(getattr(model, "nominal_matrices", None)):
            nominal = model.nominal_matrices
    elif callable(model):
        system_of = model
    else:
        raise TypeError(
            "model must have a .system(f0) method (like hill.models.Driveline) "
            f"or be a callable f0 -> PeriodicSystem, got {type(model).__name__}"
        )
    return system_of, nominal


def verify(
    table: ResonanceTable,
    model,
    *,
    window: float = DEFAULT_WINDOW,
    points: int = DEFAULT_POINTS,
    scan_points: int = DEFAULT_SCAN_POINTS,
    tol: float = 1e-8,
    harmonics="adaptive",
    xtol: float = DEFAULT_XTOL,
    refine: bool = True,
    nominal: Callable | None = None,
) -> ResonanceTable:
    """Probe each predicted zone of ``table`` with Hill's method.

    Parameters
    ----------
    table : ResonanceTable
        From :func:`~hill.resonance.predict` or
        :func:`~hill.resonance.predict_from_frequencies`.
    model : object with ``.system(f0)``, or callable
        The system family: a :class:`hill.models.Driveline` (with the
        misalignment, torque and damping to test) or any callable
        ``f0 -> PeriodicSystem``.
    window : float, optional
        Relative half-width of the detuning window, default 0.05
        (``f0 (1 +- 0.05)``).
    points : int, optional
        Samples per window (default 12), plus the predicted speed itself.
    scan_points : int, optional
        Samples of a uniform coarse scan of ``table.f0_range`` (default 40;
        0 for none) that finds unstable intervals outside every window.
        Intervals narrower than the sample spacing can be missed.
    tol : float, optional
        Tolerance passed to :func:`hill.analyze` (default 1e-8).
    harmonics : "adaptive", None or int, optional
        Hill truncation: ``"adaptive"`` (default) for analyze's own scheme
        (truncation raised until the exponents meet ``tol``; each sample
        warm-started from the nearest one analysed, within
        ``WARM_START_RANGE`` of its speed); None for
        ``ceil(w_max / omega) + HARMONIC_MARGIN``, every mode's frequency
        within the harmonics, retried once with more on a
        ConvergenceWarning; an int for a fixed one.  On the Fig. 4(d)
        table at 5 deg (``hill table --f0 0.05:4 --offset-deg 5 --c-d
        0.004``) the adaptive truncation gives the same records (zone
        edges within 1.2e-10) in half the time: the fixed rule takes
        dozens of harmonics at low speed.
    xtol : float, optional
        Relative tolerance of the boundaries (default 1e-9).
    refine : bool, optional
        If a window has no unstable sample, search its best sample's
        neighbourhood for the largest growth rate (catches zones narrower
        than the sampling when the zone's modes carry the dominant
        exponent).  Default True.
    nominal : callable, optional
        ``f0 -> (M, C, K)`` of the nominal (time-invariant) system, for the
        whirl test; default ``model.nominal_matrices`` if it exists,
        otherwise no whirl test.

    Returns
    -------
    ResonanceTable
        Same predicted rows, each with a :class:`Verification`, plus
        ``whirl`` and ``unpredicted`` rows; ``info`` records the settings,
        the total number of Floquet evaluations, ConvergenceWarnings caught
        and the time.

    Raises
    ------
    ValueError
        On a bad window, number of points or tolerance.
    TypeError
        If ``model`` is neither.
    """
    if not (0 < window < 1):
        raise ValueError(f"window must lie in (0, 1), got {window!r}")
    if points < 3 or scan_points < 0:
        raise ValueError("points must be >= 3 and scan_points >= 0")
    if not (tol > 0 and xtol > 0):
        raise ValueError("tol and xtol must be positive")
    system_of, nominal_of = _adapters(model, nominal)
    t0 = time.perf_counter()
    modes = table.modes
    w_max = max((m.frequency for m in modes), default=1.0)
    probe = _Probe(system_of, tol, harmonics, w_max)
    lo, hi = table.f0_range
    predicted = [r for r in table.rows if r.kind in (Kind.PRINCIPAL, Kind.SUM, Kind.DIFFERENCE)]

    def win(row):
        return max(row.f0 * (1 - window), lo), min(row.f0 * (1 + window), hi)

    # ---- sampling: coarse scan, then each window (charged to its row)
    samples: set[float] = set()
    if scan_points:
        scan = lo + (hi - lo) * np.arange(1, scan_points + 1) / scan_points
        for p in scan:
            probe(p)
        samples.update(float(p) for p in scan)
    scan_evals = probe.evaluations
    charge = {id(r): [0, 0] for r in predicted}
    for row in predicted:
        e0, w0 = probe.evaluations, probe.warnings
        a, b = win(row)
        # the predicted speed itself first: a zone narrower than the window's
        # spacing is centred on it (the torsion f_phi tongue at 5 deg is 4.4e-4
        # wide, the 12 window samples 1.1e-3 apart)
        grid = sorted({float(p) for p in np.linspace(a, b, points) if p > 0} | ({float(row.f0)} if a <= row.f0 <= b else set()))
        for p in grid:
            probe(p)
        samples.update(grid)
        if refine and not any(probe(p).unstable for p in grid):
            best = max(range(len(grid)), key=lambda i: probe(grid[i]).margin)
            ba, bb = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
            if bb > ba:
                res = minimize_scalar(lambda p: -probe.margin(p), bounds=(ba, bb), method="bounded",
                                      options={"xatol": 1e-6 * row.f0, "maxiter": PEAK_MAXITER})
                if -res.fun > 0:
                    samples.add(float(res.x))
        charge[id(row)][0] += probe.evaluations - e0
        charge[id(row)][1] += probe.warnings - w0

    # ---- unstable intervals
    pts = sorted(samples)
    intervals: list[_Interval] = []
    i = 0
    while i < len(pts):
        if not probe(pts[i]).unstable:
            i += 1
            continue
        j = i
        while j + 1 < len(pts) and probe(pts[j + 1]).unstable:
            j += 1
        intervals.append(_resolve(probe, pts, i, j, xtol, nominal_of, modes))
        i = j + 1

    # ---- attribution: strongest intervals choose first
    verdict: dict[int, list[_Interval]] = {}
    extra: list[ResonanceRow] = []
    for iv in sorted(intervals, key=lambda iv: -iv.peak.margin):
        if iv.whirl:
            extra.append(_found_row(Kind.WHIRL, iv, modes))
            continue
        cands = [r for r in predicted if win(r)[0] <= iv.hi and win(r)[1] >= iv.lo]
        # a row already holding a (stronger) interval takes another one only
        # if the eigenvector confirms it: a zone split by a stable gap
        cands = [r for r in cands if id(r) not in verdict or _confirms(r, iv.shares)]
        if not cands:
            extra.append(_found_row(Kind.UNPREDICTED, iv, modes))
            continue
        best = min(cands, key=lambda r: (not _confirms(r, iv.shares), id(r) in verdict,
                                         max(iv.lo - r.f0, r.f0 - iv.hi, 0.0),
                                         abs(r.f0 - iv.peak.p)))
        verdict.setdefault(id(best), []).append(iv)
    claimed = [(iv.lo, iv.hi) for ivs in verdict.values() for iv in ivs] + \
        [(r.verification.f0_lo, r.verification.f0_hi) for r in extra]

    rows = []
    for row in table.rows:
        if row.kind not in (Kind.PRINCIPAL, Kind.SUM, Kind.DIFFERENCE):
            continue  # re-verifying drops old found rows
        evals, warns = charge.get(id(row), [0, 0])
        if id(row) in verdict:
            ivs = sorted(verdict[id(row)], key=lambda iv: iv.lo)
            iv = max(ivs, key=lambda iv: iv.peak.margin)  # strongest: peak and shares
            open_ = ",".join(o for o in ("lo", "hi")
                             if (o == "lo" and "lo" in ivs[0].open) or (o == "hi" and "hi" in ivs[-1].open))
            ver = Verification(
                unstable=True, f0_lo=ivs[0].lo, f0_hi=ivs[-1].hi,
                growth_rate=iv.peak.result.growth_rate,
                f0_peak=iv.peak.p, shares=iv.shares, participation=_participating(iv.shares),
                confirmed=_confirms(row, iv.shares), open=open_,
                intervals=tuple((x.lo, x.hi) for x in ivs),
                evaluations=evals + sum(x.evaluations for x in ivs),
                warnings=warns + sum(x.warnings for x in ivs),
            )
        else:
            # largest growth over the window's stable samples (samples inside
            # an interval attributed elsewhere belong to that zone)
            a, b = win(row)
            inside = [probe.cache[p] for p in pts if a <= p <= b
                      and not any(lo_ <= p <= hi_ for lo_, hi_ in claimed)] or [probe(row.f0)]
            top = max(inside, key=lambda q: q.margin)
            ver = Verification(unstable=False, f0_lo=None, f0_hi=None,
                               growth_rate=top.result.growth_rate, f0_peak=top.p,
                               evaluations=evals, warnings=warns)
        rows.append(replace(row, verification=ver))
    rows.extend(extra)
    info = dict(table.info)
    info.update({
        "window": window, "points": points, "scan_points": scan_points, "tol": tol,
        "harmonics": harmonics, "xtol": xtol, "refine": refine,
        "evaluations": probe.evaluations, "scan_evaluations": scan_evals,
        "convergence_warnings": probe.warnings, "time": time.perf_counter() - t0,
        "whirl_test": nominal_of is not None,
    })
    return replace(table, rows=tuple(rows), info=info)


def _resolve(probe: _Probe, pts, i, j, xtol, nominal_of, modes) -> _Interval:
    """Boundaries, peak, shares and type of the unstable samples ``pts[i..j]``."""
    e0, w0 = probe.evaluations, probe.warnings
    open_ = []

    def root(a, b):
        scale = max(abs(a), abs(b))
        return brentq(probe.margin, a, b, xtol=xtol * scale, rtol=max(xtol, 4 * np.finfo(float).eps))

    if i > 0:
        lo = root(pts[i - 1], pts[i])
    else:
        lo = pts[i]
        open_.append("lo")
    if j + 1 < len(pts):
        hi = root(pts[j], pts[j + 1])
    else:
        hi = pts[j]
        open_.append("hi")
    m = max(range(i, j + 1), key=lambda k: probe(pts[k]).margin)
    a = max(lo, pts[m - 1]) if m > 0 else pts[m]
    b = min(hi, pts[m + 1]) if m + 1 < len(pts) else pts[m]
    peak = probe(pts[m])
    if b > a:
        res = minimize_scalar(lambda p: -probe.margin(p), bounds=(a, b), method="bounded",
                              options={"xatol": xtol ** 0.5 * pts[m], "maxiter": PEAK_MAXITER})
        cand = probe(float(res.x))
        if cand.margin > peak.margin:
            peak = cand
    shares = mode_shares(peak.result, peak.system, modes)
    g_nom = _nominal_growth(nominal_of, peak.p)
    whirl = bool(g_nom > STABILITY_TOL * peak.system.omega
                 and g_nom >= WHIRL_FRACTION * peak.result.growth_rate)
    return _Interval(lo, hi, ",".join(open_), peak, shares, whirl,
                     probe.evaluations - e0, probe.warnings - w0, pts[i], pts[j])


def _found_row(kind: Kind, iv: _Interval, modes) -> ResonanceRow:
    family = {m.name: m.family for m in modes}
    part = _participating(iv.shares)
    named = [n for n, s in iv.shares if n in family and s > 0]
    if not named:
        fams = ""
    else:
        first = named[0]
        second = named[1] if len(named) > 1 and dict(iv.shares)[named[1]] >= PARTICIPATION_MIN else first
        fams = families_label(family[first], family[second])
    ver = Verification(
        unstable=True, f0_lo=iv.lo, f0_hi=iv.hi, growth_rate=iv.peak.result.growth_rate,
        f0_peak=iv.peak.p, shares=iv.shares, participation=part, confirmed=None,
        open=iv.open, intervals=((iv.lo, iv.hi),), evaluations=iv.evaluations, warnings=iv.warnings,
    )
    return ResonanceRow(f0=iv.peak.p, formula="", kind=kind, families=fams, order=None,
                        modes=part, spread=0.0, verification=ver)
