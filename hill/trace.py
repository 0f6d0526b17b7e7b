"""Transition curves of a two-parameter family, traced by continuation.

:func:`trace_boundaries` finds the curves that separate stable from unstable
parameters without filling a fine grid:

1. *Scan.*  A coarse :func:`hill.chart.stability_chart` over the domain;
   every pair of neighbouring scan points with different verdicts brackets a
   crossing (a *seed*).
2. *Seed.*  The crossing on that scan edge is found by ``brentq`` along the
   edge.
3. *Continuation.*  From the seed the curve is followed both ways: a secant
   (tangent) predictor steps ``h`` along the curve, and a corrector finds the
   root of the indicator along one parameter (the one closer to the curve's
   normal) with ``brentq``, after bracketing it on the side the indicator's
   sign points to.  The step grows after easy corrections and shrinks after
   hard or rejected ones (too large a turn, no bracket).
4. *Stop.*  A branch ends when it returns to its start (closed curve), when
   the predictor leaves the domain (the last point is then corrected along
   the domain edge, so the curve ends exactly on it), or when the step falls
   below its minimum (recorded as ``"lost"``).
5. Seeds whose scan edge the traced curves already cross are skipped.

With ``algorithm="rows"`` the curves are instead found as roots along x on
rows of y (scan rows sampled fully, rows between them sampled only around
the roots predicted from their neighbours), the roots of neighbouring rows
are matched in order (unmatched roots: zones closing between the rows), and
column solves along y close tongue tips and refine flat stretches; see
:mod:`hill.row_tracer` and docs/charts.md.

The indicator
-------------
The corrector's scalar is ``g = growth_rate - STABILITY_TOL * omega``, whose
zero set is exactly where the chart's verdict (:attr:`FloquetResult.stable`)
changes, so traced curves and charts agree by construction.

* A damped system's growth rate crosses zero transversally; the offset
  ``STABILITY_TOL * omega`` (about 1e-9 omega) moves the root by
  ``offset / |grad g|``, far below the corrector tolerance for any
  appreciable gradient.
* An undamped (Hamiltonian) system's growth rate is *one-sided*: exactly
  zero (up to rounding, ~1e-13 omega) in the stable region and growing like
  ``sqrt(c * distance)`` inside a tongue.  ``growth_rate`` alone never
  changes sign there; ``g`` does (it is ``-offset`` on the stable side), and
  its root lies ``offset**2 / c`` inside the tongue, about 1e-18: nothing.
  The price is speed: Brent's interpolation is useless on a square-root
  profile and falls back to bisection, about ``log2(bracket / xtol)``
  evaluations per point.  (Smooth alternatives exist for ``+1``/``-1``
  crossings of conservative systems, e.g. ``(mu_a - s)(mu_b - s)`` for the
  two multipliers nearest ``s = +-1``, but they need the right multiplier
  pair and fail away from the curve; bisection on ``g`` is always
  bracketed.)

Coordinates are scaled to the unit square internally; ``xtol`` and the step
sizes are fractions of the axis ranges.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .continuation.results import (Boundary, BoundaryList, _crossing_count, _distance_to_polyline, _extend_ends,
                                   crossings_parity_mask, scan_edges)
from .result import STABILITY_TOL
from .row_tracer import (DEFAULT_ROW_XTOL, MAX_ROOT_ITERATIONS, ROW_COLUMNS, ROW_SCAN_ROWS, ROW_SUBROWS,
                         _gather, _trace_rows)
from .sweep import CROSSINGS, FAILED, SerialExecutor, WarmStarts, check_method, default_workers, evaluate_point

__all__ = ["Boundary", "BoundaryList", "trace_boundaries", "crossings_parity_mask"]

#: Default scan resolution ``(nx, ny)``.
DEFAULT_SCAN = (25, 9)

#: Default corrector tolerance, as a fraction of the corrected axis's range.
DEFAULT_XTOL = 1e-8

#: Largest continuation step, as a fraction of the unit square.
MAX_STEP = 0.06

#: Smallest continuation step; a branch whose step must fall below it is lost.
MIN_STEP = 2e-4

#: Below this step a sharp turn is accepted as a corner (two curves meeting),
#: instead of being rejected.
CORNER_STEP = 2e-3

#: Largest turn between successive chords accepted above ``CORNER_STEP``.
MAX_TURN = math.radians(35.0)

#: Initial corrector bracket, as a fraction of the step.
BRACKET_FRACTION = 0.3

#: How many times the corrector bracket may double before the step is rejected.
MAX_EXPAND = 4

#: Step growth after a correction smaller than ``EASY_CORRECTION * h``.
GROW = 1.6

#: Correction (fraction of the step) below which the step grows.
EASY_CORRECTION = 0.05

#: Correction (fraction of the step) above which the step shrinks.
HARD_CORRECTION = 0.25

#: Step factor after a hard correction.
SHRINK = 0.6

#: Fraction of the distance from the model root to the nearest unstable
#: point by which a one-sided (square-root) model step aims past the root.
ONE_SIDED_BIAS = 0.05

#: Largest first chord, in steps (the first tangent is a guess).
FIRST_STEP_REACH = 6.0

#: Points per branch at most.
MAX_POINTS = 400

#: A chord from the last point to the start shorter than this many steps
#: (after the branch has gone at least ``CLOSE_MIN_ARC`` steps) closes it.
CLOSE_DISTANCE = 1.2

#: Arc length, in initial steps, a branch must cover before it may close.
CLOSE_MIN_ARC = 4.0

#: Two curves traced in parallel are duplicates when this fraction of the
#: shorter one's points lie within ``DUPLICATE_DISTANCE`` of the other.
DUPLICATE_FRACTION = 0.8

#: Distance (unit square) within which a point lies "on" another curve.
DUPLICATE_DISTANCE = 1e-3


# ------------------------------------------------------------- evaluation
class _Indicator:
    """The corrector scalar ``g`` with a per-point memo and bookkeeping.

    With Hill's method each evaluation is warm-started from the result of
    the nearest point evaluated before (``analyze(..., guess=result)``).
    """

    def __init__(self, factory, x0, y0, sx, sy, method, tol, options):
        self.factory, self.method, self.tol, self.options = factory, method, tol, options
        self.origin = np.array([x0, y0], float)
        self.scale = np.array([sx, sy], float)
        self.memo: dict[tuple[float, float], tuple[float, int, float, bool, float]] = {}
        self.evaluations = 0
        self.unconverged = 0
        self._starts = WarmStarts(method, options)

    def real(self, z) -> tuple[float, float]:
        p = self.origin + self.scale * np.asarray(z, float)
        return float(p[0]), float(p[1])

    def __call__(self, z) -> float:
        return self.full(z)[0]

    def full(self, z):
        """``(g, crossing code, theta, failed, growth / omega)`` at the unit-square point ``z``."""
        key = (float(z[0]), float(z[1]))
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        x, y = self.real(key)
        record, reason, result = evaluate_point(self.factory, x, y, self.method, self.tol,
                                                self._starts.options(self.options, key))
        self.evaluations += 1
        growth, _, code, theta, _, _, _, failed = record
        if result is not None and not failed:
            self._starts.add(key, result)
        if result is None:
            value = (math.nan, FAILED, math.nan, True, math.nan)
        else:
            if failed:
                self.unconverged += 1
                code = CROSSINGS.index(result.crossing)
            value = (growth - STABILITY_TOL * result.omega, code, abs(theta), failed,
                     growth / result.omega)
        self.memo[key] = value
        return value


def _with(z, axis: int, value: float) -> tuple[float, float]:
    out = [float(z[0]), float(z[1])]
    out[axis] = float(value)
    return out[0], out[1]


def _root(fun, a: float, b: float, fa: float, fb: float, xtol: float, one_sided: bool) -> float:
    """Safeguarded secant root of ``fun`` in the bracket [a, b] (``fa``, ``fb`` of opposite signs).

    The model is a straight line through the two evaluated points nearest
    the root; when ``one_sided`` (a conservative system: the indicator is
    flat on the stable side and grows like a square root on the other) it is
    a straight line in ``g**2`` through the two nearest unstable-side
    points, which is exact to first order for a square-root profile.  A
    model step outside the bracket, or a bracket that fails to halve in two
    steps, is replaced by bisection; a step that lands within ``xtol`` of an
    end is pushed to ``2 xtol`` inside, so that the bracket collapses from
    the far side too.  Returns the midpoint of the final bracket, which is
    shorter than ``2 xtol``.
    """
    if fa > 0:
        a, b, fa, fb = b, a, fb, fa  # a: stable end (g <= 0), b: unstable end (g > 0)
    unstable = [(b, fb)]
    history = [abs(b - a)] * 3
    for _ in range(MAX_ROOT_ITERATIONS):
        if abs(b - a) <= 2 * xtol:
            break
        cand = None
        if one_sided and len(unstable) >= 2:
            (s1, f1), (s2, f2) = sorted(unstable, key=lambda u: abs(u[0] - a))[:2]
            d = f1 * f1 - f2 * f2
            if d != 0:
                root = s1 - f1 * f1 * (s1 - s2) / d
                # aim a little to the unstable side, so that the next model
                # has a closer unstable point; the stable end is closed by
                # the 2 xtol margin below
                cand = root + ONE_SIDED_BIAS * (s1 - root)
                if abs(s1 - root) < 4 * xtol:  # close the bracket from the stable side
                    cand = s1 - math.copysign(2 * xtol, s1 - a)
        elif not one_sided and fb != fa:
            cand = a - fa * (b - a) / (fb - fa)
        lo, hi = min(a, b), max(a, b)
        stalled = abs(b - a) > 0.5 * history[-3] and not (one_sided and len(unstable) >= 2)
        if cand is None or not (lo < cand < hi) or stalled:
            cand = 0.5 * (a + b)
        if hi - lo > 4 * xtol:
            cand = min(max(cand, lo + 2 * xtol), hi - 2 * xtol)
        else:
            cand = 0.5 * (a + b)
        fc = fun(cand)
        if not math.isfinite(fc):
            raise FloatingPointError("indicator is not finite inside the bracket")
        if fc > 0:
            b, fb = cand, fc
            unstable.append((cand, fc))
        else:
            a, fa = cand, fc
        history.append(abs(b - a))
    return 0.5 * (a + b)


#: A stable-side growth rate below this fraction of ``STABILITY_TOL * omega``
#: marks a conservative (one-sided) crossing.
FLAT_FRACTION = 0.01


def _solve_line(g: _Indicator, z, axis: int, a: float, b: float, xtol: float):
    """Root of g along ``axis`` through ``z`` in the bracket [a, b]; with crossing info."""
    fun = lambda s: g(_with(z, axis, s))  # noqa: E731
    fa, fb = fun(a), fun(b)
    stable_growth = g.full(_with(z, axis, a if fa <= 0 else b))[4]
    one_sided = abs(stable_growth) < FLAT_FRACTION * STABILITY_TOL
    root = _root(fun, a, b, fa, fb, xtol, one_sided)
    point = _with(z, axis, root)
    # crossing type from the unstable-side evaluation nearest to the root
    best, best_d = None, math.inf
    for key, (val, code, theta, _, _) in g.memo.items():
        if val > 0 and code != FAILED and key[1 - axis] == point[1 - axis] and abs(key[axis] - root) < best_d:
            best, best_d = (code, theta), abs(key[axis] - root)
    code, theta = best if best is not None else (FAILED, math.nan)
    return np.array(point), code, theta


def _correct(g: _Indicator, q, axis: int, normal, h: float, xtol: float):
    """Corrector: bracket and solve along ``axis`` from the predicted point ``q``."""
    gq = g(q)
    if not math.isfinite(gq):
        return None
    up = 1.0 if normal[axis] >= 0 else -1.0  # direction of increasing g along axis
    direction = -up if gq > 0 else up
    w = max(BRACKET_FRACTION * h, 4 * xtol)
    for _ in range(MAX_EXPAND + 1):
        c = min(1.0, max(0.0, q[axis] + direction * w))
        if c == q[axis]:
            return None
        gc = g(_with(q, axis, c))
        if math.isfinite(gc) and (gc > 0) != (gq > 0):
            lo, hi = sorted((q[axis], c))
            return _solve_line(g, q, axis, lo, hi, xtol)
        if c in (0.0, 1.0):
            return None
        w *= 2.0
    return None


def _inside(z, slack: float = 1e-12) -> bool:
    return bool(np.all(z >= -slack) and np.all(z <= 1 + slack))


def _exit_point(p, q):
    """Where the segment p -> q leaves the unit square, and the edge's fixed axis."""
    d = q - p
    t_best, axis = 1.0, 0
    for k in (0, 1):
        if d[k] > 0 and q[k] > 1:
            t = (1 - p[k]) / d[k]
        elif d[k] < 0 and q[k] < 0:
            t = -p[k] / d[k]
        else:
            continue
        if t < t_best:
            t_best, axis = t, k
    e = p + t_best * d
    e[axis] = round(e[axis])
    return np.clip(e, 0.0, 1.0), axis


def _perp(v) -> np.ndarray:
    return np.array([-v[1], v[0]])


def _branch(g: _Indicator, p0, n0, direction: int, h0: float, xtol: float):
    """Follow the curve from the seed ``p0`` (unstable-side normal ``n0``) one way."""
    pts, axes, codes, thetas = [], [], [], []
    p, normal = np.array(p0, float), np.array(n0, float)
    tangent = direction * _perp(normal)
    h, arc = h0, 0.0
    while len(pts) < MAX_POINTS:
        if h < MIN_STEP:
            return pts, axes, codes, thetas, "lost"
        q = p + h * tangent
        if not _inside(q):
            e, fixed_axis = _exit_point(p, q)
            free = 1 - fixed_axis
            if np.linalg.norm(e - p) < 10 * xtol:
                return pts, axes, codes, thetas, "edge"
            sol = _correct(g, e, free, normal, max(h, np.linalg.norm(e - p)), xtol)
            if sol is not None and np.linalg.norm(sol[0] - p) > 10 * xtol:
                pts.append(sol[0]); axes.append(free); codes.append(sol[1]); thetas.append(sol[2])
                return pts, axes, codes, thetas, "edge"
            h *= 0.5
            continue
        axis = 0 if abs(tangent[0]) <= abs(tangent[1]) else 1
        sol = _correct(g, q, axis, normal, h, xtol)
        if sol is None:
            h *= 0.5
            continue
        new, code, theta = sol
        chord = new - p
        length = float(np.linalg.norm(chord))
        first = not pts
        # the first tangent (normal to the seed edge) is only a guess: a root
        # anywhere on the corrector line is accepted, as long as it is near
        if length < 0.3 * h or length > (FIRST_STEP_REACH if first else 2.5) * h:
            h *= 0.5
            continue
        turn = math.acos(max(-1.0, min(1.0, float(np.dot(chord, tangent)) / length)))
        if not first and turn > MAX_TURN and h > CORNER_STEP:
            h *= 0.5
            continue
        pts.append(new); axes.append(axis); codes.append(code); thetas.append(theta)
        arc += length
        correction = float(np.linalg.norm(new - q))
        tangent = chord / length
        n_new = _perp(tangent)
        normal = n_new if np.dot(n_new, normal) >= 0 else -n_new
        p = new
        if correction < EASY_CORRECTION * h:
            h = min(MAX_STEP, GROW * h)
        elif correction > HARD_CORRECTION * h:
            h = max(MIN_STEP, SHRINK * h)
        if arc > CLOSE_MIN_ARC * h0 and len(pts) >= 4 and np.linalg.norm(new - p0) < CLOSE_DISTANCE * max(h, h0):
            return pts, axes, codes, thetas, "closed"
    return pts, axes, codes, thetas, "lost"


#: Offset (unit square) of the extra evaluation that estimates the gradient
#: across the seed edge.
GRADIENT_STEP = 1e-3


def _seed_normal(g: _Indicator, p0, axis: int, sign: float, xtol: float) -> np.ndarray:
    """Unit normal (towards g > 0) of the curve at a seed.

    Along the seed edge the slope comes from the root finder's closest
    evaluations on either side; across it from one more evaluation at
    ``GRADIENT_STEP``.  For a one-sided (conservative) crossing, whose
    indicator has no useful slope, the edge direction itself is returned.
    """
    normal = np.zeros(2)
    normal[axis] = sign
    line = [(k[axis], v[0], v[4]) for k, v in g.memo.items() if k[1 - axis] == p0[1 - axis]]
    below = [t for t in line if t[1] <= 0]
    above = [t for t in line if t[1] > 0]
    if not below or not above:
        return normal
    sb = min(below, key=lambda t: abs(t[0] - p0[axis]))
    sa = min(above, key=lambda t: abs(t[0] - p0[axis]))
    if abs(sb[2]) < FLAT_FRACTION * STABILITY_TOL or sa[0] == sb[0]:
        return normal
    d_axis = (sa[1] - sb[1]) / (sa[0] - sb[0])
    other = 1 - axis
    step = GRADIENT_STEP if p0[other] + GRADIENT_STEP <= 1 else -GRADIENT_STEP
    probe = p0.copy()
    probe[other] += step
    g1 = g(probe)
    if not math.isfinite(g1):
        return normal
    grad = np.zeros(2)
    grad[axis] = d_axis
    grad[other] = g1 / step  # g(p0) = 0 to xtol
    norm = np.linalg.norm(grad)
    return grad / norm if norm > 0 else normal


def _trace_seed(factory, seed, frame, method, tol, options, h0, xtol):
    """Worker task: trace the curve through one seed edge, both ways."""
    g = _Indicator(factory, *frame, method, tol, options)
    za, zb, axis, (ga, ra), (gb, rb) = seed
    za, zb = (float(za[0]), float(za[1])), (float(zb[0]), float(zb[1]))
    g.memo[za] = (ga, FAILED, math.nan, False, ra)
    g.memo[zb] = (gb, FAILED, math.nan, False, rb)
    p0, code0, theta0 = _solve_line(g, za, axis, za[axis], zb[axis], xtol)
    normal = _seed_normal(g, p0, axis, 1.0 if gb > ga else -1.0, xtol)
    fwd = _branch(g, p0, normal, +1, h0, xtol)
    if fwd[4] == "closed":
        bwd = ([], [], [], [], "closed")
    else:
        bwd = _branch(g, p0, normal, -1, h0, xtol)
    pts = bwd[0][::-1] + [p0] + fwd[0]
    axes = bwd[1][::-1] + [axis] + fwd[1]
    codes = bwd[2][::-1] + [code0] + fwd[2]
    thetas = bwd[3][::-1] + [theta0] + fwd[3]
    closed = fwd[4] == "closed"
    if closed:
        pts.append(p0); axes.append(axis); codes.append(code0); thetas.append(theta0)
    return {
        "z": np.array(pts), "axes": np.array(axes, np.int8), "codes": np.array(codes, np.int8),
        "thetas": np.array(thetas, float), "closed": closed,
        "ends": ("closed", "closed") if closed else (bwd[4], fwd[4]),
        "evaluations": g.evaluations, "unconverged": g.unconverged,
    }


# --------------------------------------------------------------- geometry
# ------------------------------------------------------------------ driver
def _scan_value(scan, idx, factory, x, y):
    """Indicator value and growth / omega at a scan point (the system is built to read omega)."""
    growth = scan.growth[idx]
    omega = factory(x, y).omega
    value = growth - STABILITY_TOL * omega
    # the chart's verdict defines the sign; keep it even at rounding level
    if scan.stable[idx] and value > 0:
        value = -abs(value) - 1e-300
    if not scan.stable[idx] and value <= 0:
        value = abs(value) + 1e-300
    return float(value), float(growth / omega)


def _covered(seed, lines) -> bool:
    a = np.array([seed[0]], float)
    b = np.array([seed[1]], float)
    return bool(_crossing_count(a, b, lines)[0] % 2 == 1)


def _duplicate(line, others) -> bool:
    for other in others:
        if len(other) < 2:
            continue
        short, long_ = (line, other) if len(line) <= len(other) else (other, line)
        if short is not line:
            continue
        near = _distance_to_polyline(short, long_) < DUPLICATE_DISTANCE
        if near.mean() >= DUPLICATE_FRACTION:
            return True
    return False


def _check_xtol(xtol, algorithm):
    """A positive fraction, or for the row tracer a pair of them (x, y)."""
    pair = isinstance(xtol, (tuple, list, np.ndarray))
    try:
        vals = [float(v) for v in (xtol if pair else [xtol])]
    except (TypeError, ValueError):
        raise ValueError(f"xtol must be a positive number or (for rows) a pair, got {xtol!r}") from None
    if (pair and (len(vals) != 2 or algorithm != "rows")) or not all(math.isfinite(v) and 0 < v < 1 for v in vals):
        raise ValueError(f"xtol must be a fraction in (0, 1), or for algorithm='rows' a pair of them, got {xtol!r}")
    return tuple(vals) if pair else vals[0]


def trace_boundaries(
    factory,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    *,
    names: tuple[str, str] = ("x", "y"),
    scan: tuple[int, int] = DEFAULT_SCAN,
    method: str = "hill",
    tol: float = 1e-8,
    options: Mapping[str, Any] | None = None,
    xtol: float | tuple[float, float] | None = None,
    step: float | None = None,
    executor=None,
    progress: bool = True,
    labeler: Callable | None = None,
    algorithm: str = "continuation",
    rows: tuple[int, int] = (ROW_SCAN_ROWS, ROW_SUBROWS),
    columns: int = ROW_COLUMNS,
    hints: Sequence[float] | None = None,
) -> BoundaryList:
    """Trace the stability boundaries of ``factory`` over a rectangle.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> hill.PeriodicSystem``; picklable for a process
        pool.  If it has a ``label(boundary)`` method (as
        :class:`hill.chart.DrivelineFactory` does) it names each curve.
    x_range, y_range : (float, float)
        ``(lo, hi)`` of each parameter.
    names : (str, str)
        Axis names recorded in the scan (e.g. ``("f0", "offset_deg")``);
        default taken from the factory's ``x`` and ``y`` attributes if any.
    scan : (int, int)
        Coarse scan points ``(nx, ny)`` (at least 2 each).  A zone narrower
        than the scan spacing along *both* axes everywhere is missed.
    method : {"hill", "monodromy"}
    tol : float
        Accuracy requested of each Floquet analysis.  Points that miss it are
        still used (their growth rate is the best available) and counted in
        ``Boundary.info["unconverged"]``.
    options : mapping, optional
        Further analyzer keyword arguments.
    xtol : float or (float, float), optional
        Corrector tolerance, as a fraction of the corrected axis's range;
        default :data:`DEFAULT_XTOL` (continuation) or
        :data:`DEFAULT_ROW_XTOL` (rows).  The row tracer also takes a pair,
        one fraction for roots along x and one for roots along y, e.g.
        ``(1e-6 / (x1 - x0), 1e-6 / (y1 - y0))`` for points accurate to
        1e-6 in either parameter.
    step : float, optional
        Initial continuation step (unit-square units); default half the
        smaller scan spacing.
    executor : concurrent.futures.Executor, optional
        Runs the coarse scan; default: a process pool over all cores
        (:class:`hill.sweep.SerialExecutor` for one process).  The
        continuation itself runs in the calling process, one seed at a time.
    progress : bool
        Progress line for the scan, and one line per traced seed (stderr).
    labeler : callable, optional
        ``labeler(boundary) -> str``; overrides the factory's ``label``.
    algorithm : {"continuation", "rows", "critical"}
        ``"continuation"``: scan + predictor-corrector (any curve shape).
        ``"critical"``: the bordered-Hill continuation of
        :func:`hill.continuation.trace_boundaries`, with its default
        :class:`~hill.continuation.TraceSettings` (``scan`` and ``xtol``
        passed on); still in development, see docs/charts.md.
        ``"rows"``: roots along x on rows of y, connected between rows, with
        column solves along y where a zone closes between two rows or a
        curve runs flatter than the rows resolve (see docs/charts.md; the
        faster one for the driveline chart).  ``scan`` and ``step`` are
        not used by it.
    rows : (int, int)
        ``"rows"`` only: scan rows (sampled at ``columns`` regular points
        plus ``hints``) and rows between two scan rows (sampled only around
        the roots predicted from the scan rows).
    columns : int
        ``"rows"`` only: regular sample points on a scan row.
    hints : sequence of float, optional
        ``"rows"`` only: extra x samples on every scan row (zone centres too
        narrow for the regular columns).  Default: for a driveline factory
        with ``f0`` on x, the speeds :func:`hill.resonance.predict` gives
        at the top row's parameters; otherwise none.

    Returns
    -------
    BoundaryList
        A list of :class:`Boundary`, with ``scan``, ``evaluations``,
        ``timings`` and ``stable_mask(x, y)``.

    Raises
    ------
    ValueError
        On an empty range, a scan smaller than 2 x 2 or an unknown method.
    """
    from .chart import stability_chart

    check_method(method)
    if algorithm not in ("continuation", "rows", "critical"):
        raise ValueError(f"algorithm must be 'continuation', 'rows' or 'critical', got {algorithm!r}")
    if algorithm == "critical":
        from .continuation.tracer import TraceSettings, trace_boundaries as trace_critical

        settings = TraceSettings(scan=tuple(scan), **({"xtol": float(xtol)} if xtol is not None else {}))
        return trace_critical(factory, x_range, y_range, names=None if names == ("x", "y") else names,
                              settings=settings, method=method, tol=tol, options=options, executor=executor,
                              progress=progress, labeler=labeler)
    (x0, x1), (y0, y1) = (map(float, x_range)), (map(float, y_range))
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"ranges must be increasing (lo, hi) pairs, got {x_range!r}, {y_range!r}")
    nx, ny = (int(n) for n in scan)
    if nx < 2 or ny < 2:
        raise ValueError(f"scan must be at least (2, 2), got {scan!r}")
    options = dict(options or {})
    if names == ("x", "y"):
        names = (getattr(factory, "x", "x"), getattr(factory, "y", "y"))
        names = tuple(n if isinstance(n, str) else d for n, d in zip(names, ("x", "y")))
    h0 = float(step) if step is not None else 0.5 * min(1.0 / (nx - 1), 1.0 / (ny - 1))

    t_start = time.perf_counter()
    own = executor is None
    workers = default_workers() if own else (getattr(executor, "_max_workers", None) or default_workers())
    if own:
        executor = SerialExecutor() if workers == 1 else ProcessPoolExecutor(max_workers=workers)
    if xtol is None:
        xtol = DEFAULT_ROW_XTOL if algorithm == "rows" else DEFAULT_XTOL
    xtol = _check_xtol(xtol, algorithm)
    if algorithm == "rows":
        try:
            return _rows_result(factory, (x0, x1), (y0, y1), names, method, tol, options, xtol,
                                executor, rows, columns, hints, progress, t_start, workers, labeler)
        finally:
            if own:
                executor.shutdown(wait=True, cancel_futures=True)
    try:
        chart = stability_chart(factory, (names[0], np.linspace(x0, x1, nx)),
                                (names[1], np.linspace(y0, y1, ny)), method=method,
                                executor=executor, progress=progress, tol=tol, options=options)
        t_scan = time.perf_counter() - t_start
        frame = (x0, y0, x1 - x0, y1 - y0)
        seeds = []
        for za, zb, axis, ia, ib in scan_edges(chart):
            xa, ya = chart.x[ia[1]], chart.y[ia[0]]
            xb, yb = chart.x[ib[1]], chart.y[ib[0]]
            ga = _scan_value(chart, ia, factory, xa, ya)
            gb = _scan_value(chart, ib, factory, xb, yb)
            seeds.append((za, zb, axis, ga, gb))
        traced: list[dict] = []
        lines: list[np.ndarray] = []
        coverage: list[np.ndarray] = []
        evaluations = chart.evaluations
        spacing = 2.0 / max(nx - 1, ny - 1)
        remaining = list(seeds)
        # seeds are traced one at a time, in the calling process: batches of
        # seeds traced in parallel kept re-tracing the same curve (seeds of
        # one curve are not known to be covered until it is traced)
        parallel = 1
        while remaining:
            remaining = [s for s in remaining if not _covered(s, coverage)]
            if not remaining:
                break
            batch = []
            for s in remaining:
                mid = 0.5 * (np.array(s[0]) + np.array(s[1]))
                if all(np.linalg.norm(mid - 0.5 * (np.array(b[0]) + np.array(b[1]))) > spacing for b in batch):
                    batch.append(s)
                if len(batch) == parallel:
                    break
            futures = [SerialExecutor().submit(_trace_seed, factory, s, frame, method, tol, options, h0, xtol)
                       for s in batch]
            for s, fut in zip(batch, futures):
                out = fut.result()
                evaluations += out["evaluations"]
                remaining.remove(s)
                duplicate = _duplicate(out["z"], lines)
                # every traced polyline covers seeds, a duplicate too
                coverage.append(_extend_ends(out["z"]))
                if progress:
                    sys.stderr.write(
                        f"trace: {len(out['z'])} points, ends {out['ends']}, "
                        f"{out['evaluations']} evaluations{' (duplicate)' if duplicate else ''}; "
                        f"{len(remaining)} seeds left, {time.perf_counter() - t_start:.0f} s\n")
                if duplicate:
                    continue
                traced.append(out)
                lines.append(out["z"])
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    t_trace = time.perf_counter() - t_start - t_scan

    scale = np.array([x1 - x0, y1 - y0])
    origin = np.array([x0, y0])
    boundaries = []
    label_fn = labeler or getattr(factory, "label", None)
    for out in traced:
        codes = out["codes"]
        valid = codes[codes >= 0]
        main = int(np.bincount(valid, minlength=len(CROSSINGS)).argmax()) if valid.size else 0
        sel = out["thetas"][(codes == main) & np.isfinite(out["thetas"])]
        b = Boundary(
            points=origin + scale * out["z"], crossing=CROSSINGS[main],
            theta=float(np.median(sel)) if sel.size else math.nan,
            closed=out["closed"], ends=out["ends"], corrected=out["axes"],
            crossings=codes, thetas=out["thetas"],
            info={"evaluations": out["evaluations"], "unconverged": out["unconverged"]},
        )
        if label_fn is not None:
            try:
                b = b.with_label(label_fn(b))
            except Exception as exc:  # a labelling problem must not lose the curves
                warnings.warn(f"could not label a boundary: {exc}", RuntimeWarning, stacklevel=2)
        boundaries.append(b)
    timings = {"scan": t_scan, "trace": t_trace, "wall": time.perf_counter() - t_start, "workers": workers}
    settings = {"scan": (nx, ny), "method": method, "tol": tol, "xtol": xtol, "step": h0, **options}
    return BoundaryList(boundaries, chart, (x0, x1), (y0, y1), evaluations, timings, settings)


def _make_boundary(points, axes, codes, thetas, closed, ends, info, label_fn):
    codes = np.asarray(codes, np.int8)
    thetas = np.asarray(thetas, float)
    valid = codes[codes >= 0]
    main = int(np.bincount(valid, minlength=len(CROSSINGS)).argmax()) if valid.size else 0
    sel = thetas[(codes == main) & np.isfinite(thetas)]
    b = Boundary(points=np.asarray(points, float), crossing=CROSSINGS[main],
                 theta=float(np.median(sel)) if sel.size else math.nan, closed=closed, ends=ends,
                 corrected=np.asarray(axes, np.int8), crossings=codes, thetas=thetas, info=info)
    if label_fn is not None:
        try:
            b = b.with_label(label_fn(b))
        except Exception as exc:  # a labelling problem must not lose the curves
            warnings.warn(f"could not label a boundary: {exc}", RuntimeWarning, stacklevel=3)
    return b


def _safe_label(label_fn, boundary):
    """Worker: ``(label, "")``, or ``("", reason)`` if labelling failed."""
    try:
        return label_fn(boundary), ""
    except Exception as exc:  # a labelling problem must not lose the curves
        return "", f"{type(exc).__name__}: {exc}"


def _rows_result(factory, x_range, y_range, names, method, tol, options, xtol, executor, rows,
                 columns, hints, progress, t_start, workers, labeler):
    n_scan, n_sub = (int(n) for n in rows)
    if n_scan < 2 or n_sub < 0 or int(columns) < 2:
        raise ValueError(f"rows must be (>= 2, >= 0) and columns >= 2, got {rows!r}, {columns!r}")
    chains, chart, evaluations, (unconverged, uncertified), phases, n_rows, n_cols, cpu = _trace_rows(
        factory, x_range, y_range, names, method, tol, options, xtol, executor, (n_scan, n_sub),
        int(columns), hints, progress, t_start)
    label_fn = labeler or getattr(factory, "label", None)
    boundaries = []
    for seq, closed in chains:
        pts = [q[0] for q in seq]
        ends = ("closed", "closed") if closed else ("edge", "edge")
        boundaries.append(_make_boundary(pts, [q[1] for q in seq], [q[2] for q in seq],
                                         [q[3] for q in seq], closed, ends,
                                         {"evaluations": 0, "unconverged": 0}, None))
    if label_fn is not None and boundaries:
        # each label analyses the system once: on the executor, in parallel,
        # unless the labeler cannot travel to a worker (a lambda, say)
        import pickle

        try:
            pickle.dumps(label_fn)
            labels = _gather(executor, [(_safe_label, label_fn, b) for b in boundaries])
        except (pickle.PicklingError, AttributeError, TypeError):
            labels = [_safe_label(label_fn, b) for b in boundaries]
        for i, (label, error) in enumerate(labels):
            if error:
                warnings.warn(f"could not label a boundary: {error}", RuntimeWarning, stacklevel=3)
            else:
                boundaries[i] = boundaries[i].with_label(label)
    wall = time.perf_counter() - t_start
    t_scan = phases["scan"]
    # seconds since the start at which each phase ended (scan rows with their
    # tip search, rows between, column solves; labels and assembly after)
    timings = {"scan": t_scan, "trace": wall - t_scan, "wall": wall, "workers": workers,
               "evaluation_cpu": cpu, "phases": phases}
    settings = {"algorithm": "rows", "rows": (n_scan, n_sub), "row_count": n_rows, "columns": int(columns),
                "column_solves": n_cols, "method": method, "tol": tol, "xtol": xtol,
                "unconverged": unconverged, "uncertified": uncertified, **options}
    return BoundaryList(boundaries, chart, x_range, y_range, evaluations, timings, settings)
