"""Eq. 28 predictor: the paper's Eq. 29 zones, the generic entry point, output."""

import math

import pytest

import hill.resonance as R
from hill.models import Driveline
from hill.resonance import Kind, Mode, ResonanceTable

# Eq. 29 of the paper, with its labels: (formula as we print it, kind, families, k)
EQ29 = [
    ("f1", Kind.PRINCIPAL, R.BENDING_BENDING, 1),
    ("(f1+f2)/4", Kind.SUM, R.BENDING_BENDING, 2),
    ("(f1+f2)/2", Kind.SUM, R.BENDING_BENDING, 1),
    ("f2", Kind.PRINCIPAL, R.BENDING_BENDING, 1),
    ("(f_phi+f1)/2", Kind.SUM, R.TORSION_BENDING, 1),
    ("(f_phi+f2)/2", Kind.SUM, R.TORSION_BENDING, 1),
]


@pytest.fixture(scope="module")
def paper_table():
    return R.predict(Driveline(), f0_range=(0.0, 4.0), k_max=2)


@pytest.mark.parametrize("formula, kind, families, k", EQ29)
def test_eq29_zones_present_with_labels(paper_table, formula, kind, families, k):
    row = paper_table.find(formula)
    assert row.kind is kind
    assert row.families == families
    assert row.order == k


def test_eq29_values(paper_table):
    m = Driveline()
    f1, f2, fp = m.f1, m.f2, m.f_phi
    expected = {
        "f1": f1, "(f1+f2)/4": (f1 + f2) / 4, "(f1+f2)/2": (f1 + f2) / 2, "f2": f2,
        "(f_phi+f1)/2": (fp + f1) / 2, "(f_phi+f2)/2": (fp + f2) / 2,
    }
    for formula, value in expected.items():
        row = paper_table.find(formula)
        # The prediction uses the damped nominal frequencies at the predicted
        # speed, which differ from Eq. 21's undamped f1, f2, f_phi at second
        # order: the damping ratio of f2 squared, (xi_v f2 / 2)^2 = 6.4e-5,
        # and (g2 f0)^2 ~ 1e-6 from gyroscopic splitting.  So 1e-4 relative.
        assert row.f0 == pytest.approx(value, rel=1e-4), formula
        # spread: the first-order splitting, <= g2 f0 / 2 = eps^2 pi^2 f0 / 2
        assert 0 <= row.spread <= m.eps**2 * math.pi**2 * row.f0 / 2 + 1e-12
    # The paper's printed values (f_phi = 0.125, f1 = 1 rounded, Sec. 4.2).
    assert paper_table.find("(f_phi+f1)/2").f0 == pytest.approx(0.5625, abs=1e-3)
    assert paper_table.find("(f_phi+f2)/2").f0 == pytest.approx(2.0625, abs=1e-3)


def test_enumeration_complete_and_sorted(paper_table):
    f0 = [r.f0 for r in paper_table]
    assert f0 == sorted(f0)
    assert all(0 < x <= 4.0 for x in f0)
    # 3 mode families, k = 1, 2: (3 principal + 3 pairs x (sum, difference))
    # x 2 orders = 18 candidates; the largest, f2 = 3.9993, is inside (0, 4].
    assert len(paper_table) == 18
    # one row per distinct combination: no duplicate (formula) and every
    # first-bending coordinate is folded into one mode f1
    assert len({r.formula for r in paper_table}) == len(paper_table)
    assert {m.name: m.coordinates for m in paper_table.modes}["f1"] == (0, 1, 2, 3)
    assert all(r.kind in (Kind.PRINCIPAL, Kind.SUM, Kind.DIFFERENCE) for r in paper_table)


def test_range_and_order_filter():
    t = R.predict(Driveline(), f0_range=(0.5, 0.6), k_max=1)
    assert [r.formula for r in t] == ["(f_phi+f1)/2"]
    t2 = R.predict(Driveline(), f0_range=(0.0, 4.0), k_max=1)
    assert all(r.order == 1 for r in t2) and len(t2) == 9


def test_predict_rejects_other_models():
    with pytest.raises(TypeError):
        R.predict(object())


def test_generic_entry_two_dof():
    modes = [Mode("w1", "a", 1.0, (0,)), Mode("w2", "b", 1.7, (1,))]
    t = R.predict_from_frequencies(modes, (0.0, 10.0), k_max=2, modulation=1.0)
    by = {r.formula: r for r in t}
    assert by["w1+w2"].f0 == pytest.approx(2.7, rel=1e-15)
    assert by["w2-w1"].f0 == pytest.approx(0.7, rel=1e-14)
    assert by["2*w1"].f0 == pytest.approx(2.0) and by["w1"].kind is Kind.PRINCIPAL
    assert by["(w1+w2)/2"].order == 2
    assert by["w1+w2"].families == "b-a"
    # a callable modulation W(p) = 3 p is inverted numerically
    t3 = R.predict_from_frequencies(modes, (0.0, 10.0), k_max=1, modulation=lambda p: 3 * p)
    assert t3.find("W=w1+w2").f0 == pytest.approx(0.9, rel=1e-12)


def test_degenerate_modes_are_merged():
    modes = [Mode("v", "bending", 1.0, (0,)), Mode("w", "bending", 1.0, (1,)),
             Mode("t", "torsion", 0.3, (2,))]
    t = R.predict_from_frequencies(modes, (0.0, 5.0), k_max=1, modulation=2.0)
    names = {m.name for m in t.modes}
    assert names == {"v/w", "t"}
    assert [r.formula for r in t if r.f0 == pytest.approx(1.0)] == ["v/w"]


def test_fixed_point_uses_parameter_dependent_frequencies():
    # w2 grows with the parameter: w2(p) = 2 + 0.1 p; the sum zone p = w1 + w2(p)
    # has the fixed point p = 3 / 0.9.
    modes = [Mode("w1", "a", 1.0, (0,)), Mode("w2", "a", 2.0, (1,))]
    t = R.predict_from_frequencies(
        modes, (0.0, 10.0), k_max=1,
        frequencies_at=lambda p: {"w1": [1.0], "w2": [2.0 + 0.1 * p]})
    assert t.find("w1+w2").f0 == pytest.approx(3 / 0.9, rel=1e-12)


@pytest.mark.parametrize("bad", [dict(f0_range=(2.0, 1.0)), dict(k_max=0), dict(modulation=-1.0)])
def test_bad_arguments(bad):
    args = dict(f0_range=(0.0, 4.0), k_max=2, modulation=1.0)
    args.update(bad)
    with pytest.raises(ValueError):
        R.predict_from_frequencies([Mode("w", "a", 1.0)], args.pop("f0_range"), **args)


def test_mode_validation():
    with pytest.raises(ValueError):
        Mode("w", "a", -1.0)
    with pytest.raises(ValueError):
        Mode("a;b", "a", 1.0)


def test_outputs_of_predicted_table(paper_table):
    recs = paper_table.to_records()
    assert set(recs[0]) == {"f0", "formula", "kind", "families", "order", "modes", "spread"}
    assert recs[0]["f0"] == min(r["f0"] for r in recs)
    assert ResonanceTable.records_from_csv(paper_table.to_csv()) == recs
    assert ResonanceTable.from_csv(paper_table.to_csv()).to_records() == recs
    md = paper_table.to_markdown()
    assert md.count("\n") == len(paper_table) + 2 and "(f_phi+f1)/2" in md
    tex = paper_table.to_latex()
    assert r"\begin{tabular}" in tex and r"(f\_phi+f1)/2" in tex
    text = str(paper_table)
    assert "torsion-bending" in text and len(text.splitlines()) == len(paper_table) + 2
