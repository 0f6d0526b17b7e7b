"""Verification of predicted zones by Hill's method.

Two-degree-of-freedom systems against first-order combination-resonance
theory (Hsu; Nayfeh and Mook; see REFERENCES.md), and the driveline's
torsion-bending zone and whirl.
"""

import math

import numpy as np
import pytest

import hill
import hill.resonance as R
from hill.models import Driveline
from hill.resonance import Kind, Mode, ResonanceTable

W1, W2 = 1.0, 1.7
MODES = (Mode("w1", R.BENDING, W1, (0,)), Mode("w2", R.BENDING, W2, (1,)))


def two_dof(eps, F):
    """q'' + diag(w1^2, w2^2) q + 2 eps cos(W t) F q = 0 as a family in W."""
    F = np.asarray(F, dtype=float)

    def system(W):
        return hill.PeriodicSystem.from_fourier(
            W, M=np.eye(2), K={0: np.diag([W1**2, W2**2]), 1: (2 * eps * F, np.zeros((2, 2)))})

    return system


def combination_table(k_max=1):
    # W is the parameter itself (modulation 1); the range holds w2 - w1,
    # 2 w1, w1 + w2 and 2 w2.
    return R.predict_from_frequencies(MODES, (0.5, 3.6), k_max=k_max, modulation=1.0)


def theory(kind, eps, F):
    """First-order boundaries (REFERENCES.md) of the sum or difference zone."""
    P = F[0][1] * F[1][0]
    centre = W1 + W2 if kind is Kind.SUM else W2 - W1
    half = eps * math.sqrt(abs(P) / (W1 * W2))
    return centre - half, centre + half


F_SUM = [[0.3, 1.0], [0.6, -0.2]]  # F12 F21 > 0
F_DIFF = [[0.3, 1.0], [-0.6, -0.2]]  # F12 F21 < 0

# The combination zones are 2 eps sqrt(0.6/1.7) = 0.012 (eps = 0.01) to 0.024
# wide.  A 2 % window holds the difference zone at 0.7 (+-0.014) and 25
# samples space the sum window at 2.7 by 0.0045, so each zone has unstable
# samples at both eps.
FAST = dict(window=0.02, points=25, scan_points=0)


@pytest.fixture(scope="module")
def verified():
    out = {}
    for name, F in (("sum", F_SUM), ("diff", F_DIFF)):
        for eps in (0.02, 0.01):
            out[name, eps] = combination_table().verify(two_dof(eps, F), **FAST)
    return out


@pytest.mark.parametrize("name, F, kind, other", [
    ("sum", F_SUM, Kind.SUM, Kind.DIFFERENCE),
    ("diff", F_DIFF, Kind.DIFFERENCE, Kind.SUM),
])
def test_sign_rule(verified, name, F, kind, other):
    t = verified[name, 0.02]
    zone = t.select(kind=kind)[0]
    assert zone.verification.unstable and zone.verification.confirmed
    # both modes take part in the unstable exponent
    assert set(zone.verification.participation) == {"w1", "w2"}
    # the other combination type is stable for this sign of F12 F21: the
    # undamped growth rate there is zero up to rounding (<< STABILITY_TOL W)
    assert not t.select(kind=other)[0].verification.unstable
    assert t.select(kind=other)[0].verification.growth_rate <= hill.STABILITY_TOL * 3
    # principal zones (diagonal F11, F22) are only ~eps |F_ii| / w_i wide,
    # below this sampling; when one is caught its exponent is its own mode's
    for row in t.select(kind=Kind.PRINCIPAL):
        if row.verification.unstable:
            assert row.verification.participation == row.modes
    assert not t.select(kind=[Kind.UNPREDICTED, Kind.WHIRL]).rows


@pytest.mark.parametrize("name, F, kind", [("sum", F_SUM, Kind.SUM), ("diff", F_DIFF, Kind.DIFFERENCE)])
def test_boundaries_match_first_order_theory_to_eps_squared(verified, name, F, kind):
    errors = {}
    for eps in (0.02, 0.01):
        v = verified[name, eps].select(kind=kind)[0].verification
        lo, hi = theory(kind, eps, F)
        errors[eps] = max(abs(v.f0_lo - lo), abs(v.f0_hi - hi))
        # first-order theory is exact to O(eps^2); the coefficient here is
        # about 0.01 (sum) and 0.1 (difference), so 0.5 eps^2 bounds it with
        # margin while the half-width itself is ~0.6 eps
        assert errors[eps] < 0.5 * eps**2
        assert v.width == pytest.approx(2 * eps * math.sqrt(abs(F[0][1] * F[1][0]) / (W1 * W2)),
                                        abs=0.5 * eps**2)
        # brentq tolerance (1e-9 relative) is far below the eps^2 errors
        assert v.open == "" and v.warnings <= v.evaluations
    # halving eps divides the error by 4 (O(eps^2)); O(eps^3) terms make the
    # ratio 4 (1 + O(eps)), measured 3.9; (3, 5) excludes O(eps) and O(eps^3)
    assert 3.0 < errors[0.02] / errors[0.01] < 5.0


def test_evaluations_are_bounded(verified):
    # 4 windows x 25 samples, plus per unstable zone two brentq root
    # searches (undamped: square-root onset, ~40 steps each) and one bounded
    # peak search.  A regression that doubles the work fails here.
    for t in verified.values():
        assert t.info["evaluations"] <= 400
        assert sum(r.verification.evaluations for r in t) == t.info["evaluations"]


def test_unpredicted_interval_is_reported():
    # Drop the combination rows from the prediction: the sum zone is then
    # found by the coarse scan and must be listed, not dropped.
    eps = 0.05  # zone width 2 eps sqrt(0.6/1.7) = 0.06 > scan spacing 0.031
    table = combination_table().select(kind=Kind.PRINCIPAL)
    t = table.verify(two_dof(eps, F_SUM), window=0.03, points=8, scan_points=100)
    extra = t.select(kind=Kind.UNPREDICTED)
    assert len(extra) == 1
    row = extra[0]
    lo, hi = theory(Kind.SUM, eps, F_SUM)
    assert row.verification.f0_lo == pytest.approx(lo, abs=0.5 * eps**2)
    assert row.verification.f0_hi == pytest.approx(hi, abs=0.5 * eps**2)
    assert set(row.modes) == {"w1", "w2"} and row.families == R.BENDING_BENDING
    assert row.order is None and row.formula == ""


def test_verified_table_round_trips(verified):
    t = verified["sum", 0.02]
    recs = t.to_records()
    for key in ("f0", "formula", "kind", "families", "order", "modes", "unstable", "f0_lo",
                "f0_hi", "width", "growth_rate", "participation", "confirmed"):
        assert key in recs[0]
    assert [r["f0"] for r in recs] == sorted(r["f0"] for r in recs)
    text = t.to_csv()
    assert ResonanceTable.records_from_csv(text) == recs
    assert ResonanceTable.from_csv(text).to_csv() == text
    assert "yes" in t.to_markdown() and r"\bottomrule" in t.to_latex()
    assert "Floquet evaluations" in str(t)


# ------------------------------------------------------------------ driveline
def test_driveline_torsion_bending_zone_offset_misalignment():
    # Fig. 4(d) parameters near the first torsion-bending zone; narrowed
    # range and sampling keep this to ~30 Floquet evaluations.
    model = Driveline.offset(6.0, c_d=0.004, tau=0.0)
    table = R.predict(model, f0_range=(0.5, 0.62), k_max=2)
    t = table.verify(model, points=6, scan_points=0, xtol=1e-6)
    row = t.find("(f_phi+f1)/2")
    v = row.verification
    assert row.families == R.TORSION_BENDING and row.kind is Kind.SUM
    assert v.unstable and v.confirmed
    assert v.f0_lo < 0.5625 < v.f0_hi and v.width > 0
    shares = dict(v.shares)
    # energy shares, measured 0.81 torsion / 0.19 bending: both well above
    # PARTICIPATION_MIN = 0.05, second bending negligible
    assert shares["f_phi"] > 0.5 and shares["f1"] > 0.1 and shares["f2"] < 0.01
    assert set(v.participation) == {"f_phi", "f1"}
    assert v.growth_rate > 0
    assert t.info["evaluations"] <= 40


def test_driveline_aligned_untorqued_has_no_parametric_instability():
    # No misalignment, no torque: the system is time-invariant (Eq. 18a), so
    # only whirl can be unstable, above f_w = f1 + c_d / (2 zeta) (Eq. 24),
    # here 1 + 0.004 / 0.004 = 2.
    model = Driveline(c_d=0.004)
    table = R.predict(model, f0_range=(0.0, 4.0), k_max=2)
    t = table.verify(model, points=5, scan_points=40, xtol=1e-8)
    assert not any(r.verification.unstable for r in t if r.kind is not Kind.WHIRL)
    assert not t.select(kind=Kind.UNPREDICTED).rows
    whirl = t.select(kind=Kind.WHIRL).rows
    assert whirl and all(r.verification.f0_lo >= 1.9 for r in whirl)
    # the first whirl interval starts at the nominal whirl speed; Eq. 24 is
    # the paper's first-order estimate of it (measured agreement 1e-3)
    first = min(whirl, key=lambda r: r.verification.f0_lo)
    f_w1 = model.f1 + model.c_d / (2 * model.zeta1)
    assert first.verification.f0_lo == pytest.approx(f_w1, rel=5e-3)
    assert "f1" in first.modes


def test_a_zone_narrower_than_the_window_sampling_is_found():
    # The torsion f_phi tongue at 5 deg (c_d = 0.004) is 4.4e-4 wide in f0,
    # the default 12 window samples 1.1e-3 apart; the predicted speed itself
    # (0.1249) lies inside it.  The edges must be the verdict changes of the
    # time-domain reference: stable 2e-6 outside, unstable 2e-6 inside
    # (edges are root-found to 1e-9 relative; the growth rate changes by
    # ~0.5 per unit f0 there, 1e-6 over 2e-6, far above DOP853's error)
    import floquet_ref

    model = hill.Driveline.offset(5.0, c_d=0.004)
    table = hill.resonance.predict(model, (0.05, 0.6), k_max=2)
    row = next(r for r in table.verify(model).rows if r.formula == "f_phi")
    v = row.verification
    assert v.unstable and v.f0_hi - v.f0_lo < 1e-3
    for edge, outward in ((v.f0_lo, -1), (v.f0_hi, 1)):
        assert floquet_ref.analyze(model.system(edge + outward * 2e-6)).stable
        assert not floquet_ref.analyze(model.system(edge - outward * 2e-6)).stable


def test_warm_started_samples_give_the_records_of_cold_ones(monkeypatch):
    """Warm starts change the speed of the verification, not its records (edges within brentq's xtol)."""
    import importlib

    V = importlib.import_module("hill.resonance.verify")  # the module (hill.resonance.verify is the function)

    model = Driveline.offset(5.0, c_d=0.004)
    table = R.predict(model, (0.45, 0.7), k_max=2)
    warm = table.verify(model, scan_points=10)
    monkeypatch.setattr(V, "WARM_START_RANGE", 0.0)
    cold = table.verify(model, scan_points=10)
    rows = [(r.formula or r.kind, r.verification.unstable) for r in warm.rows]
    assert rows == [(r.formula or r.kind, r.verification.unstable) for r in cold.rows]
    assert any(unstable for _, unstable in rows)  # the (f_phi+f1)/2 zone at 0.5625
    for a, b in zip(warm.rows, cold.rows):
        if a.verification.unstable:
            # both runs root-find the same margin to xtol = 1e-9 relative; the
            # margins differ by the analyses' errors (< tol = 1e-8 against
            # slopes of order 1 per unit of f0), so the edges agree to ~1e-8
            # (measured: 2e-16, the warm and cold analyses agree far below tol)
            for x, y in ((a.verification.f0_lo, b.verification.f0_lo), (a.verification.f0_hi, b.verification.f0_hi)):
                assert x == pytest.approx(y, rel=2e-8)
