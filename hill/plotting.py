"""Plots of charts, traced boundaries, resonance speeds, whirl maps and Campbell diagrams.

The only module of :mod:`hill` that imports matplotlib; the numerical
modules hand their results over to it (e.g. :meth:`StabilityChart.plot`).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "plot_chart",
    "plot_boundaries",
    "mark_resonances",
    "plot_whirl_map",
    "plot_campbell",
    "plot_traced",
    "traced_figure",
    "label_zones",
    "overlapping_texts",
    "AXIS_LABELS",
    "FAMILY_STYLES",
    "OVERLAY_STYLES",
]

#: Axis labels of the driveline parameters.
AXIS_LABELS = {
    "f0": r"shaft speed $f_0$",
    "offset_deg": r"offset misalignment $\delta=-\gamma$ (deg)",
    "delta_deg": r"input misalignment $\delta$ (deg)",
    "gamma_deg": r"output misalignment $\gamma$ (deg)",
    "tau_frac": r"load torque $\tau/\tau_{max}$",
    "c_d": r"external damping $c_d$",
    "r_d": r"damping ratio $r_d = c_d/\bar\xi_v$",
    "q": "$q$",
    "a": "$a$",
}

#: Fill colour of unstable cells.
UNSTABLE_COLOR = "0.72"

#: Colour of failed cells.
FAILED_COLOR = "tab:red"

#: Line colour per crossing type of a traced boundary.
CROSSING_COLORS = {"+1": "tab:blue", "-1": "tab:green", "complex": "k"}


#: Line colour and dash pattern per zone family (traced figures).  The
#: colours differ in lightness as well as hue, and the dashes differ too,
#: so that the families stay apart in greyscale print.
FAMILY_STYLES = {
    "bending-bending": ("#08306b", "-"),
    "torsion-bending": ("#d94801", (0, (5, 1.5))),
    "torsion-torsion": ("#41ab5d", (0, (1.5, 1.2))),
    "whirl": ("#7f2704", (0, (6, 1.5, 1.5, 1.5))),
    "unpredicted": ("0.3", (0, (3, 2))),
    "unlabelled": ("0.5", (0, (3, 2))),
}

#: How overlaid charts of one panel (e.g. two damping values) are told
#: apart, in the paper's way: the first filled, the next hatched, and the
#: line width falling with each.
OVERLAY_STYLES = (
    {"fill": "0.78", "hatch": None, "linewidth": 1.4},
    {"fill": None, "hatch": "////", "linewidth": 0.9},
    {"fill": None, "hatch": "\\\\", "linewidth": 0.6},
)


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(7, 4))
    return ax


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_chart(chart, ax=None, boundaries=None, resonances=None, color=UNSTABLE_COLOR,
               alpha: float = 1.0, title: str | None = None, label: str | None = "unstable",
               outline=None):
    """Shade the unstable cells of a chart, optionally with boundaries and resonances.

    Parameters
    ----------
    chart : hill.chart.StabilityChart
        ``x`` on the horizontal axis (the speed, for the paper's charts).
    ax : matplotlib.axes.Axes, optional
    boundaries : sequence of hill.trace.Boundary, optional
        Drawn over the shading (see :func:`plot_boundaries`).
    resonances : hill.resonance.ResonanceTable or sequence of (float, str), optional
        Marked on the horizontal axis (see :func:`mark_resonances`).
    color : color
        Fill of unstable cells.
    alpha : float
        Opacity of the fill (to overlay several charts).
    title : str, optional
    label : str, optional
        Legend entry of the fill.
    outline : color, optional
        Also draw the outline of the unstable cells in this colour (to tell
        overlaid charts apart).

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    ax = _axes(ax)
    xe, ye = _edges(np.asarray(chart.x)), _edges(np.asarray(chart.y))
    unstable = np.ma.masked_where(chart.stable | chart.failed, np.ones(chart.shape))
    ax.pcolormesh(xe, ye, unstable, cmap=ListedColormap([color]), vmin=0, vmax=1, alpha=alpha,
                  shading="flat", rasterized=True)
    handles = [Patch(color=color, alpha=alpha, label=label)] if label else []
    if chart.failed.any():
        failed = np.ma.masked_where(~chart.failed, np.ones(chart.shape))
        ax.pcolormesh(xe, ye, failed, cmap=ListedColormap([FAILED_COLOR]), vmin=0, vmax=1,
                      shading="flat", rasterized=True)
        handles.append(Patch(color=FAILED_COLOR, label=f"failed ({int(chart.failed.sum())})"))
    if outline is not None and chart.shape[0] > 1 and chart.shape[1] > 1:
        ax.contour(chart.x, chart.y, chart.unstable.astype(float), levels=[0.5], colors=[outline],
                   linewidths=1.0)
    ax.set_xlim(chart.x[0], chart.x[-1])
    ax.set_ylim(chart.y[0], chart.y[-1])
    ax.set_xlabel(AXIS_LABELS.get(chart.x_name, chart.x_name))
    ax.set_ylabel(AXIS_LABELS.get(chart.y_name, chart.y_name))
    if boundaries is not None:
        plot_boundaries(boundaries, ax=ax)
    if resonances is not None:
        mark_resonances(resonances, ax=ax)
    if handles:
        ax.legend(handles=handles, loc="upper left", fontsize="small", framealpha=0.8)
    if title:
        ax.set_title(title)
    return ax


def plot_boundaries(boundaries, ax=None, linewidth: float = 1.2, labels: bool = False):
    """Draw traced boundaries, coloured by crossing type.

    Parameters
    ----------
    boundaries : sequence of hill.trace.Boundary
    ax : matplotlib.axes.Axes, optional
    linewidth : float
    labels : bool
        Write each boundary's label next to its first point.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    for b in boundaries:
        if len(b.points) < 2:
            continue
        ax.plot(b.x, b.y, color=CROSSING_COLORS.get(b.crossing, "k"), lw=linewidth)
        if labels and b.label:
            ax.annotate(b.label, b.points[0], fontsize="x-small")
    return ax


def mark_resonances(resonances, ax=None, color: str = "tab:purple", fontsize: str = "x-small"):
    """Mark predicted resonance speeds with dotted lines and rotated labels.

    Parameters
    ----------
    resonances : hill.resonance.ResonanceTable or sequence of (float, str)
        A table's rows give ``f0`` and ``"formula, families"`` (e.g.
        ``"(f_phi+f1)/2, torsion-bending"``).
    ax : matplotlib.axes.Axes, optional
    color : color
    fontsize : str or float

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    if hasattr(resonances, "rows"):
        marks = [(row.f0, f"{row.formula}, {row.families}") for row in resonances.rows]
    else:
        marks = [(float(f), str(text)) for f, text in resonances]
    lo, hi = ax.get_xlim()
    y_top = ax.get_ylim()[1]
    for f0, text in marks:
        if not lo <= f0 <= hi:
            continue
        ax.axvline(f0, color=color, ls=":", lw=0.8)
        ax.text(f0, y_top, " " + text, rotation=90, va="top", ha="right", fontsize=fontsize,
                color=color, clip_on=True)
    return ax


def plot_whirl_map(driveline, r_d, f0_max: float | None = None, ax=None):
    """The nominal whirl map of Fig. 3: unstable speeds against ``r_d``.

    Parameters
    ----------
    driveline : hill.models.Driveline
        ``c_d`` is replaced by ``r_d * xi_v`` at each ``r_d``.
    r_d : array_like, shape (k,)
        External-to-internal damping ratios.
    f0_max : float, optional
        Top of the speed axis (default ``1.1 f2``).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
        Speed on the horizontal axis, ``r_d`` vertical; unstable region
        shaded, first-mode whirl speed solid, second-mode dashed.
    """
    ax = _axes(ax)
    r_d = np.asarray(r_d, float)
    f0_max = float(f0_max or 1.1 * driveline.f2)
    fw1, fw2 = [], []
    for r in r_d:
        w = driveline.replace(c_d=float(r) * driveline.xi_v).whirl_speeds(f0_max=f0_max)
        fw1.append(min(w.f_w1, f0_max))
        fw2.append(min(w.f_w2, f0_max))
    fw1, fw2 = np.array(fw1), np.array(fw2)
    onset = np.minimum(fw1, fw2)
    ax.fill_betweenx(r_d, onset, f0_max, color=UNSTABLE_COLOR, label="unstable")
    ax.plot(fw1, r_d, "k-", label="first mode whirl speed")
    ax.plot(fw2, r_d, "k--", label="second mode whirl speed")
    ax.set_xlim(0, f0_max)
    ax.set_ylim(r_d.min(), r_d.max())
    ax.set_xlabel(AXIS_LABELS["f0"])
    ax.set_ylabel(AXIS_LABELS["r_d"])
    ax.legend(loc="upper left", fontsize="small")
    return ax


def plot_campbell(driveline, f0, ax=None, excitation=(2.0,)):
    """Campbell diagram: nominal damped frequencies against speed.

    Parameters
    ----------
    driveline : hill.models.Driveline
    f0 : array_like, shape (p,)
        Speeds.
    ax : matplotlib.axes.Axes, optional
    excitation : sequence of float
        Multiples ``k`` of ``f0`` drawn as excitation lines ``k f0`` (the
        parametric excitation of the driveline is ``2 f0``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    data = driveline.campbell(np.asarray(f0, float))
    freq = np.abs(np.asarray(data.frequency))
    growth = np.asarray(data.growth)
    for j in range(freq.shape[1]):
        fam = getattr(data.family[j], "value", str(data.family[j]))
        whirl = getattr(data.whirl[j], "value", str(data.whirl[j]))
        line, = ax.plot(data.f0, freq[:, j], lw=1.0, label=f"{fam} {whirl}")
        unstable = growth[:, j] > 0
        if unstable.any():
            ax.plot(data.f0[unstable], freq[unstable, j], ".", color=line.get_color(), ms=2)
    for k in excitation:
        ax.plot(data.f0, k * np.asarray(data.f0), "k:", lw=0.8)
    ax.set_xlabel(AXIS_LABELS["f0"])
    ax.set_ylabel("nominal damped frequency")
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(unique.values(), unique.keys(), fontsize="x-small", loc="upper left")
    return ax


def plot_traced(boundaries, ax=None, zones=None, style=None, raster=(900, 300), label: str | None = None):
    """Unstable regions of a traced chart, filled (or hatched) and bounded by the traced curves.

    The fill is the classifier of the traced curves
    (:meth:`hill.trace.BoundaryList.stable_mask`) on a raster finer than the
    figure's pixels, except where the nearest scan point failed (no
    verdict, e.g. a singular ``M(t)``), which is cross-hatched in red; the curves are drawn over it exactly as traced, in the
    colour and dash pattern of their zone's family (:data:`FAMILY_STYLES`),
    so that a zone narrower than a pixel still shows as its two curves.

    Parameters
    ----------
    boundaries : hill.trace.BoundaryList
    ax : matplotlib.axes.Axes, optional
    zones : sequence of hill.zones.Zone, optional
        Gives each curve its family (default: every curve ``"unpredicted"``).
    style : dict, optional
        One of :data:`OVERLAY_STYLES` (default the first: filled).
    raster : (int, int)
        Classifier raster ``(nx, ny)``.
    label : str, optional
        Legend entry (a patch in the overlay's style).

    Returns
    -------
    matplotlib.patches.Patch or None
        The legend handle, if ``label`` is given.
    """
    from matplotlib.patches import Patch

    ax = _axes(ax)
    style = dict(OVERLAY_STYLES[0] if style is None else style)
    (x0, x1), (y0, y1) = boundaries.x_range, boundaries.y_range
    x, y = np.linspace(x0, x1, int(raster[0])), np.linspace(y0, y1, int(raster[1]))
    unstable = (~boundaries.stable_mask(x, y)).astype(float)
    failed = _failed_cells(boundaries.scan, x, y)
    if failed.any():  # no verdict there (the analysis failed, e.g. M(t) singular): not drawn as unstable
        unstable[failed] = 0.0
        cs = ax.contourf(x, y, failed.astype(float), levels=[0.5, 1.5], colors="none", hatches=["xx"])
        cs.set_edgecolor(FAILED_COLOR)
        cs.set_linewidth(0.0)
    if unstable.any():
        if style.get("fill"):
            ax.contourf(x, y, unstable, levels=[0.5, 1.5], colors=[style["fill"]], antialiased=True)
        if style.get("hatch"):
            cs = ax.contourf(x, y, unstable, levels=[0.5, 1.5], colors="none", hatches=[style["hatch"]])
            cs.set_edgecolor("0.35")
            cs.set_linewidth(0.0)
    family = {}
    for z in zones or ():
        for i in z.curves:
            family[i] = z.families
    for i, b in enumerate(boundaries):
        if len(b.points) < 2:
            continue
        color, dash = FAMILY_STYLES.get(family.get(i, "unpredicted"), FAMILY_STYLES["unpredicted"])
        ax.plot(b.x, b.y, color=color, ls=dash, lw=style.get("linewidth", 1.2), solid_capstyle="butt")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel(AXIS_LABELS.get(boundaries.x_name, boundaries.x_name))
    ax.set_ylabel(AXIS_LABELS.get(boundaries.y_name, boundaries.y_name))
    if label is None:
        return None
    return Patch(facecolor=style.get("fill") or "white", hatch=style.get("hatch"), edgecolor="0.35", label=label)


def _failed_cells(scan, x, y) -> np.ndarray:
    """Raster points ``(y, x)`` whose nearest scan point failed (no verdict)."""
    nx, ny = scan.x.size, scan.y.size
    fx = (np.asarray(x) - scan.x[0]) / ((scan.x[-1] - scan.x[0]) or 1.0) * (nx - 1)
    fy = (np.asarray(y) - scan.y[0]) / ((scan.y[-1] - scan.y[0]) or 1.0) * (ny - 1)
    ix = np.clip(np.rint(fx), 0, nx - 1).astype(int)
    iy = np.clip(np.rint(fy), 0, ny - 1).astype(int)
    return np.asarray(scan.failed)[np.ix_(iy, ix)]


#: Offsets (points) tried, in order, for a zone id around its tip; past the
#: ring of near places the id goes farther out with a leader line.
LABEL_OFFSETS = tuple((dx, dy) for r in (5, 11, 18, 26, 36) for dx, dy in
                      ((0, r), (r, r), (-r, r), (r, 0), (-r, 0), (r, -r), (-r, -r), (0, -r)))


def label_zones(ax, zones, key: bool = True, fontsize: float = 7.0, avoid=()):
    """Write each zone's id at its tip, no two overlapping, and its key beside the chart.

    Each id goes to the first place of :data:`LABEL_OFFSETS` around the tip
    where its box overlaps no id already placed, nothing in ``avoid`` and
    does not leave the axes (a thin leader line joins ids placed away from
    their tip); an id that finds no such place goes into a row above the
    axes, spread so that no two touch.  The key (one line per zone: id,
    formula, kind, families, tip) is written to the right of the axes in the
    family colours.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    zones : sequence of hill.zones.Zone
    key : bool
        Write the key.
    fontsize : float
    avoid : sequence of matplotlib.artist.Artist
        Artists the ids must not cover (e.g. the legend).

    Returns
    -------
    list of matplotlib.text.Text
        The ids, then the key lines.
    """
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    ax_box = ax.get_window_extent(renderer)
    taken = [a.get_window_extent(renderer).expanded(1.02, 1.1) for a in avoid]
    texts = []
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    margin = []
    for z in zones:
        color = FAMILY_STYLES.get(z.families, FAMILY_STYLES["unpredicted"])[0]
        tx = min(max(z.tip[0], x0), x1)
        ty = min(max(z.tip[1], y0), y1)
        placed = None
        for dx, dy in LABEL_OFFSETS:
            t = ax.annotate(z.id, (tx, ty), xytext=(dx, dy), textcoords="offset points", fontsize=fontsize,
                            color=color, ha="center", va="center", fontweight="bold",
                            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=color, lw=0.6, alpha=0.9),
                            arrowprops=(dict(arrowstyle="-", color=color, lw=0.5, shrinkA=0, shrinkB=0)
                                        if max(abs(dx), abs(dy)) > 11 else None),
                            annotation_clip=False)
            box = t.get_bbox_patch()
            t.draw(renderer)
            bb = box.get_window_extent(renderer) if box is not None else t.get_window_extent(renderer)
            inside = (bb.x0 >= ax_box.x0 and bb.x1 <= ax_box.x1 and bb.y0 >= ax_box.y0 and bb.y1 <= ax_box.y1)
            if inside and not any(bb.overlaps(o) for o in taken):
                placed = (t, bb)
                break
            t.remove()
        if placed is None:
            margin.append((z, color, tx, ty))
            continue
        taken.append(placed[1])
        texts.append(placed[0])
    if margin:
        texts += _margin_ids(ax, margin, fontsize, renderer, taken)
    if key and zones:
        texts += _zone_key(ax, zones, fontsize)
    return texts


def _margin_ids(ax, margin, fontsize, renderer, taken):
    """Ids that found no place near their tips, in a row above the axes, spread apart."""
    ax_box = ax.get_window_extent(renderer)
    out, right = [], -np.inf
    for z, color, tx, ty in sorted(margin, key=lambda m: m[2]):
        px = ax.transData.transform((tx, ty))[0]
        t = ax.annotate(z.id, (tx, ty), xytext=(px, ax_box.y1 + 4), textcoords="figure pixels", fontsize=fontsize,
                        color=color, ha="left", va="bottom", fontweight="bold",
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=color, lw=0.6),
                        arrowprops=dict(arrowstyle="-", color=color, lw=0.4, shrinkA=0, shrinkB=0),
                        annotation_clip=False)
        t.draw(renderer)
        bb = t.get_bbox_patch().get_window_extent(renderer)
        shift = max(0.0, right + 2 - bb.x0)
        while shift or any(bb.overlaps(o) for o in taken):
            t.set_position((px + shift, ax_box.y1 + 4))
            t.draw(renderer)
            bb = t.get_bbox_patch().get_window_extent(renderer)
            if not any(bb.overlaps(o) for o in taken) and bb.x0 > right + 1:
                break
            shift += max(2.0, bb.width)
        right = bb.x1
        taken.append(bb)
        out.append(t)
    return out


def _zone_key(ax, zones, fontsize):
    """The key beside the chart: one line per zone in its family colour."""
    out = []
    head = ax.text(1.02, 1.0, f"{'id':>3}  {'formula':<14}{'kind':<12}{'families':<17}tip (f0, y)",
                   transform=ax.transAxes, fontsize=fontsize, family="monospace", va="top", ha="left")
    out.append(head)
    step = 1.0 / max(len(zones) + 2, 22)
    for k, z in enumerate(zones):
        color = FAMILY_STYLES.get(z.families, FAMILY_STYLES["unpredicted"])[0]
        line = f"{z.id:>3}  {z.formula:<14}{z.kind:<12}{z.families:<17}{z.tip[0]:.4g}, {z.tip[1]:.3g}"
        out.append(ax.text(1.02, 1.0 - (k + 1.3) * step, line, transform=ax.transAxes, fontsize=fontsize,
                           family="monospace", va="top", ha="left", color=color))
    return out


def overlapping_texts(fig, texts) -> list[tuple[int, int]]:
    """Pairs of texts whose drawn boxes overlap (for checking a figure's labels).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    texts : sequence of matplotlib.text.Text

    Returns
    -------
    list of (int, int)
        Index pairs into ``texts``.
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = []
    for t in texts:
        patch = t.get_bbox_patch()
        boxes.append(patch.get_window_extent(renderer) if patch is not None else t.get_window_extent(renderer))
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes)) if boxes[i].overlaps(boxes[j])]


def traced_figure(boundaries, zones, key, labels, title: str = "", grids=(), path=None, figsize=(11, 4.4)):
    """A whole traced chart: overlaid regions, zone ids at their tips, key, legend.

    The layout of ``hill figures``, ``hill trace`` and the demo's Fig. 4(d):
    the axes on the left, the zone key to their right, the legend (overlays
    and families) below.

    Parameters
    ----------
    boundaries : sequence of hill.trace.BoundaryList
        One per overlaid chart (drawn in :data:`OVERLAY_STYLES` order).
    zones : sequence of sequence of hill.zones.Zone
        :func:`hill.zones.traced_zones` of each.
    key : sequence of hill.zones.Zone
        The ids to write (:func:`hill.zones.panel_zones`).
    labels : sequence of str
        Legend entry of each overlay.
    title : str
    grids : sequence of hill.chart.StabilityChart
        Brute-force check layers (one per overlay, in order), drawn faintly
        beneath, with a cross at every grid point whose verdict the traced
        regions contradict.
    path : str, optional
        Write the figure there (PNG, 110 dpi) and close it.
    figsize : (float, float)

    Returns
    -------
    (matplotlib.figure.Figure, list of matplotlib.text.Text)
        The figure and every text on it (ids, key lines, legend texts,
        title), for :func:`overlapping_texts`.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=figsize)
    fig.subplots_adjust(left=0.07, right=0.58, top=0.86, bottom=0.25)
    for chart in grids:
        plot_chart(chart, ax=ax, color="0.9", label=None)
    handles = []
    for k, (b, zs, label) in enumerate(zip(boundaries, zones, labels)):
        style = OVERLAY_STYLES[min(k, len(OVERLAY_STYLES) - 1)]
        handles.append(plot_traced(b, ax=ax, zones=zs, style=style, label=label))
    if any(np.asarray(b.scan.failed).any() for b in boundaries):
        handles.append(Patch(facecolor="none", edgecolor=FAILED_COLOR, hatch="xx",
                             label="no verdict (analysis failed)"))
    for f in FAMILY_STYLES:
        if any(z.families == f for z in key):
            color, dash = FAMILY_STYLES[f]
            handles.append(Line2D([], [], color=color, ls=dash, lw=1.4, label=f))
    if len(grids):
        handles.append(Patch(facecolor="0.9", label="grid check, %d x %d" % grids[0].shape[::-1]))
        # the check made visible: grid points whose verdict the traced regions contradict
        wrong = 0
        for b, chart in zip(boundaries, grids):
            differ = (b.stable_mask(chart.x, chart.y) != chart.stable) & ~chart.failed
            iy, ix = np.nonzero(differ)
            wrong += iy.size
            if iy.size:
                ax.plot(np.asarray(chart.x)[ix], np.asarray(chart.y)[iy], "x", color=FAILED_COLOR, ms=4, mew=0.8)
        handles.append(Line2D([], [], ls="none", marker="x", color=FAILED_COLOR, ms=4,
                              label=f"grid verdict differs ({wrong})"))
    for z in key:
        if np.isfinite(z.f0_predicted):
            ax.axvline(z.f0_predicted, color="0.6", ls=":", lw=0.6, zorder=0)
    legend = ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3,
                       fontsize="x-small", frameon=False)
    head = ax.set_title(title, fontsize="small", pad=18)
    texts = label_zones(ax, key, avoid=[legend])
    texts += list(legend.get_texts()) + [head]
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig, texts
