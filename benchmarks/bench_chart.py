"""Benchmark: boundary tracing by the default call against grids and exact curves.

Measured in one run, each with its target (issue 11) printed as met or not:

* **Fig. 4(d)** (f0 0.05-4, offset misalignment 0-10 deg, c_d = 0.004,
  tau = 0) by ``hill.trace_boundaries(factory, range, range)``: wall time
  (target under 5 s on this 2-core machine); full Floquet analyses against
  a brute-force grid (400 x 100, or 100 x 25 with ``--quick``; target at
  least 50x fewer); the fraction of grid cells whose verdict disagrees with
  the traced regions (``BoundaryList.stable_mask``; target at most 0.2 %);
  and ``--check K`` traced points verified against the time-domain
  monodromy (``floquet_ref``, DOP853 at rtol 1e-10): the verdicts
  ``POINT_ACCURACY`` either side along the curve's normal, or at a tenth or
  a fiftieth of it (the tips of stable slivers narrower than the bracket),
  must differ (target: every checked point).
* **Mathieu** (q 0.5-5, a -2..10): every transition curve in the window,
  vertices within 1e-8 of ``scipy.special.mathieu_a/b``, chords within 1e-3,
  under 1 s.
* **Two-DOF** (``hill.models.TwoDofFactory``, omega 0.8-4.8, eps 0-0.6):
  every crossing of an 81 x 13 reference grid traced.

Run::

    .venv/bin/python benchmarks/bench_chart.py                 # 400 x 100 grid (~3-4 min on 2 cores)
    .venv/bin/python benchmarks/bench_chart.py --quick         # 100 x 25 grid
    .venv/bin/python benchmarks/bench_chart.py --grid-file fig4d_grid.npz   # make the grid once, reuse it
    .venv/bin/python benchmarks/bench_chart.py --trace-only    # no grid

The grid is the baseline: the same factory and tolerance, every cell a full
analysis, on all cores.  Not a test: timings depend on the machine and its
load; read the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import scipy.special as sp

import floquet_ref
import hill
from hill.chart import StabilityChart, stability_chart
from hill.models import MathieuFactory, TwoDofFactory, driveline_factory
from hill.sweep import SerialExecutor

#: Fig. 4(d) domain and damping.
F0_RANGE = (0.05, 4.0)
OFFSET_RANGE = (0.0, 10.0)
C_D = 0.004

#: Grid sizes (nx, ny) of the full and quick runs.
FULL_GRID = (400, 100)
QUICK_GRID = (100, 25)

#: Distance (in the (f0, deg) plane) to the true boundary asked of traced
#: points, and the step either side of a checked point: the issue's 1e-6.
POINT_ACCURACY = 1e-6

#: Half-widths of the monodromy brackets tried at a checked point, widest first.
BRACKETS = (POINT_ACCURACY, POINT_ACCURACY / 10, POINT_ACCURACY / 50)

MATHIEU = ((0.5, 5.0), (-2.0, 10.0))
MATHIEU_CURVES = [("a", 0), ("b", 1), ("a", 1), ("b", 2), ("a", 2), ("b", 3), ("a", 3)]
TWO_DOF = ((0.8, 4.8), (0.0, 0.6))


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def fig4d(args) -> dict:
    factory = driveline_factory(c_d=C_D)
    print(f"cores: {os.cpu_count()}; Fig. 4(d): f0 {F0_RANGE}, offset {OFFSET_RANGE} deg, c_d = {C_D}")
    t = time.perf_counter()
    traced = hill.trace_boundaries(factory, F0_RANGE, OFFSET_RANGE)
    wall = time.perf_counter() - t
    info, tm = traced.info, traced.timings
    print(f"traced (default call): {len(traced)} curves, {wall:.1f} s wall (scan {tm['scan']:.1f} s, "
          f"tracing {tm['trace']:.1f} s, labels {wall - tm['scan'] - tm['trace']:.1f} s); {info['analyses']} "
          f"full analyses ({info['scan_analyses']} in the scan), {info['factorisations']} banded "
          f"factorisations, {info['systems']} factory calls; {info['parity_seeds']} seeds from the parity check, "
          f"{info['unexplained_edges']} scan edges left unexplained")
    for b in traced:
        cert = b.errors[b.certified]
        print(f"  {len(b.points):4d} points  {b.crossing:>7}  ends {'/'.join(b.ends):12s} "
              f"f0 {b.x.min():.3f}..{b.x.max():.3f}  offset {b.y.min():.2f}..{b.y.max():.2f}  "
              f"certified {b.certified.sum()}/{len(b.points)} (bound {np.nanmax(cert) if cert.size else np.nan:.1e})"
              f"  {b.label}")
    print(f"target under 5 s: {_met(wall < 5)}")
    result = {"traced_seconds": wall, "analyses": info["analyses"], "curves": len(traced)}
    if args.check:
        failed, inconclusive, n, n_cert, corners = _check_points(factory, traced, args.check)
        print(f"accuracy: {n} traced points ({n_cert} certified) checked by the monodromy (DOP853, rtol "
              f"1e-10) +-{POINT_ACCURACY:.0e} (or +-{BRACKETS[1]:.0e}, +-{BRACKETS[2]:.0e}) along their normal: not bracketed {failed[0]} certified, "
              f"{failed[1]} uncertified, {corners} at a corner (two pairs on the axis); {inconclusive} "
              f"inconclusive (the reference's error does not settle a sign); target every point: "
              f"{_met(sum(failed) == 0 and inconclusive == 0)}")
        result.update(check_failed=sum(failed), check_failed_certified=failed[0],
                      check_inconclusive=inconclusive)
    if args.trace_only:
        return result
    nx, ny = QUICK_GRID if args.quick else FULL_GRID
    xs, ys = np.linspace(*F0_RANGE, nx), np.linspace(*OFFSET_RANGE, ny)
    if args.grid_file and os.path.exists(args.grid_file):
        chart = StabilityChart.load(args.grid_file)
        if chart.shape != (ny, nx):
            raise SystemExit(f"bench_chart: {args.grid_file} holds a {chart.shape} grid, not {(ny, nx)}")
        print(f"grid loaded from {args.grid_file} (made by this script in {chart.timings['wall']:.1f} s)")
    else:
        chart = stability_chart(factory, ("f0", xs), ("offset_deg", ys), progress=False)
        if args.grid_file:
            chart.save(args.grid_file)
    t_grid = chart.timings["wall"]
    disagree = float((traced.stable_mask(xs, ys) != chart.stable).mean())
    ratio = chart.evaluations / info["analyses"]
    print(f"grid: {nx} x {ny} = {chart.evaluations} analyses, {t_grid:.1f} s wall on "
          f"{chart.timings['workers']} workers, {int(chart.failed.sum())} failed points")
    print(f"grid / traced: {t_grid / wall:.1f}x wall, {ratio:.1f}x analyses (target 50x: {_met(ratio >= 50)})")
    print(f"cells whose verdict disagrees: {disagree:.2%} (target 0.2 %: {_met(disagree <= 0.002)})")
    result.update(grid_seconds=t_grid, grid_analyses=chart.evaluations, disagreement=disagree)
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = chart.plot(boundaries=traced)
        ax.figure.savefig(args.out + ".png", dpi=120, bbox_inches="tight")
        plt.close(ax.figure)
    return result


def _check_points(factory, traced, k):
    """Monodromy verdicts POINT_ACCURACY either side of ``k`` traced points, along the normal.

    The normal is that of the polyline at the point (its neighbours' chord,
    turned); the verdict is the sign of the reference's growth rate, and a
    point is inconclusive where the reference's own error estimate does not
    settle either sign.  Returns ``((not bracketed certified, not
    bracketed uncertified), inconclusive, checked, certified among them)``.
    """
    pts = [(b, i) for b in traced for i in range(1, len(b.points) - 1)]
    rng = np.random.default_rng(0)
    pick = [pts[i] for i in rng.choice(len(pts), size=min(k, len(pts)), replace=False)]
    failed, inconclusive, corners = [0, 0], 0, 0
    for b, i in pick:
        chord = b.points[i + 1] - b.points[i - 1]
        normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
        # a change of verdict between -h and +h for any h <= POINT_ACCURACY puts the
        # boundary within POINT_ACCURACY; the smaller brackets are for the tips of
        # stable slivers narrower than 2 POINT_ACCURACY (beside the f1 tongues near
        # f0 = 1, 6.5 deg: both sides unstable at 1e-6 and 1e-7, one stable at 2e-8)
        outcome = "same"
        for h in BRACKETS:
            verdicts, sure = [], True
            for sign in (-1, 1):
                x, y = b.points[i] + sign * h * normal
                r = floquet_ref.analyze(factory(x, y), tol=1e-10)
                # the boundary is growth rate 0; the verdict's offset STABILITY_TOL * omega
                # moves the verdict's own level set by that over |grad Re lam| (up to 3e-6
                # on the flattest driveline curves), so the sign of the growth rate decides
                sure = sure and abs(r.growth_rate) > r.error_estimate
                verdicts.append(r.growth_rate <= 0)
            if not sure:
                outcome = "inconclusive"
                break
            if verdicts[0] != verdicts[1]:
                outcome = "bracketed"
                break
        if outcome == "inconclusive":
            inconclusive += 1
        elif outcome == "same":
            if _at_corner(factory(*b.points[i])):
                corners += 1
            else:
                failed[0 if b.certified[i] else 1] += 1
    return tuple(failed), inconclusive, len(pick), sum(1 for b, i in pick if b.certified[i]), corners


def _at_corner(system) -> bool:
    """Whether two exponent pairs sit on the imaginary axis at once (two boundaries cross there).

    At such a point the boundary of the unstable set has a corner: a step
    along one curve's normal enters the other zone, and both verdicts are
    unstable, though the point is on the boundary.
    """
    r = hill.analyze(system, tol=1e-10)
    lam = r.exponents[np.abs(r.exponents.real) <= 1e-9 + 10 * r.error_estimate]
    # conjugate pairs count once: fold into theta in [0, omega / 2]
    theta = np.abs((lam.imag + 0.5 * r.omega) % r.omega - 0.5 * r.omega)
    return np.unique(np.round(theta / r.omega, 6)).size >= 2


def mathieu() -> dict:
    t = time.perf_counter()
    bl = hill.trace_boundaries(MathieuFactory(), *MATHIEU)
    wall = time.perf_counter() - t
    found: dict = {}
    worst_vertex = worst_chord = 0.0
    for b in bl:
        exact = {c: (sp.mathieu_a if c[0] == "a" else sp.mathieu_b) for c in MATHIEU_CURVES}
        errs = {c: float(np.max(np.abs(exact[c](c[1], b.x) - b.y))) for c in MATHIEU_CURVES}
        c = min(errs, key=errs.get)
        found[c] = found.get(c, 0) + 1
        s = np.linspace(0, 1, 9)[1:-1]
        P = b.points
        mids = (P[1:, None, :] * s[None, :, None] + P[:-1, None, :] * (1 - s[None, :, None])).reshape(-1, 2)
        worst_vertex = max(worst_vertex, errs[c])
        worst_chord = max(worst_chord, float(np.max(np.abs(exact[c](c[1], mids[:, 0]) - mids[:, 1]))))
    missing = [c for c in MATHIEU_CURVES if c not in found]
    print(f"Mathieu: {len(bl)} curves for {len(MATHIEU_CURVES)} exact ones (missing {missing or 'none'}, "
          f"repeated {[c for c, n in found.items() if n > 1] or 'none'}), {wall:.2f} s wall "
          f"(scan {bl.timings['scan']:.2f} s), {bl.info['analyses']} analyses")
    print(f"  vertices within {worst_vertex:.1e} of scipy (target 1e-8: {_met(worst_vertex < 1e-8)}), "
          f"chords within {worst_chord:.1e} (target 1e-3: {_met(worst_chord < 1e-3)}), "
          f"every curve: {_met(not missing)}, time target 1 s: {_met(wall < 1)}")
    return {"mathieu_seconds": wall, "mathieu_missing": len(missing), "mathieu_vertex": worst_vertex,
            "mathieu_chord": worst_chord}


def two_dof() -> dict:
    fac = TwoDofFactory()
    (x0, x1), (y0, y1) = TWO_DOF
    t = time.perf_counter()
    bl = hill.trace_boundaries(fac, *TWO_DOF)
    wall = time.perf_counter() - t
    xs, ys = np.linspace(x0, x1, 81), np.linspace(y0, y1, 13)
    grid = stability_chart(fac, ("omega", xs), ("eps", ys), executor=SerialExecutor(), progress=False)
    missed, total = bl.missed_crossings(grid)
    kinds = sorted({b.crossing for b in bl})
    print(f"2-DOF: {len(bl)} curves ({', '.join(kinds)}), {wall:.2f} s wall; {missed} of {total} grid crossings "
          f"not traced (target 0: {_met(missed == 0)})")
    return {"two_dof_seconds": wall, "two_dof_missed": missed, "two_dof_crossings": total}


def main(argv=None) -> int:
    """Run the benchmark; returns a process exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_GRID[0]} x {QUICK_GRID[1]} grid")
    ap.add_argument("--trace-only", action="store_true", help="skip the Fig. 4(d) grid")
    ap.add_argument("--grid-file", default=None,
                    help="load the grid from this .npz if it exists (else compute and save it there)")
    ap.add_argument("--check", type=int, default=20, help="traced points checked by the monodromy")
    ap.add_argument("--skip", nargs="*", default=(), choices=("fig4d", "mathieu", "two_dof"))
    ap.add_argument("--out", default=None, help="write results (JSON, PNG) with this prefix")
    args = ap.parse_args(argv)
    result = {}
    if "mathieu" not in args.skip:
        result.update(mathieu())
    if "two_dof" not in args.skip:
        result.update(two_dof())
    if "fig4d" not in args.skip:
        result.update(fig4d(args))
    if args.out:
        with open(args.out + ".json", "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
