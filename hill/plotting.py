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
    "AXIS_LABELS",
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
