"""The paper's Figures 3-9, computed and drawn in one call.

:func:`make_figures` computes every panel named in the captions of
DeSmidt et al., Sec. 4, writes one PNG per panel into a folder together with
``summary.md`` (a short text per panel: the unstable zones found, their
speed range, the least parameter at which each appears, and the predicted
resonance nearest to it), and returns the results.

Panels (the text names the parameters; the speed windows of Figs. 6-9 are
our choice, centred on the zones the captions name):

======  ====================================================================
3       nominal whirl map, f0 against r_d (tau = 0, no misalignment)
4a-f    offset misalignment 0-10 deg against f0 in (0, f2), tau = 0,
        c_d = 0, 0.0005, 0.003, 0.004, 0.008, 0.02
5a-f    the same at tau = 0.5 tau_max
6a      misalignment, tau = 0, near f1 and (f1+f2)/4; c_d = 0.002, 0.02
6b      misalignment, tau = 0, near (f1+f2)/2; c_d = 0.01, 0.5
7a      torque (tau/tau_max 0-1), no misalignment, near f1 and (f1+f2)/4;
        c_d = 0.002, 0.01, 0.02
7b      the same near (f1+f2)/2; c_d = 0.01, 0.2, 0.5
8a-d    misalignment near (f_phi+f1)/2; c_d = 0, 0.04;
        tau = 0, 0.25, 0.5, 1 tau_max
9a-d    misalignment near (f_phi+f2)/2; c_d = 0.01, 0.2; same torques
======  ====================================================================

Run ``python -m hill.figures OUTDIR [--resolution NX NY] [--panels 4d 8a]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from .chart import StabilityChart, stability_chart
from .models import driveline_factory

__all__ = ["PANELS", "Panel", "PanelResult", "make_figures", "zones", "main"]

#: Default grid (nx speeds, ny values of the other parameter) per chart.
DEFAULT_RESOLUTION = (60, 16)

#: Damping values of Figs. 4 and 5, panels a-f.
FIG45_DAMPING = (0.0, 0.0005, 0.003, 0.004, 0.008, 0.02)

#: Torque fractions of Figs. 8 and 9, panels a-d.
FIG89_TORQUE = (0.0, 0.25, 0.5, 1.0)

#: Lowest speed of the full-range charts (f0 = 0 is not a valid speed).
F0_MIN = 0.05

#: Half-width of the speed windows of Figs. 6-9 around the named zones.
WINDOW = 0.15

#: Range of r_d in Fig. 3.
R_D_RANGE = (0.0, 4.0)


@dataclass(frozen=True)
class Panel:
    """One panel: a set of charts over the same axes, overlaid.

    Attributes
    ----------
    name : str
        ``"4d"`` and so on.
    caption : str
    y : str
        The vertical parameter (``offset_deg`` or ``tau_frac``).
    y_range : (float, float)
    f0_range : (float, float)
    fixed : tuple of dict
        One dict of fixed parameters per overlaid chart.
    """

    name: str
    caption: str
    y: str
    y_range: tuple
    f0_range: tuple
    fixed: tuple


@dataclass(frozen=True)
class PanelResult:
    """A computed panel.

    Attributes
    ----------
    panel : Panel
    charts : tuple of StabilityChart
        One per entry of ``panel.fixed``.
    zones : tuple of list of dict
        :func:`zones` of each chart.
    text : str
        The panel's summary.
    png : str
        Path of the figure written.
    extra : dict
        Panel-specific data (Fig. 3: the whirl speeds at the plotted r_d).
    """

    panel: Panel
    charts: tuple
    zones: tuple
    text: str
    png: str = ""
    extra: dict = field(default_factory=dict)


def _panels(model) -> dict[str, Panel]:
    f1, f2, fphi = model.f1, model.f2, model.f_phi
    out = {}
    for fig, tau in (("4", 0.0), ("5", 0.5)):
        for letter, cd in zip("abcdef", FIG45_DAMPING):
            out[fig + letter] = Panel(
                fig + letter, f"Fig. {fig}({letter}): misalignment-speed, tau = {tau} tau_max, c_d = {cd}",
                "offset_deg", (0.0, 10.0), (F0_MIN, f2 * (1 - 1e-3)), ({"c_d": cd, "tau_frac": tau},))
    low = (f1 - WINDOW, 0.25 * (f1 + f2) + WINDOW)
    mid = (0.5 * (f1 + f2) - 2 * WINDOW, 0.5 * (f1 + f2) + 2 * WINDOW)
    out["6a"] = Panel("6a", "Fig. 6(a): misalignment-induced bending-bending near f1, (f1+f2)/4, tau = 0",
                      "offset_deg", (0.0, 10.0), low, ({"c_d": 0.002}, {"c_d": 0.02}))
    out["6b"] = Panel("6b", "Fig. 6(b): misalignment-induced bending-bending near (f1+f2)/2, tau = 0",
                      "offset_deg", (0.0, 10.0), mid, ({"c_d": 0.01}, {"c_d": 0.5}))
    out["7a"] = Panel("7a", "Fig. 7(a): torque-induced bending-bending near f1, (f1+f2)/4, no misalignment",
                      "tau_frac", (0.0, 1.0), low,
                      tuple({"c_d": c, "offset_deg": 0.0} for c in (0.002, 0.01, 0.02)))
    out["7b"] = Panel("7b", "Fig. 7(b): torque-induced bending-bending near (f1+f2)/2, no misalignment",
                      "tau_frac", (0.0, 1.0), mid,
                      tuple({"c_d": c, "offset_deg": 0.0} for c in (0.01, 0.2, 0.5)))
    for fig, centre, damping in (("8", 0.5 * (fphi + f1), (0.0, 0.04)), ("9", 0.5 * (fphi + f2), (0.01, 0.2))):
        for letter, tau in zip("abcd", FIG89_TORQUE):
            out[fig + letter] = Panel(
                fig + letter,
                f"Fig. {fig}({letter}): {'first' if fig == '8' else 'second'} torsion-bending zone, "
                f"tau = {tau} tau_max, c_d = {damping[0]}, {damping[1]}",
                "offset_deg", (0.0, 10.0), (centre - WINDOW, centre + WINDOW),
                tuple({"c_d": c, "tau_frac": tau} for c in damping))
    return out


#: Names of all panels, in the paper's order (Fig. 3 first).
PANELS = ("3",) + tuple(
    f"{fig}{letter}" for fig, letters in (("4", "abcdef"), ("5", "abcdef"), ("6", "ab"), ("7", "ab"),
                                          ("8", "abcd"), ("9", "abcd")) for letter in letters)


def zones(chart: StabilityChart, table=None, model=None) -> list[dict]:
    """Connected unstable zones of a chart, with their extent and nearest resonance.

    Parameters
    ----------
    chart : StabilityChart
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


def _zone_text(zs, y_name) -> str:
    if not zs:
        return "no unstable zone"
    unit = " deg" if y_name == "offset_deg" else " tau_max" if y_name == "tau_frac" else ""
    parts = []
    for z in zs:
        label = f" [{z['label']}]" if z["label"] else ""
        parts.append(f"f0 {z['f0_lo']:.3f}-{z['f0_hi']:.3f} from {z['y_min']:.3g}{unit}{label}")
    return "; ".join(parts)


def _compute_panel(panel: Panel, model, resolution, executor, cache, progress, tol):
    from .resonance import predict

    nx, ny = resolution
    xs = np.linspace(*panel.f0_range, nx)
    ys = np.linspace(*panel.y_range, ny)
    charts, zone_lists = [], []
    for i, fixed in enumerate(panel.fixed):
        factory = driveline_factory(model, x="f0", y=panel.y, **fixed)
        sub = os.path.join(cache, f"fig{panel.name}-{i}") if cache else None
        chart = stability_chart(factory, ("f0", xs), (panel.y, ys), executor=executor, cache=sub,
                                progress=progress, tol=tol)
        at = factory.model(xs[0], ys[0])[0]
        table = predict(at, panel.f0_range, k_max=2)
        charts.append(chart)
        zone_lists.append(zones(chart, table, at))
    return charts, zone_lists


def _draw_panel(result_charts, panel: Panel, path: str, model):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import plotting
    from .resonance import predict

    fig, ax = plt.subplots(figsize=(7, 4))
    styles = list(zip(["0.6", "0.35", "0.1"], ["tab:orange", "tab:blue", "k"]))
    if len(result_charts) == 1:
        styles = [(plotting.UNSTABLE_COLOR, None)]
    from matplotlib.patches import Patch

    handles = []
    for chart, fixed, (shade, edge) in zip(result_charts, panel.fixed, styles):
        text = f"unstable, c_d = {fixed.get('c_d', model.c_d)}"
        plotting.plot_chart(chart, ax=ax, color=shade, alpha=0.45 if edge else 1.0, label=None,
                            outline=edge)
        handles.append(Patch(facecolor=shade, edgecolor=edge or shade, alpha=0.6, label=text))
    ax.legend(handles=handles, loc="upper left", fontsize="small", framealpha=0.8)
    plotting.mark_resonances(predict(model, panel.f0_range, k_max=2), ax=ax)
    ax.set_title(panel.caption, fontsize="small")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _figure3(model, folder, resolution):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import plotting

    r_d = np.linspace(*R_D_RANGE, max(resolution[1], 8))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plotting.plot_whirl_map(model, r_d, ax=axes[0])
    axes[0].set_title("Fig. 3: nominal whirl map", fontsize="small")
    plotting.plot_campbell(model, np.linspace(F0_MIN, 1.1 * model.f2, max(resolution[0], 20)), ax=axes[1])
    axes[1].set_title("Campbell diagram (nominal system)", fontsize="small")
    path = os.path.join(folder, "fig3.png")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    speeds = [model.replace(c_d=float(r) * model.xi_v).whirl_speeds() for r in (0.0, 0.75, 2.0)]
    text = ("f_w1 = f1 + r_d / f1 grows with r_d, f_w2 = f2 does not: "
            + ", ".join(f"r_d = {r}: f_w1 = {w.f_w1:.3f}, f_w2 = {w.f_w2:.3f}"
                        for r, w in zip((0.0, 0.75, 2.0), speeds)))
    return PanelResult(Panel("3", "Fig. 3: nominal whirl stability", "r_d", R_D_RANGE, (0, 1.1 * model.f2), ()),
                       (), (), text, path, {"whirl_speeds": [tuple(w) for w in speeds]})


def make_figures(folder, resolution=DEFAULT_RESOLUTION, panels=None, model=None, executor=None,
                 cache=None, progress: bool = False, tol: float = 1e-8) -> dict[str, PanelResult]:
    """Compute the paper's Figures 3-9 and write them as PNGs with a summary.

    Parameters
    ----------
    folder : str or os.PathLike
        Output folder (created): ``fig<name>.png`` per panel, ``summary.md``
        and ``summary.json``.
    resolution : (int, int)
        Grid ``(nx, ny)`` of every chart; small values give a coarse, quick
        version.
    panels : sequence of str, optional
        Subset of :data:`PANELS` (default: all).
    model : hill.models.Driveline, optional
        Base model (default: the paper's Sec. 4 parameters).
    executor : concurrent.futures.Executor, optional
        Shared by all charts (default: a process pool per chart).
    cache : str or os.PathLike, optional
        Directory of resumable chart caches, one sub-folder per chart.
    progress : bool
        Progress lines on stderr (off by default: library calls print nothing).
    tol : float
        Floquet tolerance.

    Returns
    -------
    dict of str to PanelResult

    Raises
    ------
    ValueError
        On an unknown panel name.
    """
    if model is None:
        from .models import Driveline

        model = Driveline()
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    names = list(PANELS if panels is None else panels)
    unknown = [p for p in names if p not in PANELS]
    if unknown:
        raise ValueError(f"unknown panels {unknown}; choose from {PANELS}")
    table = _panels(model)
    results: dict[str, PanelResult] = {}
    for name in names:
        if name == "3":
            results[name] = _figure3(model, folder, resolution)
            continue
        panel = table[name]
        charts, zs = _compute_panel(panel, model, resolution, executor, cache, progress, tol)
        path = os.path.join(folder, f"fig{name}.png")
        _draw_panel(charts, panel, path, model)
        text = " | ".join(f"c_d = {fixed.get('c_d')}: {_zone_text(z, panel.y)}" for fixed, z in zip(panel.fixed, zs))
        failed = sum(int(c.failed.sum()) for c in charts)
        if failed:
            text += f" ({failed} failed points, shown red)"
        results[name] = PanelResult(panel, tuple(charts), tuple(zs), text, path)
    _write_summary(folder, results, resolution)
    return results


def _write_summary(folder, results, resolution) -> None:
    lines = ["# Figures 3-9, reproduced", "",
             f"Grid per chart: {resolution[0]} speeds x {resolution[1]} values. "
             "Zones: speed range, least misalignment (or torque) inside the zone, nearest predicted "
             "resonance.", ""]
    for name, r in results.items():
        lines += [f"## Fig. {name}", "", r.panel.caption, "", f"![fig{name}](fig{name}.png)", "", r.text, ""]
    with open(os.path.join(folder, "summary.md"), "w") as fh:
        fh.write("\n".join(lines))
    with open(os.path.join(folder, "summary.json"), "w") as fh:
        json.dump({name: {"caption": r.panel.caption, "text": r.text,
                          "zones": [list(z) for z in r.zones]} for name, r in results.items()},
                  fh, indent=1, default=str)


def main(argv=None) -> int:
    """Command line: ``python -m hill.figures OUTDIR [--resolution NX NY] [--panels ...]``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    ap = argparse.ArgumentParser(prog="python -m hill.figures", description="The paper's Figures 3-9.")
    ap.add_argument("folder")
    ap.add_argument("--resolution", nargs=2, type=int, default=list(DEFAULT_RESOLUTION), metavar=("NX", "NY"))
    ap.add_argument("--panels", nargs="*", default=None)
    ap.add_argument("--cache", default=None, help="resumable cache directory")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    results = make_figures(args.folder, tuple(args.resolution), args.panels, cache=args.cache,
                           progress=not args.quiet)
    for name, r in results.items():
        print(f"Fig. {name}: {r.text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
