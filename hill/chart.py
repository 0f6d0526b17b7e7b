"""Stability charts: Floquet verdicts on a grid over any two parameters.

:func:`stability_chart` evaluates a *factory* ``factory(x, y) ->
PeriodicSystem`` on the grid ``x_values x y_values`` (in parallel, in
resumable chunks, see :mod:`hill.sweep`) and returns a frozen
:class:`StabilityChart` that holds the growth-rate grid, the stable mask,
the dominant crossing per cell, failures with their reasons, the axes, the
fixed parameters, the method, its settings and the timings, and saves and
loads itself bit-for-bit.

Factories shipped here: :func:`driveline_factory` (the driveline of
:mod:`hill.models.driveline` over two of its parameters) and
:class:`MathieuFactory` (the damped Mathieu equation, a reference case).
Any picklable callable works the same way.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .result import STABILITY_TOL
from .sweep import CROSSINGS, FAILED, check_method, run_points
from .system import PeriodicSystem

__all__ = [
    "StabilityChart",
    "stability_chart",
    "driveline_factory",
    "DrivelineFactory",
    "MathieuFactory",
    "DRIVELINE_PARAMETERS",
    "CROSSINGS",
]

#: A traced boundary is named after a predicted resonance (or the whirl
#: speed) when its root lies within this fraction of ``max(f0, 1)`` of it.
LABEL_TOLERANCE = 0.04

#: Axes whose zero is the aligned, unloaded shaft: a boundary is labelled
#: whirl only if its root lies at zero of such an axis (within WHIRL_ZERO,
#: in the axis' units).
WHIRL_FREE_AXES = ("offset_deg", "delta_deg", "gamma_deg", "tau_frac")
WHIRL_ZERO = 1e-6

#: Format tag written into saved charts.
CHART_FORMAT = "hill.StabilityChart/1"

#: Parameters a :class:`DrivelineFactory` can put on an axis or fix, with
#: their meaning.
DRIVELINE_PARAMETERS = {
    "f0": "ND shaft speed",
    "offset_deg": "offset misalignment delta = -gamma, degrees",
    "delta_deg": "input misalignment delta, degrees",
    "gamma_deg": "output misalignment gamma, degrees",
    "tau_frac": "load torque as a fraction of tau_max",
    "c_d": "external (mid-span damper) damping",
    "r_d": "external-to-internal damping ratio c_d / xi_v",
}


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
    progress: bool = True,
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
        :func:`driveline_factory` returns; not a closure or lambda).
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
        two seconds.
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
    check_method(method)
    x_name, xs = _axis(x, "x")
    y_name, ys = _axis(y, "y")
    options = dict(options or {})
    X, Y = np.meshgrid(xs, ys)
    points = np.column_stack([X.ravel(), Y.ravel()])
    out = run_points(factory, points, method, tol, options, executor, cache, progress,
                     chunk_size, label=f"chart {x_name} x {y_name}")
    shape = (ys.size, xs.size)
    col = {k: v.reshape(shape) for k, v in out.columns.items()}
    bad = np.flatnonzero(out.columns["failed"])
    failure_index = np.column_stack(np.unravel_index(bad, shape)) if bad.size else np.zeros((0, 2), int)
    return StabilityChart(
        x_name=x_name, x=xs, y_name=y_name, y=ys,
        growth=col["growth"], stable=col["stable"], crossing=col["crossing"], theta=col["theta"],
        error=col["error"], harmonics=col["harmonics"], seconds=col["seconds"], failed=col["failed"],
        failure_index=failure_index, failure_reason=[out.reasons[i] for i in bad],
        fixed=fixed_parameters(factory), method=method,
        settings={"tol": float(tol), "stability_tol": STABILITY_TOL, **options},
        timings=out.timings,
    )


# -------------------------------------------------------------- factories
@dataclass(frozen=True)
class DrivelineFactory:
    """A picklable ``factory(x, y)`` building driveline systems (see :func:`driveline_factory`).

    Attributes
    ----------
    driveline : hill.models.Driveline
        Base model; the axis parameters (and ``fixed``) override it.
    x, y : str
        Axis parameter names, keys of :data:`DRIVELINE_PARAMETERS`.
    settings : tuple of (str, float)
        Further parameters fixed on top of ``driveline`` (e.g. ``f0`` when
        speed is not an axis).
    """

    driveline: Any
    x: str = "f0"
    y: str = "offset_deg"
    settings: tuple = ()

    def __post_init__(self):
        for name in (self.x, self.y) + tuple(k for k, _ in self.settings):
            if name not in DRIVELINE_PARAMETERS:
                raise ValueError(f"unknown driveline parameter {name!r}; use one of {sorted(DRIVELINE_PARAMETERS)}")
        if self.x == self.y:
            raise ValueError(f"x and y must differ, both are {self.x!r}")
        names = {self.x, self.y} | {k for k, _ in self.settings}
        if "f0" not in names:
            raise ValueError("f0 is neither an axis nor fixed; pass f0=... to driveline_factory")
        if {"offset_deg"} & names and {"delta_deg", "gamma_deg"} & names:
            raise ValueError("offset_deg fixes delta and gamma together; do not combine it with delta_deg/gamma_deg")
        if {"c_d", "r_d"} <= names:
            raise ValueError("c_d and r_d are the same parameter; give only one")

    def model(self, x: float, y: float):
        """The :class:`~hill.models.Driveline` at ``(x, y)`` and the speed ``f0``.

        The axis values and the fixed ``settings`` are applied to the base
        ``driveline``: ``offset_deg`` sets ``delta = radians(offset_deg)``
        and ``gamma = -delta``; ``delta_deg`` and ``gamma_deg`` set one
        angle each; ``r_d`` sets ``c_d = r_d * xi_v``; ``tau_frac`` sets
        ``tau = tau_frac * tau_max`` (after the other changes).  The model's
        :class:`~hill.models.driveline.ValidityWarning` is suppressed here.

        Parameters
        ----------
        x : float
            Value of the horizontal-axis parameter ``self.x`` (in the units
            of :data:`DRIVELINE_PARAMETERS`, angles in degrees).
        y : float
            Value of the vertical-axis parameter ``self.y``.

        Returns
        -------
        driveline : hill.models.Driveline
            The base model with the changes applied.
        f0 : float
            ND shaft speed, from an axis or from ``settings``.

        Raises
        ------
        ValueError
            If the changed parameters are invalid for
            :class:`~hill.models.Driveline` (e.g. a negative ``c_d``).
        """
        values = dict(self.settings)
        values[self.x] = float(x)
        values[self.y] = float(y)
        d = self.driveline
        from .models.driveline import misalignment_angles

        changes: dict[str, float] = misalignment_angles(values)
        if "c_d" in values:
            changes["c_d"] = values["c_d"]
        if "r_d" in values:
            changes["c_d"] = values["r_d"] * d.xi_v
        with warnings.catch_warnings():
            # the paper itself plots tau = tau_max (Figs. 8d, 9d), the edge of
            # the model's validity range; the chart records tau_frac instead
            from .models.driveline import ValidityWarning

            warnings.simplefilter("ignore", ValidityWarning)
            if changes:
                d = d.replace(**changes)
            if "tau_frac" in values:
                d = d.replace(tau=values["tau_frac"] * d.tau_max)
        return d, values["f0"]

    def __call__(self, x: float, y: float) -> PeriodicSystem:
        """The periodic system (Eq. 18b) at ``(x, y)``."""
        d, f0 = self.model(x, y)
        return d.system(f0)

    def label(self, boundary) -> str:
        """Name the zone a traced boundary belongs to: predictor plus eigenvector.

        Only when ``f0`` is an axis.  The curve's *root* is its point of
        smallest other parameter (tongues open from zero misalignment or
        torque).  The label is ``"whirl"`` if the root lies within
        :data:`LABEL_TOLERANCE` of the nominal whirl speed ``f_w`` (Eq. 24)
        and, when the other axis is a misalignment angle or the torque, at
        zero of it: whirl is an instability of the aligned, unloaded shaft,
        and a zone that closes above zero misalignment is a parametric one
        even above ``f_w`` (on Fig. 4(d) the (f_phi+f2)/2 zone touches down
        at 1.6 deg, f0 = 2.07, above the whirl zone, which misalignment
        closes at 1.2 deg).  Otherwise the candidates are the Eq. 28 speeds
        (:func:`hill.resonance.predict`, ``k <= 2``) within that distance of
        the root; the system is analysed at the root and the resonant energy
        shares of the crossing exponent's eigenvector
        (:func:`hill.resonance.verify.mode_shares`) pick the candidate whose
        modes carry the most of it (ties: lower order, then nearer speed).
        The result is ``"formula, families"`` (e.g.
        ``"(f_phi+f1)/2, torsion-bending"``), or empty if no candidate is
        near.

        Parameters
        ----------
        boundary : hill.trace.Boundary

        Returns
        -------
        str
        """
        if "f0" not in (self.x, self.y) or len(boundary.points) == 0:
            return ""
        k = 0 if self.x == "f0" else 1
        root = boundary.points[np.argmin(boundary.points[:, 1 - k])]
        f0 = float(root[k])
        model, _ = self.model(*root)
        tolerance = LABEL_TOLERANCE * max(f0, 1.0)
        try:
            f_w = model.replace(delta=0.0, gamma=0.0, tau=0.0).whirl_speeds().f_w
        except Exception:  # the label is a convenience; never fail on it
            f_w = math.inf
        other = self.y if k == 0 else self.x
        at_zero = other not in WHIRL_FREE_AXES or abs(float(root[1 - k])) <= WHIRL_ZERO
        if abs(f0 - f_w) < tolerance and at_zero:
            return "whirl"
        from .resonance import predict
        from .resonance.verify import mode_shares

        table = predict(model, (max(f0 - 2 * tolerance, 1e-3), f0 + 2 * tolerance), k_max=2)
        rows = [r for r in table.rows if abs(r.f0 - f0) < tolerance]
        if not rows:
            return ""
        score = {}
        try:
            from .result import ConvergenceWarning
            from .solver import analyze

            system = self(*root)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                result = analyze(system, tol=1e-6)
            shares = dict(mode_shares(result, system, table.modes))
            score = {id(r): sum(shares.get(m, 0.0) for m in r.modes) for r in rows}
        except Exception:  # fall back on the nearest speed
            pass
        row = min(rows, key=lambda r: (-round(score.get(id(r), 0.0), 2), r.order or 0, abs(r.f0 - f0)))
        return f"{row.formula}, {row.families}"

    @property
    def fixed(self) -> dict:
        """Every parameter of the base model, plus the fixed settings and axis names."""
        import dataclasses

        out = {f.name: getattr(self.driveline, f.name) for f in dataclasses.fields(self.driveline)}
        out.update(dict(self.settings))
        out["x"], out["y"] = self.x, self.y
        out["tau_max"] = self.driveline.tau_max
        return out


def driveline_factory(driveline=None, x: str = "f0", y: str = "offset_deg", **fixed) -> DrivelineFactory:
    """A picklable factory over two driveline parameters.

    Parameters
    ----------
    driveline : hill.models.Driveline, optional
        Base model (default: the paper's Sec. 4 parameters,
        ``Driveline()``).
    x, y : str
        Axis parameters, keys of :data:`DRIVELINE_PARAMETERS`: ``f0``,
        ``offset_deg``, ``delta_deg``, ``gamma_deg``, ``tau_frac``, ``c_d``,
        ``r_d``.
    **fixed : float
        Further parameters of the same list held fixed, e.g. ``tau_frac=0.5``
        or ``f0=1.2`` (``f0`` is required when it is not an axis).

    Returns
    -------
    DrivelineFactory
        ``factory(x, y) -> PeriodicSystem`` with ``omega = 2 f0``.

    Raises
    ------
    ValueError
        On an unknown or conflicting parameter, or if ``f0`` is nowhere.
    """
    if driveline is None:
        from .models import Driveline

        driveline = Driveline()
    return DrivelineFactory(driveline, x, y, tuple(sorted((k, float(v)) for k, v in fixed.items())))


@dataclass(frozen=True)
class MathieuFactory:
    """The damped Mathieu equation ``x'' + 2 zeta x' + (a - 2 q cos 2t) x = 0``.

    A reference factory with axes ``(q, a)``: for ``zeta = 0`` the
    transition curves are ``scipy.special.mathieu_a`` / ``mathieu_b``.

    Attributes
    ----------
    zeta : float
        Damping ratio (default 0).
    """

    zeta: float = 0.0

    def __call__(self, q: float, a: float) -> PeriodicSystem:
        """The system at ``(q, a)``, ``omega = 2``."""
        return PeriodicSystem.from_fourier(
            2.0, M=[[1.0]], C=[[2.0 * self.zeta]], K={0: [[a]], 1: ([[-2.0 * q]], [[0.0]])})

    @property
    def fixed(self) -> dict:
        """``{"zeta": zeta}``."""
        return {"zeta": self.zeta}
