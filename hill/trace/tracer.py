"""The boundary tracer: scan, seeds, continuation of the critical exponent, certification."""

from __future__ import annotations

import functools
import math
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..result import STABILITY_TOL
from .._threads import blas_threads_for
from ..sweep import CROSSINGS, SerialExecutor, _die_with_parent, check_method, default_workers
from .curve import BoundaryEquation, FollowSettings, correct, follow, follow_branch
from .operator import HillOperator
from .probe import Probe
from .results import (Boundary, BoundaryList, _crossing_count, _distance_to_polyline, _extend_ends, _segment_distances,
                      _parity_verdict, scan_edges)

__all__ = ["TraceSettings", "trace_boundaries"]


@dataclass(frozen=True)
class TraceSettings:
    """What a user may tune in :func:`trace_boundaries` (unit-square units: fractions of the axis ranges).

    Attributes
    ----------
    scan : (int, int)
        Coarse scan ``(nx, ny)``; seeds are its edges with a change of
        verdict (and the factory's predicted zones, see ``hints``).
    chord : float
        Largest deviation of a polyline chord from the curve, estimated
        from the curvature the corrector measures.
    max_step, min_step : float
        Continuation step bounds; a branch whose step falls below
        ``min_step`` ends as ``"lost"``.
    max_turn_deg : float
        Largest turn of the tangent over one step.
    xtol : float
        Newton tolerance of the corrector.
    certify_every : int
        A full Floquet analysis certifies every this many points (and each
        end, and every point between two that disagree).
    harmonics_margin : int
        Harmonics added to the certified truncation for the traced equation.
    hints : bool
        Look for predicted zones narrower than the scan: the factory's
        ``hints``, or the mean system's principal and sum-combination
        conditions on the far edges (:mod:`hill.trace.hints`).
    max_points : int
        Points per branch at most.
    repair_rounds : int
        Rounds of the parity check after tracing: a scan edge whose verdicts
        the traced curves do not explain (crossed an odd number of times
        between equal verdicts, or an even number between different ones)
        has a boundary missing on it, which is found by bisection on the
        disagreement between the analyses and the curves' prediction, and
        traced from there (0 turns the check off).
    """

    scan: tuple = (25, 9)
    chord: float = 5e-5
    max_step: float = 0.05
    min_step: float = 1e-6
    max_turn_deg: float = 20.0
    xtol: float = 1e-10
    certify_every: int = 4
    harmonics_margin: int = 2
    hints: bool = True
    max_points: int = 4000
    repair_rounds: int = 2

    def __post_init__(self):
        nx, ny = (int(n) for n in self.scan)
        if nx < 2 or ny < 2:
            raise ValueError(f"scan must be at least (2, 2), got {self.scan!r}")
        for name in ("chord", "max_step", "min_step", "max_turn_deg", "xtol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if self.min_step >= self.max_step:
            raise ValueError(f"min_step {self.min_step} must be below max_step {self.max_step}")
        if int(self.certify_every) < 1 or int(self.max_points) < 2 or int(self.harmonics_margin) < 0:
            raise ValueError("certify_every >= 1, max_points >= 2 and harmonics_margin >= 0 are required")
        if int(self.repair_rounds) < 0:
            raise ValueError(f"repair_rounds must be >= 0, got {self.repair_rounds!r}")


#: A full analysis's exponent matches the traced one within this many omega
#: (the Jordan-block rounding of two meeting exponents, sqrt(eps), with room).
MATCH = 1e-6

CERTIFIED, COVERED, UNVERIFIED = 0, 1, 2

#: An unstable exponent this close (units of omega, wrapped) to the traced one
#: is its nearly degenerate partner: the driveline's two bending planes split
#: by ~1e-5 omega under misalignment; distinct zones' exponents lie farther.
PARTNER = 1e-3

#: A cut where a curve enters another zone is located to this (unit square):
#: a fifth of the scan spacing of a 100-point grid, so that a grid cell's
#: verdict near a corner is not left to a gap in the polyline.
CORNER_RESOLUTION = 2e-3

#: A complex branch lost within this of theta / omega = 0 or 1/2 (mod 1)
#: has met the real axis: the real curve is started there.
SWITCH_T = 0.02

#: A complex vertex within this of theta / omega = 0 or 1/2 is near the
#: branch point where its pair meets the real axis; its certificate is the
#: verdict bracket.  The branch point's square root makes the first-order
#: bound fail there: on the driveline's f1 zones (theta = 0.99 pi, 0.005
#: from 1/2 in t) a point certified by it to 1e-11 had both sides unstable
#: 1e-6 away (by the monodromy).
BRANCH_T = 0.01

#: The real curve's point must lie this close (unit square) to where the
#: complex branch was lost (a few of the smallest steps taken there).
SWITCH_REACH = 0.02

#: Bisections on the verdict before a seed edge is given up: the Newton
#: start gets within 2^-6 of the edge (a steep, square-root onset, as of a
#: +1 zone where two real exponents split, needs a close start).
SEED_BISECTIONS = 6

#: Length (unit square) a seed edge is bisected to when its seed lands on a
#: traced curve that is covered there (:meth:`_Tracer.tighten`): a sixteenth
#: of ``DUPLICATE``, so that the nearly coincident curve the verdict change
#: belongs to, farther than that from the covered one, is bracketed alone.
TIGHT_SEED = 1.25e-5

#: Half-width of the bracket that certifies a vertex the analysis at it cannot
#: (unit-square units: 1e-7 of the axis ranges, below the 1e-6 accuracy asked
#: of traced points and far above the corrector's tolerance).
BRACKET = 1e-7


def _canonical_target(kind: str, w, omega: float) -> complex:
    if kind == "+1":
        return 0.0
    if kind == "-1":
        return 0.5j * omega
    return 1j * float(w[2]) * omega


def _wrapped(lam: np.ndarray, target: complex, omega: float) -> np.ndarray:
    d = lam - target
    im = (d.imag + 0.5 * omega) % omega - 0.5 * omega
    return np.abs(d.real + 1j * im)


class _Tracer:
    def __init__(self, factory, origin, scale, probe: Probe, settings: TraceSettings):
        self.factory, self.probe, self.settings = factory, probe, settings
        self.origin, self.scale = np.asarray(origin, float), np.asarray(scale, float)
        self.follow = FollowSettings(chord=settings.chord, max_step=settings.max_step,
                                     min_step=settings.min_step,
                                     max_turn=math.radians(settings.max_turn_deg),
                                     xtol=settings.xtol, max_points=settings.max_points)
        self.factorisations = 0
        self.systems = 0
        self.executor, self.workers = None, 1  # batches of full analyses run there when set
        self._recording = None  # a list while prefetch_statuses records the analyses wanted

    def point(self, w):
        p = self.origin + self.scale * np.asarray(w[:2], float)
        return float(p[0]), float(p[1])

    def analyse(self, w):
        if self._recording is not None and self.point(w) not in self.probe:
            self._recording.append(w)
            raise _Missing
        return self.probe(*self.point(w))

    def prefetch_statuses(self, items, rounds: int = 2) -> None:
        """Run on the executor, in parallel, the analyses that the statuses of ``items`` (``(eq, vertex)``) will ask for.

        Each round works every status out as far as the analyses kept allow,
        recording the first one missing (a bracket side, where the vertex's
        own analysis does not certify it), and analyses those together;
        what a later round would still need is left to :meth:`status`.  The
        statuses computed after are the same: only where the analyses run
        changes.
        """
        if self.executor is None:
            return
        for _ in range(rounds):
            self._recording = wanted = []
            try:
                for eq, v in items:
                    try:
                        self.status(eq, v)
                    except _Missing:
                        pass
            finally:
                self._recording = None
            if not wanted:
                return
            self.analyse_many(wanted)

    def analyse_many(self, ws) -> None:
        """Full analyses of many unit points at once, on the executor (kept by the probe)."""
        self.probe.prefetch([self.point(w) for w in ws], self.executor, self.workers)

    # ---------------------------------------------------------------- seed
    def seed(self, wa, wb):
        """Solve the boundary on the edge ``wa`` (stable) - ``wb`` (unstable), unit points.

        The edge may lie in any direction: along a scan axis, or the step
        into another zone at a corner.
        """
        ra, rb = self.analyse(wa), self.analyse(wb)
        if rb is None or ra is None or rb.method != "hill":
            return None
        for _ in range(SEED_BISECTIONS):
            v = self._seed_try(wa, wb, ra, rb)
            if v is not None:
                return v
            # closer brackets by bisection on the verdict
            wm = 0.5 * (np.asarray(wa) + np.asarray(wb))
            rm = self.analyse(wm)
            if rm is None:
                return None
            if rm.stable:
                wa, ra = wm, rm
            else:
                wb, rb = wm, rm
        return None

    def tighten(self, wa, wb):
        """The seed edge ``wa`` (stable) - ``wb`` (unstable), bisected on the verdict to ``TIGHT_SEED``.

        None if an analysis fails.

        At the unstable end of so short a bracket only the exponent whose
        crossing changes the verdict there is unstable: the seed then starts
        from it, not from another one unstable farther on (the other bending
        plane's exponent of a nearly coincident pair of curves).
        """
        wa, wb = np.asarray(wa, float), np.asarray(wb, float)
        while float(np.linalg.norm(wb - wa)) > TIGHT_SEED:
            wm = 0.5 * (wa + wb)
            rm = self.analyse(wm)
            if rm is None:
                return None
            if rm.stable:
                wa = wm
            else:
                wb = wm
        return wa, wb

    def _seed_try(self, wa, wb, ra, rb):
        omega = rb.omega
        kind = rb.crossing
        j = rb.dominant
        lam_unf, Q = rb.info["start"]
        lam_j = complex(lam_unf[j])
        ga, gb = ra.growth_rate, rb.growth_rate
        if gb > ga and ga < 0:  # damped: the root of the growth rates' chord
            s = float(np.clip(-ga / (gb - ga), 0.1, 0.9))
        elif gb > ga:  # undamped: the growth rate is zero on the stable side, a square root past it
            s = 0.25
        else:
            s = 0.5
        w0 = (1 - s) * np.asarray(wa, float) + s * np.asarray(wb, float)
        N = max(rb.harmonics, ra.harmonics or 0) + self.settings.harmonics_margin
        eq = BoundaryEquation(self.factory, self.origin, self.scale, kind, N)
        if kind == "+1":
            shift = int(round(lam_j.imag / omega))
        elif kind == "-1":
            shift = int(round(lam_j.imag / omega - 0.5))
        else:
            shift = int(round(lam_j.imag / omega))
            theta = lam_j.imag - shift * omega
            w0 = np.append(w0, theta / omega)
        v = self._start(eq, w0, Q[:, :, j], shift)
        if v is None:
            return None
        # solve on the edge's line: the constraint is its normal
        d = np.asarray(wb, float)[:2] - np.asarray(wa, float)[:2]
        a = np.zeros(eq.dim)
        a[:2] = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        nv, ok = correct(eq, w0, v.J, v.data["borders"], a, float(np.dot(a, w0)), self.settings.xtol, 12,
                         monotone=False)
        self._count(eq)
        along = float(np.dot(nv.w[:2] - np.asarray(wa, float)[:2], d) / np.dot(d, d))
        if not ok or not (-0.5 <= along <= 1.5) or not _inside(nv.w):
            return None
        nb = eq.borders_from(nv, v.data["borders"])
        nv = eq.rebordered(nv, nb)
        eq.jacobian(nv)
        nv.data["borders"] = nb
        nv.data["eq"] = eq
        return nv

    def _start(self, eq, w0, Q, shift):
        system = eq._system(w0)
        op = HillOperator(system, eq.N, eq.half)
        vec = op.embed(Q, shift)
        if not np.any(vec):
            return None
        borders = (vec / np.linalg.norm(vec), vec / np.linalg.norm(vec))
        v = eq.evaluate(w0, borders)
        for _ in range(2):  # two rounds of inverse iteration sharpen the borders
            borders = eq.borders_from(v, borders)
            v = eq.rebordered(v, borders)
        eq.jacobian(v)
        v.data["borders"] = borders
        return v

    def _count(self, eq):
        self.factorisations += eq.evaluations
        self.systems += eq.systems
        eq.evaluations = eq.systems = 0

    # --------------------------------------------------------------- trace
    def trace(self, v0):
        """Follow the curve through ``v0`` both ways.

        With an executor the ``-1`` branch runs there while this process
        follows the ``+1`` one (both start from the same solved seed, so the
        result does not depend on where each ran); it is dropped if the
        ``+1`` branch closes the curve.
        """
        eq = v0.data["eq"]
        h0 = 0.2 * self.settings.max_step
        minus_job = None
        if self.executor is not None:
            light = v0.light()
            light.data.pop("eq", None)
            minus_job = self.executor.submit(follow_branch, eq, light, v0.data["borders"], -1, h0, self.follow,
                                             os.getpid())
        plus, end_plus = follow(eq, v0, v0.data["borders"], +1, h0, self.follow)
        plus = [v.light() for v in plus]
        if end_plus == "closed":
            if minus_job is not None:
                minus_job.cancel()
            verts, ends = [v0] + plus, ("closed", "closed")
        else:
            if minus_job is not None:
                minus, end_minus, factorisations, systems = minus_job.result()
                self.factorisations += factorisations
                self.systems += systems
            else:
                minus, end_minus = follow(eq, v0, v0.data["borders"], -1, h0, self.follow)
                minus = [v.light() for v in minus]
            verts, ends = minus[::-1] + [v0] + plus, (end_minus, end_plus)
        self._count(eq)
        return eq, verts, ends

    def switch(self, eq, verts, ends) -> list:
        """Seeds of the real-multiplier curves where a complex branch ends lost at theta = 0 or pi.

        A complex pair reaching ``-1`` (``t = theta / omega`` at a
        half-integer) or ``+1`` (an integer) merges onto the real axis: the
        complex equation degenerates there (its two roots in ``t`` meet)
        and the boundary goes on as a ``-1`` (or ``+1``) curve through that
        point.  From each such lost end the real equation is started with
        the complex null vector, relabelled onto half-integer (or integer)
        harmonics, and solved across the branch's last direction.
        """
        if eq.kind != "complex" or len(verts) < 2:
            return []
        out = []
        for end, (v, u) in zip(ends, ((verts[0], verts[1]), (verts[-1], verts[-2]))):
            if end != "lost" or v.x is None:
                continue
            t = float(v.w[2])
            if abs(abs(t - round(t)) - 0.5) < SWITCH_T:
                kind, shift = "-1", int(math.floor(t))
            elif abs(t - round(t)) < SWITCH_T:
                kind, shift = "+1", int(round(t))
            else:
                continue
            real = BoundaryEquation(self.factory, self.origin, self.scale, kind, eq.N)
            w0 = np.array(v.w[:2], float)
            start = self._start(real, w0, v.x.reshape(-1, v.op.n), shift)
            if start is None:
                continue
            a = np.array(v.w[:2] - u.w[:2], float)
            norm = float(np.linalg.norm(a))
            if not norm > 0:
                continue
            a /= norm
            nv, ok = correct(real, w0, start.J, start.data["borders"], a, float(np.dot(a, w0)),
                             self.settings.xtol, 12, monotone=False)
            self._count(real)
            if not ok or not _inside(nv.w) or np.linalg.norm(nv.w - w0) > SWITCH_REACH:
                continue
            nb = real.borders_from(nv, start.data["borders"])
            nv = real.rebordered(nv, nb)
            real.jacobian(nv)
            nv.data["borders"], nv.data["eq"] = nb, real
            out.append(nv)
        return out

    # ------------------------------------------------------------- certify
    def status(self, eq, v):
        """(status, error bound) of a vertex, from full analyses.

        At the vertex: the traced exponent must be on the imaginary axis
        and every other one stable; the bound is ``(|Re lam| + error) /
        |grad Re lam|``.  A nearly degenerate partner (within ``PARTNER``
        omega of the traced exponent: the same mode in the other bending
        plane) unstable by less than ``|grad Re lam|`` times the bracket
        half-width has its boundary within that distance, and leaves the
        vertex certified with that bound; any other unstable exponent puts
        the vertex inside another zone (covered).  Where that analysis cannot decide (it missed its
        tolerance, as at the Jordan block where two exponents of an
        undamped system meet, or the gradient is not finite), the vertex is
        bracketed instead: the verdict must change within ``BRACKET``
        along the normal (between the vertex and the side the sensitivity
        points to, or between the two sides), and the bound is that
        distance; both sides unstable is a vertex inside another zone.  The
        bracket is also tried where the analysis's bound is looser than it.
        """
        if "status" in v.data:
            return v.data["status"]
        r = self.analyse(v.w)
        out = None
        if r is not None and r.converged and r.method == "hill":
            omega = r.omega
            target = _canonical_target(eq.kind, v.w, omega)
            d = _wrapped(r.exponents, target, omega)
            near = d <= MATCH * omega + 10 * r.error_estimate
            if eq.kind == "complex":
                near |= _wrapped(r.exponents, np.conj(target), omega) <= MATCH * omega + 10 * r.error_estimate
            if near.any():
                others = r.exponents[~near]
                slope = float(np.linalg.norm(v.sensitivity)) if v.sensitivity is not None else math.nan
                reach = BRACKET * float(np.linalg.norm(self.scale))
                unstable = others[others.real > STABILITY_TOL * omega]
                # a partner within PARTNER omega of the traced exponent is the same mode in
                # the other bending plane (nearly degenerate): its gradient is the traced one's
                # (complex crossings only: two real exponents near +-1 are the pair that
                # splits on the real axis, where the other one is simply unstable)
                # and away from theta = 0, pi, where the gradient blows up at the branch point
                partner = ((_wrapped(unstable, complex(target), omega) <= PARTNER * omega) | (
                    _wrapped(unstable, np.conj(target), omega) <= PARTNER * omega)) & (
                        eq.kind == "complex" and not _near_real_axis(eq, v))
                excess = float(np.max(unstable.real, initial=-math.inf)) - STABILITY_TOL * omega
                if unstable.size and not (partner.all() and math.isfinite(slope) and slope > 0
                                          and excess / slope <= reach):
                    out = (COVERED, math.nan)
                elif math.isfinite(slope) and slope > 0:
                    # an exponent unstable by less than the gradient times the bracket is
                    # a zone whose boundary lies that close (the two bending planes' nearly
                    # degenerate whirl pair, or a corner): the vertex is within that of the
                    # boundary of the unstable set too
                    dev = float(np.max(np.abs(r.exponents.real[near]))) + r.error_estimate
                    out = (CERTIFIED, max(dev, excess, 0.0) / slope)
            if r.harmonics is not None and r.harmonics + 1 > eq.N:
                v.data["harmonics_short"] = r.harmonics
        if out is None:
            out = self._bracket(eq, v)
        elif out[0] == CERTIFIED and (not out[1] <= BRACKET * float(np.linalg.norm(self.scale))
                                      or _near_real_axis(eq, v)):
            # a flat exponent (small gradient, or the Jordan block of an undamped
            # crossing where the gradient is a rounding artefact) gives a loose
            # bound, and next to theta = 0 or pi (a complex pair about to meet on
            # the real axis: a branch point, where the first-order bound does not
            # hold) none at all; the bracket certifies to its half-width when it can
            tighter = self._bracket(eq, v)
            if tighter[0] != UNVERIFIED:  # certified to the bracket's width, or inside another zone
                out = tighter
        v.data["status"] = out
        return out

    def _bracket(self, eq, v):
        n = v.J[0, :2] if v.J is not None else np.array([np.nan, np.nan])
        norm = float(np.linalg.norm(n))
        if not (math.isfinite(norm) and norm > 0):
            return (UNVERIFIED, math.nan)
        n = n / norm
        bound = float(np.linalg.norm(BRACKET * n * self.scale))

        def verdict(sign):
            return _verdict(self.analyse(np.clip(v.w[:2] + sign * BRACKET * n, 0, 1)))

        # the vertex's own verdict and the side where Re lam should have the other
        # one (from the sensitivity): one analysis when they differ, as they should
        r0 = self.analyse(v.w)
        v0 = _verdict(r0)
        up = None
        if v.sensitivity is not None and np.all(np.isfinite(v.sensitivity)):
            slope = float(np.dot(v.sensitivity * self.scale, n))
            up = 1 if slope > 0 else -1 if slope < 0 else None
            if v0 and abs(slope) * BRACKET < STABILITY_TOL * r0.omega and _isolated(eq, v, r0):
                # a stable vertex on the curve Re lam = 0 whose traced exponent, simple,
                # moves by less than the verdict's threshold across the bracket: both
                # sides are stable, and a side found unstable would be rounding, not the
                # crossing (Fig. 9(d) at c_d = 0.2: 42 of its 543 analyses)
                return (UNVERIFIED, math.nan)
        if v0 is not None and up is not None:
            first = up if v0 else -up
            if verdict(first) not in (None, v0):
                return (CERTIFIED, bound)
        verdicts = [verdict(1)]
        if verdicts[0] is None:  # no certificate either way: spare the other side's analysis
            if v0 is None:
                v.data["undecided"] = True  # neither the vertex's analysis nor its bracket decides
            return (UNVERIFIED, math.nan)
        verdicts.append(verdict(-1))
        if None in verdicts:
            return (UNVERIFIED, math.nan)
        if verdicts[0] != verdicts[1] or (v0 is not None and v0 not in verdicts):
            return (CERTIFIED, bound)
        return (COVERED, math.nan) if not verdicts[0] else (UNVERIFIED, math.nan)

    def certify_submit(self, verts):
        """Start the full analyses at every ``certify_every``-th vertex and the ends; a handle.

        Of those, a vertex closer along the curve than ``CORNER_RESOLUTION``
        to the last one kept is left out (the last vertex never): where the
        steps shrink (tips, turns, curves' ends) four vertices can span less
        than that, and their statuses are settled as every uncertified
        vertex's are, by their certified neighbours and, where those
        disagree, by the analyses between them.
        """
        k = int(self.settings.certify_every)
        n = len(verts)
        arc = np.concatenate([[0.0], np.cumsum([float(np.linalg.norm(b.w[:2] - a.w[:2]))
                                                for a, b in zip(verts[:-1], verts[1:])])])
        idx = [0]
        for i in sorted(set(range(k, n, k)) | {n - 1}):
            if i == n - 1 or arc[i] - arc[idx[-1]] >= CORNER_RESOLUTION:
                idx.append(i)
        idx = sorted(set(idx))
        return idx, self.probe.submit([self.point(verts[i].w) for i in idx], self.executor, self.workers)

    def certify_finish(self, eq, verts, handle):
        """Statuses from the submitted analyses, then of the vertices between disagreeing ones.

        The corners are refined after, for all the curves of a pass
        together (:meth:`refine_corners`).
        """
        idx, pending = handle
        self.probe.collect(pending)
        self.prefetch_statuses([(eq, verts[i]) for i in idx])
        for i in idx:
            self.status(eq, verts[i])
        between = _between_disagreeing(idx, verts)
        self.analyse_many([verts[i].w for i in between])
        self.prefetch_statuses([(eq, verts[i]) for i in between])
        for i in between:
            self.status(eq, verts[i])

    def refine_corners(self, curves) -> None:
        """Refine each step between a covered and an uncovered vertex of the curves ``(eq, verts)`` (in place).

        A curve is cut where it enters another zone; on a long straight
        step that cut would leave a gap of the step's length.  Points of
        the curve are inserted (corrected onto it across the chord where the
        covering exponent is predicted to cross, :meth:`_corner_fraction`)
        and certified until the covered and uncovered vertices lie within
        :data:`CORNER_RESOLUTION` of each other.  The curves advance
        together, one inserted point each a round, so that the rounds'
        analyses run on the executor as one batch.
        """
        cursor = [0] * len(curves)
        while True:
            inserted = []
            for c, (eq, verts) in enumerate(curves):
                i = cursor[c]
                while i < len(verts) - 1:
                    a, b = verts[i], verts[i + 1]
                    sa, sb = (v.data.get("status", (None,))[0] for v in (a, b))
                    if not (None in (sa, sb) or (sa == COVERED) == (sb == COVERED)
                            or np.linalg.norm(b.w[:2] - a.w[:2]) <= CORNER_RESOLUTION):
                        mid = self._midpoint(eq, a, b, self._corner_fraction(a, b, sa == COVERED))
                        if mid is not None:
                            inserted.append((c, i, mid))
                            break
                    i += 1
                cursor[c] = i
            if not inserted:
                return
            self.analyse_many([mid.w for _, _, mid in inserted])
            self.prefetch_statuses([(curves[c][0], mid) for c, _, mid in inserted])
            for c, i, mid in inserted:
                eq, verts = curves[c]
                self.status(eq, mid)
                verts.insert(i + 1, mid)  # the cursor stays: the step to the new point is checked next

    def _corner_fraction(self, a, b, a_covered: bool) -> float:
        """Where along ``a``-``b`` the covering exponent crosses, by regula falsi on its real part.

        The covering exponent is the largest unstable one at the covered
        end; at the other end the exponent nearest it (wrapped modulo
        ``i omega``) is taken as the same.  Clamped to [0.1, 0.9] of the
        step, so that a poor guess costs no more than a bisection.
        """
        ra, rb = self.analyse(a.w), self.analyse(b.w)
        if ra is None or rb is None:
            return 0.5
        rc, rf = (ra, rb) if a_covered else (rb, ra)
        c = rc.exponents[int(np.argmax(rc.exponents.real))]
        d = _wrapped(rf.exponents, c, rf.omega)
        f = rf.exponents[int(np.argmin(d))]
        if not (f.real < 0 < c.real):
            return 0.5
        s = f.real / (f.real - c.real)  # from the uncovered end
        s = float(np.clip(s, 0.1, 0.9))
        return 1.0 - s if a_covered else s

    def _midpoint(self, eq, a, b, fraction: float = 0.5):
        """The curve's point across the chord ``a``-``b`` at ``fraction`` of it (None if the corrector fails)."""
        chord = b.w - a.w
        wm = a.w + fraction * chord
        borders = eq.borders_from(a)
        nv, ok = correct(eq, wm, a.J, borders, chord, float(np.dot(chord, wm)), self.settings.xtol, 8)
        self._count(eq)
        if not ok or not _inside(nv.w):
            return None
        nv = eq.rebordered(nv, eq.borders_from(nv, borders))
        eq.jacobian(nv)
        return nv


class _Missing(Exception):
    """An analysis :meth:`_Tracer.prefetch_statuses` records instead of running."""


def _between_disagreeing(idx, verts) -> list:
    """Indices of the vertices between two certified ones (``idx``) whose statuses differ.

    Wherever two certified neighbours disagree, every vertex between is
    certified, except next to a vertex whose analyses decide nothing (where
    ``M(t)`` is nearly singular: the vertices between would be as undecided,
    at the cost of an analysis at the harmonic cap each).
    """
    return [i for a, b in zip(idx[:-1], idx[1:])
            if verts[a].data["status"][0] != verts[b].data["status"][0]
            and not (verts[a].data.get("undecided") or verts[b].data.get("undecided"))
            for i in range(a + 1, b)]


def _verdict(r):
    """The stability verdict of an analysis, or None where it decides nothing.

    An analysis that missed its tolerance decides only where its growth
    rate lies farther from the stability threshold than its error estimate
    (where M(t) is nearly singular the estimate can exceed the growth
    rate a thousandfold, and the verdict is a coin toss).
    """
    if r is None:
        return None
    if not r.converged and not abs(r.growth_rate - STABILITY_TOL * r.omega) > r.error_estimate:
        return None
    return bool(r.stable)


def _isolated(eq, v, r) -> bool:
    """Whether the traced exponent of analysis ``r`` at vertex ``v`` lies farther than ``PARTNER`` omega from every other.

    Its first-order sensitivity then predicts how it moves over a bracket
    (1e-7 of the unit square).  Near a Jordan block it does not: on the
    stable side of an undamped crossing the pair sits at ``+-i c
    sqrt(delta)``, 1e-6 to 2e-5 omega apart at the Mathieu chart's
    vertices, with a zero gradient of ``Re lam``, and meets and splits
    within the bracket; the exponents at Fig. 9(d)'s vertices lie 6e-3
    omega apart or more.
    """
    omega = r.omega
    target = _canonical_target(eq.kind, v.w, omega)
    d = _wrapped(r.exponents, target, omega)
    if eq.kind == "complex":
        d = np.minimum(d, _wrapped(r.exponents, np.conj(target), omega))
    k = int(np.argmin(d))
    others = np.delete(r.exponents, k)
    return bool(others.size == 0 or _wrapped(others, r.exponents[k], omega).min() > PARTNER * omega)


def _near_real_axis(eq, v) -> bool:
    """Whether a complex-crossing vertex has ``theta / omega`` within ``BRANCH_T`` of 0 or 1/2 (mod 1)."""
    if eq.kind != "complex":
        return False
    frac = abs(float(v.w[2]) - round(float(v.w[2])))
    return frac < BRANCH_T or abs(frac - 0.5) < BRANCH_T


def _inside(w, slack: float = 1e-9) -> bool:
    return bool(np.all(w[:2] >= -slack) and np.all(w[:2] <= 1 + slack))


def _pieces(verts, ends):
    """Runs of vertices that bound the unstable set.

    Cut out: vertices covered by another zone, and those marked ``shared``
    (on a curve traced before, as where two degenerate exponents cross
    together: one boundary, which must be counted once by the classifier).
    """
    status = [v.data.get("status", (None,))[0] for v in verts]
    # an uncertified vertex takes the status of its certified neighbours when they agree
    known = [i for i, s in enumerate(status) if s is not None]
    filled = []
    for i, s in enumerate(status):
        if s is None:
            left = max((j for j in known if j < i), default=None)
            right = min((j for j in known if j > i), default=None)
            s = status[left] if left is not None else status[right]
        filled.append(s)
    out, cur, start_end = [], [], ends[0]
    for i, s in enumerate(filled):
        if s == COVERED or verts[i].data.get("shared"):
            if cur:
                out.append((cur, (start_end, "corner")))
                cur = []
            start_end = "corner"
        else:
            cur.append(i)
    if cur:
        out.append((cur, (start_end, ends[1])))
    return out, filled


def trace_boundaries(
    factory,
    x_range,
    y_range,
    *,
    names: tuple[str, str] | None = None,
    settings: TraceSettings | None = None,
    method: str = "hill",
    tol: float = 1e-8,
    options: Mapping[str, Any] | None = None,
    executor=None,
    progress: bool = False,
    labeler: Callable | None = None,
) -> BoundaryList:
    """Trace the stability boundaries of a two-parameter family over a rectangle.

    A coarse scan (:func:`hill.chart.stability_chart`) and the factory's
    predicted zones give seeds; from each, the curve on which one Floquet
    multiplier sits exactly on the unit circle (at ``+1``, at ``-1``, or a
    complex pair) is followed by predictor-corrector continuation of the
    bordered Hill operator (docs/charts.md), and its points are certified by
    full Floquet analyses.  Parts of a curve that lie inside another zone
    (where another exponent is already unstable) are cut off, so that the
    curves returned bound the unstable set.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> hill.PeriodicSystem``, picklable for the scan's
        process pool.  Optional methods: ``label(boundary) -> str`` names
        each curve, ``hints(x_range, y_range)`` returns predicted zone
        points ``(x, y)`` (checked for zones narrower than the scan), and
        ``axes`` the two axis names.
    x_range, y_range : (float, float)
        ``(lo, hi)`` of each parameter.
    names : (str, str), optional
        Axis names; default ``factory.axes`` or ``("x", "y")``.
    settings : TraceSettings, optional
        Scan size, chord tolerance, step bounds, certification rate.
    method : {"hill", "monodromy"}
        Analyzer of the scan and of the certifying analyses.
    tol : float
        Accuracy requested of each full Floquet analysis.
    options : mapping, optional
        Further analyzer keyword arguments.
    executor : concurrent.futures.Executor, optional
        Runs the scan and the batches of full analyses (certification,
        hint samples); default a process pool over all cores, shut down on
        return.
    progress : bool
        Progress lines on stderr (off by default: library calls print
        nothing).
    labeler : callable, optional
        ``labeler(boundary) -> str``; overrides the factory's ``label``.

    Returns
    -------
    BoundaryList
        The curves, with ``scan``, ``evaluations`` (full analyses),
        ``timings``, ``info`` and ``unstable(x, y)``.

    Raises
    ------
    ValueError
        On an empty range or bad settings.
    """
    from ..chart import _chart

    check_method(method)
    settings = settings or TraceSettings()
    if not isinstance(settings, TraceSettings):
        raise ValueError(f"settings must be a TraceSettings, got {type(settings).__name__}")
    try:
        (x0, x1), (y0, y1) = (tuple(float(v) for v in x_range), tuple(float(v) for v in y_range))
    except (TypeError, ValueError):
        raise ValueError(f"ranges must be (lo, hi) pairs of numbers, got {x_range!r}, {y_range!r}") from None
    if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(y0) and math.isfinite(y1)
            and x1 > x0 and y1 > y0):
        raise ValueError(f"ranges must be increasing finite (lo, hi) pairs, got {x_range!r}, {y_range!r}")
    if names is None:
        names = tuple(getattr(factory, "axes", None) or ("x", "y"))
    options = dict(options or {})
    nx, ny = (int(n) for n in settings.scan)

    t_start = time.perf_counter()
    own = executor is None
    workers = default_workers() if own else (getattr(executor, "_max_workers", None) or default_workers())
    if own:
        executor = (SerialExecutor() if workers == 1
                    else ProcessPoolExecutor(max_workers=workers, initializer=_die_with_parent))
    try:
        # one chunk per scan row: each row is one warm-started chain (the default
        # chunking of 225 points starts 57 of them cold)
        scan, scan_results = _chart(factory, (names[0], np.linspace(x0, x1, nx)), (names[1], np.linspace(y0, y1, ny)),
                                    method, executor, None, progress, tol, options, nx, keep_results=True)
        t_scan = time.perf_counter() - t_start
        origin, scale = np.array([x0, y0]), np.array([x1 - x0, y1 - y0])
        probe = Probe(factory, method, tol, options, scale)
        tracer = _Tracer(factory, origin, scale, probe, settings)
        # the scan's analyses are the seeds' ends: kept under the keys the seeds'
        # unit coordinates give back (scan_edges), not run again
        zx = (scan.x - scan.x[0]) / (scan.x[-1] - scan.x[0])
        zy = (scan.y - scan.y[0]) / (scan.y[-1] - scan.y[0])
        for (iy, ix), result in np.ndenumerate(scan_results):
            probe.adopt(tracer.point(np.array([zx[ix], zy[iy]])), result)
        tracer.executor, tracer.workers = (None if isinstance(executor, SerialExecutor) else executor), workers
        seeds = _scan_seeds(scan)
        lines: dict = {"all": [], "bounding": []}
        traced = []
        repaired = 0
        with blas_threads_for(0):  # small dense solves: one BLAS thread, restored after
            lost_seeds = _trace_seeds(tracer, seeds, lines, traced, progress, t_start)
            if settings.hints:
                hinted = _hint_seeds(factory, tracer, (x0, x1), (y0, y1), (nx, ny), scan,
                                     [line for line, _ in lines["bounding"]])
                seeds += hinted
                lost_seeds += _trace_seeds(tracer, hinted, lines, traced, progress, t_start)
            tried: set = set()
            for _ in range(int(settings.repair_rounds)):
                missing = _parity_seeds(tracer, scan, [line for line, _ in lines["bounding"]], tried)
                if not missing:
                    break
                seeds += missing
                repaired += len(missing)
                lost_seeds += _trace_seeds(tracer, missing, lines, traced, progress, t_start)
        t_trace = time.perf_counter() - t_start - t_scan
        boundaries = []
        for eq, verts, ends in traced:
            pieces, status = _pieces(verts, ends)
            closed = ends == ("closed", "closed") and len(pieces) == 1 and len(pieces[0][0]) == len(verts)
            for idx, piece_ends in pieces:
                vs = [verts[i] for i in idx]
                boundaries.append(_boundary(eq, vs, [status[i] for i in idx], piece_ends, closed, origin, scale))
        boundaries = _labelled(boundaries, labeler, factory, tracer.executor)
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)

    # what the classifier will see: the returned curves, ends on the domain edge extended
    unit = [_extend_ends((b.points - origin) / scale) for b in boundaries]
    unexplained = len(_unexplained_edges(scan, unit))
    timings = {"scan": t_scan, "trace": t_trace, "wall": time.perf_counter() - t_start, "workers": workers}
    info = {"analyses": scan.evaluations + probe.evaluations, "scan_analyses": scan.evaluations,
            "factorisations": tracer.factorisations, "systems": tracer.systems,
            "seeds": len(seeds), "lost_seeds": lost_seeds, "unconverged": probe.unconverged,
            "parity_seeds": repaired, "unexplained_edges": unexplained}
    return BoundaryList(boundaries, scan, (x0, x1), (y0, y1), scan.evaluations + probe.evaluations, timings,
                        {**asdict(settings), "method": method, "tol": tol, **options}, info)


def _labelled(boundaries, labeler, factory, executor) -> list:
    """The boundaries with their labels: ``labeler``'s here, or the factory's ``label`` on the executor.

    A factory's labels each analyse the system at the curve's root (a
    cold analysis of some 15 ms for the driveline), so they run on the pool
    when there is one (the factory is picklable: the scan ran there); a
    ``labeler`` may be a local function and runs in this process.  A
    labelling problem must not lose the curves: it leaves that curve
    unlabelled, with a warning.
    """
    label = labeler or getattr(factory, "label", None)
    if label is None:
        return boundaries
    if labeler is None and executor is not None and len(boundaries) > 1:
        futures = [executor.submit(label, b) for b in boundaries]
        results = (f.result for f in futures)
    else:
        results = (functools.partial(label, b) for b in boundaries)
    out = []
    for b, get in zip(boundaries, results):
        try:
            out.append(b.with_label(get()))
        except Exception as exc:
            warnings.warn(f"could not label a boundary: {exc}", RuntimeWarning, stacklevel=3)
            out.append(b)
    return out


def _trace_seeds(tracer, seeds, lines, traced, progress, t_start) -> int:
    """Trace from every seed not yet explained by a traced curve; returns the seeds lost.

    ``lines`` holds two lists of unit-square polylines: ``"all"`` (whole
    traced curves, for seeds that converge onto one already traced) and
    ``"bounding"`` (pieces that bound the unstable set, with their vertices:
    only these explain a change of verdict on a scan edge, a curve inside
    another zone does not).

    The seeds are worked in passes.  Within a pass each traced curve's
    certifying analyses run on the executor while the next curves are
    traced; a seed whose edge a curve of the same pass crosses waits for the
    next pass, when that curve is certified and its bounding pieces known.
    Every decision depends on the order of the seeds only, never on which
    analysis finishes first.
    """
    lost_seeds = 0
    queue = list(seeds)
    while queue:
        pending, deferred = [], []
        for item in queue:
            if isinstance(item, tuple):
                wa, wb = item
                edge = (np.array([wa]), np.array([wb]))
                bounding = [line for line, _ in lines["bounding"]]
                if bounding and _crossing_count(*edge, bounding)[0] % 2 == 1:
                    continue  # the verdict change on this edge is explained by a traced curve
                fresh = [lines["all"][traced.index(curve)] for curve, _ in pending]
                if fresh and _crossing_count(*edge, fresh)[0] > 0:
                    deferred.append(item)  # decided once this pass's curves are certified
                    continue
                v0 = tracer.seed(wa, wb)
                if v0 is None:
                    lost_seeds += 1
                    continue
            else:
                v0 = item  # a real curve started where a complex branch met the real axis
            on = _traced_under(v0, lines, traced)
            if on and isinstance(item, tuple) and all(_covered_beside(curve, v0) for curve in on):
                # the seed's verdict change is not that curve's, which is covered there (another
                # exponent unstable): the boundary is a nearly coincident curve of that other
                # exponent, which the seed missed for the one unstable at its far end
                tight = tracer.tighten(wa, wb)
                v0 = None if tight is None else tracer.seed(*tight)
                if v0 is None or _traced_under(v0, lines, traced):
                    continue
            elif on:
                continue  # the seed converged onto a curve already traced
            eq, verts, ends = tracer.trace(v0)
            curve = (eq, verts, ends)
            lines["all"].append(_extend_ends(np.array([v.w[:2] for v in verts])))
            traced.append(curve)
            pending.append((curve, tracer.certify_submit(verts)))
            if progress:
                sys.stderr.write(f"trace: {len(verts)} points ({eq.kind}), ends {ends}, "
                                 f"{time.perf_counter() - t_start:.1f} s\n")
        switched, corners = [], []
        for (eq, verts, _), handle in pending:
            tracer.certify_finish(eq, verts, handle)
        tracer.refine_corners([(eq, verts) for (eq, verts, _), _ in pending])
        for curve, handle in pending:
            eq, verts, ends = curve
            # where the curve runs on a bounding curve traced before (two degenerate
            # exponents crossing together), that stretch is one boundary, counted once
            poly = np.array([v.w[:2] for v in verts])
            for line, other in lines["bounding"]:
                close = _distance_to_polyline(poly, line) < SHARED
                for v in (verts[i] for i in np.flatnonzero(close)):
                    if not v.data.get("shared") and _same_side(other, v):
                        v.data["shared"] = True
            # a curve that comes back along itself: the boundaries of two nearly
            # degenerate exponents, joined by the follower where their angles meet
            # (Fig. 5(f), (f_phi+f2)/2: the two bending planes' tongues, 1e-5 apart)
            for run, k in _self_runs(poly):
                i = int(run[len(run) // 2])
                if _one_boundary(tracer, poly[i], _tangent_at(poly, i), poly[:k + 1], poly[k + 1:],
                                 [line for line, _ in lines["bounding"]]):
                    for j in run:
                        verts[j].data["shared"] = True
            pieces, status = _pieces(verts, ends)
            lines["bounding"] += [(_extend_ends(np.array([verts[i].w[:2] for i in idx])), [verts[i] for i in idx])
                                  for idx, _ in pieces]
            switched += tracer.switch(eq, verts, ends)
            corners += _corner_seeds(verts, status)
        queue = switched + corners + deferred
    return lost_seeds


#: A seed this close (unit square) to the zero set of a traced curve's own
#: equation lies on that curve: far above the corrector's 1e-10 and the
#: truncation differences of two equations, far below the gap between two
#: distinct nearby curves that matters (the two nearly degenerate whirl
#: curves of the driveline lie ~1e-4 apart).
SAME_CURVE = 1e-7

#: Two null vectors whose coordinate-energy vectors have a cosine above this
#: describe the same Floquet solution (a rounding-level difference gives 1;
#: the driveline's two bending planes, or two different zones' modes, are far
#: below).
SAME_MODE = 0.9


def _corner_seeds(verts, status) -> list:
    """Seed edges where a curve enters another zone: from its last uncovered vertex to the first covered one.

    At the uncovered end every other exponent is stable, at the covered end
    one is not: that zone's boundary crosses the step between them (the
    step bisected to ``CORNER_RESOLUTION``).  It is traced from there unless
    it already is; so a zone that the scan never saw (one plane's tongue
    beside its nearly degenerate partner's) is completed from its corner.
    """
    out = []
    for i in range(len(verts) - 1):
        a, b = status[i], status[i + 1]
        if (a == COVERED) == (b == COVERED) or None in (a, b):
            continue
        free, covered = (verts[i], verts[i + 1]) if b == COVERED else (verts[i + 1], verts[i])
        if covered.data.get("status", (None,))[0] != COVERED:
            continue  # only where the covered vertex was itself certified so
        out.append((tuple(free.w[:2]), tuple(covered.w[:2])))
    return out


def _traced_under(v0, lines, traced) -> list:
    """The traced curves the solved seed ``v0`` lies on (within ``DUPLICATE``, the same zero set and mode)."""
    kind = v0.data["eq"].kind
    return [curve for line, curve in zip(lines["all"], traced)
            if _distance_to_polyline(v0.w[None, :2], line)[0] < DUPLICATE and _same_curve(curve, v0, kind)]


def _covered_beside(curve, v0) -> bool:
    """Is the traced ``curve`` covered (inside another zone) at its vertex nearest ``v0``?

    An uncertified vertex takes the status of its nearest certified one
    along the curve, as in :func:`_pieces`.
    """
    verts = curve[1]
    k = int(np.argmin([float(np.linalg.norm(v.w[:2] - v0.w[:2])) for v in verts]))
    for j in sorted(range(len(verts)), key=lambda j: abs(j - k)):
        status = verts[j].data.get("status", (None,))[0]
        if status is not None:
            return status == COVERED
    return False


def _nearest_vertex(verts, v0):
    d = [float(np.linalg.norm(v.w[:2] - v0.w[:2])) for v in verts]
    return verts[int(np.argmin(d))]


def _vertex_beside(verts, v0):
    """The vertex of ``verts`` (a polyline) beside ``v0``: an end of the polyline's segment nearest to it.

    Not the nearest vertex outright: where the polyline takes long steps
    (0.05 of the unit square along the right side of the driveline's f1
    tongue on Fig. 4(d)), the nearest vertex can lie on another part of the
    curve (the tongue's left side, 0.01 away across it) whose exponent has
    its unstable side the other way.
    """
    if len(verts) == 1:
        return verts[0]
    d, t = _segment_distances(np.asarray(v0.w[:2], float)[None], np.array([v.w[:2] for v in verts]))
    m = int(np.argmin(d[0]))
    return verts[m] if t[0, m] <= 0.5 else verts[m + 1]


def _runs(index):
    """Runs of consecutive integers in a sorted index array."""
    return np.split(index, np.flatnonzero(np.diff(index) > 1) + 1) if index.size else []


def _tangent_at(poly, i: int):
    """Unit tangent of a polyline at its vertex ``i`` (central difference), or None."""
    t = poly[min(i + 1, len(poly) - 1)] - poly[max(i - 1, 0)]
    norm = float(np.linalg.norm(t))
    return t / norm if norm > 0 else None


def _self_runs(poly):
    """Runs of vertices lying within ``SHARED`` of the same polyline's earlier part, for ``SELF_GAP`` or more.

    The earlier part of vertex ``j`` ends ``SELF_GAP`` of arc length before
    it.  Returns ``(run, k)`` pairs: the run's vertex indices, and the end
    vertex of the earlier segment nearest to the run's middle vertex (the
    polyline up to ``k`` is the part the run lies beside, the rest the
    part that holds the run).
    """
    n = len(poly)
    if n < 3:
        return []
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    d = _segment_distances(poly, poly)[0]  # (vertex, segment)
    earlier = arc[1:][None, :] <= arc[:, None] - SELF_GAP  # segment m ends SELF_GAP before vertex j
    d = np.where(earlier, d, np.inf)
    out = []
    for run in _runs(np.flatnonzero(d.min(axis=1) < SHARED)):
        if _runs_together(poly, run):
            i = int(run[len(run) // 2])
            out.append((run, int(np.argmin(d[i])) + 1))
    return out


def _runs_together(poly, run) -> bool:
    """Do the vertices ``run`` of ``poly`` (each within ``SHARED`` of another curve) run together with it?

    At least ``RUN_VERTICES`` vertices and ``SELF_GAP`` of arc length.
    """
    arc = float(np.linalg.norm(np.diff(poly[run[0]:run[-1] + 1], axis=0), axis=1).sum())
    return len(run) >= RUN_VERTICES and arc >= SELF_GAP


def _one_boundary(tracer, w, t, line, own, bounding):
    """Are the part ``own`` of a curve at ``w`` (unit tangent ``t``) and the part ``line`` beside it one boundary?

    For a curve that comes back along itself (:func:`_self_runs`).  Decided
    by two full analyses, ``SIDE_STEP`` either side of ``own`` along its
    normal: the verdict changes once across the pair where it is one
    boundary (two nearly degenerate exponents crossing together), and not
    at all where the two are the sides of a sliver between them (or of a
    tongue), each a boundary.  On Fig. 5(f) the follower joined the tongue
    boundaries of the two bending planes' ``(f_phi+f2)/2`` zones (1e-5
    apart, angles 0.234 and 0.201 at the domain edge) into one curve that
    comes back along itself.  The test between two different curves is
    :func:`_same_side` (by the exponents' sensitivities), which does not
    apply here: the sensitivities along that curve were 1e-3 of their size
    elsewhere and of either sign, the parts were compared with nothing,
    both were kept, their crossings cancelled in every parity count, and
    the classifier was wrong in 16% of a 61 x 31 grid beside them.  (The
    verdict test in place of the sensitivities between different curves was
    tried and not kept: on Fig. 5(a) it took pieces that meet end to end,
    or cross, for one boundary, and the scan edges left unexplained went
    from 2 to 6.)

    ``bounding`` are the other bounding polylines, none of which may pass
    between the test points.  None when the test cannot decide: an
    analysis that decides nothing, a test point not clear of both curves,
    or another curve between the test points.
    """
    if t is None or len(line) < 2 or len(own) < 2:
        return None
    n = np.array([-t[1], t[0]])
    ends = [np.clip(w + sign * SIDE_STEP * n, 0.0, 1.0) for sign in (1.0, -1.0)]
    pair = np.array(ends)
    if min(_distance_to_polyline(pair, line).min(), _distance_to_polyline(pair, own).min()) < SHARED:
        return None  # a test point next to one of the two curves (a tip, a turn, the domain edge)
    segment = (pair[:1], pair[1:])
    if (_crossing_count(*segment, [own])[0] != 1 or _crossing_count(*segment, [line])[0] != 1
            or (bounding and _crossing_count(*segment, bounding)[0] != 0)):
        return None  # the pair is not alone between the test points
    verdicts = [_verdict(tracer.analyse(w)) for w in ends]
    if None in verdicts:
        return None
    return verdicts[0] != verdicts[1]


def _same_side(piece, v0) -> bool:
    """Whether ``v0`` and the bounding ``piece`` (its vertices) beside it have their unstable side the same way.

    Two bounding curves that run together this way are one boundary (two
    nearly degenerate exponents crossing together, as the driveline's two
    bending planes near zero misalignment); the two sides of a narrow
    tongue face each other instead.  Decided by the exponents'
    sensitivities (a positive dot product); undecided (a Jordan block,
    where the sensitivity is not finite) counts as not the same.  The
    sensitivity is the piece's own, never that of a covered part of its
    curve: beside the stable sliver between the driveline's two f1 tongues
    (Fig. 4(d), 7-8.5 deg, 2e-4 wide in f0) the curve of the sliver's left
    side comes back, covered, along its right side, and the right side was
    taken for the same boundary and dropped.
    """
    sa, sb = _vertex_beside(piece, v0).sensitivity, v0.sensitivity
    if sa is None or sb is None or not (np.all(np.isfinite(sa)) and np.all(np.isfinite(sb))):
        return False
    return float(np.dot(sa, sb)) > 0


def _same_curve(curve, v0, kind: str) -> bool:
    """Whether the vertex ``v0`` (of a crossing ``kind``) lies on the traced ``curve``'s zero set.

    The traced curve's equation, bordered at its vertex nearest ``v0``, is
    evaluated at ``v0``; its first-order distance to that zero set,
    ``|J^+ F|``, must be below ``SAME_CURVE``.  For a complex crossing the
    frequency is taken modulo 1 and up to sign (the same pair folded
    otherwise).  That zero set is where ``T`` is singular, which holds every
    exponent's crossing; the null vectors must also describe the same
    solution (:func:`_coordinate_energy`).
    """
    eq, verts, _ = curve
    if eq.kind != kind:
        return False
    vk = _nearest_vertex(verts, v0)
    if vk.J is None or vk.x is None:
        return True
    w = np.array(v0.w, float)
    if eq.kind == "complex":
        cands = [t + k for t in (w[2], -w[2]) for k in (-1, 0, 1)]
        w[2] = min(cands, key=lambda t: abs(t - vk.w[2]))
    e = eq.evaluate(w, eq.borders_from(vk))
    if not np.all(np.isfinite(e.F)):
        return False
    step = np.linalg.lstsq(vk.J, e.F, rcond=None)[0]
    if not float(np.linalg.norm(step)) < SAME_CURVE:
        return False
    # on the zero set of det T, which holds every exponent's crossing: the same
    # exponent only if the null vectors put their energy in the same coordinates
    return float(np.dot(_coordinate_energy(vk), _coordinate_energy(v0))) > SAME_MODE


def _coordinate_energy(v) -> np.ndarray:
    """Unit vector of the null vector's energy per coordinate, summed over harmonics.

    Blind to harmonic shifts and to conjugation, so it compares two
    representations of one Floquet solution; the two bending planes of a
    nearly degenerate pair put their energy in different coordinates.
    """
    e = (np.abs(v.x.reshape(-1, v.op.n)) ** 2).sum(axis=0)
    return e / np.linalg.norm(e)


def _boundary(eq, verts, status, ends, closed, origin, scale) -> Boundary:
    pts = np.array([origin + scale * v.w[:2] for v in verts])
    if eq.kind == "+1":
        thetas = np.zeros(len(verts))
    elif eq.kind == "-1":
        thetas = np.full(len(verts), math.pi)
    else:
        thetas = np.abs(np.array([v.w[2] for v in verts])) * 2 * math.pi
    certified = np.array([s == CERTIFIED and "status" in v.data for v, s in zip(verts, status)])
    errors = np.array([v.data["status"][1] if "status" in v.data else math.nan for v in verts])
    sens = np.array([v.sensitivity if v.sensitivity is not None else (math.nan, math.nan) for v in verts])
    code = CROSSINGS.index(eq.kind)
    return Boundary(points=pts, crossing=eq.kind, theta=float(np.median(thetas)), closed=closed, ends=ends,
                    crossings=np.full(len(verts), code, np.int8), thetas=thetas, certified=certified,
                    errors=errors, sensitivity=sens, info={"harmonics": eq.N})


def _scan_seeds(scan) -> list:
    """Scan edges with a change of verdict: (stable end, unstable end)."""
    return [(a, b) if scan.stable[ia] else (b, a) for a, b, _, ia, _ in scan_edges(scan)]


#: A seed closer than this (unit square) to a traced polyline is on that curve
#: (a few chord deviations: the polyline is a chord approximation).
DUPLICATE = 4 * TraceSettings.chord

#: A vertex this close (unit square) to an earlier bounding curve, with its
#: unstable side the same way, is on the same boundary (two chord
#: deviations: the polylines' own error).
SHARED = 2 * TraceSettings.chord

#: Distance (unit square) from a curve to the points whose verdicts decide
#: whether it and a bounding curve beside it are one boundary
#: (:func:`_one_boundary`): three times ``SHARED``, so that both points lie
#: at least ``SHARED`` clear of two curves that run within ``SHARED`` of
#: each other.
SIDE_STEP = 3 * SHARED

#: Arc length (unit square) and vertices that make a curve that comes back
#: within ``SHARED`` of itself "run together" with its earlier part
#: (:func:`_runs_together`): the corner resolution, about seven test steps,
#: and five vertices (on Fig. 5(f) the stretch is 138 vertices; where a
#: curve only turns or crosses near itself, one to three).  ``SELF_GAP`` is
#: also the arc length before a vertex where the earlier part of its curve
#: begins (:func:`_self_runs`), so that the test at a run's middle is far
#: from the turn that joined the two parts.
SELF_GAP = CORNER_RESOLUTION
RUN_VERTICES = 5

#: Offsets (in scan spacings) sampled along x around a predicted zone.
HINT_OFFSETS = (0.0, 1 / 16, -1 / 16, 1 / 8, -1 / 8, 1 / 4, -1 / 4)


#: Bisections along an unexplained scan edge before it is given up: from a
#: scan spacing (1/24 of the axis) to a millionth of it, 4e-8 of the axis,
#: where the stable sliver between the driveline's nearly degenerate f1
#: tongues is 5e-5 of the axis wide at 7 deg (2e-4 in f0, Fig. 4(d)) and
#: closes to nothing at its tip.  The bisection stops as soon as no traced
#: curve lies inside its bracket (8-10 steps there).
PARITY_BISECTIONS = 20


def _unexplained_edges(scan, lines, skip=frozenset()) -> list:
    """Scan edges whose verdicts the polylines ``lines`` (unit square) do not explain.

    An edge is explained when the curves cross it an odd number of times
    between different verdicts, or an even number between equal ones.
    Edges with a failed end, and those in ``skip``, are left out.

    Returns
    -------
    list of tuple
        ``((ia, ib), a, b)``: the ends' ``(iy, ix)`` indices and unit coordinates.
    """
    edges = [e for e in scan_edges(scan, changed=False) if (e[3], e[4]) not in skip]
    if not edges:
        return []
    odd = _crossing_count(np.array([e[0] for e in edges]), np.array([e[1] for e in edges]), lines) % 2 == 1
    return [((ia, ib), np.array(za), np.array(zb)) for (za, zb, _, ia, ib), flips in zip(edges, odd)
            if flips == (bool(scan.stable[ia]) == bool(scan.stable[ib]))]


def _parity_seeds(tracer: _Tracer, scan, lines, tried: set) -> list:
    """Seed edges of boundaries missing on scan edges the traced curves do not explain.

    On a scan edge from ``a`` to ``b`` the traced bounding curves predict
    each point's verdict: ``a``'s, flipped at every crossing.  Where that
    prediction misses ``b``'s verdict (:func:`_unexplained_edges`), the
    disagreement ``D(x)`` between the analysis at ``x`` and the prediction
    is 0 at ``a`` and 1 at ``b``, and it changes only where a boundary is
    missing (or misplaced).  The edge is bisected on ``D`` until no traced
    curve crosses the bracket: then the verdicts at its ends differ, and the
    bracket is a seed edge ``(stable, unstable)``.  A bracket that closes
    onto a traced crossing (a misplaced curve, not a missing one) gives no
    seed.  An edge that gave no seed is not tried again (``tried`` holds
    them); one that did is checked again in the next round, as the curve
    traced from it may end before it explains the edge.
    """
    edges = []
    for key, wa, wb in _unexplained_edges(scan, lines, tried):
        va, vb = bool(scan.stable[key[0]]), bool(scan.stable[key[1]])
        # D(lo) = 0, D(hi) = 1, with their verdicts (the scan's at the ends, not analysed again)
        edges.append({"key": key, "wa": wa, "va": va, "lo": wa, "hi": wb, "v_lo": va, "v_hi": vb, "seed": None})
    # the edges are bisected together, one midpoint each a round, so that a
    # round's analyses run on the executor as one batch; seeds in edge order
    active = list(edges)
    for _ in range(PARITY_BISECTIONS):
        halves = []
        for e in active:
            lo, hi = e["lo"], e["hi"]
            if _crossing_count(lo[None], hi[None], lines)[0] == 0:
                if e["v_lo"] != e["v_hi"]:
                    e["seed"] = (tuple(lo), tuple(hi)) if e["v_lo"] else (tuple(hi), tuple(lo))
                continue
            halves.append((e, 0.5 * (lo + hi)))
        if not halves:
            break
        tracer.analyse_many([mid for _, mid in halves])
        active = []
        for e, mid in halves:
            r = tracer.analyse(mid)
            if r is None:
                continue
            predicted = e["va"] ^ bool(_crossing_count(e["wa"][None], mid[None], lines)[0] % 2)
            if r.stable == predicted:
                e["lo"], e["v_lo"] = mid, bool(r.stable)
            else:
                e["hi"], e["v_hi"] = mid, bool(r.stable)
            active.append(e)
    for e in edges:
        if e["seed"] is None:
            tried.add(e["key"])  # nothing to seed here; an edge that gave a seed is checked again next round
    return [e["seed"] for e in edges if e["seed"] is not None]


def _hint_seeds(factory, tracer: _Tracer, x_range, y_range, shape, scan, lines) -> list:
    """Seed edges around predicted zone points (zones narrower than the scan).

    The points are the factory's ``hints`` (sampled along ``x``), or for a
    factory without them the mean system's resonance conditions on the far
    edges (:func:`hill.trace.hints.mean_system_hints`, each sampled along
    its edge).  Each point is sampled at :data:`HINT_OFFSETS` (in scan
    spacings along its axis), one offset per round for every hint without
    an unstable sample yet, each round one batch of analyses.  Samples
    inside a zone already traced (by the scan and the traced pieces'
    crossings) are not analysed: they cannot show a new zone.  Around an
    unstable sample a stable point is sought outward along the same axis.
    """
    hints = getattr(factory, "hints", None)
    try:
        if hints is not None:
            points = [(float(hx), float(hy), 0) for hx, hy in hints(tuple(x_range), tuple(y_range))]
        else:
            from .hints import mean_system_hints

            points = mean_system_hints(factory, x_range, y_range)
    except Exception:  # hints are an optimisation; never fail on them
        return []
    spacing = [1.0 / (n - 1) for n in shape]
    unit = []
    for hx, hy, axis in points:
        u = (float(hx) - x_range[0]) / (x_range[1] - x_range[0])
        v = (float(hy) - y_range[0]) / (y_range[1] - y_range[0])
        if 0 <= u <= 1 and 0 <= v <= 1:
            unit.append((np.array([u, v]), int(axis)))
    if not unit:
        return []

    def moved(w, axis, d):
        out = np.array(w, float)
        out[axis] = float(np.clip(out[axis] + d, 0, 1))
        return tuple(out)

    pending = unit
    found = []
    for off in HINT_OFFSETS:
        if not pending:
            break
        ws = [moved(w, axis, off * spacing[axis]) for w, axis in pending]
        # a sample inside a traced zone cannot show a new one: only the others are analysed
        open_ = _parity_verdict(scan, lines, np.array(ws))
        tracer.analyse_many([w for w, o in zip(ws, open_) if o])
        still = []
        for (p, axis), w, o in zip(pending, ws, open_):
            r = tracer.analyse(w) if o else None
            if r is not None and not r.stable:
                found.append((w, axis))  # unstable where the traced curves say stable: an untraced zone
            else:
                still.append((p, axis))
        pending = still
    out = []
    for wb, axis in found:
        # a stable point on either side, stepping outward from the unstable one
        for sign in (1, -1):
            step = spacing[axis] / 32
            while step <= spacing[axis]:
                w = moved(wb, axis, sign * step)
                r = tracer.analyse(w)
                if r is not None and r.stable:
                    out.append((w, wb))
                    break
                if w[axis] in (0.0, 1.0):
                    break
                step *= 2
    return out
