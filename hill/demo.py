"""The main job: the paper's driveline, Hill and monodromy side by side, and its Fig. 4(d).

Run with ``python3 dev.py demo`` (or ``python -m hill.demo [OUTDIR]`` inside
the environment).  For the paper's driveline with c_d = 0.004 (the setting of
its Fig. 4(d)) it

1. prints the growth rate and verdict at the predicted resonance speeds and
   between them (5 degrees of offset misalignment), by Hill's method and by
   the time-domain monodromy matrix, with their timings and agreement;
2. prints the Eq. 28 resonance table (candidate speeds, kind, families) and
   writes it to ``OUTDIR/resonances.md``;
3. computes the Fig. 4(d) chart (shaft speed 0.05..4 against offset
   misalignment 0..10 degrees) on a coarse grid with both cores, traces its
   stability boundaries (row tracer, each boundary labelled from the Eq. 28
   predictor and the crossing exponent's eigenvector), and writes the chart
   with the traced curves and the predicted resonance speeds to
   ``OUTDIR/fig4d.png`` (data in ``OUTDIR/fig4d.npz``, curves in
   ``OUTDIR/fig4d_boundaries.csv``).

``OUTDIR`` defaults to ``out``.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .models import Driveline
from .solver import analyze

#: Shaft speeds shown: a subcritical point, the first torsion-bending zone
#: (f_phi + f1)/2, the bending-bending zone near f1, a point between zones,
#: and the second torsion-bending zone (f_phi + f2)/2.
SPEEDS = (0.3, 0.5625, 1.0, 1.5, 2.0625)

#: Fig. 4(d) domain: speeds f0 and offset misalignments (degrees).
FIG4D_F0 = (0.05, 4.0)
FIG4D_OFFSET = (0.0, 10.0)

#: Grid of the demo's Fig. 4(d) chart: speeds x misalignments (about half
#: a minute on two cores).
CHART_GRID = (80, 11)


def run(driveline: Driveline, speeds=SPEEDS, out=sys.stdout) -> list[dict]:
    """Analyse ``driveline`` at ``speeds`` by both methods and print a table.

    Parameters
    ----------
    driveline : Driveline
    speeds : sequence of float
        ND shaft speeds f0.
    out : file-like
        Where the table goes.

    Returns
    -------
    list of dict
        One record per speed with both results.
    """
    import floquet_ref

    rows = []
    print(f"{driveline!r}", file=out)
    print(
        f"{'f0':>7} | {'Hill growth':>12} {'N':>3} {'ms':>7} | {'DOP853 growth':>13} {'ms':>7} |"
        f" {'|diff|':>8} | verdict",
        file=out,
    )
    for f0 in speeds:
        system = driveline.system(f0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # reported in the table instead
            t = time.perf_counter()
            h = analyze(system, tol=1e-8)
            th = time.perf_counter() - t
            t = time.perf_counter()
            r = floquet_ref.analyze(system, rtol=1e-10, tol=1e-8)
            tr = time.perf_counter() - t
        diff = abs(h.growth_rate - r.growth_rate)
        verdict = "stable" if h.stable else "UNSTABLE"
        if h.stable != r.stable:
            verdict += " (methods disagree)"
        print(
            f"{f0:7.4f} | {h.growth_rate:+12.4e} {h.harmonics:3d} {th * 1e3:7.1f} |"
            f" {r.growth_rate:+13.4e} {tr * 1e3:7.1f} | {diff:8.1e} | {verdict}",
            file=out,
        )
        rows.append({"f0": f0, "hill": h, "monodromy": r, "hill_time": th, "monodromy_time": tr})
    return rows


def fig4d(out: Path, grid=CHART_GRID, progress: bool = True, trace=True):
    """The Fig. 4(d) chart with traced boundaries and predicted resonances.

    Parameters
    ----------
    out : pathlib.Path
        Output folder (created).
    grid : (int, int)
        Speeds and misalignment values.
    progress : bool
        Progress line on stderr.
    trace : bool or hill.TraceSettings
        Trace the boundaries (``True``: the default call of
        :func:`hill.trace_boundaries`; or give its settings); False for none.

    Returns
    -------
    (StabilityChart, ResonanceTable, list of Boundary)
    """
    from . import plotting
    from .chart import stability_chart
    from .models import Driveline, driveline_factory
    from .resonance import predict

    base = Driveline(c_d=0.004)
    table = predict(base, f0_range=FIG4D_F0, k_max=2)
    # marked on the chart: the sum-type zones and first-order principal zones
    # of distinct families (the paper's Eq. 29 speeds); the table lists all
    marks = [
        (row.f0, f"{row.formula}, {row.families}")
        for row in table.rows
        if row.kind == "sum" or (row.kind == "principal" and row.order == 1 and row.families != "torsion-torsion")
    ]
    factory = driveline_factory(base, x="f0", y="offset_deg")
    chart = stability_chart(
        factory,
        x=("f0", np.linspace(*FIG4D_F0, grid[0])),
        y=("offset_deg", np.linspace(*FIG4D_OFFSET, grid[1])),
        progress=progress,
    )
    boundaries = []
    if trace:
        from .trace import trace_boundaries

        settings = None if trace is True else trace
        boundaries = trace_boundaries(factory, FIG4D_F0, FIG4D_OFFSET, settings=settings, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    chart.save(out / "fig4d.npz")
    with open(out / "fig4d_boundaries.csv", "w") as fh:
        fh.write("boundary,label,crossing,f0,offset_deg\n")
        for i, b in enumerate(boundaries):
            for x, y in b.points:
                fh.write(f"{i},{b.label},{b.crossing},{x:.9g},{y:.9g}\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if boundaries:
        from .zones import panel_zones, traced_zones

        zones = traced_zones(boundaries, table)
        plotting.traced_figure([boundaries], [zones], panel_zones([zones]), ["unstable (traced), c_d = 0.004"],
                               "Fig. 4(d): tau = 0, c_d = 0.004 (traced boundaries; %d x %d grid beneath)" % grid,
                               grids=[chart], path=out / "fig4d.png")
    else:
        fig, ax = plt.subplots(figsize=(9, 4.5))
        plotting.plot_chart(chart, ax=ax, resonances=marks,
                            title="Fig. 4(d): tau = 0, c_d = 0.004 (Hill's method, %d x %d grid)" % grid)
        fig.tight_layout()
        fig.savefig(out / "fig4d.png", dpi=120)
        plt.close(fig)
    (out / "resonances.md").write_text(table.to_markdown() + "\n")
    return chart, table, boundaries


def main(argv: list[str] | None = None) -> int:
    """Run the main job; returns the process exit code."""
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else Path("out")
    d = Driveline.offset(5.0, c_d=0.004)
    run(d)
    print()
    t = time.perf_counter()
    chart, table, boundaries = fig4d(out)
    print("Eq. 28 resonance speeds, 0.05 < f0 < 4 (k <= 2):")
    print(table.to_markdown())
    print("\nTraced boundaries (label from the predictor and the eigenvector):")
    for b in boundaries:
        lo, hi = b.points[:, 0].min(), b.points[:, 0].max()
        print(f"  {b.label or '(unlabelled)':38s} {b.crossing:>8s}  f0 {lo:.3f}..{hi:.3f}, "
              f"from {b.points[:, 1].min():.2f} deg")
    evaluations = chart.evaluations + getattr(boundaries, "evaluations", 0)
    print(
        f"\nFig. 4(d): {evaluations} Floquet evaluations in {time.perf_counter() - t:.0f} s, "
        f"{chart.unstable_fraction():.1%} of the grid cells unstable, {int(chart.failed.sum())} failed "
        f"-> {out / 'fig4d.png'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
