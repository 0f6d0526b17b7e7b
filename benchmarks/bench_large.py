"""Large rotor models: the dense Hill path against the sparse structured one, 20 to 200 DOF.

The model is the chain rotor of docs/rotors.md: a uniform shaft with every
element asymmetric (principal stiffnesses EI (1 +- 0.1)), a gyroscopic disk
at mid-span and two damped isotropic bearings, at the speed 2 (omega = 4),
with 4, 12, 24 and 49 elements (20, 52, 100, 200 coordinates).  Its rotating
frame is constant, so every result is checked against the exact multipliers
``-exp(mu T)``.

Each case runs in a fresh interpreter, so that its peak memory (the
process's maximum resident set, ``resource.getrusage``, about 90 MB of it
the interpreter with numpy and scipy) is its own.  Timings are wall-clock seconds
of one ``hill.analyze`` call at tol 1e-8; read the ratios of one run (a
2-core machine with other work running; the process's CPU seconds are
printed too, less affected by other load: the sparse path is single-threaded
apart from its dense start, the dense path uses both cores).  Run:

    .venv/bin/python benchmarks/bench_large.py            # the table
    .venv/bin/python benchmarks/bench_large.py --quick    # without the dense 200-DOF case
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

ELEMENTS = (4, 12, 24, 49)
TOL = 1e-8
SPEED = 2.0
SELECT = ("least_damped", 20)

#: The issue's targets at 200 DOF.
TARGET_ALL_SECONDS = 5.0
TARGET_ALL_BYTES = 2**30
TARGET_SELECT_SECONDS = 1.0


def _case(kind: str, n_elements: int) -> dict:
    """One measurement, in this (fresh) process."""
    import resource
    import warnings

    import numpy as np

    import hill
    from hill.models import Bearing, Disk, Rotor

    rotor = Rotor.uniform(n_elements, 1.0, 1.0, 1.0, asymmetry=0.1, disks=[Disk(n_elements // 2, 1.0, 0.02, 0.04)],
                          bearings=[Bearing(0, 200.0, 0.5), Bearing(n_elements, 200.0, 0.5)])
    system = rotor.system(SPEED)
    kwargs = {"dense": dict(solver="dense"), "all": {}, "select": dict(select=SELECT)}[kind]
    t0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hill.ConvergenceWarning)  # reported as "converged" below
        r = hill.analyze(system, tol=TOL, **kwargs)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    exact = -np.exp(rotor.rotating_frame_exponents(SPEED) * np.pi / SPEED)
    # each multiplier's distance to the nearest exact one (a subset for select)
    err = float(np.abs(r.multipliers[:, None] - exact[None, :]).min(axis=1).max())
    return {"kind": kind, "dof": system.n, "seconds": seconds, "cpu": cpu, "rss": rss, "count": int(r.exponents.size),
            "error": err, "estimate": r.error_estimate, "converged": r.converged, "harmonics": r.harmonics,
            "solvers": r.info["eigensolvers"], "multipliers": [[z.real, z.imag] for z in r.multipliers]}


def _run(kind: str, n_elements: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--case", kind, str(n_elements)], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _dense_agreement(a: dict, b: dict) -> float:
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    x = np.array([complex(*z) for z in a["multipliers"]])
    y = np.array([complex(*z) for z in b["multipliers"]])
    d = np.abs(x[:, None] - y[None, :])
    i, j = linear_sum_assignment(d)
    return float(d[i, j].max())


def main(argv) -> int:
    if argv[:1] == ["--case"]:
        print(json.dumps(_case(argv[1], int(argv[2]))))
        return 0
    quick = "--quick" in argv
    rows = []
    for ne in ELEMENTS:
        row = {kind: _run(kind, ne) for kind in ("all", "select")}
        if not (quick and ne == ELEMENTS[-1]):
            row["dense"] = _run("dense", ne)
        rows.append(row)
    mb = 2.0**20
    import os

    load = os.getloadavg()[0]
    print(f"Chain rotor with an asymmetric shaft, tol {TOL:g}, speed {SPEED:g} (omega = {2 * SPEED:g}); "
          f"one hill.analyze call per cell, each in a fresh process; load average {load:.1f} at the start "
          f"on {os.cpu_count()} cores")
    print()
    print("| DOF | N | dense: s (cpu s) | dense: peak RSS MB | structured, all: s (cpu s) | peak RSS MB | "
          "speed-up | select 20: s (cpu s) | error all / estimate | error vs dense | solvers |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        a, s, d = row["all"], row["select"], row.get("dense")
        dense = (f"{d['seconds']:.2f} ({d['cpu']:.2f})", f"{d['rss'] / mb:.0f}") if d else ("-", "-")
        ratio = f"{d['seconds'] / a['seconds']:.1f}x" if d else "-"
        agree = f"{_dense_agreement(a, d):.1e}" if d else "-"
        print(f"| {a['dof']} | {a['harmonics']} | {dense[0]} | {dense[1]} | {a['seconds']:.2f} ({a['cpu']:.2f}) | "
              f"{a['rss'] / mb:.0f} | {ratio} | {s['seconds']:.2f} ({s['cpu']:.2f}) | "
              f"{a['error']:.1e} / {a['estimate']:.1e} | {agree} | {'+'.join(a['solvers'])} |")
    first, last = rows[0], rows[-1]
    print()
    print("Cost growth from 20 to 200 DOF (ratios of time and of peak resident memory):")
    for kind in ("dense", "all", "select"):
        if kind in first and kind in last:
            print(f"  {kind:7s} time x{last[kind]['seconds'] / first[kind]['seconds']:.0f}, "
                  f"memory x{last[kind]['rss'] / first[kind]['rss']:.1f}")
    a, s = last["all"], last["select"]
    print()
    print("Targets at 200 DOF:")
    print(f"  all {a['count']} exponents to tol {TOL:g} in {a['seconds']:.2f} s, cpu {a['cpu']:.2f} s "
          f"(< {TARGET_ALL_SECONDS:g} s), "
          f"converged={a['converged']}: {'met' if a['seconds'] < TARGET_ALL_SECONDS and a['converged'] else 'NOT met'}")
    print(f"  peak memory {a['rss'] / mb:.0f} MB resident (< 1024 MB): "
          f"{'met' if a['rss'] < TARGET_ALL_BYTES else 'NOT met'}")
    print(f"  the 20 least-damped in {s['seconds']:.2f} s, cpu {s['cpu']:.2f} s (< {TARGET_SELECT_SECONDS:g} s), "
          f"converged={s['converged']}: "
          f"{'met' if s['seconds'] < TARGET_SELECT_SECONDS and s['converged'] else 'NOT met'}")
    print(f"  accuracy: all within {a['error']:.1e} of the exact multipliers, 20 least damped within {s['error']:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
