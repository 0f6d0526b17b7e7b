"""Factories: picklable ``factory(x, y) -> PeriodicSystem`` over two model parameters.

A *factory* is what :func:`hill.chart.stability_chart` and
:func:`hill.trace.trace_boundaries` evaluate on a grid or along a curve.
The generic modules take any picklable callable; the model-specific ones
live here:

* :func:`driveline_factory` / :class:`DrivelineFactory` - the driveline of
  :mod:`hill.models.driveline` over two of its parameters
  (:data:`DRIVELINE_PARAMETERS`), with a labeller for traced boundaries;
* :class:`MathieuFactory` - the damped Mathieu equation, a reference case;
* :class:`TwoDofFactory` - a damped two-degree-of-freedom system with a
  periodic stiffness, which has principal *and* sum-combination zones.

Every factory has ``fixed`` (its fixed parameters, recorded in charts) and
``axes`` (the names of its two arguments); the driveline and two-DOF
factories also have ``hints(x_range, y_range)``, the predicted resonance
locations as points of the chart.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..system import PeriodicSystem
from .driveline import Driveline, ValidityWarning, misalignment_angles

__all__ = [
    "DrivelineFactory",
    "driveline_factory",
    "MathieuFactory",
    "TwoDofFactory",
    "DRIVELINE_PARAMETERS",
]

#: A traced boundary is named after a predicted resonance (or the whirl
#: speed) when its root lies within this fraction of ``max(f0, 1)`` of it.
LABEL_TOLERANCE = 0.04

#: Axes whose zero is the aligned, unloaded shaft: a boundary is labelled
#: whirl only if its root lies at zero of such an axis (within WHIRL_ZERO,
#: in the axis' units).
WHIRL_FREE_AXES = ("offset_deg", "delta_deg", "gamma_deg", "tau_frac")
WHIRL_ZERO = 1e-6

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

#: Orders ``k`` of the first-order resonance conditions ``omega = S / k``
#: that :meth:`TwoDofFactory.hints` reports.
TWO_DOF_ORDERS = (1, 2)


def _top_points(speeds, x_range, y_range, speed_on_x: bool = True) -> list[tuple[float, float]]:
    """Sorted unique points ``(s, y_hi)`` (or ``(x_hi, s)``) for the speeds strictly inside their range."""
    (x0, x1), (y0, y1) = (float(v) for v in x_range), (float(v) for v in y_range)
    lo, hi = (x0, x1) if speed_on_x else (y0, y1)
    points = set()
    for s in speeds:
        s = float(s)
        if math.isfinite(s) and lo < s < hi:
            points.add((s, y1) if speed_on_x else (x1, s))
    return sorted(points)


# ------------------------------------------------------------- driveline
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

    @property
    def axes(self) -> tuple[str, str]:
        """``(x, y)``: the parameter names of the two arguments, e.g. ``("f0", "offset_deg")``."""
        return (self.x, self.y)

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
        f0 = values.pop("f0")
        return _changed_model(self.driveline, tuple(sorted(values.items()))), f0

    def __call__(self, x: float, y: float) -> PeriodicSystem:
        """The periodic system (Eq. 18b) at ``(x, y)``."""
        d, f0 = self.model(x, y)
        return d.system(f0)

    def hints(self, x_range, y_range) -> list[tuple[float, float]]:
        """Predicted resonance locations, as points ``(x, y)`` of the chart.

        Only when ``f0`` is an axis.  The candidates are the Eq. 28 speeds
        of :func:`hill.resonance.predict` (orders ``k <= 2``) for the model
        at the top of the other axis (misalignment and torque do not enter
        the prediction; the damping does), strictly inside the ``f0``
        range.  Each is placed on the far edge of the other axis, where
        tongues opening from zero misalignment or torque are widest:
        ``(f0_r, y_range[1])`` when ``f0`` is ``x``, ``(x_range[1], f0_r)``
        when it is ``y``.

        Parameters
        ----------
        x_range : (float, float)
            ``(lo, hi)`` of the horizontal-axis parameter ``self.x``.
        y_range : (float, float)
            ``(lo, hi)`` of the vertical-axis parameter ``self.y``.

        Returns
        -------
        list of (float, float)
            Sorted, without duplicates; empty if ``f0`` is not an axis or the
            prediction fails (hints are an aid; this method never raises on
            account of the model or the predictor).
        """
        if "f0" not in (self.x, self.y):
            return []
        try:
            from ..resonance import predict

            (x0, x1), (y0, y1) = (float(v) for v in x_range), (float(v) for v in y_range)
            on_x = self.x == "f0"
            lo, hi = (x0, x1) if on_x else (y0, y1)
            model, _ = self.model(0.5 * (x0 + x1), y1) if on_x else self.model(x1, 0.5 * (y0 + y1))
            rows = predict(model, (max(lo, 0.0), hi)).rows
            return _top_points([r.f0 for r in rows], x_range, y_range, speed_on_x=on_x)
        except Exception:  # hints are an optimisation; never fail on them
            return []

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
        f_w = _whirl_speed(model.replace(delta=0.0, gamma=0.0, tau=0.0))
        other = self.y if k == 0 else self.x
        at_zero = other not in WHIRL_FREE_AXES or abs(float(root[1 - k])) <= WHIRL_ZERO
        if abs(f0 - f_w) < tolerance and at_zero:
            return "whirl"
        from ..resonance import predict
        from ..resonance.verify import mode_shares

        table = predict(model, (max(f0 - 2 * tolerance, 1e-3), f0 + 2 * tolerance), k_max=2)
        rows = [r for r in table.rows if abs(r.f0 - f0) < tolerance]
        if not rows:
            return ""
        score = {}
        try:
            from ..result import ConvergenceWarning
            from ..solver import analyze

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
        out = {f.name: getattr(self.driveline, f.name) for f in dataclasses.fields(self.driveline)}
        out.update(dict(self.settings))
        out["x"], out["y"] = self.x, self.y
        out["tau_max"] = self.driveline.tau_max
        return out


@functools.lru_cache(maxsize=16)
def _changed_model(driveline, values: tuple):
    """The base model with the factory's parameters ``values`` (no ``f0``) applied, kept.

    A chart point and its neighbours at the same misalignment (a tracer's
    differences along the speed axis) share one model and its cached
    coefficient groups.
    """
    values = dict(values)
    d = driveline
    changes: dict[str, float] = misalignment_angles(values)
    if "c_d" in values:
        changes["c_d"] = values["c_d"]
    if "r_d" in values:
        changes["c_d"] = values["r_d"] * d.xi_v
    with warnings.catch_warnings():
        # the paper itself plots tau = tau_max (Figs. 8d, 9d), the edge of
        # the model's validity range; the chart records tau_frac instead
        warnings.simplefilter("ignore", ValidityWarning)
        if "tau_frac" in values:
            # tau_max depends on eps, eps_shear and nu only, none of them a factory
            # parameter: one replace (one validation) instead of two
            changes["tau"] = values["tau_frac"] * d.tau_max
        if changes:
            d = d.replace(**changes)
    return d


@functools.lru_cache(maxsize=64)
def _whirl_speed(model) -> float:
    """The nominal whirl speed ``f_w`` of a (hashable, frozen) driveline, kept per model.

    Every curve of one chart labels against the same aligned, unloaded
    model; its bracketing search is run once.
    """
    try:
        return float(model.whirl_speeds().f_w)
    except Exception:  # the label is a convenience; never fail on it
        return math.inf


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
        driveline = Driveline()
    return DrivelineFactory(driveline, x, y, tuple(sorted((k, float(v)) for k, v in fixed.items())))


# --------------------------------------------------------------- Mathieu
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

    @property
    def axes(self) -> tuple[str, str]:
        """``("q", "a")``."""
        return ("q", "a")

    def __call__(self, q: float, a: float) -> PeriodicSystem:
        """The system at ``(q, a)``, ``omega = 2``."""
        return PeriodicSystem.from_fourier(
            2.0, M=[[1.0]], C=[[2.0 * self.zeta]], K={0: [[a]], 1: ([[-2.0 * q]], [[0.0]])})

    @property
    def fixed(self) -> dict:
        """``{"zeta": zeta}``."""
        return {"zeta": self.zeta}


# --------------------------------------------------------------- two DOF
@dataclass(frozen=True)
class TwoDofFactory:
    """Two coupled oscillators with a periodic stiffness, over ``(omega, eps)``.

    The system is ``q'' + C q' + K(t) q = 0`` with ``q`` of size two,

    * ``C = 2 zeta diag(w1, w2)`` (modal damping ratio ``zeta``),
    * ``K(t) = diag(w1^2, w2^2) + eps K1 cos(omega t)``, with the full
      symmetric ``K1 = [[w1^2, w1 w2], [w1 w2, w2^2]]``.

    The diagonal of ``K1`` drives the principal parametric resonances
    ``omega ~ 2 w_i / k``; its off-diagonal coupling drives the
    sum-combination resonance ``omega ~ (w1 + w2) / k`` (a symmetric
    coupling gives no difference-combination zone at first order).  The
    zones open from ``eps = 0`` (width ``O(eps^k)``) once the excitation
    beats the damping, so ``eps`` is the vertical axis of a chart and
    ``omega`` the horizontal one.

    Attributes
    ----------
    w1, w2 : float
        Natural frequencies of the two oscillators (> 0, finite; defaults
        1.0 and 2.3, so no zone of order ``k <= 2`` coincides with another).
    zeta : float
        Damping ratio of both (>= 0, finite; default 0.01).

    Raises
    ------
    ValueError
        On a non-finite or non-positive frequency or a negative or
        non-finite damping ratio; the message names the parameter.
    """

    w1: float = 1.0
    w2: float = 2.3
    zeta: float = 0.01

    def __post_init__(self):
        for name, positive in (("w1", True), ("w2", True), ("zeta", False)):
            value = getattr(self, name)
            try:
                if isinstance(value, (bool, np.bool_)):
                    raise TypeError
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a real number, got {value!r}") from None
            if not math.isfinite(number):
                raise ValueError(f"{name} must be finite, got {value!r}")
            if positive and number <= 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
            if not positive and number < 0:
                raise ValueError(f"{name} must be non-negative, got {value!r}")
            object.__setattr__(self, name, number)

    @property
    def axes(self) -> tuple[str, str]:
        """``("omega", "eps")``."""
        return ("omega", "eps")

    def matrices(self, eps: float):
        """The constant matrices of the system at excitation depth ``eps``.

        Parameters
        ----------
        eps : float
            Excitation depth (the factor of ``K1``).

        Returns
        -------
        M, C, K0, Kc : ndarray, shape (2, 2)
            Mass (identity), damping, mean stiffness and the cosine
            amplitude ``eps K1`` of the stiffness.
        """
        w1, w2 = self.w1, self.w2
        K1 = np.array([[w1 * w1, w1 * w2], [w1 * w2, w2 * w2]])
        return (np.eye(2), 2.0 * self.zeta * np.diag([w1, w2]), np.diag([w1 * w1, w2 * w2]),
                float(eps) * K1)

    def __call__(self, omega: float, eps: float) -> PeriodicSystem:
        """The system at excitation frequency ``omega`` and depth ``eps``."""
        M, C, K0, Kc = self.matrices(eps)
        return PeriodicSystem.from_fourier(omega, M=M, C=C, K={0: K0, 1: (Kc, np.zeros((2, 2)))})

    def resonances(self) -> list[tuple[float, str]]:
        """First-order resonance frequencies with their formulas, for ``k`` in ``TWO_DOF_ORDERS``.

        Returns
        -------
        list of (float, str)
            ``(omega, formula)`` sorted by ``omega``: the principal zones
            ``2 w1 / k``, ``2 w2 / k`` and the sum combination
            ``(w1 + w2) / k``.
        """
        out = []
        for k in TWO_DOF_ORDERS:
            div = "" if k == 1 else f"/{k}"
            out += [(2.0 * self.w1 / k, f"2 w1{div}"), (2.0 * self.w2 / k, f"2 w2{div}"),
                    ((self.w1 + self.w2) / k, f"(w1+w2){div}")]
        return sorted(out)

    def hints(self, x_range, y_range) -> list[tuple[float, float]]:
        """Predicted resonance locations ``(omega_r, y_range[1])`` (first-order theory).

        The speeds of :meth:`resonances` strictly inside ``x_range``, each at
        the top of the ``eps`` range, where the zones are widest.

        Parameters
        ----------
        x_range : (float, float)
            ``(lo, hi)`` of ``omega``.
        y_range : (float, float)
            ``(lo, hi)`` of ``eps``.

        Returns
        -------
        list of (float, float)
            Sorted, without duplicates (coinciding zones give one point);
            empty on malformed ranges (never raises).
        """
        try:
            return _top_points([w for w, _ in self.resonances()], x_range, y_range)
        except Exception:  # hints are an aid; never fail on them
            return []

    @property
    def fixed(self) -> dict:
        """``{"w1": w1, "w2": w2, "zeta": zeta}``."""
        return {"w1": self.w1, "w2": self.w2, "zeta": self.zeta}
