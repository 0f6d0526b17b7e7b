"""Stability charts: Floquet verdicts on a grid over any two parameters.

:func:`stability_chart` evaluates a *factory* ``factory(x, y) ->
PeriodicSystem`` on the grid ``x_values x y_values`` (in parallel, in
resumable chunks, see :mod:`hill.sweep`) and returns a frozen
:class:`StabilityChart` that holds the growth-rate grid, the stable mask,
the dominant crossing per cell, failures with their reasons, the axes, the
fixed parameters, the method, its settings and the timings, and saves and
loads itself bit-for-bit.

This module is generic: it imports no model code.  The shipped factories
(:func:`hill.models.driveline_factory`, :class:`hill.models.MathieuFactory`,
:class:`hill.models.TwoDofFactory`) live in :mod:`hill.models.factories`;
any picklable callable works the same way.  Their old names here
(``hill.chart.driveline_factory``, ``DrivelineFactory``, ``MathieuFactory``,
``DRIVELINE_PARAMETERS``) still resolve, lazily, for old scripts.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .result import STABILITY_TOL
from .sweep import CROSSINGS, FAILED, check_method, run_points

__all__ = [
    "StabilityChart",
    "stability_chart",
    "CROSSINGS",
]

#: Format tag written into saved charts.
CHART_FORMAT = "hill.StabilityChart/1"

def _readonly(a) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


# ------------------------------------------------------------------ chart
@dataclass(frozen=True, eq=False)
class StabilityChart:
    """Floquet verdicts on a grid over two parameters.

    Arrays are indexed ``[iy, ix]``: rows run over ``y``, columns over ``x``
    (so that ``x`` is the horizontal axis of a plot).

    Attributes
    ----------
    x_name, y_name : str
        Parameter names of the axes.
    x : ndarray, shape (nx,)
    y : ndarray, shape (ny,)
    growth : ndarray, shape (ny, nx)
        Largest real part of the Floquet exponents (NaN where the system or
        solver failed outright).
    stable : ndarray of bool, shape (ny, nx)
        ``growth <= STABILITY_TOL * omega`` and not failed.
    crossing : ndarray of int8, shape (ny, nx)
        Dominant multiplier type: an index into :data:`CROSSINGS`
        (``"+1"``, ``"-1"``, ``"complex"``), or -1 where failed.
    theta : ndarray, shape (ny, nx)
        Angle of the dominant multiplier, radians.
    error : ndarray, shape (ny, nx)
        Error estimate of the exponents.
    harmonics : ndarray of int32, shape (ny, nx)
        Hill truncation used (-1 for the time-domain method or failures).
    seconds : ndarray, shape (ny, nx)
        Evaluation time per point.
    failed : ndarray of bool, shape (ny, nx)
        Points where the system could not be built, the solver raised, or
        the tolerance was not met.
    failure_index : ndarray of int, shape (k, 2)
        ``(iy, ix)`` of each failed point.
    failure_reason : tuple of str, length k
        Why each failed point failed.
    fixed : dict
        Every fixed parameter of the factory (or its ``repr``).
    method : str
        ``"hill"`` or ``"monodromy"``.
    settings : dict
        ``tol`` and the analyzer's options.
    timings : dict
        ``wall``, ``evaluation`` (seconds summed over points), ``workers``,
        ``chunks``, ``chunks_from_cache``, ``chunk_size`` of the run that
        produced the chart.
    """

    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    growth: np.ndarray
    stable: np.ndarray
    crossing: np.ndarray
    theta: np.ndarray
    error: np.ndarray
    harmonics: np.ndarray
    seconds: np.ndarray
    failed: np.ndarray
    failure_index: np.ndarray
    failure_reason: tuple
    fixed: Mapping[str, Any] = field(default_factory=dict)
    method: str = "hill"
    settings: Mapping[str, Any] = field(default_factory=dict)
    timings: Mapping[str, Any] = field(default_factory=dict)

    _ARRAYS = ("x", "y", "growth", "stable", "crossing", "theta", "error",
               "harmonics", "seconds", "failed", "failure_index")

    def __post_init__(self):
        for name in self._ARRAYS:
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "failure_reason", tuple(str(r) for r in self.failure_reason))
        for name in ("fixed", "settings", "timings"):
            object.__setattr__(self, name, dict(getattr(self, name)))
        shape = (self.y.size, self.x.size)
        for name in ("growth", "stable", "crossing", "theta", "error", "harmonics", "seconds", "failed"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")

    # ----------------------------------------------------------- views
    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return self.growth.shape

    @property
    def unstable(self) -> np.ndarray:
        """Cells that are not stable (unstable or failed), shape (ny, nx)."""
        return ~self.stable

    @property
    def evaluations(self) -> int:
        """Number of Floquet evaluations the chart holds (``nx * ny``)."""
        return int(self.growth.size)

    @property
    def failures(self) -> dict[tuple[int, int], str]:
        """``{(iy, ix): reason}`` of the failed points."""
        return {tuple(int(i) for i in idx): r for idx, r in zip(self.failure_index, self.failure_reason)}

    def crossing_name(self, iy: int, ix: int) -> str:
        """Crossing type of one cell: ``"+1"``, ``"-1"``, ``"complex"`` or ``"failed"``.

        Parameters
        ----------
        iy : int
            Row index, into ``y`` (arrays are indexed ``[iy, ix]``).
        ix : int
            Column index, into ``x``.  Both follow NumPy indexing, so
            negative indices count from the end.

        Returns
        -------
        str
            The entry of :data:`CROSSINGS` that ``crossing[iy, ix]`` indexes
            (the type of the dominant Floquet multiplier), or ``"failed"``
            where the point failed.

        Raises
        ------
        IndexError
            If an index is out of range for ``shape``.
        """
        code = int(self.crossing[iy, ix])
        return "failed" if code == FAILED else CROSSINGS[code]

    def unstable_fraction(self) -> float:
        """Fraction of the cells that are not stable."""
        return float(self.unstable.mean())

    def plot(self, ax=None, **kwargs):
        """Draw the chart; see :func:`hill.plotting.plot_chart`.

        Shades the unstable cells (and, separately, the failed ones) with
        ``x`` on the horizontal axis.  Needs matplotlib.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; default: a new figure's axes.
        **kwargs
            Forwarded to :func:`hill.plotting.plot_chart`: ``boundaries``
            (sequence of :class:`hill.trace.Boundary`, drawn over the
            shading), ``resonances`` (:class:`hill.resonance.ResonanceTable`
            or sequence of ``(f0, label)``, marked on the horizontal axis),
            ``color`` (fill of unstable cells), ``alpha`` (opacity of the
            fill), ``title``, ``label`` (legend entry of the fill, default
            ``"unstable"``) and ``outline`` (colour of an outline of the
            unstable cells).

        Returns
        -------
        matplotlib.axes.Axes
            The axes drawn into.
        """
        from . import plotting

        return plotting.plot_chart(self, ax=ax, **kwargs)

    # ----------------------------------------------------- persistence
    def save(self, path) -> None:
        """Write the chart to an ``.npz`` file (no pickles; loads bit-for-bit).

        Parameters
        ----------
        path : str or os.PathLike
        """
        meta = {
            "format": CHART_FORMAT,
            "x_name": self.x_name,
            "y_name": self.y_name,
            "fixed": self.fixed,
            "method": self.method,
            "settings": self.settings,
            "timings": self.timings,
        }
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        np.savez(path, meta=np.array(json.dumps(meta, default=repr)),
                 failure_reason=np.array(self.failure_reason, dtype=str), **arrays)

    @classmethod
    def load(cls, path) -> "StabilityChart":
        """Read a chart written by :meth:`save`.

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        StabilityChart

        Raises
        ------
        ValueError
            If the file is not a saved chart.
        """
        with np.load(path, allow_pickle=False) as data:
            if "meta" not in data:
                raise ValueError(f"{os.fspath(path)!r} is not a saved StabilityChart")
            meta = json.loads(str(data["meta"]))
            if meta.get("format") != CHART_FORMAT:
                raise ValueError(f"unknown chart format {meta.get('format')!r}")
            arrays = {name: data[name] for name in cls._ARRAYS}
            reasons = tuple(str(r) for r in data["failure_reason"])
        if arrays["failure_index"].size == 0:
            arrays["failure_index"] = arrays["failure_index"].reshape(0, 2)
        return cls(failure_reason=reasons, x_name=meta["x_name"], y_name=meta["y_name"],
                   fixed=meta["fixed"], method=meta["method"], settings=meta["settings"],
                   timings=meta["timings"], **arrays)

    def same_as(self, other: "StabilityChart") -> bool:
        """True if every array, name, fixed parameter and setting is identical.

        Timings (``timings`` and ``seconds``) are not compared: they describe
        the run, not the chart.

        Parameters
        ----------
        other : StabilityChart
            The chart to compare with; any other object compares unequal.

        Returns
        -------
        bool
            True if every array except ``seconds`` has the same shape, dtype
            and bytes (so NaNs compare equal), and ``x_name``, ``y_name``,
            ``method``, ``failure_reason``, ``fixed`` and ``settings`` are
            equal (the mappings compared as sorted JSON); False otherwise,
            including when ``other`` is not a :class:`StabilityChart`.
        """
        if not isinstance(other, StabilityChart):
            return False
        for name in self._ARRAYS:
            if name == "seconds":
                continue
            a, b = getattr(self, name), getattr(other, name)
            if a.shape != b.shape or a.dtype != b.dtype or a.tobytes() != b.tobytes():
                return False
        return (self.x_name, self.y_name, self.method, self.failure_reason,
                json.dumps(self.fixed, default=repr, sort_keys=True),
                json.dumps(self.settings, default=repr, sort_keys=True)) == (
            other.x_name, other.y_name, other.method, other.failure_reason,
            json.dumps(other.fixed, default=repr, sort_keys=True),
            json.dumps(other.settings, default=repr, sort_keys=True))

    def __repr__(self) -> str:
        ny, nx = self.shape
        return (f"StabilityChart({self.x_name} x {self.y_name}: {nx} x {ny}, method={self.method!r}, "
                f"unstable={self.unstable_fraction():.1%}, failed={int(self.failed.sum())})")


def _axis(spec, which: str) -> tuple[str, np.ndarray]:
    try:
        name, values = spec
    except (TypeError, ValueError):
        raise ValueError(f"{which} must be a pair (name, values), got {spec!r}") from None
    values = np.asarray(values, dtype=float).ravel()
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"{which} values must be a non-empty array of finite numbers")
    return str(name), values


def fixed_parameters(factory) -> dict:
    """The fixed parameters a factory reports (its ``fixed`` attribute), else its repr."""
    fixed = getattr(factory, "fixed", None)
    if callable(fixed):
        fixed = fixed()
    return dict(fixed) if isinstance(fixed, Mapping) else {"factory": repr(factory)}


def stability_chart(
    factory,
    x,
    y,
    method: str = "hill",
    executor=None,
    cache=None,
    progress: bool = False,
    tol: float = 1e-8,
    *,
    options: Mapping[str, Any] | None = None,
    chunk_size: int | None = None,
) -> StabilityChart:
    """Floquet stability on the grid ``x values x y values``.

    Parameters
    ----------
    factory : callable
        ``factory(x, y) -> hill.PeriodicSystem``.  Must be picklable for a
        process pool (a module-level function or an object such as
        :func:`hill.models.driveline_factory` returns; not a closure or
        lambda).
    x, y : (str, array_like)
        Name and values of each axis; ``x`` is the horizontal one.
    method : {"hill", "monodromy"}
        :func:`hill.analyze` or :func:`floquet_ref.analyze`.
    executor : concurrent.futures.Executor, optional
        Where chunks run.  Default: a process pool over all local cores
        (made and shut down here).  Any executor works, e.g.
        :class:`hill.sweep.SerialExecutor` or a ``dask.distributed``
        client's ``get_executor()``.
    cache : str or os.PathLike, optional
        Directory in which each finished chunk is written atomically; a
        sweep that was killed resumes from it without recomputing finished
        chunks and gives the same chart.
    progress : bool
        A one-line progress report on stderr for sweeps longer than about
        two seconds (off by default: library calls print nothing).
    tol : float
        Requested accuracy of the exponents; points that miss it are failed.
    options : mapping, optional
        Further keyword arguments of the analyzer (e.g. ``harmonics``).
    chunk_size : int, optional
        Points per chunk (default: about eight chunks per worker, at most
        64 points).

    Returns
    -------
    StabilityChart

    Raises
    ------
    ValueError
        On an unknown method, malformed axes, or a cache directory that
        belongs to another sweep.
    """
    return _chart(factory, x, y, method, executor, cache, progress, tol, options, chunk_size)[0]


def _chart(factory, x, y, method, executor, cache, progress, tol, options, chunk_size, keep_results=False):
    """:func:`stability_chart` and, with ``keep_results``, each point's result as an ``(ny, nx)`` object array."""
    check_method(method)
    x_name, xs = _axis(x, "x")
    y_name, ys = _axis(y, "y")
    options = dict(options or {})
    X, Y = np.meshgrid(xs, ys)
    points = np.column_stack([X.ravel(), Y.ravel()])
    out = run_points(factory, points, method, tol, options, executor, cache, progress,
                     chunk_size, label=f"chart {x_name} x {y_name}", keep_results=keep_results)
    shape = (ys.size, xs.size)
    col = {k: v.reshape(shape) for k, v in out.columns.items()}
    bad = np.flatnonzero(out.columns["failed"])
    failure_index = np.column_stack(np.unravel_index(bad, shape)) if bad.size else np.zeros((0, 2), int)
    kept = None
    if out.results is not None:
        kept = np.empty(len(out.results), dtype=object)
        kept[:] = out.results
        kept = kept.reshape(shape)
    return StabilityChart(
        x_name=x_name, x=xs, y_name=y_name, y=ys,
        growth=col["growth"], stable=col["stable"], crossing=col["crossing"], theta=col["theta"],
        error=col["error"], harmonics=col["harmonics"], seconds=col["seconds"], failed=col["failed"],
        failure_index=failure_index, failure_reason=[out.reasons[i] for i in bad],
        fixed=fixed_parameters(factory), method=method,
        settings={"tol": float(tol), "stability_tol": STABILITY_TOL, **options},
        timings=out.timings,
    ), kept


#: Names that moved to :mod:`hill.models.factories`, kept resolvable here
#: (lazily, by :func:`__getattr__`) for old scripts.
_MOVED = ("driveline_factory", "DrivelineFactory", "MathieuFactory", "DRIVELINE_PARAMETERS")


def __getattr__(name: str):
    """Old names of the factories, kept for old scripts: resolved from :mod:`hill.models.factories`.

    ``hill.chart.driveline_factory``, ``DrivelineFactory``, ``MathieuFactory``
    and ``DRIVELINE_PARAMETERS`` moved to :mod:`hill.models.factories`
    (exported by :mod:`hill.models`); the import happens only when one of
    them is asked for, so this module itself imports no model code.

    Parameters
    ----------
    name : str
        Attribute asked for.

    Returns
    -------
    object
        The object of that name in :mod:`hill.models.factories`.

    Raises
    ------
    AttributeError
        For any other name.
    """
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module("hill.models.factories"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
