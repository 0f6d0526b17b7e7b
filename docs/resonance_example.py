"""Regenerate the example table of docs/resonance.md (paper Fig. 4(d)).

Offset misalignment of 6 degrees, c_d = 0.004, tau = 0, speeds 0 < f0 <= 4::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python docs/resonance_example.py

writes docs/resonance_example.md (Markdown table) and
docs/resonance_example.csv, and prints the table with the number of Floquet
evaluations.  Single-threaded BLAS is much faster for these small
eigenproblems on a shared machine; the results do not depend on it.
"""

from __future__ import annotations

import pathlib
import sys

import hill.resonance as resonance
from hill.models import Driveline

HERE = pathlib.Path(__file__).resolve().parent

#: Fig. 4(d) of the paper: tau = 0, c_d = 0.004; 6 degrees offset misalignment.
MISALIGNMENT_DEG = 6.0
C_D = 0.004


def main(argv=None) -> int:
    model = Driveline.offset(MISALIGNMENT_DEG, c_d=C_D, tau=0.0)
    table = resonance.predict(model, f0_range=(0.0, 4.0), k_max=2)
    verified = table.verify(model)
    header = (
        f"Driveline.offset({MISALIGNMENT_DEG:g}, c_d={C_D:g}, tau=0): "
        f"{verified.info['evaluations']} Floquet evaluations "
        f"({verified.info['scan_evaluations']} in the coarse scan), "
        f"{verified.info['convergence_warnings']} ConvergenceWarnings caught, "
        f"{verified.info['time']:.0f} s\n\n"
    )
    (HERE / "resonance_example.md").write_text(header + verified.to_markdown())
    (HERE / "resonance_example.csv").write_text(verified.to_csv())
    print(verified)
    return 0


if __name__ == "__main__":
    sys.exit(main())
