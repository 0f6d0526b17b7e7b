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

Run ``python -m hill.figures OUTDIR [--grid NX NY] [--panels 4d 8a]`` (or ``hill figures``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from .chart import stability_chart
from .models import driveline_factory
from .models.factories import LABEL_TOLERANCE

__all__ = ["PANELS", "Panel", "PanelResult", "make_figures", "draw_panel", "main"]

#: Points of the whirl map (r_d values) and of the Campbell diagram (speeds) of Fig. 3.
FIG3_POINTS = (16, 60)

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
    boundaries : tuple of hill.trace.BoundaryList
        The traced boundaries, one list per entry of ``panel.fixed``.
    zones : tuple of tuple of hill.zones.Zone
        :func:`hill.zones.traced_zones` of each overlaid chart.
    key : tuple of hill.zones.Zone
        One zone per label over the overlaid charts
        (:func:`hill.zones.panel_zones`): the ids written on the panel.
    grids : tuple of hill.chart.StabilityChart
        The optional brute-force check layer (empty unless asked for).
    text : str
        The panel's summary.
    png : str
        Path of the figure written.
    seconds : float
        Wall time of the panel's computation.
    extra : dict
        Panel-specific data (Fig. 3: the whirl speeds at the plotted r_d).
    """

    panel: Panel
    boundaries: tuple = ()
    zones: tuple = ()
    key: tuple = ()
    grids: tuple = ()
    text: str = ""
    png: str = ""
    seconds: float = 0.0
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


def _zone_text(zs, y_name) -> str:
    if not zs:
        return "no unstable zone"
    unit = " deg" if y_name == "offset_deg" else " tau_max" if y_name == "tau_frac" else ""
    return "; ".join(f"{z.formula} ({z.families}) from {max(z.tip[1], 0.0):.3g}{unit} at f0 = {z.tip[0]:.4f}"
                     for z in zs)


def _compute_panel(panel: Panel, model, executor, tol, grid=None, settings=None, cache=None, progress=False):
    """Trace every overlaid chart of a panel (and, with ``grid``, compute its raster check layer)."""
    from .resonance import predict
    from .trace import trace_boundaries
    from .zones import traced_zones

    traced, zone_lists, grids = [], [], []
    for i, fixed in enumerate(panel.fixed):
        factory = driveline_factory(model, x="f0", y=panel.y, **fixed)
        b = trace_boundaries(factory, panel.f0_range, panel.y_range, executor=executor, tol=tol,
                             settings=settings, progress=progress)
        at = factory.model(panel.f0_range[0], panel.y_range[1])[0]
        traced.append(b)
        # the labeller names curves after rows up to LABEL_TOLERANCE past the range ends
        lo, hi = panel.f0_range
        reach = 2 * LABEL_TOLERANCE * max(hi, 1.0)
        zone_lists.append(traced_zones(b, predict(at, (max(lo - reach, 1e-3), hi + reach), k_max=2)))
        if grid is not None:
            sub = os.path.join(cache, f"fig{panel.name}-{i}") if cache else None
            grids.append(stability_chart(factory, ("f0", np.linspace(*panel.f0_range, grid[0])),
                                         (panel.y, np.linspace(*panel.y_range, grid[1])), executor=executor,
                                         cache=sub, progress=progress, tol=tol))
    return traced, zone_lists, grids


def _overlay_label(fixed, model) -> str:
    parts = [f"c_d = {fixed.get('c_d', model.c_d):g}"]
    if "tau_frac" in fixed and fixed["tau_frac"]:
        parts.append(f"tau = {fixed['tau_frac']:g} tau_max")
    return "unstable, " + ", ".join(parts)


def draw_panel(result: "PanelResult", path: str | None = None, model=None):
    """Draw a computed panel (:func:`hill.plotting.traced_figure`), and write it.

    Parameters
    ----------
    result : PanelResult
        From :func:`make_figures`.
    path : str, optional
        Write the figure there (PNG) and close it.
    model : hill.models.Driveline, optional
        For the overlay labels' defaults (default: the paper's parameters).

    Returns
    -------
    (matplotlib.figure.Figure, list of matplotlib.text.Text)
        The figure (closed if written) and every text placed on it (zone
        ids, key lines, legend texts, title): the label-overlap check runs
        on these.
    """
    from .plotting import traced_figure

    if model is None:
        from .models import Driveline

        model = Driveline()
    labels = [_overlay_label(fixed, model) for fixed in result.panel.fixed]
    return traced_figure(result.boundaries, result.zones, result.key, labels, result.panel.caption,
                         grids=result.grids, path=path)


def _figure3(model, folder):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import plotting

    r_d = np.linspace(*R_D_RANGE, FIG3_POINTS[0])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plotting.plot_whirl_map(model, r_d, ax=axes[0])
    axes[0].set_title("Fig. 3: nominal whirl map", fontsize="small")
    plotting.plot_campbell(model, np.linspace(F0_MIN, 1.1 * model.f2, FIG3_POINTS[1]), ax=axes[1])
    axes[1].set_title("Campbell diagram (nominal system)", fontsize="small")
    path = os.path.join(folder, "fig3.png")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    speeds = [model.replace(c_d=float(r) * model.xi_v).whirl_speeds() for r in (0.0, 0.75, 2.0)]
    text = ("f_w1 = f1 + r_d / f1 grows with r_d, f_w2 = f2 does not: "
            + ", ".join(f"r_d = {r}: f_w1 = {w.f_w1:.3f}, f_w2 = {w.f_w2:.3f}"
                        for r, w in zip((0.0, 0.75, 2.0), speeds)))
    return PanelResult(Panel("3", "Fig. 3: nominal whirl stability", "r_d", R_D_RANGE, (0, 1.1 * model.f2), ()),
                       text=text, png=path, extra={"whirl_speeds": [tuple(w) for w in speeds]})


def make_figures(folder, panels=None, model=None, executor=None, grid=None, cache=None,
                 progress: bool = False, tol: float = 1e-8, settings=None) -> dict[str, PanelResult]:
    """Compute the paper's Figures 3-9 from traced boundaries and write them as PNGs with a summary.

    Every chart is traced (:func:`hill.trace_boundaries`, its default
    settings unless ``settings`` is given); the panel fills the unstable
    regions bounded by the traced curves, overlays the panel's parameter
    values (filled, then hatched), writes each zone's id at its tip and a
    key beside the chart (:func:`draw_panel`).

    Parameters
    ----------
    folder : str or os.PathLike
        Output folder (created): ``fig<name>.png`` per panel, ``summary.md``
        and ``summary.json``.
    panels : sequence of str, optional
        Subset of :data:`PANELS` (default: all).
    model : hill.models.Driveline, optional
        Base model (default: the paper's Sec. 4 parameters).
    executor : concurrent.futures.Executor, optional
        Shared by all charts (default: one process pool for the whole run).
    grid : (int, int), optional
        Also compute each chart on a brute-force ``nx x ny`` grid, drawn
        faintly beneath as a check layer (default: none).
    cache : str or os.PathLike, optional
        Directory of resumable caches of the check grids.
    progress : bool
        Progress lines on stderr (off by default: library calls print nothing).
    tol : float
        Floquet tolerance.
    settings : hill.TraceSettings, optional
        Tracing settings (default: those of :func:`hill.trace_boundaries`).

    Returns
    -------
    dict of str to PanelResult

    Raises
    ------
    ValueError
        On an unknown panel name or a bad grid.
    """
    import time
    from concurrent.futures import ProcessPoolExecutor

    from .sweep import _die_with_parent, default_workers

    if model is None:
        from .models import Driveline

        model = Driveline()
    names = list(PANELS if panels is None else panels)
    unknown = [p for p in names if p not in PANELS]
    if unknown:
        raise ValueError(f"unknown panels {unknown}; choose from {PANELS}")
    if grid is not None:
        try:
            grid = tuple(int(n) for n in grid)
        except (TypeError, ValueError):
            raise ValueError(f"grid must be (nx, ny) integers, got {grid!r}") from None
        if len(grid) != 2 or min(grid) < 2:
            raise ValueError(f"grid must be (nx, ny) with both at least 2, got {grid!r}")
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    table = _panels(model)
    results: dict[str, PanelResult] = {}
    own = executor is None and any(n != "3" for n in names)
    if own:
        executor = ProcessPoolExecutor(max_workers=default_workers(), initializer=_die_with_parent)
    try:
        for name in names:
            t0 = time.perf_counter()
            if name == "3":
                results[name] = _figure3(model, folder)
                continue
            panel = table[name]
            traced, zs, grids = _compute_panel(panel, model, executor, tol, grid, settings, cache, progress)
            from .zones import panel_zones

            text = " | ".join(f"{_overlay_label(fixed, model)[10:]}: {_zone_text(z, panel.y)}"
                              for fixed, z in zip(panel.fixed, zs))
            result = PanelResult(panel, tuple(traced), tuple(zs), panel_zones(zs), tuple(grids), text,
                                 os.path.join(folder, f"fig{name}.png"), time.perf_counter() - t0)
            draw_panel(result, result.png, model)
            results[name] = result
            _write_summary(folder, results)  # after every panel: an interrupted run keeps what it drew
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    _write_summary(folder, results)
    return results


def _write_summary(folder, results) -> None:
    lines = ["# Figures 3-9, reproduced", "",
             "Traced boundaries (hill.trace_boundaries).  Zones: id on the panel, Eq. 28 formula, "
             "families, and the tip: the least misalignment (or torque) at which the zone appears, "
             "and its speed.", ""]
    for name, r in results.items():
        lines += [f"## Fig. {name}", "", r.panel.caption, "", f"![fig{name}](fig{name}.png)", "", r.text, ""]
        for k, (fixed, zs) in enumerate(zip(r.panel.fixed, r.zones)):
            if not zs:
                continue
            lines += [f"c_d = {fixed.get('c_d')}" + (f", tau = {fixed['tau_frac']} tau_max" if fixed.get("tau_frac") else ""),
                      "", "| formula | kind | families | tip f0 | tip " + r.panel.y + " | f0 extent |",
                      "| --- | --- | --- | --- | --- | --- |"]
            lines += [f"| {z.formula} | {z.kind} | {z.families} | {z.tip[0]:.4f} | {max(z.tip[1], 0.0):.4g} "
                      f"| {z.x_lo:.4f}-{z.x_hi:.4f} |" for z in zs]
            lines.append("")
    with open(os.path.join(folder, "summary.md"), "w") as fh:
        fh.write("\n".join(lines))
    with open(os.path.join(folder, "summary.json"), "w") as fh:
        json.dump({name: {"caption": r.panel.caption, "text": r.text, "seconds": r.seconds,
                          "zones": [[z.to_record() for z in zs] for zs in r.zones], "extra": r.extra}
                   for name, r in results.items()}, fh, indent=1, default=str)


def main(argv=None) -> int:
    """Command line: ``python -m hill.figures OUTDIR [--grid NX NY] [--panels ...]``.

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
    ap.add_argument("--grid", nargs=2, type=int, default=None, metavar=("NX", "NY"),
                    help="also draw a brute-force grid beneath, as a check")
    ap.add_argument("--panels", nargs="*", default=None)
    ap.add_argument("--cache", default=None, help="resumable cache directory of the check grids")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    results = make_figures(args.folder, args.panels, grid=args.grid, cache=args.cache, progress=not args.quiet)
    for name, r in results.items():
        print(f"Fig. {name}: {r.text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
