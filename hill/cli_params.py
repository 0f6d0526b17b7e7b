"""Driveline parameters on the command line: names, defaults, values and ranges.

Every driveline option of ``hill`` takes a number, and the sweeping
subcommands also take a range ``START:STOP:COUNT`` (``COUNT`` points from
``START`` to ``STOP`` inclusive) or ``START:STOP``.  Angles are in degrees.
:func:`driveline_setup` turns the parsed options into a base
:class:`~hill.models.Driveline`, the fixed values and the swept axes.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .models import Driveline, ValidityWarning
from .models.driveline import misalignment_angles

__all__ = ["CliError", "Range", "PARAMETERS", "SWEEPABLE", "parse_number", "parse_value",
           "driveline_setup", "DrivelineSetup"]


class CliError(Exception):
    """A user error: reported as one line, exit status 1."""


@dataclass(frozen=True)
class Range:
    """A parameter range ``START:STOP[:COUNT]``.

    Attributes
    ----------
    start, stop : float
    count : int or None
        Number of points (None when not given).
    """

    start: float
    stop: float
    count: int | None = None

    def values(self, default_count: int | None = None) -> np.ndarray:
        """The points ``linspace(start, stop, count)``.

        Parameters
        ----------
        default_count : int, optional
            Used when the range has no count.

        Returns
        -------
        ndarray
        """
        count = self.count or default_count
        if count is None:
            raise CliError(f"range {self} needs a point count: START:STOP:COUNT")
        return np.linspace(self.start, self.stop, count)

    def __str__(self) -> str:
        tail = "" if self.count is None else f":{self.count}"
        return f"{self.start:g}:{self.stop:g}{tail}"


#: CLI name (``--offset-deg`` is ``offset_deg``) to meaning and paper default.
PARAMETERS = {
    "f0": ("ND shaft speed Omega_0 / Omega_ND", None),
    "offset_deg": ("offset misalignment, delta = -gamma, degrees", 0.0),
    "delta_deg": ("input misalignment delta, degrees", 0.0),
    "gamma_deg": ("output misalignment gamma, degrees", 0.0),
    "tau": ("ND load torque", 0.0),
    "tau_frac": ("load torque as a fraction of the yield torque tau_max", 0.0),
    "c_d": ("ND mid-span damper coefficient", 0.0),
    "mu": ("ND load inertia J_L / (m L^3)", 0.253),
    "eps": ("slenderness ratio d / L", 0.012),
    "xi_v": ("ND internal (material) loss factor", 0.004),
}

#: Parameters that may be chart or trace axes (those of hill.models.DRIVELINE_PARAMETERS).
SWEEPABLE = ("f0", "offset_deg", "delta_deg", "gamma_deg", "tau_frac", "c_d")


def parse_number(text: str, name: str) -> float:
    """A finite float, or a :class:`CliError` naming the option.

    Parameters
    ----------
    text : str
    name : str
        Option name for the message.

    Returns
    -------
    float
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise CliError(f"{name}: not a number: {text!r}") from None
    if not math.isfinite(value):
        raise CliError(f"{name}: must be a finite number, got {text!r}")
    return value


def parse_value(text: str, name: str, allow_range: bool) -> float | Range:
    """A number, or (where allowed) a range ``START:STOP[:COUNT]``.

    Parameters
    ----------
    text : str
    name : str
        Option name for messages.
    allow_range : bool
        Whether a range is accepted here.

    Returns
    -------
    float or Range
    """
    if ":" not in text:
        return parse_number(text, name)
    if not allow_range:
        raise CliError(f"{name}: this subcommand takes a single value, not the range {text!r}")
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise CliError(f"{name}: bad range {text!r}; write START:STOP:COUNT, e.g. 0:10:21")
    start = parse_number(parts[0], f"{name} range start")
    stop = parse_number(parts[1], f"{name} range stop")
    count = None
    if len(parts) == 3:
        try:
            count = int(parts[2])
        except ValueError:
            raise CliError(f"{name}: bad range {text!r}; COUNT must be a whole number") from None
        if count < 2:
            raise CliError(f"{name}: bad range {text!r}; COUNT must be at least 2")
    if not stop > start:
        raise CliError(f"{name}: bad range {text!r}; STOP must be larger than START")
    return Range(start, stop, count)


def option(name: str) -> str:
    """``offset_deg`` -> ``--offset-deg``."""
    return "--" + name.replace("_", "-")


@dataclass(frozen=True)
class DrivelineSetup:
    """What the driveline options say.

    Attributes
    ----------
    base : Driveline
        The model with every fixed parameter applied.
    fixed : dict
        Fixed values given on the command line (CLI names).
    axes : dict
        Swept parameters: CLI name to :class:`Range`, in command-line order.
    warnings : list of str
        Validity warnings raised while building the model.
    """

    base: Driveline
    fixed: dict
    axes: dict
    warnings: list

    @property
    def f0(self) -> float | None:
        """The fixed speed, if any."""
        return self.fixed.get("f0")

    def describe(self) -> dict:
        """Every parameter in CLI names, with the model's derived values."""
        b = self.base
        out = {"eps": b.eps, "xi_v": b.xi_v, "mu": b.mu, "c_d": b.c_d,
               # + 0.0 turns -0.0 (gamma = -delta at zero offset) into 0.0
               "delta_deg": math.degrees(b.delta) + 0.0, "gamma_deg": math.degrees(b.gamma) + 0.0,
               "tau": b.tau, "tau_frac": b.tau_fraction, "tau_max": b.tau_max}
        if self.f0 is not None:
            out["f0"] = self.f0
        for name, r in self.axes.items():
            out[name] = str(r)
        return out


def _check_conflicts(given: dict) -> None:
    if "offset_deg" in given and ({"delta_deg", "gamma_deg"} & set(given)):
        raise CliError("--offset-deg sets delta and gamma together; do not combine it with "
                       "--delta-deg or --gamma-deg")
    if "tau" in given and "tau_frac" in given:
        raise CliError("--tau and --tau-frac are the same torque; give only one")


def _build(kwargs: dict, strict: bool) -> tuple[Driveline, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ValidityWarning)
        try:
            if "tau_frac" in kwargs:
                frac = kwargs.pop("tau_frac")
                model = Driveline.with_torque_fraction(frac, **kwargs)
            else:
                model = Driveline(**kwargs)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    texts = [str(w.message) for w in caught if issubclass(w.category, ValidityWarning)]
    if texts and strict:
        raise CliError(texts[0] + " (--strict)")
    return model, texts


def _model_kwargs(values: dict) -> dict:
    kw = {}
    for name in ("mu", "eps", "xi_v", "c_d", "tau", "tau_frac"):
        if name in values:
            kw[name] = values[name]
    kw.update(misalignment_angles(values))
    return kw


def driveline_setup(args, *, max_axes: int = 0, strict: bool = False) -> DrivelineSetup:
    """Read the driveline options of a parsed command line.

    Parameters
    ----------
    args : argparse.Namespace
        Holds one string (or None) per name of :data:`PARAMETERS`.
    max_axes : int
        How many parameters may be ranges (0 for ``hill point``, 2 for
        ``chart`` and ``trace``).
    strict : bool
        Turn validity warnings (Eq. 23, misalignment above 10 degrees,
        torque at or above tau_max) into errors.

    Returns
    -------
    DrivelineSetup

    Raises
    ------
    CliError
        On a malformed value or range, a conflict, too many ranges, a
        parameter that cannot be swept, an invalid model, or (with
        ``strict``) a validity warning.  The corners of the swept ranges are
        checked too.
    """
    given: dict = {}
    for name in PARAMETERS:
        text = getattr(args, name, None)
        if text is not None:
            given[name] = parse_value(text, option(name), allow_range=max_axes > 0)
    _check_conflicts(given)
    axes = {k: v for k, v in given.items() if isinstance(v, Range)}
    fixed = {k: v for k, v in given.items() if not isinstance(v, Range)}
    if len(axes) > max_axes:
        allowed = "no ranges" if max_axes == 0 else "one range" if max_axes == 1 else f"at most {max_axes} ranges"
        raise CliError(f"this subcommand takes {allowed}; got ranges for {', '.join(option(k) for k in axes)}")
    for name in axes:
        if name not in SWEEPABLE:
            hint = " (sweep --tau-frac instead)" if name == "tau" else ""
            raise CliError(f"{option(name)} cannot be swept{hint}; sweepable: "
                           + ", ".join(option(k) for k in SWEEPABLE))
    if "f0" in fixed and fixed["f0"] <= 0:
        raise CliError(f"--f0 must be positive, got {fixed['f0']:g}")
    if "f0" in axes and axes["f0"].start <= 0:
        raise CliError(f"--f0 range must stay positive, got {axes['f0']}")
    base, texts = _build(_model_kwargs(fixed), strict)
    # the corners of the swept ranges must be valid too
    names = [k for k in axes if k != "f0"]
    for corner in np.ndindex(*(2,) * len(names)):
        values = dict(fixed)
        for name, side in zip(names, corner):
            r = axes[name]
            values[name] = r.stop if side else r.start
        if names:
            _, more = _build(_model_kwargs(values), strict)
            texts += [t for t in more if t not in texts]
    return DrivelineSetup(base, fixed, axes, texts)
