"""Benchmark: Hill's method against the DOP853 monodromy reference, in one run.

Cases: the issue's 9-DOF random periodic system (natural frequencies 1..4,
omega = 2, modulation depth 3% in M, C and K), Mathieu's equation, and the
paper's driveline at its first torsion-bending zone.  Each method is run at
the setting that gives an exponent error near 1e-8 or better; errors are
measured against a tight Hill result (N = 16).  Prints a markdown table with
median times, the ratio, and the errors.  Issue 2 targets: Hill at least 2x
faster than DOP853 at equal accuracy on the 9-DOF system, and a single Hill
evaluation under 20 ms.

Run:  .venv/bin/python benchmarks/bench_core.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np

import floquet_ref
import hill
from hill.examples import mathieu, random_system


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def cases(seed):
    yield "9-DOF random, omega = 2, 3% modulation", random_system(np.random.default_rng(seed), 9, omega=2.0, depth=0.03)
    yield "Mathieu a = 1, q = 1 (first tongue)", mathieu(1.0, 1.0)
    yield "driveline, 5 deg offset, c_d = 0.004, f0 = 0.5625", hill.Driveline.offset(5.0, c_d=0.004).system(0.5625)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    print("| case | Hill (adaptive, tol 1e-8) | DOP853, default rtol 1e-12 | DOP853, rtol 1e-9 | ratios |")
    print("| --- | --- | --- | --- | --- |")
    for name, system in cases(args.seed):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hill.ConvergenceWarning)
            truth = hill.analyze(system, harmonics=16).exponents
            th, h = timed(lambda: hill.analyze(system, tol=1e-8), args.repeat)
            td, d = timed(lambda: floquet_ref.analyze(system, tol=1e-8), args.repeat)
            tr, r = timed(lambda: floquet_ref.analyze(system, rtol=1e-9, atol=1e-12, tol=1e-8), args.repeat)
        eh = hill.exponent_distance(h.exponents, truth, system.omega)
        ed = hill.exponent_distance(d.exponents, truth, system.omega)
        er = hill.exponent_distance(r.exponents, truth, system.omega)
        print(
            f"| {name} | {th * 1e3:.1f} ms, N = {h.harmonics}, error {eh:.0e} | "
            f"{td * 1e3:.1f} ms, error {ed:.0e} | {tr * 1e3:.1f} ms, error {er:.0e} | "
            f"{td / th:.1f}x, {tr / th:.1f}x |"
        )
    print("\nTargets (9-DOF case): DOP853 / Hill >= 2x; Hill < 20 ms.")


if __name__ == "__main__":
    main()
