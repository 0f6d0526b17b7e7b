"""The paper's figures, coarse: facts the paper states about each panel, not pixels."""

import json

import numpy as np
import pytest

from hill.figures import PANELS, make_figures, zones
from hill.models import Driveline

#: Coarse grid: enough to see the zones the text describes.
RESOLUTION = (14, 4)


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    folder = tmp_path_factory.mktemp("figures")
    return folder, make_figures(folder, RESOLUTION, panels=["3", "4a", "8a"], progress=False)


def test_files_written(figures):
    folder, results = figures
    for name in ("3", "4a", "8a"):
        assert (folder / f"fig{name}.png").stat().st_size > 1000
    summary = (folder / "summary.md").read_text()
    assert "Fig. 8a" in summary and "torsion-bending" in summary
    assert set(json.loads((folder / "summary.json").read_text())) == {"3", "4a", "8a"}


def test_fig3_whirl_speed(figures):
    # Sec. 4.2: c_d = 0.003 (r_d = 0.75) gives f_w = 1.75; Eq. 24 f_w2 = f2
    _, results = figures
    (w0, w075, _) = results["3"].extra["whirl_speeds"]
    assert w075[0] == pytest.approx(1.75, abs=0.01)
    assert w0[0] == pytest.approx(Driveline().f1, abs=0.01)
    assert w075[1] == pytest.approx(Driveline().f2, abs=0.01)


def test_fig4a_whirl_from_f1_and_subcritical_stability(figures):
    # Sec. 4.1/4.2: c_d = 0 means f_w = 1; every sub-critical speed is stable
    # without misalignment
    _, results = figures
    chart = results["4a"].charts[0]
    assert chart.stable[0, chart.x < 0.9].all()
    assert not chart.stable[0, chart.x > 1.3].any()
    whirl = [z for z in results["4a"].zones[0] if z["label"] == "whirl"]
    assert whirl and whirl[0]["y_min"] == 0.0 and 0.9 < whirl[0]["f0_lo"] < 1.35


def test_fig8a_first_torsion_bending_zone(figures):
    # Sec. 4.4: the zone near (f_phi + f1)/2 needs misalignment, and external
    # damping spreads it
    _, results = figures
    r = results["8a"]
    undamped, damped = r.charts
    for chart in r.charts:
        assert chart.stable[0].all(), "no misalignment, no torque: no parametric zone"
        assert not chart.stable[-1].all(), "10 deg: the zone is there"
    widths = [sum(z["f0_hi"] - z["f0_lo"] for z in zs if "torsion-bending" in z["label"]) for zs in r.zones]
    assert widths[1] > widths[0]
    assert np.count_nonzero(damped.unstable) > np.count_nonzero(undamped.unstable)


def test_panel_names():
    assert PANELS[0] == "3" and "4d" in PANELS and "9d" in PANELS and len(PANELS) == 1 + 6 + 6 + 2 + 2 + 4 + 4
    with pytest.raises(ValueError):
        make_figures("unused", RESOLUTION, panels=["10a"])


def test_zones_on_a_synthetic_chart():
    from hill.chart import StabilityChart

    x = np.linspace(0.0, 1.0, 5)
    y = np.linspace(0.0, 1.0, 3)
    stable = np.ones((3, 5), bool)
    stable[1:, 1] = False
    stable[2, 3:] = False
    z = np.zeros((3, 5))
    c = StabilityChart("f0", x, "offset_deg", y, z, stable, z.astype(np.int8), z, z, z.astype(np.int32),
                       z, np.zeros((3, 5), bool), np.zeros((0, 2), int), ())
    found = zones(c)
    assert [(zz["f0_lo"], zz["f0_hi"], zz["y_min"]) for zz in found] == [(0.25, 0.25, 0.5), (0.75, 1.0, 1.0)]
