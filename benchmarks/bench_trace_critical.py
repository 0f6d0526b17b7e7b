"""Critical-exponent tracer (``algorithm="critical"``) against exact curves, a grid, and the row tracer.

Measured in one run:

* Mathieu chart (q 0.5-5, a -2..10) by the default call: wall time,
  curves traced against the seven exact transition curves in the window,
  largest vertex and chord distance to ``scipy.special.mathieu_a/b``
  (issue targets: every curve, 1e-8, 1e-3, under 1 s);
* ``TwoDofFactory`` over omega 0.8-4.8, eps 0-0.6: crossings of an 81 x 13
  reference grid that no traced curve crosses (target: none);
* Fig. 4(d) (f0 0.05-4, offset 0-10 deg, c_d = 0.004) by the default call,
  with the row tracer run in the same process as the baseline (target:
  under 5 s); ``--skip-fig4d`` leaves it out.

Run: ``.venv/bin/python benchmarks/bench_trace_critical.py``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.special as sp

from hill.chart import stability_chart
from hill.continuation import trace_boundaries
from hill.continuation.results import _crossing_count, _extend_ends
from hill.models import MathieuFactory, TwoDofFactory, driveline_factory
from hill.sweep import SerialExecutor
from hill.trace import trace_boundaries as trace_classic

MATHIEU = ((0.5, 5.0), (-2.0, 10.0))
MATHIEU_CURVES = [("a", 0), ("b", 1), ("a", 1), ("b", 2), ("a", 2), ("b", 3), ("a", 3)]
TWO_DOF = ((0.8, 4.8), (0.0, 0.6))
FIG4D = ((0.05, 4.0), (0.0, 10.0))


def _exact(kind, r, q):
    return (sp.mathieu_a if kind == "a" else sp.mathieu_b)(r, q)


def mathieu() -> None:
    t = time.perf_counter()
    bl = trace_boundaries(MathieuFactory(), *MATHIEU)
    wall = time.perf_counter() - t
    found: dict = {}
    worst_vertex = worst_chord = 0.0
    for b in bl:
        errs = {c: float(np.max(np.abs(_exact(*c, b.x) - b.y))) for c in MATHIEU_CURVES}
        c = min(errs, key=errs.get)
        found[c] = found.get(c, 0) + 1
        s = np.linspace(0, 1, 9)[1:-1]
        P = b.points
        mids = (P[1:, None, :] * s[None, :, None] + P[:-1, None, :] * (1 - s[None, :, None])).reshape(-1, 2)
        worst_vertex = max(worst_vertex, errs[c])
        worst_chord = max(worst_chord, float(np.max(np.abs(_exact(*c, mids[:, 0]) - mids[:, 1]))))
    missing = [c for c in MATHIEU_CURVES if c not in found]
    print(f"Mathieu: {len(bl)} curves for {len(MATHIEU_CURVES)} exact ones (missing {missing or 'none'}, "
          f"repeated {[c for c, n in found.items() if n > 1] or 'none'}), {wall:.2f} s wall "
          f"(scan {bl.timings['scan']:.2f} s), {bl.info['analyses']} analyses, "
          f"{bl.info['factorisations']} factorisations")
    print(f"  vertices within {worst_vertex:.1e} of scipy (target 1e-8: {'met' if worst_vertex < 1e-8 else 'NOT met'}), "
          f"chords within {worst_chord:.1e} (target 1e-3: {'met' if worst_chord < 1e-3 else 'NOT met'}), "
          f"time target 1 s: {'met' if wall < 1 else 'NOT met'}")


def two_dof() -> None:
    fac = TwoDofFactory()
    (x0, x1), (y0, y1) = TWO_DOF
    t = time.perf_counter()
    bl = trace_boundaries(fac, *TWO_DOF)
    wall = time.perf_counter() - t
    xs, ys = np.linspace(x0, x1, 81), np.linspace(y0, y1, 13)
    grid = stability_chart(fac, ("omega", xs), ("eps", ys), executor=SerialExecutor(), progress=False)
    # curves that end on the domain edge are extended past it, as the classifier does,
    # so that grid edges lying on the domain edge count their crossing
    lines = [_extend_ends(np.column_stack([(b.x - x0) / (x1 - x0), (b.y - y0) / (y1 - y0)])) for b in bl]
    total = missed = 0
    for iy in range(ys.size):
        for ix in range(xs.size):
            for jy, jx in ((iy, ix + 1), (iy + 1, ix)):
                if jy >= ys.size or jx >= xs.size or grid.stable[iy, ix] == grid.stable[jy, jx]:
                    continue
                total += 1
                a = np.array([[(xs[ix] - x0) / (x1 - x0), (ys[iy] - y0) / (y1 - y0)]])
                b = np.array([[(xs[jx] - x0) / (x1 - x0), (ys[jy] - y0) / (y1 - y0)]])
                missed += int(_crossing_count(a, b, lines)[0] % 2 == 0)
    kinds = sorted({b.crossing for b in bl})
    print(f"2-DOF: {len(bl)} curves ({', '.join(kinds)}), {wall:.2f} s wall; {missed} of {total} grid crossings "
          f"not traced (target 0: {'met' if missed == 0 else 'NOT met'})")


def fig4d() -> None:
    fac = driveline_factory(c_d=0.004)
    t = time.perf_counter()
    bl = trace_boundaries(fac, *FIG4D)
    wall = time.perf_counter() - t
    t = time.perf_counter()
    rows = trace_classic(fac, *FIG4D, algorithm="rows", tol=1e-6, progress=False)
    wall_rows = time.perf_counter() - t
    ends = {}
    for b in bl:
        for e in b.ends:
            ends[e] = ends.get(e, 0) + 1
    print(f"Fig. 4(d): {len(bl)} pieces, ends {ends}, {wall:.1f} s wall ({bl.info['analyses']} analyses, "
          f"{bl.info['factorisations']} factorisations, {bl.info['lost_seeds']} seeds lost); "
          f"row tracer {wall_rows:.1f} s ({rows.evaluations} analyses): ratio {wall_rows / wall:.2f}x; "
          f"target 5 s: {'met' if wall < 5 else 'NOT met'}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-fig4d", action="store_true", help="leave out the Fig. 4(d) comparison (about a minute)")
    args = ap.parse_args(argv)
    mathieu()
    two_dof()
    if not args.skip_fig4d:
        fig4d()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
