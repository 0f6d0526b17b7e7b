"""Benchmark: the structured Hill core against the dense path and DOP853, in one run.

Every ratio is measured in this run against a baseline measured in this run:
``floquet_ref.analyze`` (the DOP853 monodromy at its default rtol 1e-12) and
the dense eigen-decomposition (``hill.analyze(..., solver="dense")``, the
core before the structured solver).  Errors are the largest exponent error
against a dense Hill result at N = 16.

Cases (issue 10's targets, printed with a met / not met line each):

* 9-DOF random systems (natural frequencies 1 to 4, omega = 2, 3% modulation)
  with time-varying and with constant mass, tol 1e-8: cold, and warm-started
  from a point 1% away in one parameter (the modulation depth; the
  coefficient frequency is shown too);
* the driveline (5 deg offset, c_d = 0.004) at the demo's five speeds, cold,
  and warm along a speed sweep (steps of 1%);
* a 40 x 6 sweep of the paper's Fig. 4(d) chart (the work of charts and
  tracers), cold and warm-started along rows, against the dense path;
* the Mathieu 40 x 40 Ince-Strutt grid (q 0.5-5, a -2..10) as a sweep (each
  point warm-started from its row neighbour), with the wrong verdicts
  against scipy's ``mathieu_a`` / ``mathieu_b``, and the Koopman-Hill
  projection (:mod:`hill.koopman`) at the same truncations.

Run:  .venv/bin/python benchmarks/bench_core.py [--repeat 5] [--grid 40]
      .venv/bin/python benchmarks/bench_core.py --profile   (the phase table of docs/method.md)
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
from scipy.special import mathieu_a, mathieu_b

import floquet_ref
import hill
from hill import koopman
from hill.demo import SPEEDS
from hill.examples import mathieu, random_system
from hill.sweep import limit_blas_threads


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def err(result, truth, omega):
    return hill.exponent_distance(result.exponents, truth, omega)


def verdict(ok):
    return "met" if ok else "NOT met"


def nine_dof(repeat, seed):
    print("## 9-DOF random systems, tol 1e-8\n")
    print("| case | DOP853 | Hill dense | Hill structured, cold | warm, 1% in depth | warm, 1% in omega |")
    print("| --- | --- | --- | --- | --- | --- |")
    rows = []
    for vary_mass in (True, False):
        make = lambda depth=0.03, omega=2.0: random_system(
            np.random.default_rng(seed), 9, omega=omega, depth=depth, vary_mass=vary_mass
        )
        s = make()
        truth = hill.analyze(s, harmonics=16, solver="dense").exponents
        td, d = timed(lambda: floquet_ref.analyze(s, tol=1e-8), repeat)
        tx, x = timed(lambda: hill.analyze(s, tol=1e-8, solver="dense"), repeat)
        tc, c = timed(lambda: hill.analyze(s, tol=1e-8), repeat)
        warm = {}
        for name, s1 in (("depth", make(depth=0.0303)), ("omega", make(omega=2.02))):
            prev = hill.analyze(s1, tol=1e-8)  # the neighbour, solved once
            tw, w = timed(lambda: hill.analyze(s, tol=1e-8, guess=prev), repeat)
            warm[name] = (tw, w, err(w, truth, s.omega))
        label = "time-varying M" if vary_mass else "constant M"
        print(
            f"| {label} | {td * 1e3:.1f} ms, error {err(d, truth, s.omega):.0e} "
            f"| {tx * 1e3:.1f} ms ({td / tx:.1f}x) "
            f"| {tc * 1e3:.2f} ms ({td / tc:.1f}x; {tx / tc:.1f}x dense), error {err(c, truth, s.omega):.0e}, "
            f"{'+'.join(c.info['eigensolvers'])} "
            + "".join(
                f"| {tw * 1e3:.2f} ms ({td / tw:.1f}x), error {e:.0e}, {'+'.join(w.info['eigensolvers'])} "
                for tw, w, e in warm.values()
            )
            + "|"
        )
        rows.append((label, td, tc, warm["depth"][0]))
    print()
    for label, td, tc, tw in rows:
        print(
            f"- {label}: cold {td / tc:.1f}x DOP853 (target >= 5x: {verdict(td / tc >= 5)}), "
            f"{tc * 1e3:.2f} ms (target < 5 ms: {verdict(tc < 5e-3)}); warm {td / tw:.1f}x "
            f"(target >= 12x: {verdict(td / tw >= 12)}), {tw * 1e3:.2f} ms (target < 2 ms: {verdict(tw < 2e-3)})"
        )
    print()


def driveline(repeat):
    print("## Driveline, 5 deg offset, c_d = 0.004, tol 1e-8\n")
    print("| f0 | DOP853 | Hill dense | Hill structured, cold | warm along the speed sweep (f0 / 1.01 -> f0) |")
    print("| --- | --- | --- | --- | --- |")
    d = hill.Driveline.offset(5.0, c_d=0.004)
    cold_ok, warm_ok = [], []
    for f0 in SPEEDS:
        s = d.system(f0)
        prev = hill.analyze(d.system(f0 / 1.01), tol=1e-8)
        truth = hill.analyze(s, harmonics=16, solver="dense").exponents
        td, r = timed(lambda: floquet_ref.analyze(s, tol=1e-8), repeat)
        tx, x = timed(lambda: hill.analyze(s, tol=1e-8, solver="dense"), repeat)
        tc, c = timed(lambda: hill.analyze(s, tol=1e-8), repeat)
        tw, w = timed(lambda: hill.analyze(s, tol=1e-8, guess=prev), repeat)
        cold_ok.append(tc < 5e-3)
        warm_ok.append(tw < 2e-3)
        print(
            f"| {f0} | {td * 1e3:.1f} ms | {tx * 1e3:.1f} ms | {tc * 1e3:.2f} ms ({td / tc:.1f}x; {tx / tc:.1f}x dense), "
            f"error {err(c, truth, s.omega):.0e}, {'+'.join(c.info['eigensolvers'])} "
            f"| {tw * 1e3:.2f} ms ({td / tw:.1f}x), error {err(w, truth, s.omega):.0e}, {'+'.join(w.info['eigensolvers'])} |"
        )
    print(f"\n- cold under 5 ms at {sum(cold_ok)} of {len(SPEEDS)} speeds ({verdict(all(cold_ok))}); "
          f"warm under 2 ms at {sum(warm_ok)} of {len(SPEEDS)} ({verdict(all(warm_ok))})\n")


def chart_sweep(nx, ny, ys=None):
    F, Y = np.linspace(0.05, 4.0, nx), np.linspace(0.0, 10.0, ny) if ys is None else np.asarray(ys, float)
    ny = Y.size
    where = "offset 0-10 deg" if ys is None else f"offset {', '.join(f'{y:g}' for y in Y)} deg"
    print(f"## Fig. 4(d) chart as a sweep: {nx} x {ny} points, f0 0.05-4, {where}, c_d = 0.004, tol 1e-8\n")
    from hill.models import driveline_factory

    fac = driveline_factory(hill.Driveline(c_d=0.004), x="f0", y="offset_deg")
    systems = [[fac(f, y) for f in F] for y in Y]  # built once: the model is not what is timed
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        for solver, warm in (("dense", False), ("auto", False), ("auto", True)):
            t = time.perf_counter()
            stable, final, failed = [], {}, 0
            for row in systems:
                prev = None
                for s in row:
                    r = hill.analyze(s, tol=1e-8, solver=solver, guess=prev if warm else None)
                    prev = r if r.converged else None
                    stable.append(r.stable)
                    final[r.info["eigensolvers"][-1]] = final.get(r.info["eigensolvers"][-1], 0) + 1
                    failed += "structured-failed" in r.info["timings"]
            out[(solver, warm)] = ((time.perf_counter() - t) / (nx * ny), np.array(stable), final, failed)
    base, vd, _, _ = out[("dense", False)]
    print("| solver | per point | ratio to dense | verdicts differing from dense | last level solved by "
          "| points with a failed structured attempt |")
    print("| --- | --- | --- | --- | --- | --- |")
    for (solver, warm), (t, v, final, failed) in out.items():
        name = "dense" if solver == "dense" else ("structured, warm along rows" if warm else "structured, cold")
        print(f"| {name} | {t * 1e3:.2f} ms | {base / t:.1f}x | {(v != vd).sum()} | {final} | {failed} |")
    print()


def exact_stable(q, a):
    """Ince-Strutt verdict from scipy: stable bands (a_m, b_m+1)."""
    return any(mathieu_a(m, q) < a < mathieu_b(m + 1, q) for m in range(8))


def mathieu_grid(n):
    print(f"## Mathieu {n} x {n} grid (q 0.5-5, a -2..10), default tol 1e-10, as a sweep\n")
    Q = np.linspace(0.5, 5.0, n)
    A = np.linspace(-2.0, 10.0, n)
    exact = np.array([[exact_stable(q, a) for q in Q] for a in A])

    def sweep(**kw):
        stable = np.zeros_like(exact)
        harmonics = np.zeros(exact.shape, dtype=int)
        solvers = {}
        t = time.perf_counter()
        for i, a in enumerate(A):
            prev = None
            for j, q in enumerate(Q):
                opts = dict(kw)
                if prev is not None and kw.get("warm"):
                    opts["guess"] = prev
                opts.pop("warm", None)
                r = hill.analyze(mathieu(a, q), **opts)
                prev = r if r.converged else None
                stable[i, j] = r.stable
                harmonics[i, j] = r.harmonics
                for name in r.info["eigensolvers"]:
                    solvers[name] = solvers.get(name, 0) + 1
        return (time.perf_counter() - t) / exact.size, stable, harmonics, solvers

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        tx, sx, hx, _ = sweep(solver="dense")
        tc, sc, _, solc = sweep()
        tw, sw, _, solw = sweep(warm=True)
        # the same sweep batched: each column of the grid one hill.analyze_many call, warm-started from the last
        t = time.perf_counter()
        prev, cols = None, []
        for q in Q:
            prev = hill.analyze_many([mathieu(a, q) for a in A], guess=prev)
            cols.append([r.stable for r in prev])
        tb = (time.perf_counter() - t) / exact.size
        sb = np.array(cols).T
        t = time.perf_counter()
        sbc = np.array([r.stable for r in hill.analyze_many([mathieu(a, q) for a in A for q in Q])]).reshape(exact.shape)
        tbc = (time.perf_counter() - t) / exact.size
        # the call a user writes: a chart over both cores (its chunks of small systems batched)
        from hill.models import MathieuFactory

        t = time.perf_counter()
        chart = hill.stability_chart(MathieuFactory(), ("q", Q), ("a", A), tol=1e-10, progress=False)
        tch = (time.perf_counter() - t) / exact.size
        sch = np.asarray(chart.stable)
        t = time.perf_counter()
        sk = np.array([[np.max(koopman.exponents(mathieu(a, q), int(hx[i, j])).real) <= hill.STABILITY_TOL * 2.0
                        for j, q in enumerate(Q)] for i, a in enumerate(A)])
        tk = (time.perf_counter() - t) / exact.size
    print("| method | per point | wrong verdicts | levels solved |")
    print("| --- | --- | --- | --- |")
    print(f"| Hill dense | {tx * 1e3:.2f} ms | {(sx != exact).sum()} | |")
    print(f"| Hill structured, cold | {tc * 1e3:.2f} ms ({tx / tc:.1f}x) | {(sc != exact).sum()} | {solc} |")
    print(f"| Hill structured, warm along rows | {tw * 1e3:.2f} ms ({tx / tw:.1f}x) | {(sw != exact).sum()} | {solw} |")
    print(f"| hill.analyze_many, whole grid in one call, cold | {tbc * 1e3:.2f} ms ({tx / tbc:.1f}x) | {(sbc != exact).sum()} | |")
    print(f"| hill.analyze_many, a column a call, warm from the last | {tb * 1e3:.2f} ms ({tx / tb:.1f}x) "
          f"| {(sb != exact).sum()} | |")
    print(f"| hill.stability_chart, the default call (both cores, chunks batched), wall | {tch * 1e3:.2f} ms "
          f"({tx / tch:.1f}x) | {(sch != exact).sum()} | |")
    print(f"| Koopman-Hill projection, same N as dense | {tk * 1e3:.2f} ms | {(sk != exact).sum()} | |")
    best = min(tc, tw, tb, tbc, tch)
    wrong = max((v != exact).sum() for v in (sw, sb, sbc, sch))
    print(f"\n- best {best * 1e3:.2f} ms per point (target < 0.3 ms: {verdict(best < 3e-4)}); "
          f"wrong verdicts of the fast sweeps at most {wrong} (target 0: {verdict(wrong == 0)})\n")


PHASES = ("dense-eig", "selection", "start", "structured", "structured-failed", "correction")


def profile(repeat, seed):
    """The phase table of docs/method.md: ``info["timings"]`` averaged, in ms."""
    print("## Where the time goes (info['timings'], ms per evaluation, mean of the repeats)\n")
    print("| case | total | " + " | ".join(PHASES) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in PHASES) + " |")
    d = hill.Driveline.offset(5.0, c_d=0.004)
    nine = lambda depth=0.03: random_system(np.random.default_rng(seed), 9, omega=2.0, depth=depth, vary_mass=True)
    cases = [("9-DOF (varying M) cold", nine(), None), ("9-DOF warm-started 1% away in depth", nine(), nine(0.0303))]
    for f0 in (0.3, 1.0):
        cases += [(f"driveline f0 = {f0} cold", d.system(f0), None),
                  (f"driveline f0 = {f0} warm-started from f0 / 1.01", d.system(f0), d.system(f0 / 1.01))]
    for label, s, near in cases:
        guess = None if near is None else hill.analyze(near, tol=1e-8)
        hill.analyze(s, tol=1e-8, guess=guess)
        tot, acc = 0.0, dict.fromkeys(PHASES, 0.0)
        for _ in range(repeat):
            r = hill.analyze(s, tol=1e-8, guess=guess)
            tot += r.info["time"]
            for k in PHASES:
                acc[k] += r.info["timings"].get(k, 0.0)
        print(f"| {label} | {tot / repeat * 1e3:.2f} | " + " | ".join(f"{acc[k] / repeat * 1e3:.2f}" for k in PHASES) + " |")
    from hill.models import driveline_factory

    fac = driveline_factory(hill.Driveline(c_d=0.004), x="f0", y="offset_deg")
    row = [fac(f, 5.0) for f in np.linspace(0.05, 4.0, 400)]
    tot, acc, prev = 0.0, dict.fromkeys(PHASES, 0.0), None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        for s in row:
            r = hill.analyze(s, tol=1e-8, guess=prev)
            prev = r if r.converged else None
            tot += r.info["time"]
            for k in PHASES:
                acc[k] += r.info["timings"].get(k, 0.0)
    print(f"| Fig. 4(d) row at 5 deg, 400 points, warm along the row | {tot / 400 * 1e3:.2f} | "
          + " | ".join(f"{acc[k] / 400 * 1e3:.2f}" for k in PHASES) + " |")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--grid", type=int, default=40)
    ap.add_argument("--profile", action="store_true", help="print only the phase table of docs/method.md")
    ap.add_argument("--mathieu", action="store_true", help="run only the Mathieu grid")
    args = ap.parse_args()
    limit_blas_threads(1)  # one evaluation per core, as in sweeps
    if args.profile:
        profile(args.repeat, args.seed)
        return
    if args.mathieu:
        mathieu_grid(args.grid)
        return
    nine_dof(args.repeat, args.seed)
    driveline(args.repeat)
    chart_sweep(40, 6)
    chart_sweep(400, 1, ys=[5.0])  # steps of 0.01 in f0, as in a fine chart or a tracer's row
    mathieu_grid(args.grid)


if __name__ == "__main__":
    main()
