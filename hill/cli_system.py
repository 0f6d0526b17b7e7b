"""System files for the command line: Fourier coefficient matrices in JSON or TOML.

A *system file* describes a :class:`hill.PeriodicSystem` without any Python,
for ``hill point --system FILE`` and ``hill chart --system FILE``::

    {"omega": 2.0,
     "M": [[1.0]],
     "C": {"0": [[0.1]]},
     "K": {"0": [[1.0]], "1": {"cos": [[-2.0]], "sin": [[0.0]]}}}

* ``omega`` (required): fundamental angular frequency, > 0.
* Second order: ``M`` and ``K`` required, ``C`` optional.  First order:
  ``A`` alone.  Optional ``name`` and ``description`` strings.
* Each coefficient is a square matrix (constant coefficient) or a table
  keyed by harmonic number ``"0"``, ``"1"``, ...: harmonic 0 is a matrix,
  harmonic ``k >= 1`` is ``{"cos": Xc, "sin": Xs}`` (a missing part is
  zero), meaning ``X(t) = X0 + sum_k Xc cos(k omega t) + Xs sin(k omega t)``.
  A number is a 1x1 matrix.  Entries are real.

A chart over such a system varies two *entry paths*, each ``omega`` or
``COEF.HARMONIC[.cos|.sin][i][j]`` (e.g. ``K.1.cos[0][0]``); the indices
may be left out for a 1x1 system.  A harmonic or coefficient the file does
not have starts from zero.  See ``docs/cli.md``.
"""

from __future__ import annotations

import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from .system import PeriodicSystem

__all__ = ["SystemSpec", "EntryPath", "load_system_file", "parse_entry_path", "FileSystemFactory"]

#: Coefficient names of each order.
ORDER_COEFFICIENTS = {2: ("M", "C", "K"), 1: ("A",)}

#: Highest harmonic a system file may give: a coefficient harmonic h needs
#: a truncation of at least h harmonics, and past a few hundred the Hill
#: matrix of even one degree of freedom no longer fits an eigensolver.
MAX_FILE_HARMONIC = 1000

#: Top-level keys a system file may hold besides the coefficients.
OTHER_KEYS = ("omega", "name", "description")

_PATH = re.compile(
    r"^(?P<coef>[MCKA])\.(?P<h>\d+)(?:\.(?P<part>cos|sin))?"
    r"(?:\[(?P<i>\d+)\]\[(?P<j>\d+)\]|\[(?P<i2>\d+)\s*,\s*(?P<j2>\d+)\])?$"
)


def _matrix(value, where: str) -> np.ndarray:
    if isinstance(value, bool):
        raise ValueError(f"{where}: expected a number or a matrix, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a matrix of real numbers (rows of equal length)") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{where}: expected a square matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where}: entries must be finite numbers")
    return arr


def _harmonic(key, where: str) -> int:
    text = str(key)
    if not text.isdigit():
        raise ValueError(f"{where}: harmonic keys must be 0, 1, 2, ...; got {key!r}")
    return int(text)


@dataclass(frozen=True, eq=False)
class SystemSpec:
    """A system file, parsed: real Fourier coefficient matrices by entry.

    Attributes
    ----------
    omega : float
        Fundamental angular frequency.
    order : int
        2 (``M q'' + C q' + K q = 0``) or 1 (``x' = A x``).
    terms : dict
        ``{(coef, harmonic, part): matrix}`` with ``part`` ``"mean"`` for
        harmonic 0 and ``"cos"`` or ``"sin"`` otherwise; shape ``(n, n)``.
    name : str
        The file's ``name`` (or its file name).
    """

    omega: float
    order: int
    terms: Mapping
    name: str = ""

    @property
    def n(self) -> int:
        """Matrix size."""
        return next(iter(self.terms.values())).shape[0]

    def with_values(self, values: Mapping["EntryPath", float]) -> "SystemSpec":
        """A copy with some entries (or ``omega``) replaced.

        Parameters
        ----------
        values : mapping of EntryPath to float
            New values.

        Returns
        -------
        SystemSpec
        """
        terms = {k: v.copy() for k, v in self.terms.items()}
        omega = self.omega
        n = self.n
        for path, value in values.items():
            if path.coef is None:
                omega = float(value)
                continue
            key = (path.coef, path.harmonic, path.part)
            m = terms.setdefault(key, np.zeros((n, n)))
            m[path.i, path.j] = float(value)
        return SystemSpec(omega, self.order, terms, self.name)

    def system(self) -> PeriodicSystem:
        """The :class:`hill.PeriodicSystem` (validated there).

        Returns
        -------
        hill.PeriodicSystem
        """
        n = self.n
        coefs: dict[str, dict] = {}
        for (coef, h, part), m in self.terms.items():
            spec = coefs.setdefault(coef, {})
            if h == 0:
                spec[0] = m
            else:
                pair = list(spec.get(h, (np.zeros((n, n)), np.zeros((n, n)))))
                pair[0 if part == "cos" else 1] = m
                spec[h] = tuple(pair)
        for spec in coefs.values():
            spec.setdefault(0, np.zeros((n, n)))
        if self.order == 1:
            return PeriodicSystem.first_order(self.omega, coefs["A"])
        return PeriodicSystem.from_fourier(self.omega, coefs["M"], coefs.get("C"), coefs["K"])


def _parse(data, source: str) -> SystemSpec:
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: the file must hold a table (JSON object) at the top")
    coefficient_keys = [k for k in data if k not in OTHER_KEYS]
    unknown = [k for k in coefficient_keys if k not in ("M", "C", "K", "A")]
    if unknown:
        raise ValueError(f"{source}: unknown key {unknown[0]!r}; allowed: omega, M, C, K (or A), name, description")
    if "omega" not in data:
        raise ValueError(f"{source}: 'omega' (the fundamental angular frequency) is required")
    omega = data["omega"]
    if isinstance(omega, bool) or not isinstance(omega, (int, float)) or not np.isfinite(omega) or omega <= 0:
        raise ValueError(f"{source}: omega must be a positive finite number, got {omega!r}")
    if "A" in data:
        if any(k in data for k in ("M", "C", "K")):
            raise ValueError(f"{source}: give either A (first order) or M, C, K (second order), not both")
        order = 1
    else:
        missing = [k for k in ("M", "K") if k not in data]
        if missing:
            raise ValueError(f"{source}: a second-order system needs M and K; {missing[0]} is missing")
        order = 2
    terms: dict = {}
    for coef in ORDER_COEFFICIENTS[order]:
        if coef not in data:
            continue
        value = data[coef]
        if not isinstance(value, Mapping):
            terms[(coef, 0, "mean")] = _matrix(value, f"{source}: {coef}")
            continue
        if not value:
            raise ValueError(f"{source}: {coef} is empty")
        seen: dict = {}
        for key, item in value.items():
            h = _harmonic(key, f"{source}: {coef}")
            if h in seen:
                raise ValueError(f"{source}: {coef} has harmonic {h} twice (keys {seen[h]!r} and {key!r})")
            seen[h] = key
            if h > MAX_FILE_HARMONIC:
                raise ValueError(f"{source}: {coef} harmonic {h} is above {MAX_FILE_HARMONIC}, "
                                 "more than any truncation could resolve")
            where = f"{source}: {coef}.{h}"
            if h == 0:
                if isinstance(item, Mapping):
                    raise ValueError(f"{where}: the mean term is a plain matrix, not a cos/sin table")
                terms[(coef, 0, "mean")] = _matrix(item, where)
                continue
            if not isinstance(item, Mapping) or not item or set(item) - {"cos", "sin"}:
                raise ValueError(f'{where}: harmonic {h} must be a table {{"cos": matrix, "sin": matrix}}')
            for part, m in item.items():
                terms[(coef, h, part)] = _matrix(m, f"{where}.{part}")
    sizes = {m.shape[0] for m in terms.values()}
    if len(sizes) != 1:
        raise ValueError(f"{source}: matrices of different sizes {sorted(sizes)}")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise ValueError(f"{source}: name must be a string")
    spec = SystemSpec(float(omega), order, terms, name or Path(source).name)
    spec.system()  # validate once, here
    return spec


def load_system_file(path) -> SystemSpec:
    """Read a system file (``.json`` or ``.toml``).

    Parameters
    ----------
    path : str or os.PathLike
        The file; ``.toml`` is read with :mod:`tomllib`, anything else as
        JSON.

    Returns
    -------
    SystemSpec

    Raises
    ------
    ValueError
        If the file cannot be parsed or does not describe a valid system.
    OSError
        If it cannot be read.
    """
    p = Path(path)
    text = p.read_bytes()
    try:
        data = tomllib.loads(text.decode()) if p.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        kind = "TOML" if p.suffix.lower() == ".toml" else "JSON"
        raise ValueError(f"{p}: not valid {kind}: {exc}") from None
    return _parse(data, str(p))


@dataclass(frozen=True)
class EntryPath:
    """One number of a system file: ``omega`` or a matrix entry.

    Attributes
    ----------
    text : str
        As written, e.g. ``"K.1.cos[0][0]"``.
    coef : str or None
        ``"M"``, ``"C"``, ``"K"``, ``"A"``; None for ``omega``.
    harmonic : int
    part : str
        ``"mean"``, ``"cos"`` or ``"sin"``.
    i, j : int
        Row and column.
    """

    text: str
    coef: str | None = None
    harmonic: int = 0
    part: str = "mean"
    i: int = 0
    j: int = 0


def parse_entry_path(text: str, spec: SystemSpec) -> EntryPath:
    """Parse an entry path against a system.

    Parameters
    ----------
    text : str
        ``omega`` or ``COEF.HARMONIC[.cos|.sin][i][j]``.
    spec : SystemSpec
        The system it refers to (for the order and size checks).

    Returns
    -------
    EntryPath

    Raises
    ------
    ValueError
        If the path is malformed or does not fit the system.
    """
    text = text.strip()
    if text == "omega":
        return EntryPath(text)
    m = _PATH.match(text)
    if not m:
        raise ValueError(f"bad entry path {text!r}; write omega or COEF.HARMONIC[.cos|.sin][i][j], "
                         "e.g. K.1.cos[0][0]")
    coef, h, part = m["coef"], int(m["h"]), m["part"]
    if coef not in ORDER_COEFFICIENTS[spec.order]:
        raise ValueError(f"entry path {text!r}: this {'first' if spec.order == 1 else 'second'}-order "
                         f"system has coefficients {', '.join(ORDER_COEFFICIENTS[spec.order])}")
    if h == 0 and part:
        raise ValueError(f"entry path {text!r}: harmonic 0 has no cos/sin part; write {coef}.0[i][j]")
    if h > 0 and not part:
        raise ValueError(f"entry path {text!r}: harmonic {h} needs .cos or .sin")
    i = m["i"] if m["i"] is not None else m["i2"]
    j = m["j"] if m["j"] is not None else m["j2"]
    if i is None:
        if spec.n != 1:
            raise ValueError(f"entry path {text!r}: give the entry, e.g. {text}[0][0] ({spec.n}x{spec.n} system)")
        i = j = 0
    i, j = int(i), int(j)
    if i >= spec.n or j >= spec.n:
        raise ValueError(f"entry path {text!r}: index out of range for a {spec.n}x{spec.n} system")
    return EntryPath(text, coef, h, part or "mean", i, j)


@dataclass(frozen=True)
class FileSystemFactory:
    """A picklable ``factory(x, y) -> PeriodicSystem`` over two entries of a system file.

    Attributes
    ----------
    spec : SystemSpec
        The base system.
    x, y : EntryPath
        The entries set to the chart coordinates.
    """

    spec: SystemSpec
    x: EntryPath
    y: EntryPath

    def __call__(self, x: float, y: float) -> PeriodicSystem:
        """The system with entry ``x`` and entry ``y`` set."""
        return self.spec.with_values({self.x: x, self.y: y}).system()

    @property
    def fixed(self) -> dict:
        """The file's name and size and the axis paths."""
        return {"system": self.spec.name, "order": self.spec.order, "n": self.spec.n,
                "x": self.x.text, "y": self.y.text}
