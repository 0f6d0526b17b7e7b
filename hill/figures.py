"""The paper's Figures 3-9, computed and drawn in one call.

:func:`make_figures` computes every panel named in the captions of
DeSmidt et al., Sec. 4, each chart by tracing its stability boundaries
(:func:`hill.trace_boundaries`), draws it (:func:`draw_panel`: regions
bounded by the traced curves, zone ids at their tips, a key), writes one PNG
per panel into a folder together with ``summary.md`` and ``summary.json``
(every zone: formula, kind, families, tip, speed extent), and returns the
results.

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
import contextlib
import hashlib
import json
import os
import pickle
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .chart import stability_chart
from .models import driveline_factory
from .models.factories import LABEL_TOLERANCE

__all__ = ["PANELS", "Panel", "PanelResult", "make_figures", "draw_panel", "main"]

#: Largest Hill truncation of the figures' analyses.  The driveline needs at
#: most 8 harmonics for 1e-8 on every panel except near the edge of Figs. 8d
#: and 9d (tau = tau_max), where M(t) comes close to singular (det M(t)
#: changes sign from about 9 deg) and the series converges ever more slowly
#: (15 harmonics at 7.5 deg, and many points not even at 66).  Uncapped, one
#: Fig. 8d chart took 398 s, 360 s of it in 45 analyses that still did not
#: converge at the 2400-row default limit; at 24 harmonics Figs. 8d and 9d
#: took 880 s of chart time, at 12 one Fig. 9d chart 20 s (123 of its 434
#: analyses not converged, all above about 7 deg).  Those are reported in the
#: panel text, and their verdicts carry their error estimates.
FIGURE_MAX_HARMONICS = 12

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


def _trace_chart(model, panel: Panel, fixed: dict, tol, settings=None, grid=None, executor=None,
                 progress=False):
    """One chart of a panel: traced boundaries, its zones, and the optional grid check layer.

    With ``executor`` None the chart is traced in this process alone (the
    task of a pool that runs whole charts side by side).
    """
    from .resonance import predict
    from ._threads import blas_threads_for
    from .sweep import SerialExecutor
    from .trace import trace_boundaries
    from .zones import traced_zones

    alone = executor is None
    ex = SerialExecutor() if alone else executor
    factory = driveline_factory(model, x="f0", y=panel.y, **fixed)
    with blas_threads_for(0) if alone else contextlib.nullcontext():
        options = {"max_harmonics": FIGURE_MAX_HARMONICS}
        b = trace_boundaries(factory, panel.f0_range, panel.y_range, executor=ex, tol=tol,
                             settings=settings, progress=progress, options=options)
        g = None
        if grid is not None:
            g = stability_chart(factory, ("f0", np.linspace(*panel.f0_range, grid[0])),
                                (panel.y, np.linspace(*panel.y_range, grid[1])), executor=ex,
                                progress=progress, tol=tol, options=options)
    at = factory.model(panel.f0_range[0], panel.y_range[1])[0]
    # the labeller names curves after rows up to LABEL_TOLERANCE past the range ends
    lo, hi = panel.f0_range
    reach = 2 * LABEL_TOLERANCE * max(hi, 1.0)
    zones = traced_zones(b, predict(at, (max(lo - reach, 1e-3), hi + reach), k_max=2))
    return b, zones, g


def _chart_key(model, panel: Panel, fixed: dict, tol, settings, grid) -> str:
    """Hash of everything a traced chart depends on (its cache file's name)."""
    h = hashlib.sha256()
    h.update(pickle.dumps((model, panel.y, panel.y_range, panel.f0_range, sorted(fixed.items()), float(tol),
                           settings, grid, CACHE_VERSION), protocol=4))
    return h.hexdigest()[:20]


#: Version of the traced-chart cache files (bumped when their content changes).
CACHE_VERSION = 3


def _cached(cache, key):
    """A traced chart from the cache folder, or None (a damaged file is recomputed)."""
    if not cache:
        return None
    path = os.path.join(cache, f"{key}.trace.pkl")
    if not os.path.exists(path):
        return None
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except Exception as exc:  # a damaged or foreign file: recompute, say so
        warnings.warn(f"ignoring unreadable cache file {path}: {exc}", RuntimeWarning, stacklevel=3)
        return None


def _store(cache, key, value) -> None:
    """Write a traced chart to the cache folder atomically."""
    if not cache:
        return
    os.makedirs(cache, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=cache, prefix=".tmp-", suffix=".pkl")
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(value, fh, protocol=4)
        os.replace(tmp, os.path.join(cache, f"{key}.trace.pkl"))
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    key beside the chart (:func:`draw_panel`).  With at least as many charts
    as workers, whole charts are traced side by side (one per worker, each
    serially); otherwise each chart's tracing uses the pool.  The summary is
    rewritten after every finished panel, and with ``cache`` every traced
    chart is kept, so an interrupted run resumes where it stopped.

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
        Runs the charts, or each chart's scan and certifications (default:
        one process pool over all cores for the whole run, shut down on
        return).
    grid : (int, int), optional
        Also compute each chart on a brute-force ``nx x ny`` grid, drawn
        faintly beneath as a check layer (default: none).
    cache : str or os.PathLike, optional
        Folder that keeps every traced chart (with its grid), named by a
        hash of all it depends on; a rerun takes them from there.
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
    from .sweep import SerialExecutor, _die_with_parent, default_workers
    from .zones import panel_zones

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
    cache = os.fspath(cache) if cache else None
    table = _panels(model)
    charts = [(name, i) for name in names if name != "3" for i in range(len(table[name].fixed))]
    own = executor is None and bool(charts)
    if own:
        workers = default_workers()
        executor = (SerialExecutor() if workers == 1
                    else ProcessPoolExecutor(max_workers=workers, initializer=_die_with_parent))
    else:
        workers = getattr(executor, "_max_workers", None) or 1
    # whole charts side by side, one per worker, when there are enough of
    # them: the tracer alone keeps two cores about 65% busy (it follows
    # curves in this process while the pool certifies)
    side_by_side = (workers > 1 and len(charts) >= workers and executor is not None
                    and not isinstance(executor, SerialExecutor))
    done: dict = {}
    results: dict[str, PanelResult] = {}

    def finish_panels():
        for name in names:
            if name in results or name == "3":
                continue
            panel = table[name]
            if not all((name, i) in done for i in range(len(panel.fixed))):
                continue
            parts = [done[(name, i)] for i in range(len(panel.fixed))]
            traced = tuple(p[0] for p in parts)
            zs = tuple(p[1] for p in parts)
            grids = tuple(p[2] for p in parts if p[2] is not None)
            text = " | ".join(f"{_overlay_label(fixed, model)[10:]}: {_zone_text(z, panel.y)}"
                              + (f" ({b.info['unconverged']} analyses not converged at "
                                 f"{FIGURE_MAX_HARMONICS} harmonics)" if b.info.get("unconverged") else "")
                              + (f" ({b.info['unexplained_edges']} scan edges the curves do not explain: "
                                 f"the fill may be wrong near them)" if b.info.get("unexplained_edges") else "")
                              for fixed, z, b in zip(panel.fixed, zs, traced))
            result = PanelResult(panel, traced, zs, panel_zones(zs), grids, text,
                                 os.path.join(folder, f"fig{name}.png"),
                                 sum(b.timings["wall"] for b in traced))
            draw_panel(result, result.png, model)
            results[name] = result
        _write_summary(folder, {n: results[n] for n in names if n in results})  # kept after every panel

    def figure3():
        if "3" in names:
            t0 = time.perf_counter()
            results["3"] = _figure3(model, folder)
            results["3"] = dataclasses.replace(results["3"], seconds=time.perf_counter() - t0)

    try:
        keys = {c: _chart_key(model, table[c[0]], table[c[0]].fixed[c[1]], tol, settings, grid) for c in charts}
        for c in charts:
            hit = _cached(cache, keys[c])
            if hit is not None:
                done[c] = hit
        todo = [c for c in charts if c not in done]
        if side_by_side:
            # the longest charts first, so that no worker is left alone with one at the end
            todo.sort(key=lambda c: _expected_cost(table[c[0]], table[c[0]].fixed[c[1]]), reverse=True)
            futures = {executor.submit(_trace_chart, model, table[c[0]], table[c[0]].fixed[c[1]], tol, settings,
                                       grid): c for c in todo}
            figure3()  # while the pool traces
            for fut in as_completed(futures):
                c = futures[fut]
                done[c] = fut.result()
                _store(cache, keys[c], done[c])
                if progress:
                    print(f"fig {c[0]} chart {c[1] + 1}: traced in {done[c][0].timings['wall']:.1f} s",
                          file=sys.stderr, flush=True)
                finish_panels()
        else:
            figure3()
            for c in todo:
                done[c] = _trace_chart(model, table[c[0]], table[c[0]].fixed[c[1]], tol, settings, grid,
                                       executor=executor, progress=progress)
                _store(cache, keys[c], done[c])
                finish_panels()
        finish_panels()
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    return {n: results[n] for n in names if n in results}


def _expected_cost(panel: Panel, fixed: dict) -> tuple:
    """Sort key of a chart's expected tracing time (larger first).

    Measured on the paper's set (docs/figures.md): the charts at tau =
    tau_max (Figs. 8d, 9d), where M(t) comes close to singular and analyses
    climb to the harmonic cap, take the longest (up to 35 s each); then the
    full-range charts (12-30 s), then the windows around one zone (3-15 s).
    """
    return (fixed.get("tau_frac", 0.0) >= 1.0, panel.f0_range[1] - panel.f0_range[0])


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
