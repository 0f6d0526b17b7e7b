"""Cached, counted, warm-started Floquet analyses of a two-parameter family."""

from __future__ import annotations

from ..sweep import WarmStarts, check_method, evaluate_point

__all__ = ["Probe"]


class Probe:
    """Full Floquet analyses of ``factory(x, y)``, one per point, kept.

    Each new point is warm-started from the kept result nearest to it
    (``analyze(..., guess=result)``), so that analyses along a curve or a
    line cost a few Newton steps each.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> PeriodicSystem``.
    method : {"hill", "monodromy"}
    tol : float
        Requested accuracy of each analysis.
    options : mapping, optional
        Further analyzer keyword arguments.
    scale : (float, float)
        Axis units of the warm-start distance.

    Attributes
    ----------
    evaluations : int
        Analyses run (cache hits not counted).
    unconverged : int
        Analyses that missed ``tol`` (their result is still returned).
    failures : dict
        ``(x, y) -> reason`` of points whose system or analysis raised.
    """

    def __init__(self, factory, method: str = "hill", tol: float = 1e-8, options=None, scale=(1.0, 1.0)):
        check_method(method)
        self.factory, self.method, self.tol = factory, method, float(tol)
        self.options = dict(options or {})
        self._starts = WarmStarts(method, self.options, scale)
        self._memo: dict = {}
        self.evaluations = 0
        self.unconverged = 0
        self.failures: dict = {}

    def __call__(self, x: float, y: float):
        """The result at ``(x, y)`` (None if the system or its analysis raised)."""
        key = (float(x), float(y))
        if key in self._memo:
            return self._memo[key]
        self.evaluations += 1
        _, reason, result = evaluate_point(self.factory, *key, self.method, self.tol,
                                           self._starts.options(self.options, key))
        if result is None:
            self.failures[key] = reason
        elif not result.converged:
            self.unconverged += 1
        else:
            self._starts.add(key, result)
        self._memo[key] = result
        return result
