"""The main job (python3 dev.py demo) on a small grid."""

import io

import numpy as np

from hill import demo
from hill.chart import StabilityChart
from hill.models import Driveline


def test_side_by_side_table_agrees_between_methods():
    out = io.StringIO()
    rows = demo.run(Driveline.offset(5.0, c_d=0.004), speeds=(0.5625, 1.5), out=out)
    text = out.getvalue()
    assert "UNSTABLE" in text and "stable" in text
    for row in rows:
        # both methods converged to 1e-8 on these exponents
        assert abs(row["hill"].growth_rate - row["monodromy"].growth_rate) < 1e-8
    assert not rows[0]["hill"].stable and rows[1]["hill"].stable


def test_fig4d_writes_chart_and_table(tmp_path):
    chart, table, boundaries = demo.fig4d(tmp_path, grid=(5, 2), progress=False, trace=False)
    assert (tmp_path / "fig4d.png").stat().st_size > 1000
    assert StabilityChart.load(tmp_path / "fig4d.npz").same_as(chart)
    text = (tmp_path / "resonances.md").read_text()
    for formula in ("(f_phi+f1)/2", "(f1+f2)/4", "(f_phi+f2)/2"):
        assert formula in text
    # the grid's corners: aligned and slow is stable; 10 degrees at f0 = 4 is not
    assert chart.stable[0, 0] and not chart.stable[-1, -1]
    assert np.isclose(chart.x[-1], 4.0) and np.isclose(chart.y[-1], 10.0)
