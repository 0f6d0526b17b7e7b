"""Unstable zones of a traced chart: one record per resonance, with its id, tip and key entry.

:func:`traced_zones` groups the curves of :func:`hill.trace_boundaries` by
their zone label (the factory's ``label``: ``"formula, families"`` from the
Eq. 28 predictor and the crossing eigenvector, or ``"whirl"``) and gives
each group a short id, its *tip* (the point of least value of the vertical
parameter on its curves: the least misalignment or torque at which the zone
appears), its speed extent and the predicted row it belongs to.  Figures
write the ids on the chart and the records in a key beside it; reports take
the records as a table (:meth:`Zone.to_record`).

:func:`grid_zones` does the same for a brute-force grid chart (connected
unstable cells), for ``hill chart``.  No plotting here (see
:mod:`hill.plotting`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = ["Zone", "traced_zones", "panel_zones", "grid_zones", "FAMILY_ORDER"]

#: Family labels in the order of the legends (the driveline's pairs, whirl,
#: then whatever is unpredicted).
FAMILY_ORDER = ("bending-bending", "torsion-bending", "torsion-torsion", "whirl", "unpredicted", "unlabelled")


@dataclass(frozen=True)
class Zone:
    """One unstable zone of a traced chart.

    Attributes
    ----------
    id : str
        Short id written on the chart (``"1"``, ``"2"``, ... by tip speed).
    label : str
        The curves' label (``"(f_phi+f1)/2, torsion-bending"``, ``"whirl"``,
        or ``""`` when no predicted zone is near).
    formula : str
        Eq. 28 formula (``"(f_phi+f1)/2"``), ``"f_w"`` for whirl, ``"?"``
        for an unlabelled curve.
    kind : str
        ``"principal"``, ``"sum"``, ``"difference"``, ``"whirl"``,
        ``"unpredicted"`` (a label the table does not hold), ``"?"`` (no
        table given) or
        ``"unlabelled"`` (no label: no predicted zone near the curve's
        lowest point, as for a piece of a zone's boundary that a corner
        cut off).
    families : str
        ``"torsion-bending"`` and so on; ``"whirl"`` or ``"unlabelled"``.
    f0_predicted : float
        The predicted speed (NaN when unpredicted or whirl).
    tip : (float, float)
        ``(x, y)`` of the least ``y`` on the zone's curves.
    x_lo, x_hi : float
        Extent of the curves along the horizontal axis.
    curves : tuple of int
        Indices of the zone's curves in the boundary list.
    certified : bool
        Whether the tip was confirmed by a full Floquet analysis (else it is
        interpolated between certified points by the traced equation).
    """

    id: str
    label: str
    formula: str
    kind: str
    families: str
    f0_predicted: float
    tip: tuple
    x_lo: float
    x_hi: float
    curves: tuple
    certified: bool

    def to_record(self) -> dict:
        """The zone as a flat dict (for tables and JSON)."""
        return {"id": self.id, "formula": self.formula, "kind": self.kind, "families": self.families,
                "f0_predicted": self.f0_predicted, "tip_x": float(self.tip[0]), "tip_y": float(self.tip[1]),
                "x_lo": self.x_lo, "x_hi": self.x_hi, "label": self.label, "certified": self.certified}


def _row_of(label: str, rows):
    """The predicted row a ``"formula, families"`` label names, or None."""
    formula, _, families = label.partition(", ")
    for row in rows:
        if row.formula == formula and row.families == families:
            return row
    return None


def traced_zones(boundaries, table=None) -> tuple[Zone, ...]:
    """Group traced curves into zones, one per label, with ids by tip speed.

    Parameters
    ----------
    boundaries : sequence of hill.trace.Boundary
        Traced curves (labelled, e.g. by the driveline factory's ``label``).
        Curves with fewer than two points are left out.
    table : hill.resonance.ResonanceTable, optional
        Predicted resonances; gives each labelled zone its kind and
        predicted speed (without it, only whirl has a kind; other labelled
        zones get kind ``"?"`` and speed NaN).

    Returns
    -------
    tuple of Zone
        Sorted by tip speed; ids ``"1"``, ``"2"``, ... in that order.
        Unlabelled curves form one zone each (kind ``"unlabelled"``).
    """
    rows = list(getattr(table, "rows", ()) or ())
    groups: dict[str, list[int]] = {}
    loose: list[list[int]] = []
    for i, b in enumerate(boundaries):
        if len(b.points) < 2:
            continue
        if b.label:
            groups.setdefault(b.label, []).append(i)
        else:
            loose.append([i])
    found = [(label, idx) for label, idx in groups.items()] + [("", idx) for idx in loose]
    zones = []
    for label, idx in found:
        pts = np.concatenate([boundaries[i].points for i in idx])
        cert = np.concatenate([boundaries[i].certified for i in idx]) if all(
            len(boundaries[i].certified) == len(boundaries[i].points) for i in idx) else np.zeros(len(pts), bool)
        k = int(np.argmin(pts[:, 1]))
        row = _row_of(label, rows) if label and label != "whirl" else None
        if label == "whirl":
            formula, kind, families, f_pred = "f_w", "whirl", "whirl", float("nan")
        elif row is not None:
            formula, kind, families, f_pred = row.formula, str(row.kind), row.families, float(row.f0)
        elif label:
            formula, _, families = label.partition(", ")
            # a label the table does not hold, or no table to look it up in
            kind, f_pred = ("unpredicted" if rows else "?"), float("nan")
        else:
            # the labeller found no predicted zone near the curve's lowest
            # point (often a piece of a zone's boundary cut off by a corner)
            formula, kind, families, f_pred = "?", "unlabelled", "unlabelled", float("nan")
        zones.append(dict(label=label, formula=formula, kind=kind, families=families or "unpredicted",
                          f0_predicted=f_pred, tip=(float(pts[k, 0]), float(pts[k, 1])),
                          x_lo=float(pts[:, 0].min()), x_hi=float(pts[:, 0].max()), curves=tuple(idx),
                          certified=bool(cert[k])))
    zones.sort(key=lambda z: (z["tip"][0], z["tip"][1]))
    return tuple(Zone(id=str(j + 1), **z) for j, z in enumerate(zones))


def panel_zones(zone_lists) -> tuple[Zone, ...]:
    """One zone per label over several overlaid charts (e.g. two damping values), renumbered.

    Parameters
    ----------
    zone_lists : sequence of sequence of Zone
        :func:`traced_zones` of each overlaid chart.

    Returns
    -------
    tuple of Zone
        For each label (unlabelled zones stay separate), the zone of the
        chart where it reaches lowest (its tip is the least ``y`` over the
        charts), with ``x_lo``/``x_hi`` spanning all charts and ``curves``
        those of that chart; ids ``"1"``, ``"2"``, ... by tip speed.
    """
    best: dict = {}
    for zl in zone_lists:
        for z in zl:
            key = z.label or ("", id(z))
            cur = best.get(key)
            if cur is None:
                best[key] = z
                continue
            lo, hi = min(cur.x_lo, z.x_lo), max(cur.x_hi, z.x_hi)
            keep = z if z.tip[1] < cur.tip[1] else cur
            best[key] = replace(keep, x_lo=lo, x_hi=hi)
    out = sorted(best.values(), key=lambda z: (z.tip[0], z.tip[1]))
    return tuple(replace(z, id=str(j + 1)) for j, z in enumerate(out))


def grid_zones(chart, table=None, model=None) -> list[dict]:
    """Connected unstable zones of a grid chart (cells), with their extent and nearest resonance.

    Parameters
    ----------
    chart : hill.chart.StabilityChart
        ``x`` must be the speed ``f0``.
    table : hill.resonance.ResonanceTable, optional
        Predicted resonances for the labels.
    model : hill.models.Driveline, optional
        For the whirl speed (a zone whose lowest row is the bottom row and
        which reaches the whirl speed there is labelled ``"whirl"``).

    Returns
    -------
    list of dict
        Per zone: ``f0_lo``, ``f0_hi`` (speed extent), ``y_min`` (least value
        of the vertical parameter inside the zone), ``f0_at_y_min`` (centre
        of the zone on that row), ``cells``, ``label``.
    """
    from scipy import ndimage

    lab, n = ndimage.label(chart.unstable)
    out = []
    f_w = np.inf
    if model is not None:
        try:
            f_w = model.replace(delta=0.0, gamma=0.0, tau=0.0).whirl_speeds().f_w
        except Exception:  # the whirl label is a convenience
            pass
    dx = float(np.diff(chart.x).mean()) if chart.x.size > 1 else 0.0
    for k in range(1, n + 1):
        iy, ix = np.nonzero(lab == k)
        row = iy.min()
        on_row = ix[iy == row]
        centre = float(chart.x[on_row].mean())
        zone = {"f0_lo": float(chart.x[ix.min()]), "f0_hi": float(chart.x[ix.max()]),
                "y_min": float(chart.y[row]), "f0_at_y_min": centre, "cells": int(ix.size), "label": ""}
        if row == 0 and chart.x[on_row].min() - dx <= f_w <= chart.x[on_row].max() + dx and np.isfinite(f_w):
            zone["label"] = "whirl"
        elif table is not None and len(table.rows):
            row_ = min(table.rows, key=lambda r: abs(r.f0 - centre))
            if abs(row_.f0 - centre) <= max(3 * dx, 0.04):
                zone["label"] = f"{row_.formula}, {row_.families}"
        out.append(zone)
    out.sort(key=lambda z: z["f0_lo"])
    return out
