"""The main job: the paper's driveline at a few speeds, Hill and monodromy side by side.

Run with ``python3 dev.py demo`` (or ``python -m hill.demo`` inside the
environment).  Prints, for the paper's default driveline with 5 degrees of
offset misalignment and c_d = 0.004 (the setting of the paper's Fig. 4(d)),
the growth rate and verdict at the predicted resonance speeds and between
them, by Hill's method and by the time-domain monodromy matrix, with their
timings and agreement.
"""

from __future__ import annotations

import sys
import time
import warnings

from .models import Driveline
from .solver import analyze

#: Shaft speeds shown: a subcritical point, the first torsion-bending zone
#: (f_phi + f1)/2, the bending-bending zone near f1, a point between zones,
#: and the second torsion-bending zone (f_phi + f2)/2.
SPEEDS = (0.3, 0.5625, 1.0, 1.5, 2.0625)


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


def main(argv: list[str] | None = None) -> int:
    """Run the main job; returns the process exit code."""
    run(Driveline.offset(5.0, c_d=0.004))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
