"""Predicted resonance locations of any two-parameter family, from its mean system.

The classical first-order conditions of parametric resonance (principal and
sum combination): a zone opens where ``k omega = w_i + w_j`` for natural
frequencies ``w_i, w_j`` of the time-averaged system (``i = j`` is the
principal resonance ``omega = 2 w_i / k``), ``k = 1, 2, ...``.  Along the two
far edges of the chart (the top edge, varying ``x``, and the right edge,
varying ``y``), where a modulation growing with the parameter makes the
zones widest, the places where one of these conditions holds are the hints
that :func:`hill.trace.trace_boundaries` samples for zones narrower than its
scan, for any factory that offers no ``hints`` of its own.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mean_frequencies", "mean_system_hints"]

#: Samples along each far edge.
EDGE_SAMPLES = 64

#: Highest k of the conditions ``k omega = w_i + w_j``.
K_MAX = 2


def mean_frequencies(system) -> np.ndarray:
    """Natural frequencies of the time-averaged system: the positive imaginary parts of its eigenvalues.

    Parameters
    ----------
    system : hill.PeriodicSystem

    Returns
    -------
    ndarray
        Sorted increasing; only oscillatory eigenvalues (imaginary part
        above 1e-9 of the largest magnitude) count.
    """
    def mean(name):
        c = system.fourier(name)
        return c[(c.shape[0] - 1) // 2]

    if system.order == 2:
        M, C, K = (mean(name) for name in ("M", "C", "K"))
        n = M.shape[0]
        Minv = np.linalg.inv(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    else:
        A = mean("A")
    lam = np.linalg.eigvals(A)
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    return np.sort(lam.imag[lam.imag > 1e-9 * scale])


def mean_system_hints(factory, x_range, y_range, samples: int = EDGE_SAMPLES, k_max: int = K_MAX) -> list:
    """Hint points ``(x, y, axis)`` where a principal or sum-combination condition holds on a far edge.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> PeriodicSystem``.
    x_range, y_range : (float, float)
        The chart.
    samples : int
        Points along each far edge.
    k_max : int
        Highest ``k`` of ``k omega = w_i + w_j``.

    Returns
    -------
    list of (float, float, int)
        The point and the axis along which it moves (0 on the top edge, 1
        on the right edge), where ``k omega - (w_i + w_j)`` changes sign
        between two samples (linear interpolation).  Empty if the systems
        cannot be built (hints are an aid; this never raises).
    """
    (x0, x1), (y0, y1) = (float(v) for v in x_range), (float(v) for v in y_range)
    out = []
    for axis, coords in ((0, np.linspace(x0, x1, samples)), (1, np.linspace(y0, y1, samples))):
        rows = []
        for c in coords:
            point = (c, y1) if axis == 0 else (x1, c)
            try:
                system = factory(*point)
                w = mean_frequencies(system)
            except Exception:  # an aid only
                rows.append(None)
                continue
            i, j = np.triu_indices(w.size)
            pair = w[i] + w[j]
            rows.append(np.concatenate([k * system.omega - pair for k in range(1, k_max + 1)]))
        for a, b, ra, rb in zip(coords[:-1], coords[1:], rows[:-1], rows[1:]):
            if ra is None or rb is None or ra.size != rb.size:
                continue  # a frequency appeared or vanished: pairing across the step is unknown
            change = np.flatnonzero(np.sign(ra) * np.sign(rb) < 0)
            for m in change:
                c = a + (b - a) * ra[m] / (ra[m] - rb[m])
                out.append(((float(c), y1, 0) if axis == 0 else (x1, float(c), 1)))
    return sorted(set(out))
