"""Reference systems for the tests (re-exported from :mod:`hill.examples`)."""

from hill.examples import mathieu, meissner, random_system
from hill.result import exponent_distance as wrapped_error

__all__ = ["mathieu", "meissner", "random_system", "time_domain_equivalent", "wrapped_error"]


def time_domain_equivalent(system):
    """The same multipliers, in balanced coordinates and a time unit of the fastest mode.

    Floquet multipliers do not change under a constant change of coordinates
    ``q = D q~`` or of the time unit (``t = c tau``: ``C -> c C``,
    ``K -> c^2 K``, ``omega -> c omega``); floquet_ref's work guard measures
    ``T |A|`` in the system's own units, which a finite-element model's tilts
    and fast modes inflate.  The time unit comes from the mean mass and
    stiffness (a time-varying mass included).
    """
    import numpy as np

    import hill
    from hill.solver import _balancing, _scaled

    s = _scaled(system, _balancing(system))
    mean = {name: s.coefficients[name][s.bandwidth_of(name)].real for name in ("M", "K")}
    c = 1.0 / np.sqrt(np.abs(np.linalg.solve(mean["M"], mean["K"])).sum(axis=0).max())
    spec = {}
    for name, f in (("M", 1.0), ("C", c), ("K", c * c)):
        x = s.coefficients[name] * f
        H = (x.shape[0] - 1) // 2
        spec[name] = {0: x[H].real, **{h: (2 * x[H + h].real, -2 * x[H + h].imag) for h in range(1, H + 1)}}
    return hill.PeriodicSystem.from_fourier(system.omega * c, **spec)
