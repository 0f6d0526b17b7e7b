"""The paper's figures from traced boundaries: facts the paper states about each panel, and readable labels."""

import json

import numpy as np
import pytest

import hill
from hill.figures import PANELS, _panels, make_figures
from hill.models import Driveline
from hill.plotting import FAMILY_STYLES, label_zones, overlapping_texts
from hill.resonance import predict
from hill.trace import Boundary
from hill.zones import Zone, panel_zones, traced_zones


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    folder = tmp_path_factory.mktemp("figures")
    return folder, make_figures(folder, panels=["3", "8a"])


def test_files_written(figures):
    folder, results = figures
    for name in ("3", "8a"):
        assert (folder / f"fig{name}.png").stat().st_size > 1000
    summary = (folder / "summary.md").read_text()
    assert "Fig. 8a" in summary and "torsion-bending" in summary
    data = json.loads((folder / "summary.json").read_text())
    assert set(data) == {"3", "8a"}
    assert data["8a"]["zones"][0][0]["families"] == "torsion-bending"


def test_fig3_whirl_speed(figures):
    # Sec. 4.2: c_d = 0.003 (r_d = 0.75) gives f_w = 1.75; Eq. 24 f_w2 = f2
    _, results = figures
    (w0, w075, _) = results["3"].extra["whirl_speeds"]
    assert w075[0] == pytest.approx(1.75, abs=0.01)
    assert w0[0] == pytest.approx(Driveline().f1, abs=0.01)
    assert w075[1] == pytest.approx(Driveline().f2, abs=0.01)


def _unstable_width(boundaries, y, n=2001):
    """Fraction of the speed window unstable at ``y``, from the traced curves."""
    x = np.linspace(*boundaries.x_range, n)
    return float(boundaries.unstable(x, np.full_like(x, y)).mean())


def test_fig8a_first_torsion_bending_zone(figures):
    # Sec. 4.4: the zone near (f_phi + f1)/2 needs misalignment, and external
    # damping spreads it (Fig. 8a: c_d = 0.04 wider than c_d = 0)
    _, results = figures
    r = results["8a"]
    undamped, damped = r.boundaries
    for b in r.boundaries:
        assert _unstable_width(b, 0.0) == 0.0, "no misalignment, no torque: no parametric zone"
        assert _unstable_width(b, 10.0) > 0.0, "10 deg: the zone is there"
    assert _unstable_width(damped, 10.0) > _unstable_width(undamped, 10.0)
    tb = [z for z in r.key if z.formula == "(f_phi+f1)/2"]
    assert tb and tb[0].families == "torsion-bending" and tb[0].kind == "sum"
    # the zone's tip lies at its Eq. 28 speed, within the labeller's reach
    assert abs(tb[0].tip[0] - tb[0].f0_predicted) < 0.04


def test_fig8a_labels_do_not_overlap(figures):
    from hill.figures import draw_panel

    _, results = figures
    fig, texts = draw_panel(results["8a"])
    assert len(texts) >= len(results["8a"].key) + 2
    assert overlapping_texts(fig, texts) == []


def _synthetic_zones(panel, model):
    """Zones at every Eq. 28 speed of a panel, tips on its lowest tenth: the crowding the panel can have."""
    rows = predict(model, panel.f0_range, k_max=2).rows
    y0, y1 = panel.y_range
    out = []
    for k, row in enumerate(sorted(rows, key=lambda r: r.f0)):
        out.append(Zone(id=str(k + 1), label=f"{row.formula}, {row.families}", formula=row.formula,
                        kind=str(row.kind), families=row.families, f0_predicted=row.f0,
                        tip=(row.f0, y0 + 0.1 * (y1 - y0) * (k % 3) / 2), x_lo=row.f0, x_hi=row.f0,
                        curves=(), certified=True))
    return out


@pytest.mark.parametrize("name", [p for p in PANELS if p != "3"])
def test_labels_never_overlap_on_any_panel(name):
    # every panel's axes, with one zone at each predicted speed of its range
    # (Fig. 5(c) has about a dozen between f0 = 0.1 and 1.3): the ids, the key
    # and the legend must keep apart, whatever the crowding
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = Driveline()
    panel = _panels(model)[name]
    fig, ax = plt.subplots(figsize=(11, 4.4))
    fig.subplots_adjust(left=0.07, right=0.58, top=0.86, bottom=0.25)
    ax.set_xlim(*panel.f0_range)
    ax.set_ylim(*panel.y_range)
    legend = ax.legend(handles=[matplotlib.lines.Line2D([], [], label=f) for f in FAMILY_STYLES],
                       loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize="x-small")
    zones = _synthetic_zones(panel, model.replace(**{k: v for k, v in panel.fixed[0].items() if k == "c_d"}))
    texts = label_zones(ax, zones, avoid=[legend]) + list(legend.get_texts())
    assert overlapping_texts(fig, texts) == [], name
    plt.close(fig)


def test_panel_names():
    assert PANELS[0] == "3" and "4d" in PANELS and "9d" in PANELS and len(PANELS) == 1 + 6 + 6 + 2 + 2 + 4 + 4
    with pytest.raises(ValueError, match="unknown panels"):
        make_figures("unused", panels=["10a"])
    with pytest.raises(ValueError, match="grid"):
        make_figures("unused", panels=["4d"], grid=(1, 5))


def _curve(points, label):
    return Boundary(points=np.array(points, float), crossing="complex", theta=1.0, label=label,
                    certified=np.ones(len(points), bool))


def test_traced_zones_group_by_label_and_find_tips():
    table = predict(Driveline(), (0.05, 4.0), k_max=2)
    row = next(r for r in table.rows if r.formula == "(f_phi+f1)/2")
    label = f"{row.formula}, {row.families}"
    curves = [_curve([[0.55, 10], [0.56, 2.0]], label), _curve([[0.56, 2.0], [0.57, 10]], label),
              _curve([[2.0, 0.0], [2.1, 1.0]], "whirl"), _curve([[3.0, 5.0], [3.1, 4.0]], ""),
              _curve([[1.0, 1.0]], "")]  # one point: no curve to draw
    zones = traced_zones(curves, table)
    assert [z.id for z in zones] == ["1", "2", "3"]
    first, whirl, loose = zones
    assert first.formula == "(f_phi+f1)/2" and first.kind == "sum" and first.families == "torsion-bending"
    assert first.tip == (0.56, 2.0) and first.curves == (0, 1) and first.f0_predicted == pytest.approx(row.f0)
    assert whirl.kind == "whirl" and whirl.tip == (2.0, 0.0)
    assert loose.kind == "unlabelled" and loose.tip == (3.1, 4.0)
    # without a table only whirl has a kind; the formula still comes from the label
    bare = traced_zones(curves)
    assert bare[0].kind == "?" and bare[0].formula == "(f_phi+f1)/2" and bare[1].kind == "whirl"
    # two overlays: one id per label, at the lower tip, extent over both
    other = traced_zones([_curve([[0.50, 10], [0.555, 1.0], [0.60, 10]], label)], table)
    key = panel_zones([zones, other])
    tb = [z for z in key if z.formula == "(f_phi+f1)/2"]
    assert len(tb) == 1 and tb[0].tip == (0.555, 1.0) and (tb[0].x_lo, tb[0].x_hi) == (0.50, 0.60)
    assert [z.id for z in key] == [str(k + 1) for k in range(len(key))]


def test_make_figures_with_a_grid_check_layer_and_a_cache(tmp_path, monkeypatch):
    # the brute-force raster is optional and drawn beneath; the zones come
    # from the traced curves either way.  With a cache, a rerun (an
    # interrupted run resumed) takes every traced chart from it
    import hill.figures

    cache = tmp_path / "cache"
    r = make_figures(tmp_path, panels=["6b"], grid=(8, 3), cache=cache)["6b"]
    assert len(r.grids) == 2 and r.grids[0].shape == (3, 8)
    assert (tmp_path / "fig6b.png").stat().st_size > 1000
    assert isinstance(r.boundaries[0], hill.BoundaryList)
    assert len(list(cache.glob("*.trace.pkl"))) == 2

    def no_tracing(*args, **kwargs):
        raise AssertionError("traced again despite the cache")

    monkeypatch.setattr(hill.figures, "_trace_chart", no_tracing)
    again = make_figures(tmp_path, panels=["6b"], grid=(8, 3), cache=cache, executor=hill.sweep.SerialExecutor())["6b"]
    for a, b in zip(r.boundaries, again.boundaries):
        assert len(a) == len(b) and all(np.array_equal(p.points, q.points) for p, q in zip(a, b))
    # another grid is another chart: not taken from the cache
    with pytest.raises(AssertionError, match="traced again"):
        make_figures(tmp_path, panels=["6b"], grid=(9, 3), cache=cache, executor=hill.sweep.SerialExecutor())


def test_fig5d_traces_the_sum_zone_between_the_bending_modes():
    """Fig. 5(d) (tau = 0.5 tau_max, c_d = 0.004) holds the (f1+f2)/2 zone, from about 3.1 deg at f0 = 2.43.

    A trial corrector start (an extrapolated Jacobian) traced every Fig. 4(d)
    curve but lost this zone here (23 curves instead of 26), and no other
    test saw it.  Its interior is checked by full analyses: well inside the
    zone's tip (0.1 deg above it, which is far more than the tracer's
    corner resolution of 0.02 deg) the system is unstable, and the traced
    regions say so.
    """
    from hill.figures import FIGURE_MAX_HARMONICS
    from hill.models import Driveline, driveline_factory

    model = Driveline()
    fac = driveline_factory(model, x="f0", y="offset_deg", c_d=0.004, tau_frac=0.5)
    bl = hill.trace_boundaries(fac, (0.05, model.f2 * (1 - 1e-3)), (0.0, 10.0),
                               options={"max_harmonics": FIGURE_MAX_HARMONICS})
    zone = [b for b in bl if b.label.startswith("(f1+f2)/2")]
    assert zone, sorted({b.label for b in bl})
    tip = min((b.points[np.argmin(b.points[:, 1])] for b in zone), key=lambda p: p[1])
    assert 2.3 < tip[0] < 2.5 and 2.5 < tip[1] < 3.5, tip
    inside = (tip[0], tip[1] + 0.1)
    assert not hill.analyze(fac(*inside), max_harmonics=FIGURE_MAX_HARMONICS).stable
    assert bl.unstable(*inside)
