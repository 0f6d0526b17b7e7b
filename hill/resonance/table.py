"""Resonance tables: rows, verification results and their text forms.

A :class:`ResonanceTable` is what :func:`hill.resonance.predict` returns and
what :meth:`ResonanceTable.verify` refines.  Rows are frozen; a verified row
carries a :class:`Verification`.  ``to_records()`` is the canonical flat
form; CSV, Markdown, LaTeX and ``str()`` are rendered from it, and
:meth:`ResonanceTable.from_csv` reads the CSV back to equal records.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

from .labels import Kind, Mode

__all__ = ["ResonanceRow", "Verification", "ResonanceTable", "PREDICTED_KEYS", "VERIFIED_KEYS", "TIP_KEYS"]

#: Record keys of every row, in column order.
PREDICTED_KEYS = ("f0", "formula", "kind", "families", "order", "modes", "spread")

#: Further record keys once a table has been verified.
VERIFIED_KEYS = (
    "unstable", "f0_lo", "f0_hi", "width", "growth_rate", "f0_peak",
    "participation", "shares", "confirmed", "open", "intervals", "evaluations", "warnings",
)

#: Further record keys of a table with zone tips (:meth:`ResonanceTable.with_tips`):
#: where the zone appears first (its speed and the least value of the other
#: parameter), and the parameter's name.
TIP_KEYS = ("tip_f0", "tip", "tip_parameter")

#: How each record key is read back from CSV text.
_FLOAT_KEYS = {"f0", "spread", "f0_lo", "f0_hi", "width", "growth_rate", "f0_peak", "tip_f0", "tip"}
_INT_KEYS = {"order", "evaluations", "warnings"}
_BOOL_KEYS = {"unstable", "confirmed"}

#: Separator of list-valued record fields (modes, participation, shares).
LIST_SEP = ";"


@dataclass(frozen=True)
class Verification:
    """What Hill's method found in one zone.

    Attributes
    ----------
    unstable : bool
        An unstable interval was found and attributed to this row.
    f0_lo, f0_hi : float or None
        Its boundaries (root-found), None if stable.
    growth_rate : float
        Largest growth rate found (in the interval if unstable; otherwise the
        largest over the probed window, negative for a damped stable system).
    f0_peak : float
        Where ``growth_rate`` was found.
    shares : tuple of (str, float)
        Resonant energy share of each mode in the dominant exponent's
        eigenvector at ``f0_peak``, largest first, then ``("off", x)``: the
        fraction of energy off every mode's resonance (see
        :func:`hill.resonance.verify.mode_shares`).
    participation : tuple of str
        Modes whose share is at least ``PARTICIPATION_MIN``.
    confirmed : bool or None
        Whether the participating modes agree with the row's label; None if
        stable.
    open : str
        ``""``; or ``"lo"``, ``"hi"``, ``"lo,hi"`` when that boundary was not
        found within the probed range (the interval continues beyond it).
    intervals : tuple of (float, float)
        The unstable sub-intervals attributed to the row (more than one when
        a stable gap splits the zone); ``f0_lo``/``f0_hi`` are their hull.
    evaluations : int
        Floquet evaluations spent on this row (shared scan points are
        charged to the first row that used them).
    warnings : int
        ConvergenceWarnings caught on those evaluations (Jordan blocks at
        boundaries).
    """

    unstable: bool
    f0_lo: float | None
    f0_hi: float | None
    growth_rate: float
    f0_peak: float
    shares: tuple[tuple[str, float], ...] = ()
    participation: tuple[str, ...] = ()
    confirmed: bool | None = None
    open: str = ""
    intervals: tuple[tuple[float, float], ...] = ()
    evaluations: int = 0
    warnings: int = 0

    @property
    def width(self) -> float | None:
        """Total length of the unstable intervals (``f0_hi - f0_lo`` for one); None if stable."""
        if self.f0_lo is None or self.f0_hi is None:
            return None
        if len(self.intervals) > 1:
            return float(sum(b - a for a, b in self.intervals))
        return self.f0_hi - self.f0_lo


@dataclass(frozen=True)
class ResonanceRow:
    """One candidate (or found) resonance zone.

    Attributes
    ----------
    f0 : float
        Predicted parameter value; for whirl and unpredicted rows the
        parameter of largest growth.
    formula : str
        The prediction as text, e.g. ``"(f_phi+f1)/2"``; empty for whirl and
        unpredicted rows.
    kind : Kind
    families : str
        Pair label, e.g. ``"torsion-bending"``.
    order : int or None
        ``k`` of Eq. 28; None for whirl and unpredicted rows.
    modes : tuple of str
        Names of the modes involved (one for a principal zone).
    spread : float
        Half-range of the prediction over split frequencies (0 if none).
    verification : Verification or None
    tip : (float, float) or None
        Where the zone appears first over a range of another parameter
        (misalignment, torque): ``(f0, least value)`` from traced
        boundaries (:meth:`ResonanceTable.with_tips`); None if not asked or
        not found in the range.
    """

    f0: float
    formula: str
    kind: Kind
    families: str
    order: int | None
    modes: tuple[str, ...]
    spread: float = 0.0
    verification: Verification | None = None
    tip: tuple | None = None

    def record(self, verified: bool, tip_parameter: str = "") -> dict[str, Any]:
        """The row as a flat dict (see :meth:`ResonanceTable.to_records`).

        Parameters
        ----------
        verified : bool
            Also write the :data:`VERIFIED_KEYS` from ``verification``
            (which must then be set); otherwise only the
            :data:`PREDICTED_KEYS`.
        tip_parameter : str, optional
            Also write the :data:`TIP_KEYS` (the table has tips over this
            parameter).

        Returns
        -------
        dict of str to str, int, float, bool or None
            ``kind`` as its value string; list-valued fields (``modes``,
            ``participation``, ``shares``, ``intervals``) joined with
            ``";"``, shares written ``name=share`` (four decimals) and
            intervals ``lo:hi``.

        Raises
        ------
        AttributeError
            If ``verified`` is true but the row has no verification.
        """
        rec = {
            "f0": self.f0, "formula": self.formula, "kind": self.kind.value,
            "families": self.families, "order": self.order,
            "modes": LIST_SEP.join(self.modes), "spread": self.spread,
        }
        if verified:
            v = self.verification
            rec.update({
                "unstable": v.unstable, "f0_lo": v.f0_lo, "f0_hi": v.f0_hi, "width": v.width,
                "growth_rate": v.growth_rate, "f0_peak": v.f0_peak,
                "participation": LIST_SEP.join(v.participation),
                "shares": LIST_SEP.join(f"{n}={s:.4f}" for n, s in v.shares),
                "confirmed": v.confirmed, "open": v.open,
                "intervals": LIST_SEP.join(f"{a!r}:{b!r}" for a, b in v.intervals),
                "evaluations": v.evaluations, "warnings": v.warnings,
            })
        if tip_parameter:
            rec.update({"tip_f0": None if self.tip is None else float(self.tip[0]),
                        "tip": None if self.tip is None else float(self.tip[1]),
                        "tip_parameter": tip_parameter})
        return rec


def _sorted_rows(rows) -> tuple[ResonanceRow, ...]:
    return tuple(sorted(rows, key=lambda r: (r.f0, r.kind.value, r.formula)))


@dataclass(frozen=True, eq=False)
class ResonanceTable:
    """Predicted (and optionally verified) resonance zones, sorted by parameter.

    Attributes
    ----------
    rows : tuple of ResonanceRow
        Sorted by ``f0``.
    modes : tuple of Mode
        The modes the prediction used.
    f0_range : (float, float)
    k_max : int
    modulation : float or callable
        ``a`` of ``W = a f0`` (2 for the driveline), or ``W(f0)``.
    info : mapping
        How the table was made (frequencies, and after verification the
        settings, the number of Floquet evaluations and the time taken).
    tip_parameter : str
        The parameter the rows' tips range over (``"offset_deg"``, ...);
        empty when the table has no tips.
    """

    rows: tuple[ResonanceRow, ...]
    modes: tuple[Mode, ...] = ()
    f0_range: tuple[float, float] = (0.0, math.inf)
    k_max: int = 0
    modulation: Any = 1.0
    info: Mapping[str, Any] = field(default_factory=dict)
    tip_parameter: str = ""

    def __post_init__(self):
        object.__setattr__(self, "rows", _sorted_rows(self.rows))
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "info", dict(self.info))

    # ---------------------------------------------------------------- access
    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __getitem__(self, i) -> ResonanceRow:
        return self.rows[i]

    @property
    def verified(self) -> bool:
        """True if every row carries a verification."""
        return bool(self.rows) and all(r.verification is not None for r in self.rows)

    def find(self, formula: str) -> ResonanceRow:
        """The row with this formula text.

        Parameters
        ----------
        formula : str
            The formula exactly as in :attr:`ResonanceRow.formula`, e.g.
            ``"(f_phi+f1)/2"``.

        Returns
        -------
        ResonanceRow
            The first such row in table order (by ``f0``).

        Raises
        ------
        KeyError
            If there is none.
        """
        for r in self.rows:
            if r.formula == formula:
                return r
        raise KeyError(f"no row with formula {formula!r}; have {[r.formula for r in self.rows]}")

    def near(self, f0: float) -> ResonanceRow:
        """The row whose ``f0`` is nearest to the given value.

        Parameters
        ----------
        f0 : float
            Parameter value to look near.

        Returns
        -------
        ResonanceRow
            The row minimising ``abs(row.f0 - f0)``; on a tie, the first in
            table order.

        Raises
        ------
        KeyError
            If the table is empty.
        """
        if not self.rows:
            raise KeyError("empty table")
        return min(self.rows, key=lambda r: abs(r.f0 - f0))

    def select(self, *, kind=None, families=None) -> "ResonanceTable":
        """A table with only the rows of this kind and/or families.

        Both filters apply together; the other fields (``modes``,
        ``f0_range``, ``info``, ...) are kept.

        Parameters
        ----------
        kind : Kind, str or iterable of Kind or str, optional
            Kind(s) to keep, e.g. ``"sum"`` or ``[Kind.SUM, Kind.DIFFERENCE]``;
            default: every kind.
        families : str or iterable of str, optional
            Pair label(s) to keep, e.g. ``"torsion-bending"``; default: every
            family.

        Returns
        -------
        ResonanceTable

        Raises
        ------
        ValueError
            If a kind is not a :class:`Kind` value.
        """
        kinds = None if kind is None else {Kind(k) for k in ([kind] if isinstance(kind, (str, Kind)) else kind)}
        fams = None if families is None else ({families} if isinstance(families, str) else set(families))
        keep = [r for r in self.rows
                if (kinds is None or r.kind in kinds) and (fams is None or r.families in fams)]
        return replace(self, rows=tuple(keep))

    # ------------------------------------------------------------ verification
    def verify(self, model, **kwargs) -> "ResonanceTable":
        """Probe every zone with Hill's method; see :func:`hill.resonance.verify.verify`.

        Parameters
        ----------
        model : object with ``.system(f0)``, or callable
            The system family: a :class:`hill.models.Driveline` (with the
            misalignment, torque and damping to test) or any callable
            ``f0 -> PeriodicSystem``.
        **kwargs
            Forwarded to :func:`hill.resonance.verify.verify`, all optional:
            ``window`` (relative half-width of each detuning window, default
            0.05), ``points`` (samples per window, default 12),
            ``scan_points`` (samples of a coarse scan of ``f0_range``,
            default 40, 0 for none), ``tol`` (tolerance of
            :func:`hill.analyze`, default 1e-8), ``harmonics`` (``"adaptive"``,
            the default, None or an int), ``xtol`` (relative tolerance of the
            boundaries, default 1e-9), ``refine`` (search a window with no
            unstable sample for its largest growth rate, default True) and
            ``nominal`` (callable ``f0 -> (M, C, K)`` for the whirl test;
            default ``model.nominal_matrices`` if it exists).

        Returns
        -------
        ResonanceTable
            Same predicted rows, each with a :class:`Verification`, plus
            ``whirl`` and ``unpredicted`` rows; ``info`` records the
            settings, the number of Floquet evaluations and the time.

        Raises
        ------
        ValueError
            On a bad window, number of points or tolerance.
        TypeError
            If ``model`` has no ``system`` method and is not callable, or on
            an unknown keyword argument.
        """
        from .verify import verify

        return verify(self, model, **kwargs)

    # ----------------------------------------------------------------- output
    def to_records(self) -> list[dict[str, Any]]:
        """Rows as dicts of plain values (str, int, float, bool, None).

        Keys: ``f0, formula, kind, families, order, modes, spread``; after
        verification also ``unstable, f0_lo, f0_hi, width, growth_rate,
        f0_peak, participation, shares, confirmed, open, evaluations,
        warnings``; with tips (:meth:`with_tips`) also ``tip_f0, tip,
        tip_parameter``.  List-valued fields are joined with ``";"`` and
        shares written ``name=share``.
        """
        verified = self.verified
        return [r.record(verified, self.tip_parameter) for r in self.rows]

    @property
    def columns(self) -> tuple[str, ...]:
        """Record keys in column order."""
        return PREDICTED_KEYS + (VERIFIED_KEYS if self.verified else ()) + (TIP_KEYS if self.tip_parameter else ())

    def with_tips(self, zones, parameter: str) -> "ResonanceTable":
        """A copy whose rows carry the tips of their traced zones.

        Parameters
        ----------
        zones : sequence of hill.zones.Zone
            :func:`hill.zones.traced_zones` of a chart traced over ``f0``
            and ``parameter`` (e.g. ``trace_boundaries`` of
            ``driveline_factory(model, x="f0", y="offset_deg")``).
        parameter : str
            Name of the chart's other axis (the tips' second value).

        Returns
        -------
        ResonanceTable
            Each predicted row takes the tip of the zone with its formula
            and families (the whirl row that of the whirl zone); rows no
            traced zone matches keep ``tip`` None (stable over the whole
            range, or beyond its speed range).

        Raises
        ------
        ValueError
            If ``parameter`` is empty.
        """
        if not parameter:
            raise ValueError("with_tips needs the name of the parameter the tips range over")
        found = {}
        for z in zones:
            key = ("whirl", "") if z.kind == "whirl" else (z.formula, z.families)
            if key not in found or z.tip[1] < found[key][1]:
                found[key] = tuple(float(v) for v in z.tip)
        rows = []
        for r in self.rows:
            key = ("whirl", "") if r.kind == Kind.WHIRL else (r.formula, r.families)
            rows.append(replace(r, tip=found.get(key)))
        return replace(self, rows=tuple(rows), tip_parameter=str(parameter))

    def to_csv(self) -> str:
        """CSV text with a header; floats exact (``repr``), None as empty."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for rec in self.to_records():
            w.writerow(["" if rec[k] is None else (repr(rec[k]) if isinstance(rec[k], float) else rec[k])
                        for k in self.columns])
        return buf.getvalue()

    @staticmethod
    def records_from_csv(text: str) -> list[dict[str, Any]]:
        """Records read back from :meth:`to_csv` text (equal to ``to_records()``).

        Parameters
        ----------
        text : str
            CSV text with a header row, as written by :meth:`to_csv`.

        Returns
        -------
        list of dict
            One dict per data row, keyed by the header; numeric and boolean
            columns are parsed back (empty cells to None), the others stay
            strings.

        Raises
        ------
        ValueError
            If a numeric cell cannot be parsed.
        KeyError
            If a boolean cell is not ``True``, ``False`` or empty.
        """
        reader = csv.DictReader(io.StringIO(text))
        return [{k: _parse(k, v) for k, v in row.items()} for row in reader]

    @classmethod
    def from_csv(cls, text: str, **kwargs) -> "ResonanceTable":
        """Rebuild a table from :meth:`to_csv` text.

        Modes and settings are not in the CSV; pass them as keyword
        arguments (``modes=..., f0_range=...``) if needed.

        Parameters
        ----------
        text : str
            CSV text as written by :meth:`to_csv`.
        **kwargs
            Forwarded through :meth:`from_records` to the
            :class:`ResonanceTable` constructor: ``modes``, ``f0_range``,
            ``k_max``, ``modulation`` and ``info``.

        Returns
        -------
        ResonanceTable
            Rows equal to those written; verified if the CSV has the
            verification columns.

        Raises
        ------
        ValueError, KeyError
            If the text is not a table written by :meth:`to_csv`.
        """
        return cls.from_records(cls.records_from_csv(text), **kwargs)

    @classmethod
    def from_records(cls, records, **kwargs) -> "ResonanceTable":
        """Rebuild a table from :meth:`to_records` output.

        Parameters
        ----------
        records : iterable of dict
            Records as from :meth:`to_records` or :meth:`records_from_csv`;
            a record with an ``"unstable"`` key also rebuilds the row's
            :class:`Verification`.
        **kwargs
            Forwarded to the :class:`ResonanceTable` constructor: ``modes``,
            ``f0_range``, ``k_max``, ``modulation`` and ``info`` (not in the
            records).

        Returns
        -------
        ResonanceTable

        Raises
        ------
        KeyError
            If a record lacks a key.
        ValueError
            If a ``kind`` is not a :class:`Kind` value, or a list field is
            malformed.
        """
        records = list(records)
        rows = []
        for rec in records:
            ver = None
            if "unstable" in rec:
                shares = tuple(
                    (n, float(s)) for n, s in (item.split("=") for item in _split(rec["shares"]))
                )
                ver = Verification(
                    unstable=rec["unstable"], f0_lo=rec["f0_lo"], f0_hi=rec["f0_hi"],
                    growth_rate=rec["growth_rate"], f0_peak=rec["f0_peak"], shares=shares,
                    participation=_split(rec["participation"]), confirmed=rec["confirmed"],
                    open=rec["open"] or "",
                    intervals=tuple(tuple(float(x) for x in item.split(":"))
                                    for item in _split(rec["intervals"])),
                    evaluations=rec["evaluations"], warnings=rec["warnings"],
                )
            tip = None
            if rec.get("tip") is not None and rec.get("tip_f0") is not None:
                tip = (rec["tip_f0"], rec["tip"])
            rows.append(ResonanceRow(
                f0=rec["f0"], formula=rec["formula"] or "", kind=Kind(rec["kind"]),
                families=rec["families"], order=rec["order"], modes=_split(rec["modes"]),
                spread=rec["spread"], verification=ver, tip=tip,
            ))
        params = {rec.get("tip_parameter") for rec in records if rec.get("tip_parameter")}
        if params and "tip_parameter" not in kwargs:
            kwargs["tip_parameter"] = params.pop()
        return cls(rows=tuple(rows), **kwargs)

    def _display(self) -> tuple[list[str], list[list[str]]]:
        """Header and formatted cells shared by str, Markdown and LaTeX."""
        head = ["f0", "formula", "kind", "families", "k", "modes"]
        if self.verified:
            head += ["unstable", "f0_lo", "f0_hi", "width", "max growth", "participation", "confirmed"]
        if self.tip_parameter:
            head += ["tip f0", f"least {self.tip_parameter}"]
        body = []
        for r in self.rows:
            cells = [f"{r.f0:.4f}", r.formula or "-", r.kind.value, r.families,
                     "-" if r.order is None else str(r.order), ", ".join(r.modes)]
            if self.verified:
                v = r.verification
                cells += [
                    "yes" if v.unstable else "no",
                    _num(v.f0_lo, "lo" in v.open), _num(v.f0_hi, "hi" in v.open),
                    _num(v.width, bool(v.open)), f"{v.growth_rate:.3g}",
                    ", ".join(f"{n} {s:.2f}" for n, s in v.shares if s >= 0.005 and n != "off") or "-",
                    {True: "yes", False: "no", None: "-"}[v.confirmed],
                ]
            if self.tip_parameter:
                cells += ["-", "-"] if r.tip is None else [f"{r.tip[0]:.4f}", f"{max(r.tip[1], 0.0):.4g}"]
            body.append(cells)
        return head, body

    def to_markdown(self) -> str:
        """A GitHub-flavoured Markdown table (``>`` / ``<`` mark open boundaries)."""
        head, body = self._display()
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in body]
        return "\n".join(lines) + "\n"

    def to_latex(self) -> str:
        """A LaTeX ``tabular`` (booktabs rules)."""
        head, body = self._display()

        def tex(s: str) -> str:
            s = s.replace("\\", r"\textbackslash{}")
            for ch in "&%$#_{}":
                s = s.replace(ch, "\\" + ch)
            return s.replace("<", r"$<$").replace(">", r"$>$")

        lines = [r"\begin{tabular}{" + "l" * len(head) + "}", r"\toprule",
                 " & ".join(tex(h) for h in head) + r" \\", r"\midrule"]
        lines += [" & ".join(tex(c) for c in row) + r" \\" for row in body]
        lines += [r"\bottomrule", r"\end{tabular}"]
        return "\n".join(lines) + "\n"

    def __str__(self) -> str:
        head, body = self._display()
        widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(head)]
        fmt = "  ".join(f"{{:<{w}}}" for w in widths)
        lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
        lines += [fmt.format(*row) for row in body]
        if "evaluations" in self.info:
            lines.append(f"({self.info['evaluations']} Floquet evaluations, "
                         f"{self.info.get('time', float('nan')):.1f} s)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        state = "verified" if self.verified else "predicted"
        return f"ResonanceTable({len(self.rows)} rows, {state}, f0_range={self.f0_range})"


def _num(x, open_: bool) -> str:
    if x is None:
        return "-"
    return (">" if open_ else "") + f"{x:.4f}"


def _split(text) -> tuple[str, ...]:
    if not text:
        return ()
    return tuple(text.split(LIST_SEP))


def _parse(key: str, value: str):
    if key in _FLOAT_KEYS:
        return None if value == "" else float(value)
    if key in _INT_KEYS:
        return None if value == "" else int(value)
    if key in _BOOL_KEYS:
        return {"True": True, "False": False, "": None}[value]
    return value
