"""Benchmark: the Fig. 4(d) chart as a brute-force grid against boundary tracing.

Fig. 4(d): f0 from 0.05 to 4, offset misalignment 0-10 degrees, c_d = 0.004,
tau = 0.  Prints wall time, Floquet evaluations and the fraction of grid
cells whose verdict disagrees with the one implied by the traced boundaries
(:meth:`hill.trace.BoundaryList.stable_mask`).

Run::

    .venv/bin/python benchmarks/bench_chart.py            # 400 x 100 grid (hours here)
    .venv/bin/python benchmarks/bench_chart.py --quick    # 80 x 20 grid
    .venv/bin/python benchmarks/bench_chart.py --trace-only

Not a test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from hill.chart import driveline_factory, stability_chart
from hill.trace import trace_boundaries

#: Fig. 4(d) domain and damping.
F0_RANGE = (0.05, 4.0)
OFFSET_RANGE = (0.0, 10.0)
C_D = 0.004

#: Grid sizes (nx, ny) of the full and quick runs.
FULL_GRID = (400, 100)
QUICK_GRID = (80, 20)

#: Coarse scan of the tracer.
TRACE_SCAN = (40, 6)


def main(argv=None) -> int:
    """Run the benchmark; returns a process exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_GRID[0]} x {QUICK_GRID[1]} grid")
    ap.add_argument("--trace-only", action="store_true", help="skip the grid")
    ap.add_argument("--cache", default=None, help="cache directory for the grid (resumable)")
    ap.add_argument("--out", default=None, help="write results (JSON, chart .npz, PNG) with this prefix")
    args = ap.parse_args(argv)

    factory = driveline_factory(c_d=C_D)
    nx, ny = QUICK_GRID if args.quick else FULL_GRID
    xs = np.linspace(*F0_RANGE, nx)
    ys = np.linspace(*OFFSET_RANGE, ny)
    print(f"cores: {os.cpu_count()}; Fig. 4(d): f0 {F0_RANGE}, offset {OFFSET_RANGE} deg, c_d = {C_D}")

    t = time.perf_counter()
    traced = trace_boundaries(factory, F0_RANGE, OFFSET_RANGE, scan=TRACE_SCAN)
    t_trace = time.perf_counter() - t
    print(f"traced: {len(traced)} boundaries, {traced.evaluations} evaluations "
          f"(scan {traced.scan.evaluations}), {t_trace:.1f} s wall "
          f"(scan {traced.timings['scan']:.1f} s, continuation {traced.timings['trace']:.1f} s)")
    for b in traced:
        print(f"  {len(b.points):4d} points  {b.crossing:>7}  ends {b.ends}  "
              f"f0 {b.x.min():.3f}..{b.x.max():.3f}  offset {b.y.min():.2f}..{b.y.max():.2f}  {b.label}")
    result = {"traced_seconds": t_trace, "traced_evaluations": traced.evaluations,
              "boundaries": len(traced), "grid": [nx, ny]}

    if not args.trace_only:
        t = time.perf_counter()
        chart = stability_chart(factory, ("f0", xs), ("offset_deg", ys), cache=args.cache)
        t_grid = time.perf_counter() - t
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


if __name__ == "__main__":
    sys.exit(main())
