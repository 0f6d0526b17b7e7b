"""The row tracer: stability boundaries as roots along rows of a chart.

For charts whose transition curves are mostly graphs over the vertical axis
(the driveline's tongues over misalignment or torque), the boundaries are
found as roots of the growth indicator along x on rows of y:

1. *scan rows*, sampled fully (regular columns plus predicted resonance
   speeds), every sign change solved; zones that a neighbouring scan row
   holds and this one lacks are looked for as slivers (tips);
2. *rows between*, sampled only around the roots predicted from the row
   before and the scan row on the other side (a Newton step brackets each);
3. roots of neighbouring rows matched in order (by position and crossing
   angle), unmatched ones closing zones; column solves along y close tips
   and refine flat stretches; the matched roots are assembled into
   polylines.

Every root is solved by a secant on a max-of-lines model of the indicator
built from all the exponents (:func:`_branch_root`), and certified: its two
bracketing evaluations must have signs their own error estimates settle.
:func:`hill.trace.trace_boundaries` (``algorithm="rows"``) is the entry
point; docs/charts.md describes the method and its measurements.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from .result import STABILITY_TOL
from .sweep import CROSSINGS, FAILED, WarmStarts, evaluate_point

__all__ = ["DEFAULT_ROW_XTOL", "ROW_SCAN_ROWS", "ROW_SUBROWS", "ROW_COLUMNS"]

#: Iterations of a one-dimensional root search at most.
MAX_ROOT_ITERATIONS = 200

#: Default root tolerance of the row tracer (fraction of the axis range):
#: 4e-7 in f0 on the driveline chart, inside the claimed 1e-6.
DEFAULT_ROW_XTOL = 1e-7

#: Default rows of the row tracer: scan rows (full sample) and rows between
#: two scan rows (sampled only near the predicted roots).  On the Fig. 4(d)
#: chart (benchmarks/bench_chart.py) 6 and 2 put the traced verdict off
#: the 400 x 100 grid's in 0.31% of cells, 6 and 3 in 0.29% for a fifth
#: more evaluations.
ROW_SCAN_ROWS = 6
ROW_SUBROWS = 2

#: Regular sample columns on each scan row.
ROW_COLUMNS = 60

#: Each scan row is sampled in this many pieces, run as separate tasks: the
#: rows differ in cost by up to 3x (the number of roots), so whole rows
#: would leave workers idle.
ROW_PIECES = 3

#: Half-width (fraction of the x range) of the sample pair around a
#: predicted root on an intermediate row, at least; around a root that has
#: no counterpart on the scan row below (a zone closing).
ROW_BRACKET = 3e-4
ROW_TIP_BRACKET = 2e-3

#: The Newton step from a predicted root is lengthened by this factor so
#: that its end lands just past the root and brackets it (the slope carried
#: over from the neighbouring rows is a few per cent off).
SEED_OVERSHOOT = 1.5

#: The first step of the seeded search is at least this fraction of the
#: root's predicted displacement from the neighbouring row (the linear
#: prediction is off by a fraction of it), and a quarter of ``ROW_BRACKET``.
SEED_SPREAD = 0.05

#: The seeded bracket search gives up (and the root is sampled the old way)
#: beyond this many times ``ROW_BRACKET``, or the root's move between the
#: scan rows if larger, from the prediction.
SEED_WINDOW = 8.0

#: Samples across a neighbouring row's zone when looking for its tip on this
#: row (see :func:`_tip_samples`).
TIP_SAMPLES = 9

#: Half-span of those samples, in widths of the neighbouring row's zone.
TIP_SPAN = 0.75

#: Rounds of the tip search on the scan rows: a zone found on a scan row is
#: looked for again on the next one in the following round.
TIP_ROUNDS = 3

#: Cost (unit square) of leaving a pair of roots unmatched between two rows.
ROW_PAIR_COST = 0.08

#: Cost of a match per radian of difference in crossing angle (same units
#: as ROW_PAIR_COST): a difference of 1.6 rad costs as much as leaving a
#: pair unmatched.
ROW_THETA_COST = 0.05

#: Largest chord (unit square, along x) between two matched roots of
#: neighbouring rows before the segment is refined by column solves.
ROW_CHORD = 0.02


#: Certification of a root: rounds of refinement of the two evaluations
#: that bracket it, each refined to this fraction of its indicator value
#: (so that its error estimate settles its sign), but not below the floor,
#: where rounding dominates any truncation.
CERTIFY_ROUNDS = 4
CERTIFY_FRACTION = 0.1
CERTIFY_FLOOR = 1e-12

#: Counters every row-tracer task returns (summed over tasks).
COUNTERS = ("evaluations", "unconverged", "uncertified", "cpu")


def _counters(probe) -> dict:
    return {k: getattr(probe, k) for k in COUNTERS}


class _RowProbe:
    """Indicator along lines of a factory, with a memo; lives in a worker.

    With Hill's method each evaluation is warm-started (``guess``) from the
    result of the nearest point evaluated before, in units of the axis
    ranges ``scale``: its truncation, exponents and eigenvectors start the
    structured solver, and a truncation that already meets the tolerance by
    its own estimate is then accepted after one solve.
    """

    def __init__(self, factory, method, tol, options, scale=(1.0, 1.0)):
        from .sweep import limit_blas_threads

        limit_blas_threads(1)
        self.factory, self.method, self.tol, self.options = factory, method, tol, options
        self.memo = {}
        self.evaluations = 0
        self.unconverged = 0
        self.uncertified = 0
        self.cpu = 0.0
        self.scale = (float(scale[0]) or 1.0, float(scale[1]) or 1.0)
        self._starts = WarmStarts(method, options, self.scale)  # good evaluations at self.tol
        self._own = {}  # point -> its own last good result (refine starts there)

    def __call__(self, x, y):
        key = (float(x), float(y))
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        return self._evaluate(key, self.tol, self._starts.options(self.options, key))

    def refine(self, x, y, tol):
        """Evaluate ``(x, y)`` again at the tighter ``tol`` (warm-started at
        its own truncation); the memo keeps the refined value."""
        key = (float(x), float(y))
        own = self._own.get(key) if self._starts.enabled else None
        return self._evaluate(key, tol, self.options if own is None else {**self.options, "guess": own})

    def _evaluate(self, key, tol, options):
        c0 = time.process_time()
        record, reason, result = evaluate_point(self.factory, key[0], key[1], self.method, tol, options)
        self.cpu += time.process_time() - c0
        self.evaluations += 1
        if result is None:
            value = (math.nan, FAILED, math.nan, record, None)
        else:
            growth, _, code, theta, _, harmonics, _, failed = record
            if failed:
                self.unconverged += 1
                code = CROSSINGS.index(result.crossing)
            elif harmonics > 0:
                self._own[key] = result
                if tol == self.tol:
                    self._starts.add(key, result)
            value = (growth - STABILITY_TOL * result.omega, code, abs(theta), record,
                     (np.asarray(result.exponents), float(result.omega)))
        self.memo[key] = value
        return value


class _NoModel(Exception):
    """The branch model cannot be built (no exponents at a point)."""


def _match_exponents(la, lb, omega):
    """Permutation ``p`` with ``lb[p[j]]`` the exponent of ``lb`` that continues ``la[j]``."""
    from scipy.optimize import linear_sum_assignment

    dim = np.abs(lb.imag[None, :] - la.imag[:, None]) % omega
    dim = np.minimum(dim, omega - dim)
    cost = np.abs(lb.real[None, :] - la.real[:, None]) + dim
    _, cols = linear_sum_assignment(cost)
    return cols


def _model_root(P, Q, lo, hi):
    """Root in [lo, hi] of the max-of-lines model of the indicator through the points P and Q.

    ``P`` and ``Q`` are ``(s, g, exponents, omega)``.  Each exponent of P is
    joined to its continuation at Q (:func:`_match_exponents`) by a line in
    its real part; the indicator's model is the largest line minus the
    stability offset.  That is exact to first order through a kink, where
    the largest real part passes from one exponent to another.  Returns the
    model root nearest to the point with the smaller ``|g|``, or None.
    """
    (sp, gp, lp, om), (sq, gq, lq, _) = P, Q
    if sp == sq or lp.shape != lq.shape or not (np.isfinite(lp).all() and np.isfinite(lq).all()):
        return None
    rq = lq[_match_exponents(lp, lq, om)].real
    rp = lp.real
    off = rp.max() - gp  # the stability offset: growth rate minus indicator
    slope = (rq - rp) / (sq - sp)
    with np.errstate(divide="ignore", invalid="ignore"):
        cand = sp + (off - rp) / slope
    cand = cand[np.isfinite(cand) & (cand >= lo) & (cand <= hi)]
    if cand.size == 0:
        return None
    model = (rp[None, :] + slope[None, :] * (cand[:, None] - sp)).max(axis=1) - off
    scale = max(abs(gp), abs(gq), 1e-300)
    ok = cand[np.abs(model) <= 1e-9 * scale]
    if ok.size == 0:
        return None
    ref = sp if abs(gp) <= abs(gq) else sq
    return float(ok[np.argmin(np.abs(ok - ref))])


def _branch_root(probe, pt, a, b, xtol):
    """Root of the indicator in the bracket [a, b] on a line (``pt(s)`` is the point at ``s``).

    Secant-like on the max-of-lines model (:func:`_model_root`) through the
    two evaluated points nearest the last estimate; a step that would not
    move ``xtol`` from the nearest end of the bracket goes ``1.8 xtol`` past
    it instead, so the bracket closes; a bracket that fails to halve in
    three steps, or no model root, gives a bisection step.  Returns the
    midpoint of the final bracket, shorter than ``2 xtol``.  Raises
    :class:`_NoModel` if a point has no exponents (then ``brentq`` is used).
    """
    def point(s):
        val = probe(*pt(s))
        if not math.isfinite(val[0]):
            raise FloatingPointError("indicator not finite")
        if val[4] is None:
            raise _NoModel
        return (s, val[0], val[4][0], val[4][1])

    pa, pb = point(a), point(b)
    lo, hi = (pa, pb) if pa[1] <= 0 else (pb, pa)  # lo: stable end, hi: unstable end
    pts = [pa, pb]
    estimate = 0.5 * (a + b)
    history = [math.inf] * 3
    for _ in range(MAX_ROOT_ITERATIONS):
        width = abs(hi[0] - lo[0])
        if width <= 2 * xtol:
            break
        left, right = min(lo[0], hi[0]), max(lo[0], hi[0])
        P, Q = sorted(pts, key=lambda q: abs(q[0] - estimate))[:2]
        r = _model_root(P, Q, left, right)
        if r is None or width > 0.5 * history[-3]:
            r = 0.5 * (left + right)
        near = lo if abs(r - lo[0]) <= abs(r - hi[0]) else hi
        if abs(r - near[0]) < xtol:
            r = near[0] + math.copysign(1.8 * xtol, (hi[0] if near is lo else lo[0]) - near[0])
        r = min(max(r, left + 0.1 * xtol), right - 0.1 * xtol)
        c = point(r)
        pts.append(c)
        estimate = r
        if c[1] > 0:
            hi = c
        else:
            lo = c
        history.append(abs(hi[0] - lo[0]))
    return 0.5 * (lo[0] + hi[0])


def _line_root(probe, fixed, axis, a, b, xtol):
    """Root of the indicator between ``a`` and ``b`` along ``axis`` (the other coordinate ``fixed``).

    Solved by :func:`_branch_root`, or by ``brentq`` when the method gives
    no exponents.  Returns ``(root, crossing code, theta, slope)``; ``slope`` is the
    indicator's slope across the root, from the nearest evaluations on either
    side of it on this line.
    """
    from scipy.optimize import brentq

    def pt(s):
        return (s, fixed) if axis == 0 else (fixed, s)

    def fun(s):
        v = probe(*pt(s))[0]
        if not math.isfinite(v):
            raise FloatingPointError("indicator not finite")
        return v

    def solve(a_, b_):
        try:
            return _branch_root(probe, pt, a_, b_, xtol)
        except _NoModel:
            return brentq(fun, a_, b_, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=MAX_ROOT_ITERATIONS)

    root = solve(a, b)
    # certify: the two evaluations that bracket the root must have signs that
    # their own error estimates settle; refine those that do not, and solve
    # again if a refined sign moves the bracket
    certified = False
    for _ in range(CERTIFY_ROUNDS):
        line = sorted((k[axis], k) for k, v in probe.memo.items()
                      if k[1 - axis] == fixed and math.isfinite(v[0]))
        lo = [k for s_, k in line if s_ <= root]
        hi = [k for s_, k in line if s_ > root]
        if not (lo and hi):
            break
        ends = (lo[-1], hi[0])
        vals = [probe.memo[k] for k in ends]
        if (vals[0][0] > 0) == (vals[1][0] > 0):
            # a refinement moved the root out of this bracket: the nearest sign change
            pairs = [(line[i][1], line[i + 1][1]) for i in range(len(line) - 1)
                     if (probe.memo[line[i][1]][0] > 0) != (probe.memo[line[i + 1][1]][0] > 0)]
            if not pairs:
                break
            ka, kb = min(pairs, key=lambda p_: abs(0.5 * (p_[0][axis] + p_[1][axis]) - root))
            root = solve(ka[axis], kb[axis])
            continue
        unsure = [k for k, v in zip(ends, vals) if not abs(v[0]) > v[3][4]]
        if not unsure:
            certified = True
            break
        for k, v in zip(ends, vals):
            if k in unsure:
                probe.refine(*k, max(CERTIFY_FRACTION * abs(v[0]), CERTIFY_FLOOR))
    if not certified:
        probe.uncertified += 1
    # crossing type from the nearest unstable-side evaluation on this line;
    # slope from the nearest evaluations on either side
    best, best_d = (FAILED, math.nan), math.inf
    left, right = (-math.inf, math.nan), (math.inf, math.nan)
    for key, val in probe.memo.items():
        if key[1 - axis] != fixed or not math.isfinite(val[0]):
            continue
        s_ = key[axis]
        if val[0] > 0 and val[1] != FAILED and abs(s_ - root) < best_d:
            best, best_d = (val[1], val[2]), abs(s_ - root)
        if left[0] < s_ < root:
            left = (s_, val[0])
        if root < s_ < right[0]:
            right = (s_, val[0])
    slope = (right[1] - left[1]) / (right[0] - left[0]) if math.isfinite(right[0] - left[0]) and right[0] > left[0] else math.nan
    return root, best[0], best[1], slope


def _row_task(factory, y, xs, method, tol, options, xtol, scale, records=False):
    """Worker: sample row ``y`` at ``xs``; solve every sign change between neighbouring samples."""
    probe = _RowProbe(factory, method, tol, options, scale)
    out = _sample_row(probe, y, xs, xtol, records)
    out.update(_counters(probe))
    return out


def _join_pieces(parts):
    """One scan row from its pieces (in x order; each shares its last sample with the next)."""
    roots = sorted({r[0]: r for p in parts for r in p["roots"]}.values())
    xs, records = [], []
    for p in parts:
        for x, rec in zip(p["xs"], p["records"]):
            if not xs or x > xs[-1]:
                xs.append(x)
                records.append(rec)
    return {"y": parts[0]["y"], "roots": roots, "left_stable": parts[0]["left_stable"],
            "records": records, "xs": np.asarray(xs),
            **{k: sum(p[k] for p in parts) for k in COUNTERS}}


def _seed_bracket(probe, fixed, p, direction, slope, window, lo, hi, xtol, spread=0.0, axis=0):
    """Two points on the line ``fixed`` (a row, or a column for ``axis=1``) that
    bracket the root predicted at ``p``, or None.

    The indicator at ``p`` tells on which side the root lies (``direction``
    is +1 when the unstable side is at larger coordinates); a Newton step with the
    ``slope`` carried over from the neighbouring rows, lengthened by
    :data:`SEED_OVERSHOOT`, should land just past it.  If it does not, the
    step doubles until the root is bracketed or ``window`` is exhausted.
    """
    def g(v):
        return probe(v, fixed)[0] if axis == 0 else probe(fixed, v)[0]

    gp = g(p)
    if not math.isfinite(gp):
        return None
    side = -1.0 if (gp > 0) == (direction > 0) else 1.0
    if math.isfinite(slope) and slope * direction > 0:
        step = SEED_OVERSHOOT * abs(gp / slope)
    else:
        step = 0.25 * window
    step = min(max(step, spread, 2.0 * xtol), window)
    a, ga = p, gp
    while True:
        q = min(hi, max(lo, a + side * step))
        if q == a:
            return None
        gq = g(q)
        if not math.isfinite(gq):
            return None
        if (gq > 0) != (ga > 0):
            return a, q
        if abs(q - p) >= window:
            return None
        a, ga, step = q, gq, 2.0 * step


def _subrow_samples(probe, near, far, y, x0, sx, bracket, xtol):
    """Sample points (real x) on row ``y``, predicted from the rows ``near`` (the
    neighbouring row already solved) and ``far`` (the scan row on the other side).

    A root matched between the two rows is predicted on this row by linear
    interpolation and bracketed by :func:`_seed_bracket`; a root with no
    counterpart (near a tip, where a zone closes) or whose seeded search
    fails gets a pair of samples :data:`ROW_TIP_BRACKET` (or ``bracket``)
    either side, with a sample between it and its neighbours.
    """
    ra = [((r[0] - x0) / sx, r[1], r[4]) for r in near["roots"]]
    rb = [((r[0] - x0) / sx, r[1], r[4]) for r in far["roots"]]
    t = (near["y"] - y) / (near["y"] - far["y"])
    matches, ua, ub = _match_rows([r[:2] + (th,) for r, th in zip(ra, _thetas(near))],
                                  [r[:2] + (th,) for r, th in zip(rb, _thetas(far))], ROW_PAIR_COST)
    samples = [0.0, 1.0]
    loose = []  # (u, half-width) of predictions sampled pairwise
    seeded = []
    for i, k in matches:
        u = (1 - t) * ra[i][0] + t * rb[k][0]
        move = abs(rb[k][0] - ra[i][0]) * min(1.0, t)  # predicted displacement from the near row
        slope = ra[i][2] if math.isfinite(ra[i][2]) and ra[i][2] * ra[i][1] > 0 else math.nan
        br = _seed_bracket(probe, y, x0 + sx * u, ra[i][1], slope, sx * max(SEED_WINDOW * bracket, 2 * move),
                           x0, x0 + sx, xtol, sx * max(SEED_SPREAD * move, 0.25 * bracket))
        if br is None:
            loose.append((u, max(bracket, 0.5 * move)))
        else:
            seeded.append(u)
            samples += [(v - x0) / sx for v in br]
    for roots_, groups in ((ra, ua), (rb, ub)):
        for g in groups:
            if len(g) == 2:  # a zone (or gap) closing: sample across it densely
                samples += list(_tip_samples(roots_[g[0]][0], roots_[g[1]][0]))
            else:
                loose += [(roots_[i][0], ROW_TIP_BRACKET) for i in g]
    if loose:
        preds = sorted([(u, True) for u, _ in loose] + [(u, False) for u in seeded])
        for u, w in loose:
            samples += [u - w, u + w]
        # a sample between a pairwise sampled prediction and its neighbours
        samples += [0.5 * (a[0] + b[0]) for a, b in zip(preds[:-1], preds[1:]) if a[1] or b[1]]
    samples = sorted({min(1.0, max(0.0, u)) for u in samples})
    return x0 + sx * np.array(samples)


def _tip_samples(ua: float, ub: float) -> np.ndarray:
    """Unit-x samples across a zone ``[ua, ub]`` of a neighbouring row that
    this row may hold only as a sliver: :data:`TIP_SAMPLES` evenly over the
    zone's centre +- ``TIP_SPAN`` times its width (at least +-``ROW_TIP_BRACKET``):
    towards its tip a tongue narrows about its centre line, and leans a little."""
    centre, width = 0.5 * (ua + ub), abs(ub - ua)
    half = max(ROW_TIP_BRACKET, TIP_SPAN * width)
    return np.linspace(centre - half, centre + half, TIP_SAMPLES)


def _tip_windows(row, neighbour, x0, sx):
    """The zones (unit-x pairs) of ``neighbour`` with no counterpart on ``row``."""
    ra = [((r[0] - x0) / sx, r[1], r[3]) for r in row["roots"]]
    rb = [((r[0] - x0) / sx, r[1], r[3]) for r in neighbour["roots"]]
    _, _, ub = _match_rows(ra, rb, ROW_PAIR_COST)
    return [(rb[g[0]][0], rb[g[1]][0]) for g in ub if len(g) == 2]


def _tip_task(factory, row, windows, method, tol, options, xtol, x0, sx, scale):
    """Worker: look on scan row ``row`` for the zones ``windows`` (unit-x pairs) of its neighbours.

    Each is sampled across by :func:`_tip_samples`, and every sign change
    between those samples is solved.  Returns the new roots (possibly none).
    """
    probe = _RowProbe(factory, method, tol, options, scale)
    new = []
    for ua, ub in windows:
        us = _tip_samples(ua, ub)
        found = _sample_row(probe, row["y"], x0 + sx * np.clip(us, 0.0, 1.0), xtol)["roots"]
        new += [r for r in found if all(abs(r[0] - q[0]) > 2 * xtol for q in row["roots"] + new)]
    return {"roots": new, **_counters(probe)}


def _add_roots(row, new) -> bool:
    """Merge ``new`` roots into ``row`` if the directions still alternate; True if merged."""
    roots = sorted(row["roots"] + list(new))
    dirs = [r[1] for r in roots]
    first_ok = row["left_stable"] is None or not roots or (dirs[0] > 0) == bool(row["left_stable"])
    if not new or not first_ok or any(a == b for a, b in zip(dirs[:-1], dirs[1:])):
        return False
    row["roots"] = roots
    return True


def _subrow_task(factory, start, far, ys, method, tol, options, xtol, x0, sx, bracket, scale):
    """Worker: the rows ``ys`` between the scan rows ``start`` and ``far``, in order
    away from ``start``, each predicted from the row before it and ``far``."""
    probe = _RowProbe(factory, method, tol, options, scale)
    out, near = [], start
    for y in ys:
        row = _sample_row(probe, y, _subrow_samples(probe, near, far, y, x0, sx, bracket, xtol), xtol)
        out.append(row)
        near = row
    for row in out:
        row.update({k: 0 for k in COUNTERS})
    out[0].update(_counters(probe))
    return out


def _sample_row(probe, y, xs, xtol, records=False):
    xs = np.unique(np.asarray(xs, float))
    vals = [probe(x, y)[0] for x in xs]
    good = [(x, v) for x, v in zip(xs, vals) if math.isfinite(v)]
    roots = []
    for (xa, ga), (xb, gb) in zip(good[:-1], good[1:]):
        if (ga > 0) != (gb > 0):
            try:
                r, code, theta, slope = _line_root(probe, y, 0, xa, xb, xtol)
            except (FloatingPointError, ValueError, RuntimeError):
                continue
            roots.append((r, 1 if gb > 0 else -1, code, theta, slope))
    left = bool(good[0][1] <= 0) if good else None
    out = {"y": float(y), "roots": roots, "left_stable": left}
    if records:
        out["records"] = [probe.memo[(float(x), float(y))][3] for x in xs]
        out["xs"] = xs
    return out


def _column_task(factory, columns, method, tol, options, xtol, scale):
    """Worker: for each ``(x, ya, yb, y_pred, slope)`` the root along y in [ya, yb], or None.

    The root is first bracketed near a prediction by :func:`_seed_bracket`:
    ``y_pred`` with the indicator's (signed) y-slope ``slope`` when given
    (a chord between two matched row roots), else the root of the previous
    job of the same row interval within ``2 ROW_CHORD`` in x (linearly
    extrapolated from the two before it), with its slope.  Without a
    prediction, or if the seeded search fails, the bracket is the whole
    interval between the rows.
    """
    probe = _RowProbe(factory, method, tol, options, scale)
    out = []
    done = []  # (x, root, y-slope) of this interval's solved columns, in order
    for x, ya, yb, y_pred, slope in columns:
        lo, hi = min(ya, yb), max(ya, yb)
        done = [d for d in done if d[3] == (lo, hi) and abs(d[0] - x) <= 2 * ROW_CHORD * scale[0]]
        if not (math.isfinite(y_pred) and math.isfinite(slope)) and done:
            y_pred, slope = done[-1][1], done[-1][2]
            if len(done) >= 2 and done[-1][0] != done[-2][0]:
                y_pred += (x - done[-1][0]) * (done[-1][1] - done[-2][1]) / (done[-1][0] - done[-2][0])
            y_pred = min(hi, max(lo, y_pred))
        br = None
        if math.isfinite(y_pred) and math.isfinite(slope) and slope != 0:
            br = _seed_bracket(probe, x, y_pred, 1 if slope > 0 else -1, slope, hi - lo, lo, hi, xtol,
                               SEED_SPREAD * (hi - lo), axis=1)
        a, b = sorted(br) if br is not None else (lo, hi)
        ga, gb = probe(x, a)[0], probe(x, b)[0]
        if not (math.isfinite(ga) and math.isfinite(gb)) or (ga > 0) == (gb > 0):
            out.append(None)
            continue
        try:
            root, code, theta, gy = _line_root(probe, x, 1, a, b, xtol)
        except (FloatingPointError, ValueError, RuntimeError):
            out.append(None)
            continue
        out.append((root, code, theta))
        done.append((x, root, gy, (lo, hi)))
    return {"points": out, **_counters(probe)}


def _thetas(row):
    return [r[3] for r in row["roots"]]


def _match_rows(ra, rb, cost_pair):
    """Order-preserving matching of two rows' roots ``[(u, direction[, theta]), ...]`` (unit x).

    A match costs the x distance plus ``ROW_THETA_COST`` times the
    difference of the crossing angles ``|theta|`` when both are known: the
    multiplier leaves the unit circle at about the same angle all along one
    boundary, and at another angle on the boundary of another zone, which
    may lie closer in x.

    Unmatched roots come in adjacent pairs of one row (a zone that closes
    between the rows), or singly at the row's ends (a zone that leaves
    through a side edge).  Returns ``(matches, unmatched_a, unmatched_b)``:
    ``matches`` a list of index pairs, the others lists of index groups.
    """
    na, nb = len(ra), len(rb)
    INF = math.inf
    dp = np.full((na + 1, nb + 1), INF)
    back = {}
    dp[0, 0] = 0.0

    def edge_ok(row, n, i, j):
        # a single root may vanish only at either end of its row
        return i == 0 or i == n - 1

    for i in range(na + 1):
        for k in range(nb + 1):
            c = dp[i, k]
            if c == INF:
                continue
            if i < na and k < nb and ra[i][1] == rb[k][1]:
                v = c + abs(ra[i][0] - rb[k][0])
                if len(ra[i]) > 2 and len(rb[k]) > 2 and math.isfinite(ra[i][2]) and math.isfinite(rb[k][2]):
                    v += ROW_THETA_COST * abs(abs(ra[i][2]) - abs(rb[k][2]))
                if v < dp[i + 1, k + 1]:
                    dp[i + 1, k + 1], back[(i + 1, k + 1)] = v, ("m", i, k)
            if i + 1 < na and ra[i][1] != ra[i + 1][1]:
                v = c + cost_pair + (ra[i + 1][0] - ra[i][0])
                if v < dp[i + 2, k]:
                    dp[i + 2, k], back[(i + 2, k)] = v, ("pa", i, k)
            if k + 1 < nb and rb[k][1] != rb[k + 1][1]:
                v = c + cost_pair + (rb[k + 1][0] - rb[k][0])
                if v < dp[i, k + 2]:
                    dp[i, k + 2], back[(i, k + 2)] = v, ("pb", i, k)
            if i < na and (i == 0 or i == na - 1):
                v = c + cost_pair + 0.5 * min(ra[i][0], 1 - ra[i][0])
                if v < dp[i + 1, k]:
                    dp[i + 1, k], back[(i + 1, k)] = v, ("sa", i, k)
            if k < nb and (k == 0 or k == nb - 1):
                v = c + cost_pair + 0.5 * min(rb[k][0], 1 - rb[k][0])
                if v < dp[i, k + 1]:
                    dp[i, k + 1], back[(i, k + 1)] = v, ("sb", i, k)
    matches, ua, ub = [], [], []
    state = (na, nb)
    if dp[na, nb] == INF:
        return [], [[i] for i in range(na)], [[k] for k in range(nb)]
    while state != (0, 0):
        kind, i, k = back[state]
        if kind == "m":
            matches.append((i, k))
        elif kind == "pa":
            ua.append([i, i + 1])
        elif kind == "pb":
            ub.append([k, k + 1])
        elif kind == "sa":
            ua.append([i])
        else:
            ub.append([k])
        state = (i, k)
    return matches[::-1], ua[::-1], ub[::-1]


def _hint_columns(factory, x_range, y_range) -> list:
    """x values of the factory's predicted zone points (``factory.hints``, e.g. the
    Eq. 28 speeds of a driveline factory with ``f0`` on x); else none."""
    hints = getattr(factory, "hints", None)
    if hints is None:
        return []
    try:
        points = hints(tuple(x_range), tuple(y_range))
    except Exception:  # hints are an optimisation; never fail on them
        return []
    return sorted({float(x) for x, _ in points if x_range[0] < x < x_range[1]})


def _gather(executor, tasks, costs=None):
    """Run ``tasks`` (``(fn, *args)``) on ``executor``; results in task order.

    With ``costs`` (estimates, any scale) the costliest are submitted first,
    so that the last tasks to finish are short ones (fewer idle workers at
    the end of a phase).
    """
    order = range(len(tasks)) if costs is None else sorted(range(len(tasks)), key=lambda i: -costs[i])
    futures = {i: executor.submit(*tasks[i]) for i in order}
    return [futures[i].result() for i in range(len(tasks))]


def _trace_rows(factory, x_range, y_range, names, method, tol, options, xtol, executor,
                rows, columns, hints, progress, t_start):
    """The row tracer (see :func:`trace_boundaries`, ``algorithm="rows"``)."""
    (x0, x1), (y0, y1) = x_range, y_range
    sx, sy = x1 - x0, y1 - y0
    n_scan, n_sub = rows
    xtol_x, xtol_y = xtol if isinstance(xtol, tuple) else (xtol, xtol)
    xtol_abs = xtol_x * sx
    ys_scan = np.linspace(y0, y1, n_scan)
    xs_reg = np.linspace(x0, x1, columns)
    hint_xs = list(hints) if hints is not None else _hint_columns(factory, x_range, y_range)
    xs_scan = np.unique(np.concatenate([xs_reg, np.asarray(hint_xs, float)]))
    evaluations = 0
    unconverged = 0
    uncertified = 0
    # phase 1: scan rows
    # each scan row in ROW_PIECES pieces (tasks) for load balance; neighbouring
    # pieces share their end sample, so no sign change falls between them
    bounds = np.linspace(0, len(xs_scan) - 1, ROW_PIECES + 1).round().astype(int)
    pieces = [xs_scan[bounds[m]:bounds[m + 1] + 1] for m in range(ROW_PIECES) if bounds[m + 1] > bounds[m]]
    scan_parts = _gather(executor, [(_row_task, factory, y, xs_p, method, tol, options, xtol_abs, (sx, sy), True)
                                    for y in ys_scan for xs_p in pieces])
    scan_out = [_join_pieces(scan_parts[i * len(pieces):(i + 1) * len(pieces)]) for i in range(n_scan)]
    # tips: a zone on one scan row and not on the next may reach it as a
    # sliver narrower than the sample spacing; look across it there
    tip_evals = dict.fromkeys(COUNTERS, 0)
    changed, examined = set(range(n_scan)), set()
    for _ in range(TIP_ROUNDS):
        jobs = []
        for j in range(n_scan):
            windows = []
            for k in (j - 1, j + 1):
                if 0 <= k < n_scan and k in changed:
                    for w in _tip_windows(scan_out[j], scan_out[k], x0, sx):
                        key = (j, round(w[0], 6), round(w[1], 6))
                        if key not in examined:
                            examined.add(key)
                            windows.append(w)
            if windows:
                jobs.append((j, windows))
        outs = _gather(executor, [(_tip_task, factory, scan_out[j], w, method, tol, options, xtol_abs,
                                   x0, sx, (sx, sy)) for j, w in jobs], [len(w) for _, w in jobs])
        changed = set()
        for (j, _), o in zip(jobs, outs):
            for k in COUNTERS:
                tip_evals[k] += o[k]
            if _add_roots(scan_out[j], o["roots"]):
                changed.add(j)
        if not changed:
            break
    scan_out[0].update({k: scan_out[0][k] + v for k, v in tip_evals.items()})
    t_scan = time.perf_counter() - t_start
    if progress:
        sys.stderr.write(f"trace rows: {n_scan} scan rows, {sum(o['evaluations'] for o in scan_out)} "
                         f"evaluations, {t_scan:.1f} s\n")
    # scan chart from the regular columns
    from .chart import StabilityChart, fixed_parameters

    recs = np.empty((n_scan, columns), object)
    for iy, o in enumerate(scan_out):
        pos = {float(x): k for k, x in enumerate(o["xs"])}
        for ix, x in enumerate(xs_reg):
            recs[iy, ix] = o["records"][pos[float(x)]]
    cols = {name: np.array([[r[k] for r in row] for row in recs]) for k, name in enumerate(
        ("growth", "stable", "crossing", "theta", "error", "harmonics", "seconds", "failed"))}
    bad = np.argwhere(cols["failed"] & np.isnan(cols["growth"].astype(float)))
    chart = StabilityChart(
        x_name=names[0], x=xs_reg, y_name=names[1], y=ys_scan,
        growth=cols["growth"].astype(float), stable=cols["stable"].astype(bool),
        crossing=cols["crossing"].astype(np.int8), theta=cols["theta"].astype(float),
        error=cols["error"].astype(float), harmonics=cols["harmonics"].astype(np.int32),
        seconds=cols["seconds"].astype(float), failed=cols["failed"].astype(bool) & np.isnan(cols["growth"].astype(float)),
        failure_index=bad.reshape(-1, 2), failure_reason=["no result"] * len(bad),
        fixed=fixed_parameters(factory), method=method,
        settings={"tol": float(tol), "stability_tol": STABILITY_TOL, **options},
        timings={"wall": t_scan, "workers": getattr(executor, "_max_workers", 1)})

    def unit_roots(o):
        return [((r[0] - x0) / sx, r[1], r[3]) for r in o["roots"]]

    # phase 2: rows between scan rows, sampled only around the roots predicted
    # from the row before and the scan row on the other side; each interval's
    # upper rows are done downwards from its upper scan row, the lower ones
    # upwards from its lower scan row (two independent tasks per interval)
    tasks = []
    for j in range(n_scan - 1, 0, -1):
        ys = [y0 + sy * (j - s_ / (n_sub + 1)) / (n_scan - 1) for s_ in range(1, n_sub + 1)]
        half = (len(ys) + 1) // 2
        for start, far, chain in ((scan_out[j], scan_out[j - 1], ys[:half]),
                                  (scan_out[j - 1], scan_out[j], ys[half:][::-1])):
            if chain:
                tasks.append((_subrow_task, factory, start, far, chain, method, tol,
                              options, xtol_abs, x0, sx, ROW_BRACKET, (sx, sy)))
    # cost of a chain: its rows times the roots predicted on them
    costs = [len(t[4]) * (len(t[2]["roots"]) + len(t[3]["roots"]) + 2) for t in tasks]
    sub_out = [row for rows_ in _gather(executor, tasks, costs) for row in rows_]
    t_rows = time.perf_counter() - t_start
    all_rows = sorted(scan_out + sub_out, key=lambda o: o["y"])
    evaluations += sum(o["evaluations"] for o in all_rows)
    unconverged += sum(o["unconverged"] for o in all_rows)
    uncertified += sum(o["uncertified"] for o in all_rows)
    cpu = sum(o["cpu"] for o in all_rows)
    if progress:
        sys.stderr.write(f"trace rows: {len(all_rows)} rows, {evaluations} evaluations, "
                         f"{time.perf_counter() - t_start:.1f} s\n")

    # phase 3: connect neighbouring rows; column solves for caps and flat chords
    nodes = {}  # (j, i) -> (point, axis, code, theta)
    for j, o in enumerate(all_rows):
        for i, r in enumerate(o["roots"]):
            nodes[(j, i)] = ((r[0], o["y"]), 0, r[2], r[3])
    links = []  # (node_a, node_b or None, column indices, kind)
    col_jobs = []

    def columns_between(ua_, ub_, ya, yb, include_edge=None, chord=None):
        """Column jobs between ``ua_`` and ``ub_``; ``chord = (slope_a, slope_b)``
        when the two are matched roots of the rows ``ya`` and ``yb`` (x-slopes of
        the indicator), so that each column's root is predicted on the chord."""
        lo, hi = sorted((ua_, ub_))
        n = max(1, int(math.ceil((hi - lo) / ROW_CHORD)) - 1)
        us = [lo + (hi - lo) * (m + 1) / (n + 1) for m in range(n)]
        if include_edge is not None:
            us.append(include_edge)
        idx = []
        for u in us:
            y_pred = slope = math.nan
            if chord is not None and ub_ != ua_:
                w = (u - ua_) / (ub_ - ua_)
                y_pred = ya + w * (yb - ya)
                gx = (1 - w) * chord[0] + w * chord[1]
                # the indicator is constant along the boundary: g_y = -g_x dx/dy
                slope = -gx * sx * (ub_ - ua_) / (yb - ya)
            idx.append(len(col_jobs))
            col_jobs.append((x0 + sx * u, ya, yb, y_pred, slope))
        return idx

    for j in range(len(all_rows) - 1):
        A, B = all_rows[j], all_rows[j + 1]
        ra, rb = unit_roots(A), unit_roots(B)
        matches, ua, ub = _match_rows(ra, rb, ROW_PAIR_COST)
        dv = (B["y"] - A["y"]) / sy
        for i, k in matches:
            du = abs(rb[k][0] - ra[i][0])
            chord = (A["roots"][i][4], B["roots"][k][4])
            idx = (columns_between(ra[i][0], rb[k][0], A["y"], B["y"], chord=chord)
                   if du > max(ROW_CHORD, dv) else [])
            links.append(((j, i), (j + 1, k), idx))
        for rowj, row_r, groups, other in ((j, ra, ua, A), (j + 1, rb, ub, B)):
            for group in groups:
                if len(group) == 2:
                    i, i2 = group
                    idx = columns_between(row_r[i][0], row_r[i2][0], A["y"], B["y"])
                    links.append(((rowj, i), (rowj, i2), idx))
                else:
                    (i,) = group
                    if len(row_r) == 1:
                        other_row = B if rowj == j else A
                        this_row = A if rowj == j else B
                        left = this_row["left_stable"] != other_row["left_stable"]
                    else:
                        left = i == 0
                    edge = 0.0 if left else 1.0
                    idx = columns_between(row_r[i][0], edge, A["y"], B["y"], include_edge=edge)
                    links.append(((rowj, i), None, idx))
    n_workers = max(1, getattr(executor, "_max_workers", 1) or 1)
    # contiguous chunks: the jobs of one link are neighbours, and each
    # predicts the next (see _column_task)
    order = [list(c) for c in np.array_split(np.arange(len(col_jobs)), min(len(col_jobs), n_workers * 4))]
    chunks = [[col_jobs[m] for m in c] for c in order]
    col_out = _gather(executor, [(_column_task, factory, c, method, tol, options, xtol_y * sy, (sx, sy))
                                 for c in chunks if c])
    t_columns = time.perf_counter() - t_start
    col_points = [None] * len(col_jobs)
    for ids, o in zip([o for o in order if o], col_out):
        evaluations += o["evaluations"]
        unconverged += o["unconverged"]
        uncertified += o["uncertified"]
        cpu += o["cpu"]
        for m, p in zip(ids, o["points"]):
            if p is not None:
                col_points[m] = ((col_jobs[m][0], p[0]), 1, p[1], p[2])

    # assemble polylines: a graph of root nodes, each link carrying column points
    adj = {key: [] for key in nodes}
    for li, (a, b, idx) in enumerate(links):
        adj[a].append(li)
        if b is not None:
            adj[b].append(li)

    def link_points(li, start):
        a, b, idx = links[li]
        pts = [col_points[m] for m in idx if col_points[m] is not None]
        pa = nodes[a][0]
        pts.sort(key=lambda q: abs(q[0][0] - pa[0]))
        if start != a:
            pts = pts[::-1]
        return pts, (b if start == a else a)

    used, seen = set(), set()

    def walk(start, li):
        seq, node = [], start
        while True:
            used.add(li)
            pts, nxt = link_points(li, node)
            seq += pts
            if nxt is None:
                return seq, False
            if nxt == start:
                return seq + [nodes[start]], True
            seq.append(nodes[nxt])
            seen.add(nxt)
            node = nxt
            free = [m for m in adj[node] if m not in used]
            if not free:
                return seq, False
            li = free[0]

    chains = []
    for start in sorted(nodes, key=lambda n: (len(adj[n]) != 1, n)):
        if start in seen:
            continue
        seen.add(start)
        seq, closed = [nodes[start]], False
        free = [m for m in adj[start] if m not in used]
        if free:
            fwd, closed = walk(start, free[0])
            seq += fwd
            rest = [m for m in adj[start] if m not in used]
            if not closed and rest:
                bwd, _ = walk(start, rest[0])
                seq = bwd[::-1] + seq
        chains.append((seq, closed))
    phases = {"scan": t_scan, "rows": t_rows, "columns": t_columns}
    return chains, chart, evaluations, (unconverged, uncertified), phases, len(all_rows), len(col_jobs), cpu
