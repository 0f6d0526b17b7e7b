"""Traced boundaries as results: :class:`Boundary`, :class:`BoundaryList`, and the region classifier."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

__all__ = ["Boundary", "BoundaryList", "crossings_parity_mask", "scan_edges"]


# ------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class Boundary:
    """One traced transition curve.

    Attributes
    ----------
    points : ndarray, shape (m, 2)
        ``(x, y)`` along the curve, each a root of the boundary equation
        (a multiplier exactly on the unit circle) to the corrector tolerance.
    crossing : str
        How the multiplier leaves the unit circle: ``"+1"``, ``"-1"`` or
        ``"complex"`` (the same along the whole curve: the equation traced).
    theta : float
        Median angle (radians, in [0, pi]) of that multiplier along the curve.
    label : str
        Zone label (from the factory's ``label`` method or the ``labeler``
        argument; empty if none).
    closed : bool
        Whether the curve closes on itself.
    ends : tuple of str
        How each end stopped: ``"edge"`` (on the domain boundary),
        ``"corner"`` (where another zone's exponent becomes unstable, so the
        curve stops bounding the unstable set), ``"closed"``, ``"lost"``
        (step underflow) or ``"length"`` (point limit).
    crossings : ndarray of int8, shape (m,)
        Crossing code per point (index into :data:`hill.sweep.CROSSINGS`).
    thetas : ndarray, shape (m,)
        Multiplier angle per point.
    certified : ndarray of bool, shape (m,)
        Whether a full Floquet analysis at the point confirmed it: the
        crossing exponent on the imaginary axis within its error, every
        other exponent on the stable side.  Points between certified ones
        are interpolated by the same equation; see ``info["certify_every"]``.
    errors : ndarray, shape (m,)
        Bound on the distance (in the ``(x, y)`` plane) to the true
        boundary at certified points, from the full analysis (NaN elsewhere).
    sensitivity : ndarray, shape (m, 2)
        ``d Re(lambda) / d(x, y)`` of the crossing exponent at each point,
        from first-order perturbation of the Hill operator (infinite where
        two exponents meet, as on the curves of an undamped system).
    info : dict
        ``harmonics``, ``factorisations``, ``systems`` (factory calls),
        ``analyses`` (full Floquet analyses), ``seed``.
    """

    points: np.ndarray
    crossing: str
    theta: float
    label: str = ""
    closed: bool = False
    ends: tuple = ()
    crossings: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    thetas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    certified: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    errors: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sensitivity: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        for name in ("points", "crossings", "thetas", "certified", "errors", "sensitivity"):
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
    info : mapping, optional
        Counters of the tracer (full analyses, factorisations, seeds), with
        ``parity_seeds`` (seeds found by the parity check) and
        ``unexplained_edges``: scan edges whose verdicts the returned curves
        still do not explain (crossed an odd number of times between equal
        verdicts, or an even number between different ones).  Zero on a
        complete chart; elsewhere the classifier can be wrong near them.

    Attributes
    ----------
    scan : hill.chart.StabilityChart
    x_name, y_name : str
    x_range, y_range : tuple of float
    evaluations : int
    timings : dict
    settings : dict
    info : dict
    """

    def __init__(self, boundaries, scan, x_range, y_range, evaluations, timings, settings, info=None):
        super().__init__(boundaries)
        self.scan = scan
        self.x_name, self.y_name = scan.x_name, scan.y_name
        self.x_range, self.y_range = tuple(x_range), tuple(y_range)
        self.evaluations = int(evaluations)
        self.timings = dict(timings)
        self.settings = dict(settings)
        self.info = dict(info or {})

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

    def unstable(self, x, y) -> np.ndarray:
        """Whether each point ``(x[i], y[i])`` lies in an unstable region of the traced chart.

        The verdict of the nearest scan point, flipped once for every
        traced curve between the two (see :func:`crossings_parity_mask`).

        Parameters
        ----------
        x, y : array_like
            Coordinates, broadcast together.

        Returns
        -------
        ndarray of bool
            The broadcast shape of ``x`` and ``y``.
        """
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return ~_parity_stable(self, self.scan, x.ravel(), y.ravel()).reshape(x.shape)


    def missed_crossings(self, chart) -> tuple[int, int]:
        """Verdict changes of a reference chart that no traced curve accounts for.

        Every pair of neighbouring good points of ``chart`` with different
        verdicts must be crossed an odd number of times by the traced
        curves (those ending on the domain edge extended past it, as the
        classifier does).

        Parameters
        ----------
        chart : hill.chart.StabilityChart
            A grid over (part of) the traced domain, on the same axes.

        Returns
        -------
        missed, total : int
            Edges with a change of verdict that no curve crosses, and all
            edges with a change of verdict.
        """
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        lines = [_extend_ends(np.column_stack([(b.x - x0) / (x1 - x0), (b.y - y0) / (y1 - y0)])) for b in self]
        to_unit = np.array([[(chart.x[-1] - chart.x[0]) / (x1 - x0), 0.0], [0.0, (chart.y[-1] - chart.y[0]) / (y1 - y0)]])
        shift = np.array([(chart.x[0] - x0) / (x1 - x0), (chart.y[0] - y0) / (y1 - y0)])
        edges = scan_edges(chart)
        if not edges:
            return 0, 0
        a = np.array([e[0] for e in edges]) @ to_unit + shift
        b = np.array([e[1] for e in edges]) @ to_unit + shift
        odd = _crossing_count(a, b, lines) % 2 == 1 if lines else np.zeros(len(edges), bool)
        return int((~odd).sum()), len(edges)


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


def _segment_crossings(a, b, sa, sb) -> np.ndarray:
    """Number of crossings of each segment a[i]-b[i] with the segments sa[j]-sb[j], in chunks of 2000."""
    count = np.zeros(len(a), int)
    if len(sa):
        for start in range(0, len(a), 2000):
            sl = slice(start, start + 2000)
            count[sl] = _segments_intersect(a[sl], b[sl], sa, sb).sum(axis=1)
    return count


def _crossing_count(a, b, polylines) -> np.ndarray:
    """Number of crossings of each segment a[i]-b[i] with the polylines."""
    count = np.zeros(len(a), int)
    for line in polylines:
        if len(line) >= 2:
            count += _segment_crossings(a, b, line[:-1], line[1:])
    return count


def _segment_distances(points, line):
    """Distances of ``points`` (p, 2) to each segment of the polyline ``line`` (m+1, 2), and where they fall.

    Returns ``(d, t)``, both (p, m): the distance to segment ``j`` and the
    fraction along it of the nearest point.
    """
    a, b = line[:-1], line[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(axis=1), 1e-300)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(axis=2) / denom[None], 0, 1)
    return np.linalg.norm(points[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2), t


def _distance_to_polyline(points, line) -> np.ndarray:
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    return _segment_distances(points, line)[0].min(axis=1)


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

    Each good corner of the scan cell that holds a grid point gives a
    verdict: its own, flipped once for every traced curve the straight
    segment between them crosses; the majority decides, the nearest scan
    point a tie.  Exact when the traced set is complete (all votes agree);
    where a curve has a gap, only segments through the gap are misled.  A
    zone that no scan edge brackets (narrower than the scan spacing
    everywhere) is missed.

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
    X, Y = np.meshgrid(x, y)
    return _parity_stable(boundaries, scan, X.ravel(), Y.ravel()).reshape(y.size, x.size)


def _parity_stable(boundaries, scan, x, y) -> np.ndarray:
    """Stable verdict at the points ``(x[i], y[i])`` (see :func:`crossings_parity_mask`)."""
    x0, x1 = scan.x[0], scan.x[-1]
    y0, y1 = scan.y[0], scan.y[-1]
    sx, sy = (x1 - x0) or 1.0, (y1 - y0) or 1.0
    targets = np.column_stack([(x - x0) / sx, (y - y0) / sy])
    lines = [_extend_ends(np.column_stack([(b.points[:, 0] - x0) / sx, (b.points[:, 1] - y0) / sy]))
             for b in boundaries]
    return _parity_verdict(scan, lines, targets)


def _parity_verdict(scan, lines, targets) -> np.ndarray:
    """Stable verdict at unit-square ``targets`` (m, 2) from the scan and unit-square polylines."""
    SX, SY = np.meshgrid((scan.x - scan.x[0]) / ((scan.x[-1] - scan.x[0]) or 1.0),
                         (scan.y - scan.y[0]) / ((scan.y[-1] - scan.y[0]) or 1.0))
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
    if not lines:
        return verdict[nearest]
    # every good corner of the target's scan cell votes (its verdict, flipped per
    # curve crossed on the way); the nearest decides a tie.  With a complete set
    # of curves all votes agree; where a curve has a gap (an end lost), a gap
    # misleads only the anchors whose segments pass through it.  A corner's
    # segment to a point of its cell lies inside the cell, so only the curve
    # segments that meet the cell can cross it: each cell is counted against
    # those alone (a 900 x 300 raster of Fig. 4(d) in 0.17 s, where
    # every segment against every point took 16 s)
    fx = np.clip(targets[:, 0] * (nx - 1), 0, nx - 1) if nx > 1 else np.zeros(len(targets))
    fy = np.clip(targets[:, 1] * (ny - 1), 0, ny - 1) if ny > 1 else np.zeros(len(targets))
    x0 = np.minimum(np.floor(fx).astype(int), max(nx - 2, 0))
    y0 = np.minimum(np.floor(fy).astype(int), max(ny - 2, 0))
    seg_a = np.concatenate([line[:-1] for line in lines if len(line) >= 2] or [np.zeros((0, 2))])
    seg_b = np.concatenate([line[1:] for line in lines if len(line) >= 2] or [np.zeros((0, 2))])
    seg_lo, seg_hi = np.minimum(seg_a, seg_b), np.maximum(seg_a, seg_b)
    hx, hy = 1.0 / max(nx - 1, 1), 1.0 / max(ny - 1, 1)
    out = np.zeros(len(targets), bool)
    cells, inverse = np.unique(y0 * nx + x0, return_inverse=True)
    for c, cell in enumerate(cells):
        pts = np.flatnonzero(inverse == c)
        cy, cx = divmod(int(cell), nx)
        # the cell's box, a rounding margin wide (segments touching it are kept)
        lo = np.array([cx * hx, cy * hy]) - 1e-12
        hi = np.array([min(cx + 1, nx - 1) * hx, min(cy + 1, ny - 1) * hy]) + 1e-12
        near = np.all(seg_hi >= lo, axis=1) & np.all(seg_lo <= hi, axis=1)
        T = targets[pts]
        votes = np.zeros(len(pts))
        vote_of = {}
        for dx in (0, 1):
            for dy in (0, 1):
                kx, ky = min(cx + dx, nx - 1), min(cy + dy, ny - 1)
                k = index_of[ky * nx + kx]
                if k < 0 or k in vote_of:
                    continue
                flips = _segment_crossings(np.broadcast_to(anchors[k], T.shape), T, seg_a[near], seg_b[near]) % 2 == 1
                vote_of[k] = verdict[k] ^ flips
                votes += np.where(vote_of[k], 1.0, -1.0)
        res = votes > 0
        tie = np.flatnonzero(votes == 0)
        for i in tie:  # the nearest scan point decides (all segments if it is not a corner of the cell)
            k = nearest[pts[i]]
            if k in vote_of:
                res[i] = vote_of[k][i]
            else:
                flips = _crossing_count(anchors[k][None], T[i][None], lines)[0] % 2 == 1
                res[i] = verdict[k] ^ flips
        out[pts] = res
    return out


def scan_edges(scan, changed: bool = True) -> list:
    """Edges of a scan whose ends have different verdicts (or every edge), in the unit square.

    Failed points are left out: their verdict is "not stable", not a
    measurement.

    Parameters
    ----------
    scan : hill.chart.StabilityChart
    changed : bool
        Only the edges with a change of verdict (default), or all of them.

    Returns
    -------
    list of tuple
        ``(za, zb, axis, ia, ib)``: the ends in unit coordinates, the axis
        along the edge (0 for x), and the ends' ``(iy, ix)`` indices.
    """
    nx, ny = scan.x.size, scan.y.size
    zx = (scan.x - scan.x[0]) / (scan.x[-1] - scan.x[0])
    zy = (scan.y - scan.y[0]) / (scan.y[-1] - scan.y[0])
    good = ~scan.failed
    edges = []
    for iy in range(ny):
        for ix in range(nx):
            for diy, dix, axis in ((0, 1, 0), (1, 0, 1)):
                jy, jx = iy + diy, ix + dix
                if jy >= ny or jx >= nx or not (good[iy, ix] and good[jy, jx]):
                    continue
                if not changed or scan.stable[iy, ix] != scan.stable[jy, jx]:
                    edges.append(((zx[ix], zy[iy]), (zx[jx], zy[jy]), axis, (iy, ix), (jy, jx)))
    return edges
