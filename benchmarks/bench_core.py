"""Benchmark: one Hill evaluation against the DOP853 monodromy reference.

A 9-DOF random periodic system (natural frequencies 1..4, omega = 2,
modulation depth 3% in M, C and K), both methods to 1e-8.  Prints the
median time of each, the ratio, and the agreement of the exponents.
Targets (issue 2): Hill at least 2x faster than DOP853 at equal accuracy,
and a single Hill evaluation under 20 ms.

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
from hill.examples import random_system


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    system = random_system(np.random.default_rng(args.seed), 9, omega=2.0, depth=0.03)
    truth = hill.analyze(system, tol=1e-12).exponents
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)
        th, h = timed(lambda: hill.analyze(system, tol=1e-8), args.repeat)
        # DOP853 tolerance chosen for an exponent error of about 1e-8
        tr, r = timed(lambda: floquet_ref.analyze(system, rtol=1e-9, atol=1e-12, tol=1e-8), args.repeat)
    eh = hill.exponent_distance(h.exponents, truth, system.omega)
    er = hill.exponent_distance(r.exponents, truth, system.omega)
    print(f"system: {system!r}")
    print(f"hill.analyze(tol=1e-8):     {th * 1e3:8.1f} ms   N={h.harmonics}   error vs N=tight: {eh:.1e}")
    print(f"floquet_ref DOP853 rtol1e-9: {tr * 1e3:8.1f} ms   nfev={r.info.get('nfev')}   error: {er:.1e}")
    print(f"speed ratio (DOP853 / Hill): {tr / th:.2f}x   (target >= 2x)")
    print(f"single Hill evaluation:      {th * 1e3:.1f} ms   (target < 20 ms)")


if __name__ == "__main__":
    main()
