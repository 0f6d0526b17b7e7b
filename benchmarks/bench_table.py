"""Benchmark: the verified resonance table over the full speed range (issue 12's table target).

Measured in one run, for ``hill table --f0 0.05:4 --offset-deg 5 --c-d 0.004``
(the driveline at 5 deg of offset misalignment):

* wall time and Floquet evaluations of the default verification (adaptive
  truncation, each sample warm-started from its nearest analysed
  neighbour), against the same with cold samples
  (``WARM_START_RANGE = 0``, the default before) and against the fixed
  ``ceil(w_max / omega) + margin`` truncation (``harmonics=None``), both
  baselines measured in the same run (target: under 10 s); the zone edges
  of the warm and cold runs must agree to the root-finder's tolerance;
* every unstable zone's edges against the time-domain monodromy
  (``floquet_ref``, DOP853 at rtol 1e-10): the reference's verdicts 1e-6
  either side of each closed edge must differ (target: zone edges accurate
  to 1e-6 in f0).

Run: ``.venv/bin/python benchmarks/bench_table.py``.  Not a test: timings
depend on the machine and its load; read the ratio.
"""

from __future__ import annotations

import importlib
import time

import floquet_ref
import hill
from hill.resonance import predict

#: the module (``hill.resonance.verify`` is the function of that name)
verify_module = importlib.import_module("hill.resonance.verify")

F0_RANGE = (0.05, 4.0)
EDGE_ACCURACY = 1e-6


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def main() -> int:
    model = hill.Driveline.offset(5.0, c_d=0.004)
    table = predict(model, F0_RANGE, k_max=2)
    runs = {}
    warm_range = verify_module.WARM_START_RANGE
    for name, kw, warm in (("default", {}, warm_range), ("cold samples", {}, 0.0),
                           ("baseline harmonics=None", {"harmonics": None}, warm_range)):
        verify_module.WARM_START_RANGE = warm
        try:
            t = time.perf_counter()
            verified = table.verify(model, **kw)
        finally:
            verify_module.WARM_START_RANGE = warm_range
        runs[name] = (time.perf_counter() - t, verified)
        print(f"{name}: {runs[name][0]:.1f} s wall, {verified.info['evaluations']} evaluations")
    wall, verified = runs["default"]
    print(f"speed-up against cold samples: {runs['cold samples'][0] / wall:.1f}x, against harmonics=None: "
          f"{runs['baseline harmonics=None'][0] / wall:.1f}x; target under 10 s: {_met(wall < 10)}")
    cold = runs["cold samples"][1]
    shift = max((abs(a - b) / b for r, c in zip(verified.rows, cold.rows)
                 if r.verification is not None and r.verification.unstable
                 and c.verification is not None and c.verification.unstable
                 for a, b in ((r.verification.f0_lo, c.verification.f0_lo), (r.verification.f0_hi, c.verification.f0_hi))),
                default=0.0)
    same = [(r.formula or r.kind, r.verification is not None and r.verification.unstable) for r in verified.rows] == \
        [(r.formula or r.kind, r.verification is not None and r.verification.unstable) for r in cold.rows]
    print(f"warm against cold samples: the same rows: {same}, largest relative change of a zone edge {shift:.1e} "
          f"(root-finder tolerance {verified.info['xtol']:.0e})")
    edges = bad = 0
    for row in verified.rows:
        v = row.verification
        if v is None or not v.unstable:
            continue
        for lo, hi in v.intervals:
            for edge, outward in ((lo, -1), (hi, 1)):
                if (outward < 0 and "lo" in v.open and lo == v.f0_lo) or \
                        (outward > 0 and "hi" in v.open and hi == v.f0_hi):
                    continue  # an interval open at the range's end has no edge there
                edges += 1
                out = floquet_ref.analyze(model.system(edge + outward * EDGE_ACCURACY), tol=1e-10).stable
                inside = floquet_ref.analyze(model.system(edge - outward * EDGE_ACCURACY), tol=1e-10).stable
                if not (out and not inside):
                    bad += 1
                    print(f"  edge {edge:.9f} of {row.formula or row.kind}: monodromy verdicts "
                          f"{'stable' if out else 'unstable'} outside, {'stable' if inside else 'unstable'} inside")
    zones = sum(1 for r in verified.rows if r.verification is not None and r.verification.unstable)
    print(f"{zones} unstable zones, {edges} closed edges checked by the monodromy +-{EDGE_ACCURACY:.0e}: "
          f"{bad} not bracketed; target every edge: {_met(bad == 0)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
