"""Cached, counted, warm-started Floquet analyses of a two-parameter family."""

from __future__ import annotations

import os

import numpy as np

from ..sweep import WarmStarts, _run_chain, check_method, evaluate_point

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

    def prefetch(self, points, executor=None, workers: int = 1) -> None:
        """Analyse many points at once (results kept for later calls).

        The points not yet kept are cut into one run per worker, in the
        order given (neighbours along a curve stay in one run and warm-start
        each other); each run starts from the kept result nearest its first
        point.  Without an executor, or with one point, this is a loop.

        Parameters
        ----------
        points : iterable of (float, float)
        executor : concurrent.futures.Executor, optional
        workers : int
            How many runs to cut the points into.
        """
        self.collect(self.submit(points, executor, workers))

    def submit(self, points, executor=None, workers: int = 1) -> list:
        """Start the analyses of :meth:`prefetch` on the executor and return at once.

        Returns a handle for :meth:`collect`, which keeps the results (in the
        order submitted, so that what is kept, and so every later warm
        start, does not depend on which analysis finishes first).  Without
        an executor the points are left to :meth:`collect`.
        """
        todo = list(dict.fromkeys((float(x), float(y)) for x, y in points if (float(x), float(y)) not in self._memo))
        if executor is None or workers <= 1 or len(todo) < 2:
            return [(todo, None)]
        runs = np.array_split(np.arange(len(todo)), min(workers, len(todo)))
        parent = os.getpid()
        handle = []
        for run in runs:
            pts = [todo[i] for i in run]
            guess = self._starts.options(self.options, pts[0]).get("guess")
            handle.append((pts, executor.submit(_run_chain, self.factory, pts, guess, self.method, self.tol,
                                                self.options, parent)))
        return handle

    def collect(self, handle) -> None:
        """Wait for the analyses of a :meth:`submit` handle and keep their results."""
        for pts, future in handle:
            if future is None:
                for key in pts:
                    self(*key)
                continue
            for key, (_, reason, result) in zip(pts, future.result()):
                if key not in self._memo:
                    self._keep(key, reason, result)

    def _keep(self, key, reason, result) -> None:
        self.evaluations += 1
        if result is None:
            self.failures[key] = reason
        elif not result.converged:
            self.unconverged += 1
        else:
            self._starts.add(key, result)
        self._memo[key] = result

    def adopt(self, key, result) -> None:
        """Keep an analysis run elsewhere (the tracer's scan) as this point's, if it converged.

        It is not counted in ``evaluations`` (the scan counts it) and warm
        starts may come from it, as from any kept result.
        """
        key = (float(key[0]), float(key[1]))
        if result is not None and result.converged and key not in self._memo:
            self._memo[key] = result
            self._starts.add(key, result)

    def __contains__(self, key) -> bool:
        """Whether the point ``(x, y)`` is analysed and kept."""
        return (float(key[0]), float(key[1])) in self._memo

    def __call__(self, x: float, y: float):
        """The result at ``(x, y)`` (None if the system or its analysis raised)."""
        key = (float(x), float(y))
        if key in self._memo:
            return self._memo[key]
        _, reason, result = evaluate_point(self.factory, *key, self.method, self.tol,
                                           self._starts.options(self.options, key))
        self._keep(key, reason, result)
        return result
