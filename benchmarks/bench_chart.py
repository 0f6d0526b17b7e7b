"""Benchmark: the Fig. 4(d) chart as a brute-force grid against boundary tracing.

Fig. 4(d): f0 from 0.05 to 4, offset misalignment 0-10 degrees, c_d = 0.004,
tau = 0.  Prints wall time, Floquet evaluations and the fraction of grid
cells whose verdict disagrees with the one implied by the traced boundaries
(:meth:`hill.trace.BoundaryList.stable_mask`).

Run::

    .venv/bin/python benchmarks/bench_chart.py            # 400 x 100 grid (~11 min on 2 cores)
    .venv/bin/python benchmarks/bench_chart.py --quick    # 100 x 25 grid (~3-4 min)
    .venv/bin/python benchmarks/bench_chart.py --trace-only
    .venv/bin/python benchmarks/bench_chart.py --quick --grid-file grid.npz   # reuse a saved grid
    .venv/bin/python benchmarks/bench_chart.py --algorithm continuation       # the older tracer

Traced points are asked to be accurate to ``POINT_ACCURACY`` (1e-6) in the
parameter they were solved along, and ``--check K`` verifies K of them: the
indicator is evaluated again at tol = 1e-10 at +-1e-6 either side, and must
change sign (or the point counts as inconclusive where the reference's own
error estimate cannot settle a sign there).  Reported CPU seconds are the evaluations' own process time,
summed over workers: on a loaded machine the wall time is inflated, and
``cpu / workers`` is what an idle machine would need.

Not a test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from hill.chart import stability_chart
from hill.models import driveline_factory
from hill.trace import ROW_COLUMNS, ROW_SCAN_ROWS, ROW_SUBROWS, trace_boundaries

#: Fig. 4(d) domain and damping.
F0_RANGE = (0.05, 4.0)
OFFSET_RANGE = (0.0, 10.0)
C_D = 0.004

#: Grid sizes (nx, ny) of the full and quick runs.
FULL_GRID = (400, 100)
QUICK_GRID = (100, 25)

#: Coarse scan of the continuation tracer.
TRACE_SCAN = (40, 6)

#: Row tracer settings: (scan rows, rows between two scan rows) and regular
#: columns per scan row (the tracer's defaults), and the evaluation
#: tolerance of the tracing.
TRACE_ROWS = (ROW_SCAN_ROWS, ROW_SUBROWS)
TRACE_COLUMNS = ROW_COLUMNS
TRACE_TOL = 1e-6

#: Accuracy asked of, and checked on, traced points, in the units of the
#: corrected parameter (f0 for row roots, degrees for column roots): the
#: issue's 1e-6.
POINT_ACCURACY = 1e-6


def main(argv=None) -> int:
    """Run the benchmark; returns a process exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_GRID[0]} x {QUICK_GRID[1]} grid")
    ap.add_argument("--trace-only", action="store_true", help="skip the grid")
    ap.add_argument("--cache", default=None, help="cache directory for the grid (resumable)")
    ap.add_argument("--out", default=None, help="write results (JSON, chart .npz, PNG) with this prefix")
    ap.add_argument("--grid-file", default=None,
                    help="load the grid from this .npz if it exists (else compute and save it there)")
    ap.add_argument("--algorithm", default="rows", choices=("rows", "continuation"))
    ap.add_argument("--rows", type=int, nargs=2, default=TRACE_ROWS, metavar=("SCAN", "SUB"))
    ap.add_argument("--columns", type=int, default=TRACE_COLUMNS)
    ap.add_argument("--tol", type=float, default=TRACE_TOL, help="evaluation tolerance of the tracing")
    ap.add_argument("--xtol", type=float, nargs=2, default=None, metavar=("X", "Y"),
                    help="root tolerance of the tracing, fractions of the x and y ranges "
                         "(default: POINT_ACCURACY in each parameter's units)")
    ap.add_argument("--check", type=int, default=20, help="traced roots re-bracketed at tol=1e-8")
    args = ap.parse_args(argv)

    factory = driveline_factory(c_d=C_D)
    nx, ny = QUICK_GRID if args.quick else FULL_GRID
    xs = np.linspace(*F0_RANGE, nx)
    ys = np.linspace(*OFFSET_RANGE, ny)
    print(f"cores: {os.cpu_count()}; Fig. 4(d): f0 {F0_RANGE}, offset {OFFSET_RANGE} deg, c_d = {C_D}")

    xtol = tuple(args.xtol) if args.xtol else (POINT_ACCURACY / (F0_RANGE[1] - F0_RANGE[0]),
                                               POINT_ACCURACY / (OFFSET_RANGE[1] - OFFSET_RANGE[0]))
    t = time.perf_counter()
    if args.algorithm == "rows":
        traced = trace_boundaries(factory, F0_RANGE, OFFSET_RANGE, algorithm="rows", rows=tuple(args.rows),
                                  columns=args.columns, tol=args.tol, xtol=xtol)
    else:
        traced = trace_boundaries(factory, F0_RANGE, OFFSET_RANGE, scan=TRACE_SCAN, tol=args.tol)
    t_trace = time.perf_counter() - t
    cpu = traced.timings.get("evaluation_cpu")
    print(f"traced ({args.algorithm}, tol {args.tol:g}): {len(traced)} boundaries, {traced.evaluations} "
          f"evaluations (scan {traced.scan.evaluations}), {t_trace:.1f} s wall "
          f"(scan {traced.timings['scan']:.1f} s, rest {traced.timings['trace']:.1f} s)"
          + (f", {cpu:.1f} s evaluation CPU = {cpu / traced.timings['workers']:.1f} s per worker "
             f"(idle-machine estimate)" if cpu else ""))
    phases = traced.timings.get("phases")
    if phases:
        print("phases ended at: " + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items())
              + f"; labels and assembly {t_trace - max(phases.values()):.1f} s")
    print(f"settings: {traced.settings}")
    for b in traced:
        print(f"  {len(b.points):4d} points  {b.crossing:>7}  ends {b.ends}  "
              f"f0 {b.x.min():.3f}..{b.x.max():.3f}  offset {b.y.min():.2f}..{b.y.max():.2f}  {b.label}")
    result = {"traced_seconds": t_trace, "traced_evaluations": traced.evaluations,
              "traced_cpu": cpu, "boundaries": len(traced), "grid": [nx, ny]}
    if args.check:
        worst = _check_points(factory, traced, args.check)
        print(f"accuracy: {worst[3]} traced points re-bracketed at tol=1e-10, +-{worst[2]:.0e} along their "
              f"corrected parameter: {worst[0]} not bracketed, {worst[1]} inconclusive (the reference's "
              f"error estimate does not settle a sign)")
        result["check_failed"], result["check_inconclusive"] = worst[0], worst[1]

    if not args.trace_only:
        t = time.perf_counter()
        from hill.chart import StabilityChart

        if args.grid_file and os.path.exists(args.grid_file):
            chart = StabilityChart.load(args.grid_file)
            assert chart.shape == (ny, nx), "grid file has another shape"
            print(f"grid loaded from {args.grid_file} (computed in {chart.timings['wall']:.1f} s)")
        else:
            chart = stability_chart(factory, ("f0", xs), ("offset_deg", ys), cache=args.cache)
            if args.grid_file:
                chart.save(args.grid_file)
        t_grid = chart.timings["wall"]
        mask = traced.stable_mask(xs, ys)
        disagree = float((mask != chart.stable).mean())
        print(f"grid: {nx} x {ny} = {chart.evaluations} evaluations, {t_grid:.1f} s wall, "
              f"{chart.timings['evaluation']:.1f} s of evaluation on {chart.timings['workers']} workers "
              f"({chart.timings['evaluation'] / max(t_grid, 1e-9):.2f} cores busy), "
              f"{int(chart.failed.sum())} failed points")
        print(f"evaluations grid / traced: {chart.evaluations / traced.evaluations:.1f}x")
        print(f"cells whose verdict disagrees: {disagree:.2%}")
        result.update(grid_seconds=t_grid, grid_evaluations=chart.evaluations,
                      grid_busy_cores=chart.timings["evaluation"] / max(t_grid, 1e-9),
                      disagreement=disagree, failed=int(chart.failed.sum()))
        if args.out:
            chart.save(args.out + "_grid.npz")
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            ax = chart.plot(boundaries=traced)
            ax.figure.savefig(args.out + ".png", dpi=120, bbox_inches="tight")
            plt.close(ax.figure)
    if args.out:
        with open(args.out + ".json", "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


def _check_points(factory, traced, k):
    """Re-bracket ``k`` traced points at tol = 1e-10, +-POINT_ACCURACY along their corrected axis.

    Returns ``(not bracketed, inconclusive, d, points checked)``: a point is inconclusive when
    the reference's own error estimate does not settle the sign on one side
    (a boundary so flat that its root is not determined to ``d`` by any
    evaluation at that tolerance).
    """
    from hill.result import STABILITY_TOL
    from hill.sweep import evaluate_point

    pts = [(b, i) for b in traced for i in range(len(b.points))]
    rng = np.random.default_rng(0)
    pick = [pts[i] for i in rng.choice(len(pts), size=min(k, len(pts)), replace=False)]
    d = POINT_ACCURACY
    failed = inconclusive = 0
    for b, i in pick:
        x, y = b.points[i]
        axis = int(b.corrected[i])
        g, sure = [], True
        for sgn in (-1, 1):
            xx, yy = (x + sgn * d, y) if axis == 0 else (x, y + sgn * d)
            rec, _, res = evaluate_point(factory, xx, yy, "hill", 1e-10, {})
            g.append(rec[0] - STABILITY_TOL * res.omega)
            sure = sure and abs(g[-1]) > rec[4]
        if not sure:
            inconclusive += 1
        elif (g[0] > 0) == (g[1] > 0):
            failed += 1
    return failed, inconclusive, d, len(pick)


if __name__ == "__main__":
    sys.exit(main())
