"""The main job: Floquet exponents of sample systems by both methods, side by side.

Run with ``python3 dev.py demo`` (or ``python -m hill.demo`` inside the
environment).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from . import PeriodicSystem, analyze


def _mathieu(a: float, q: float) -> PeriodicSystem:
    return PeriodicSystem.from_fourier(2.0, M=[[1.0]], K={0: [[a]], 1: ([[-2.0 * q]], [[0.0]])})


def _side_by_side(title: str, system: PeriodicSystem, out=sys.stdout) -> None:
    import floquet_ref

    t = time.perf_counter()
    h = analyze(system, tol=1e-10)
    th = time.perf_counter() - t
    t = time.perf_counter()
    r = floquet_ref.analyze(system)
    tr = time.perf_counter() - t
    print(f"\n{title}", file=out)
    print(f"  {'Hill (N=%d)' % h.harmonics:>34}   {'monodromy (DOP853)':>34}", file=out)
    for a, b in zip(h.exponents, r.exponents):
        print(f"  {a.real:+.10f} {a.imag:+.10f}i   {b.real:+.10f} {b.imag:+.10f}i", file=out)
    print(
        f"  stable: {h.stable} / {r.stable}   growth rate {h.growth_rate:+.3e} / {r.growth_rate:+.3e}"
        f"   time {th * 1e3:.1f} ms / {tr * 1e3:.1f} ms"
        f"   error estimate {h.error_estimate:.1e} / {r.error_estimate:.1e}",
        file=out,
    )


def main(argv: list[str] | None = None) -> int:
    """Print exponents of sample systems by Hill's method and by the monodromy matrix."""
    np.set_printoptions(precision=6, suppress=True)
    _side_by_side("Mathieu a=1.0, q=0.5 (stable)", _mathieu(1.0, 0.5))
    _side_by_side("Mathieu a=1.0, q=1.0 (first tongue, multipliers < 0)", _mathieu(1.0, 1.0))
    _side_by_side(
        "Damped, time-varying mass: (1 + 0.2 cos t) x'' + 0.05 x' + (2 + 0.5 sin t) x = 0",
        PeriodicSystem.from_fourier(
            1.0, M={0: [[1.0]], 1: ([[0.2]], [[0.0]])}, C=[[0.05]], K={0: [[2.0]], 1: ([[0.0]], [[0.5]])}
        ),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
