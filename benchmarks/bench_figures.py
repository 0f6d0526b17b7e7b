"""Benchmark: every panel of ``hill figures`` from traced boundaries, against the grid panels of before, in one run.

The traced run is the call a user writes, ``hill.figures.make_figures(DIR)``
(every chart traced by the default :func:`hill.trace_boundaries`, one process
pool over both cores).  The baseline is what the panels were before: each
chart a brute-force ``60 x 16`` grid (the previous default resolution) by
:func:`hill.chart.stability_chart`, measured here on the charts of a few
panels (``--baseline-panels``) and scaled to the whole set by its number of
charts (printed as an estimate).  Also printed per panel: zones found, the
narrowest zone (at its widest traced extent: what a grid cell of the baseline
would have to resolve), and the label overlaps found by
:func:`hill.plotting.overlapping_texts` on the drawn panel.

Issue 12's targets: all panels in under 3 minutes on 2 cores; no overlapping
labels on any panel.

Run:  .venv/bin/python benchmarks/bench_figures.py [--out DIR] [--baseline-panels 4d 8a]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from hill.chart import stability_chart
from hill.figures import PANELS, _panels, draw_panel, make_figures
from hill.models import Driveline, driveline_factory
from hill.plotting import overlapping_texts
from hill.sweep import _die_with_parent, default_workers

#: The previous default grid of every chart.
BASELINE_GRID = (60, 16)

#: Issue 12's target for the whole set (seconds, 2 cores).
TARGET_SECONDS = 180.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="folder for the panels (default: a temporary one)")
    ap.add_argument("--baseline-panels", nargs="*", default=["4d", "8a"])
    ap.add_argument("--panels", nargs="*", default=None, help="subset of panels to trace (default: all)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = args.out or tempfile.mkdtemp(prefix="hill-figures-")
    names = args.panels or list(PANELS)
    model = Driveline()
    table = _panels(model)
    workers = default_workers()
    print(f"# hill figures from traced boundaries ({workers} workers)\n")
    with ProcessPoolExecutor(workers, initializer=_die_with_parent) as ex:
        t = time.perf_counter()
        results = make_figures(out, panels=names, model=model, executor=ex)
        traced_total = time.perf_counter() - t
        print("| panel | charts | seconds | zones | narrowest zone (f0) | analyses | label overlaps |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        overlaps = 0
        for name, r in results.items():
            if not r.boundaries:
                print(f"| {name} | whirl map | {r.seconds:.1f} | | | | |")
                continue
            fig, texts = draw_panel(r, model=model)
            bad = overlapping_texts(fig, texts)
            plt.close(fig)
            overlaps += bool(bad)
            widths = [z.x_hi - z.x_lo for z in r.key if z.x_hi > z.x_lo]
            analyses = sum(b.evaluations for b in r.boundaries)
            print(f"| {name} | {len(r.boundaries)} | {r.seconds:.1f} | {len(r.key)} | "
                  f"{min(widths) if widths else float('nan'):.2g} | {analyses} | {len(bad)} |")
        print(f"\nall {len(results)} panels traced and drawn: {traced_total:.1f} s "
              f"(target under {TARGET_SECONDS:.0f} s: {'met' if traced_total < TARGET_SECONDS else 'NOT met'}); "
              f"panels with overlapping labels: {overlaps} (target 0: {'met' if overlaps == 0 else 'NOT met'})")

        # baseline: the grid charts of a few panels, scaled by the number of charts
        charts, seconds = 0, 0.0
        for name in args.baseline_panels:
            panel = table[name]
            for fixed in panel.fixed:
                factory = driveline_factory(model, x="f0", y=panel.y, **fixed)
                t = time.perf_counter()
                stability_chart(factory, ("f0", np.linspace(*panel.f0_range, BASELINE_GRID[0])),
                                (panel.y, np.linspace(*panel.y_range, BASELINE_GRID[1])), executor=ex)
                seconds += time.perf_counter() - t
                charts += 1
        all_charts = sum(len(table[n].fixed) for n in names if n != "3")
        estimate = seconds / max(charts, 1) * all_charts
        traced_charts = sum(r.seconds for r in results.values() if r.boundaries)
        print(f"\nbaseline, {BASELINE_GRID[0]} x {BASELINE_GRID[1]} grids: {seconds:.1f} s for the {charts} charts of "
              f"panels {' '.join(args.baseline_panels)} ({seconds / max(charts, 1):.1f} s a chart); "
              f"the {all_charts} charts of these panels: about {estimate:.0f} s, "
              f"{estimate / max(traced_charts, 1e-9):.1f}x the traced panels' {traced_charts:.0f} s")
    print(f"\npanels in {out}")


if __name__ == "__main__":
    main()
