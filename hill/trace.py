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
:func:`_trace_rows` and docs/charts.md.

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

from .result import STABILITY_TOL, ConvergenceWarning
from .sweep import CROSSINGS, FAILED, SerialExecutor, check_method, default_workers, evaluate_point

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

#: Iterations of the one-dimensional root finder at most.
MAX_ROOT_ITERATIONS = 200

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


# ------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class Boundary:
    """One traced transition curve.

    Attributes
    ----------
    points : ndarray, shape (m, 2)
        ``(x, y)`` along the curve; each point is a root of the indicator in
        one parameter (see ``corrected``) to ``xtol``.
    crossing : str
        Most frequent type of the multiplier leaving the unit circle along
        the curve: ``"+1"``, ``"-1"`` or ``"complex"``.
    theta : float
        Median angle (radians, in [0, pi]) of that multiplier over the points
        of the dominant crossing type.
    label : str
        Zone label (from the factory's ``label`` method or the ``labeler``
        argument; empty if none).
    closed : bool
        Whether the curve closes on itself.
    ends : tuple of str
        How each end stopped: ``"edge"`` (on the domain boundary),
        ``"lost"`` (step underflow) or ``"closed"``.
    corrected : ndarray of int8, shape (m,)
        Which parameter (0 for x, 1 for y) was solved for at each point.
    crossings : ndarray of int8, shape (m,)
        Crossing code per point (index into :data:`hill.sweep.CROSSINGS`).
    thetas : ndarray, shape (m,)
        Multiplier angle per point, from the unstable side of the root.
    info : dict
        ``evaluations``, ``unconverged`` (points where the analysis missed
        its tolerance; their growth rate was still used), ``seed``.
    """

    points: np.ndarray
    crossing: str
    theta: float
    label: str = ""
    closed: bool = False
    ends: tuple = ()
    corrected: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    crossings: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    thetas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        for name in ("points", "corrected", "crossings", "thetas"):
            a = np.array(getattr(self, name), copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "ends", tuple(self.ends))
        object.__setattr__(self, "info", dict(self.info))

    @property
    def x(self) -> np.ndarray:
        """First coordinate of the points."""
        return self.points[:, 0]

    @property
    def y(self) -> np.ndarray:
        """Second coordinate of the points."""
        return self.points[:, 1]

    def with_label(self, label: str) -> "Boundary":
        """A copy with another label.

        Parameters
        ----------
        label : str
            The new zone label (e.g. ``"(f_phi+f1)/2, torsion-bending"``).

        Returns
        -------
        Boundary
        """
        import dataclasses

        return dataclasses.replace(self, label=str(label))

    def __repr__(self) -> str:
        return (f"Boundary({len(self.points)} points, crossing={self.crossing!r}, "
                f"theta={self.theta:.3f}, label={self.label!r}, closed={self.closed})")


class BoundaryList(list):
    """The list of :class:`Boundary` returned by :func:`trace_boundaries`, with its context.

    Parameters
    ----------
    boundaries : iterable of Boundary
        The traced curves.
    scan : hill.chart.StabilityChart
        The coarse scan that seeded the tracing (its axis names are taken as
        ``x_name`` and ``y_name``).
    x_range, y_range : (float, float)
        The traced domain.
    evaluations : int
        Floquet evaluations in total (scan plus tracing).
    timings : mapping
        ``scan``, ``trace`` and ``wall`` seconds, ``workers``.
    settings : mapping
        The tracing settings.

    Attributes
    ----------
    scan : hill.chart.StabilityChart
    x_name, y_name : str
    x_range, y_range : tuple of float
    evaluations : int
    timings : dict
    settings : dict
    """

    def __init__(self, boundaries, scan, x_range, y_range, evaluations, timings, settings):
        super().__init__(boundaries)
        self.scan = scan
        self.x_name, self.y_name = scan.x_name, scan.y_name
        self.x_range, self.y_range = tuple(x_range), tuple(y_range)
        self.evaluations = int(evaluations)
        self.timings = dict(timings)
        self.settings = dict(settings)

    def stable_mask(self, x, y) -> np.ndarray:
        """Verdict on a grid implied by the scan and the traced curves.

        See :func:`crossings_parity_mask`.

        Parameters
        ----------
        x : array_like, shape (nx,)
        y : array_like, shape (ny,)

        Returns
        -------
        ndarray of bool, shape (ny, nx)
        """
        return crossings_parity_mask(self, self.scan, x, y)


# ------------------------------------------------------------- evaluation
class _Indicator:
    """The corrector scalar ``g`` with a per-point memo and bookkeeping."""

    def __init__(self, factory, x0, y0, sx, sy, method, tol, options):
        self.factory, self.method, self.tol, self.options = factory, method, tol, options
        self.origin = np.array([x0, y0], float)
        self.scale = np.array([sx, sy], float)
        self.memo: dict[tuple[float, float], tuple[float, int, float, bool, float]] = {}
        self.evaluations = 0
        self.unconverged = 0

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
        record, reason, result = evaluate_point(self.factory, x, y, self.method, self.tol, self.options)
        self.evaluations += 1
        growth, _, code, theta, _, _, _, failed = record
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
def _segments_intersect(p1, p2, q1, q2) -> np.ndarray:
    """Vectorised proper intersection of segments p1-p2 (m,2) with q1-q2 (k,2): (m,k) bool."""
    def cross(o, a, b):
        return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])
    P1, P2 = p1[:, None, :], p2[:, None, :]
    Q1, Q2 = q1[None, :, :], q2[None, :, :]
    d1 = cross(Q1, Q2, P1)
    d2 = cross(Q1, Q2, P2)
    d3 = cross(P1, P2, Q1)
    d4 = cross(P1, P2, Q2)
    return ((d1 > 0) != (d2 > 0)) & ((d3 > 0) != (d4 > 0))


def _crossing_count(a, b, polylines) -> np.ndarray:
    """Number of crossings of each segment a[i]-b[i] with the polylines."""
    count = np.zeros(len(a), int)
    for line in polylines:
        if len(line) < 2:
            continue
        for start in range(0, len(a), 2000):
            sl = slice(start, start + 2000)
            count[sl] += _segments_intersect(a[sl], b[sl], line[:-1], line[1:]).sum(axis=1)
    return count


def _distance_to_polyline(points, line) -> np.ndarray:
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(axis=1), 1e-300)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(axis=2) / denom[None], 0, 1)
    proj = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - proj, axis=2).min(axis=1)


#: Curves ending on the domain edge are extended this far beyond it (unit
#: square), so that grid points on the edge itself are counted correctly.
EDGE_EXTENSION = 1e-6


def _extend_ends(line):
    if len(line) < 2:
        return line
    line = line.copy()
    for end, prev in ((0, 1), (-1, -2)):
        if np.any(np.abs(line[end] - 0.5) >= 0.5 - 1e-12):
            d = line[end] - line[prev]
            n = np.linalg.norm(d)
            if n > 0:
                line[end] = line[end] + EDGE_EXTENSION * d / n
    return line


def crossings_parity_mask(boundaries, scan, x, y) -> np.ndarray:
    """Stable mask on a grid from a coarse scan and traced curves.

    Each grid point takes the verdict of its nearest good scan point,
    flipped once for every traced curve the straight segment between them
    crosses.  Exact when the traced set is complete; a zone that no scan
    edge brackets (narrower than the scan spacing everywhere) is missed.

    Parameters
    ----------
    boundaries : sequence of Boundary
    scan : hill.chart.StabilityChart
    x : array_like, shape (nx,)
    y : array_like, shape (ny,)

    Returns
    -------
    ndarray of bool, shape (ny, nx)
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    x0, x1 = scan.x[0], scan.x[-1]
    y0, y1 = scan.y[0], scan.y[-1]
    sx, sy = (x1 - x0) or 1.0, (y1 - y0) or 1.0
    X, Y = np.meshgrid((x - x0) / sx, (y - y0) / sy)
    targets = np.column_stack([X.ravel(), Y.ravel()])
    SX, SY = np.meshgrid((scan.x - x0) / sx, (scan.y - y0) / sy)
    good = ~np.isnan(scan.growth.ravel())
    anchors = np.column_stack([SX.ravel(), SY.ravel()])[good]
    verdict = scan.stable.ravel()[good]
    # nearest anchor on the scaled grid (regular spacing: round the index)
    nx, ny = scan.x.size, scan.y.size
    ix = np.clip(np.rint(targets[:, 0] * (nx - 1)), 0, nx - 1).astype(int) if nx > 1 else np.zeros(len(targets), int)
    iy = np.clip(np.rint(targets[:, 1] * (ny - 1)), 0, ny - 1).astype(int) if ny > 1 else np.zeros(len(targets), int)
    flat = iy * nx + ix
    index_of = -np.ones(nx * ny, int)
    index_of[np.flatnonzero(good)] = np.arange(good.sum())
    nearest = index_of[flat]
    missing = nearest < 0
    if missing.any():
        d = np.linalg.norm(targets[missing, None, :] - anchors[None], axis=2)
        nearest[missing] = d.argmin(axis=1)
    lines = [_extend_ends(np.column_stack([(b.points[:, 0] - x0) / sx, (b.points[:, 1] - y0) / sy]))
             for b in boundaries]
    flips = _crossing_count(anchors[nearest], targets, lines) % 2 == 1
    stable = verdict[nearest] ^ flips
    return stable.reshape(y.size, x.size)


# ------------------------------------------------------------ row tracing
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

    With Hill's method each evaluation is warm-started (``guess``) at the
    truncation of the nearest point evaluated before, in units of the axis
    ranges ``scale``: neighbouring points of a root search need about the
    same number of harmonics, and a truncation that already meets the
    tolerance by its own estimate is then accepted after one eigensolve.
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
        self._warm = method == "hill" and "harmonics" not in options and "guess" not in options
        self._seen = []  # (x / sx, y / sy, harmonics) of good evaluations

    def _guess(self, x, y):
        if not (self._warm and self._seen):
            return None
        pts = np.asarray(self._seen)
        d = np.abs(pts[:, 0] - x / self.scale[0]) + np.abs(pts[:, 1] - y / self.scale[1])
        return int(pts[int(np.argmin(d)), 2])

    def __call__(self, x, y):
        key = (float(x), float(y))
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        return self._evaluate(key, self.tol, self._guess(*key))

    def refine(self, x, y, tol):
        """Evaluate ``(x, y)`` again at the tighter ``tol`` (warm-started at
        its own truncation); the memo keeps the refined value."""
        key = (float(x), float(y))
        old = self.memo.get(key)
        guess = None
        if self._warm and old is not None and old[3][5] > 0:
            guess = int(old[3][5])
        return self._evaluate(key, tol, guess)

    def _evaluate(self, key, tol, guess):
        c0 = time.process_time()
        options = self.options if guess is None else {**self.options, "guess": guess}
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
            elif harmonics > 0 and tol == self.tol:
                self._seen.append((key[0] / self.scale[0], key[1] / self.scale[1], harmonics))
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


def _line_root(probe, fixed, axis, a, b, ga, gb, xtol):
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

    def solve(a_, b_, ga_, gb_):
        try:
            return _branch_root(probe, pt, a_, b_, xtol)
        except _NoModel:
            return brentq(fun, a_, b_, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=MAX_ROOT_ITERATIONS)

    root = solve(a, b, ga, gb)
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
            root = solve(ka[axis], kb[axis], probe.memo[ka][0], probe.memo[kb][0])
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
                r, code, theta, slope = _line_root(probe, y, 0, xa, xb, ga, gb, xtol)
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
            root, code, theta, gy = _line_root(probe, x, 1, a, b, ga, gb, xtol)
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
    """Predicted zone speeds (Eq. 28-29) of a driveline factory with ``f0`` on x; else none."""
    if getattr(factory, "x", None) != "f0" or not hasattr(factory, "model"):
        return []
    try:
        from .resonance import predict

        model, _ = factory.model(0.5 * (x_range[0] + x_range[1]), y_range[1])
        rows = predict(model, tuple(x_range)).rows
    except Exception:  # hints are an optimisation; never fail on them
        return []
    return sorted({float(r.f0) for r in rows if x_range[0] < r.f0 < x_range[1]})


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


# ------------------------------------------------------------------ driver
def _seeds(scan) -> list:
    """Scan edges whose ends have different verdicts, in the unit square."""
    nx, ny = scan.x.size, scan.y.size
    zx = (scan.x - scan.x[0]) / (scan.x[-1] - scan.x[0])
    zy = (scan.y - scan.y[0]) / (scan.y[-1] - scan.y[0])
    good = ~scan.failed  # a failed point's verdict is "not stable", not a measurement
    seeds = []
    for iy in range(ny):
        for ix in range(nx):
            for diy, dix, axis in ((0, 1, 0), (1, 0, 1)):
                jy, jx = iy + diy, ix + dix
                if jy >= ny or jx >= nx or not (good[iy, ix] and good[jy, jx]):
                    continue
                if scan.stable[iy, ix] != scan.stable[jy, jx]:
                    seeds.append(((zx[ix], zy[iy]), (zx[jx], zy[jy]), axis, (iy, ix), (jy, jx)))
    return seeds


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
    algorithm : {"continuation", "rows"}
        ``"continuation"``: scan + predictor-corrector (any curve shape).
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
    if algorithm not in ("continuation", "rows"):
        raise ValueError(f"algorithm must be 'continuation' or 'rows', got {algorithm!r}")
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
        for za, zb, axis, ia, ib in _seeds(chart):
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
