"""The boundary tracer (hill.trace): exact Mathieu curves, the bordered operator, a 2-DOF grid, the driveline
against the time-domain reference."""

import math

import numpy as np
import pytest
import scipy.special as sp

import floquet_ref
import hill
from hill.chart import stability_chart
from hill.trace import TraceSettings, trace_boundaries
from hill.trace.curve import BoundaryEquation
from hill.trace.operator import HillOperator, bordered_solve, symmetrize
from hill.examples import mathieu
from hill.models import MathieuFactory, TwoDofFactory
from hill.sweep import SerialExecutor

Q_RANGE, A_RANGE = (0.5, 5.0), (-2.0, 10.0)

#: The transition curves of Mathieu's equation inside the window (a <= 10 for q in 0.5..5).
MATHIEU_CURVES = [("a", 0), ("b", 1), ("a", 1), ("b", 2), ("a", 2), ("b", 3), ("a", 3)]


def _exact(kind, r, q):
    return (sp.mathieu_a if kind == "a" else sp.mathieu_b)(r, q)


@pytest.fixture(scope="module")
def mathieu_trace():
    return trace_boundaries(MathieuFactory(), Q_RANGE, A_RANGE, executor=SerialExecutor())


def test_mathieu_every_curve_traced_to_exact_values(mathieu_trace):
    found = {}
    for b in mathieu_trace:
        errs = {c: np.max(np.abs(_exact(*c, b.points[:, 0]) - b.points[:, 1])) for c in MATHIEU_CURVES}
        c = min(errs, key=errs.get)
        found.setdefault(c, []).append(b)
        # vertices: Newton to 1e-10 of the unit square (1.2e-9 in a) on a truncation
        # two harmonics past a 1e-8 analysis; scipy's characteristic values are
        # accurate to ~1e-12 here
        assert errs[c] < 1e-8, (c, errs[c])
        # chords: the settings' chord deviation, 5e-5 of the unit square, is 6e-4 in a;
        # the bound is 1e-3
        t = np.linspace(0, 1, 9)[1:-1]
        P = b.points
        mids = (P[1:, None, :] * t[None, :, None] + P[:-1, None, :] * (1 - t[None, :, None])).reshape(-1, 2)
        assert np.max(np.abs(_exact(*c, mids[:, 0]) - mids[:, 1])) < 1e-3
        assert b.crossing == ("+1" if (c[1] % 2 == 0) else "-1")
        assert b.ends == ("edge", "edge")
    assert sorted(found) == sorted(MATHIEU_CURVES)
    # one curve each: a seed that falls on a traced curve is not traced again
    assert all(len(v) == 1 for v in found.values()), {k: len(v) for k, v in found.items()}


def test_mathieu_points_certified(mathieu_trace):
    for b in mathieu_trace:
        assert b.certified.any()
        # undamped: the analysis at a point cannot settle a Jordan block, the
        # bracket of 1e-7 of the unit square does: at most 1e-7 * |(4.5, 12)|
        # = 1.28e-6 in the plane
        assert np.nanmax(b.errors[b.certified]) <= 1e-7 * math.hypot(4.5, 12.0) * (1 + 1e-12)


def test_mathieu_unstable_classifier_against_exact_chart(mathieu_trace):
    q = np.linspace(0.55, 4.95, 23)
    a = np.linspace(-1.9, 9.9, 31)
    Q, A = np.meshgrid(q, a)
    # exact verdict: unstable between a_r and b_{r+1} ... (Ince-Strutt): below a0,
    # and between b_r and a_r for r >= 1
    unstable = A < _exact("a", 0, Q)
    for r in (1, 2, 3, 4):
        lo, hi = np.minimum(_exact("b", r, Q), _exact("a", r, Q)), np.maximum(_exact("b", r, Q), _exact("a", r, Q))
        unstable |= (A > lo) & (A < hi)
    # points within 1e-3 of a curve are left out: the polylines are chords,
    # within 1e-3 of the curve by the test above
    near = np.zeros_like(unstable)
    for c in MATHIEU_CURVES:
        near |= np.abs(A - _exact(*c, Q)) < 1e-3
    got = mathieu_trace.unstable(Q, A)
    assert np.array_equal(got[~near], unstable[~near])


def test_mathieu_fine_raster_against_exact_chart(mathieu_trace):
    # a raster far finer than the scan (figures fill from stable_mask on
    # such rasters, cell by cell on the segments that meet each scan cell);
    # the exact Ince-Strutt chart
    # decides every pixel farther than 1e-3 from a curve (the chord bound
    # of the test above)
    q = np.linspace(Q_RANGE[0], Q_RANGE[1], 400)
    a = np.linspace(A_RANGE[0], A_RANGE[1], 120)
    Q, A = np.meshgrid(q, a)
    unstable = A < _exact("a", 0, Q)
    near = np.zeros_like(unstable)
    for r in (1, 2, 3, 4):
        lo, hi = np.minimum(_exact("b", r, Q), _exact("a", r, Q)), np.maximum(_exact("b", r, Q), _exact("a", r, Q))
        unstable |= (A > lo) & (A < hi)
    for c in MATHIEU_CURVES:
        near |= np.abs(A - _exact(*c, Q)) < 1e-3
    got = ~mathieu_trace.stable_mask(q, a)
    assert np.array_equal(got[~near], unstable[~near])


@pytest.mark.parametrize("fn,half", [(lambda q: sp.mathieu_a(0, q), False), (lambda q: sp.mathieu_b(1, q), True),
                                     (lambda q: sp.mathieu_a(1, q), True), (lambda q: sp.mathieu_b(2, q), False)])
def test_bordered_scalar_vanishes_at_characteristic_values(fn, half):
    q = 1.7
    a0 = fn(q)
    op = HillOperator(mathieu(a0, q), 12, half)
    # borders from a generic symmetric vector, sharpened by three rounds of
    # inverse iteration at the root (converging to the null vector of T(0)).
    # Complex, so that it holds both parities: Mathieu's T also commutes with
    # k -> -k, and a real start symmetrizes to a cosine series, blind to the
    # sine-type (b_r) null vectors
    rng = np.random.default_rng(1)
    b = c = symmetrize(op, rng.standard_normal(op.rows) + 1j * rng.standard_normal(op.rows))
    values = []
    for da in (0.0, -1e-4, 1e-4):  # the null vector at the root first, then either side
        lu = HillOperator(mathieu(a0 + da, q), 12, half).factor(0.0)
        for _ in range(3):
            g, x, y = bordered_solve(lu, b, c)
            nb, nc = symmetrize(op, y), symmetrize(op, x)
            b = nb if np.vdot(nb, b).real >= 0 else -nb  # keep the orientation (the sign of g)
            c = nc if np.vdot(nc, c).real >= 0 else -nc
        g, x, y = bordered_solve(lu, b, c)
        assert abs(g.imag) < 1e-12 * max(1.0, abs(g))  # symmetric borders: g is real
        values.append(g.real)
    # zero at the exact value to rounding (the truncation at 12 harmonics is
    # below 1e-15 for q = 1.7), and a sign change across it
    assert abs(values[0]) < 1e-12
    assert values[1] * values[2] < 0


def test_jacobian_matches_differences_with_omega_on_an_axis():
    fac = TwoDofFactory()
    eq = BoundaryEquation(fac, (1.0, 0.0), (3.0, 1.0), "complex", 8)
    w = np.array([0.4, 0.5, 0.2])
    op = HillOperator(fac(*eq.point(w)), 8)
    rng = np.random.default_rng(2)
    v0 = rng.standard_normal(op.rows) + 1j * rng.standard_normal(op.rows)
    v = eq.evaluate(w, (v0 / np.linalg.norm(v0), v0 / np.linalg.norm(v0)))
    J = eq.jacobian(v)
    h = 1e-6
    for i in range(3):
        wp, wm = w.copy(), w.copy()
        wp[i] += h
        wm[i] -= h
        fd = (eq.evaluate(wp, (v0 / np.linalg.norm(v0),) * 2).F - eq.evaluate(wm, (v0 / np.linalg.norm(v0),) * 2).F) / (2 * h)
        # the Jacobian's parameter columns are forward differences of the
        # coefficients with a step of 1e-7 (omega = 1 + 3 u is an axis, so T is
        # quadratic in it): first-order error h |F''| / 2, about 1e-7 of |J|;
        # the central difference here is good to ~h^2 = 1e-12
        assert np.allclose(J[:, i], fd, rtol=0, atol=1e-6 * np.abs(J).max())


def test_corrector_stops_on_contraction_at_the_exact_curve():
    """The corrector's last iterate, accepted by the contraction test without a new factorisation, is on the curve.

    Mathieu's a_0(q) curve (``+1`` kind), the corrector started 1e-4 to 3e-2
    of the unit square off it at fixed a: the iterate returned must lie
    within the corrector's tolerance (1e-10 of the unit square) of the root
    from scipy's characteristic value (accurate to ~1e-12 here; the
    truncation at 12 harmonics is below 1e-15 at q = 1.7), and the Jacobian of the
    returned vertex, taken at the point its factors belong to, must be the
    one of a vertex solved there.
    """
    from hill.trace.curve import correct

    q = 1.7
    eq = BoundaryEquation(MathieuFactory(), (Q_RANGE[0], A_RANGE[0]), (Q_RANGE[1] - Q_RANGE[0], A_RANGE[1] - A_RANGE[0]),
                          "+1", 12)
    u = (q - Q_RANGE[0]) / (Q_RANGE[1] - Q_RANGE[0])
    root = np.array([u, (_exact("a", 0, q) - A_RANGE[0]) / (A_RANGE[1] - A_RANGE[0])])
    rng = np.random.default_rng(3)
    b0 = rng.standard_normal(HillOperator(eq.factory(*eq.point(root)), 12).rows) + 0j
    v = eq.evaluate(root, (b0, b0))
    for _ in range(3):  # null vectors at the root as bordering vectors
        v = eq.rebordered(v, eq.borders_from(v))
    borders = eq.borders_from(v)
    J = eq.jacobian(eq.rebordered(v, borders))
    accepted = 0
    for off in (1e-4, 1e-3, 1e-2, 3e-2):
        for stale in (1.0, 1.05, 1.3):  # a continuation step's Jacobian, from a point before
            # at fixed a, along q (where g is not linear, unlike along a at fixed q)
            nv, ok = correct(eq, root + np.array([off, 0.0]), J * stale, borders, np.array([0.0, 1.0]), root[1],
                             1e-10, 8)
            assert ok
            assert abs(nv.w[0] - root[0]) < 1e-10, (off, stale)
            if nv.solved_at is not None:  # accepted by the contraction test
                accepted += 1
                fresh = eq.evaluate(nv.solved_at, borders)
                np.testing.assert_allclose(eq.jacobian(nv), eq.jacobian(fresh), rtol=1e-12, atol=0)
    assert accepted >= 6  # else the contraction test was hardly exercised (10 of the 12 starts end by it)


def test_two_dof_every_grid_crossing_traced():
    """Principal and sum-combination zones of a damped 2-DOF system: every verdict
    change between neighbours of an 81 x 13 reference grid is crossed by a traced curve."""
    fac = TwoDofFactory()
    (x0, x1), (y0, y1) = (0.8, 4.8), (0.0, 0.6)
    bl = trace_boundaries(fac, (x0, x1), (y0, y1), executor=SerialExecutor())
    assert {b.crossing for b in bl} >= {"-1", "complex"}  # principal and combination zones
    xs, ys = np.linspace(x0, x1, 81), np.linspace(y0, y1, 13)
    grid = stability_chart(fac, ("omega", xs), ("eps", ys), executor=SerialExecutor(), progress=False)
    missed, total = bl.missed_crossings(grid)
    assert total > 50  # the window holds several zones
    assert missed == 0, f"{missed} of {total} grid crossings not traced"


def test_settings_are_validated():
    with pytest.raises(ValueError, match="scan"):
        TraceSettings(scan=(1, 5))
    with pytest.raises(ValueError, match="chord"):
        TraceSettings(chord=-1.0)
    with pytest.raises(ValueError, match="repair_rounds"):
        TraceSettings(repair_rounds=-1)
    with pytest.raises(ValueError, match="ranges"):
        trace_boundaries(MathieuFactory(), (1.0, 0.5), A_RANGE)
    with pytest.raises(ValueError, match="settings"):
        trace_boundaries(MathieuFactory(), Q_RANGE, A_RANGE, settings={"scan": (5, 5)})


def test_library_call_prints_nothing(capsys):
    trace_boundaries(MathieuFactory(), (0.5, 1.5), (-1.0, 2.0), executor=SerialExecutor(),
                     settings=TraceSettings(scan=(5, 5)))
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


@pytest.mark.parametrize("half", [False, True])
def test_banded_factor_and_block_forms_match_the_dense_operator(half):
    """Band-storage LU solves and block-summed forms against the dense T(lam) and numpy."""
    d = hill.Driveline.offset(4.0, c_d=0.004)
    op = HillOperator(d.system(0.61), 5, half)
    lam = 0.013 + 0.4j
    T = op.matrix(lam)
    assert op.H == 1 and np.count_nonzero(np.abs(T) > 0) < 0.3 * T.size  # block-tridiagonal
    rng = np.random.default_rng(3)
    b, y, x = (rng.standard_normal(op.rows) + 1j * rng.standard_normal(op.rows) for _ in range(3))
    lu = op.factor(lam)
    # solves of a matrix of condition ~1e4 to rounding: 1e-10 relative
    assert np.allclose(T @ lu.solve(b), b, rtol=0, atol=1e-10 * np.linalg.norm(b))
    assert np.allclose(T.conj().T @ lu.solve(b, conjugate_transpose=True), b, rtol=0, atol=1e-10 * np.linalg.norm(b))
    scale = np.linalg.norm(T) * np.linalg.norm(x) * np.linalg.norm(y)
    assert abs(op.form(y, x, lam) - np.vdot(y, T @ x)) < 1e-13 * scale
    Td = op.derivative(lam)
    # dT/dlam against a central difference of the dense matrix (h^2 error ~1e-12)
    h = 1e-6
    assert np.allclose(Td, (op.matrix(lam + h) - op.matrix(lam - h)) / (2 * h), rtol=0, atol=1e-7 * np.abs(Td).max())
    assert abs(op.form(y, x, lam, derivative=True) - np.vdot(y, Td @ x)) < 1e-13 * np.linalg.norm(Td) * \
        np.linalg.norm(x) * np.linalg.norm(y)


def test_unconverged_analyses_are_counted_not_raised():
    # pytest turns ConvergenceWarning into an error; a truncation capped
    # below what tol needs must be recorded in info["unconverged"], and the
    # curves still traced from the equation (its own truncation)
    opts = {"max_harmonics": 4}
    bl = trace_boundaries(MathieuFactory(), (0.5, 1.5), (-1.0, 1.0), options=opts, tol=1e-10,
                          settings=TraceSettings(scan=(5, 9)), executor=SerialExecutor())
    assert bl.info["unconverged"] > 0
    b1 = [b for b in bl if b.crossing == "-1"]
    # the traced equation carries harmonics_margin = 2 more harmonics than the
    # capped analyses (6): Mathieu's truncation error at q <= 1.5 is then far
    # below the 1e-8 vertex accuracy of the uncapped test above
    assert b1 and np.abs(b1[0].y - sp.mathieu_b(1, b1[0].x)).max() < 1e-8


def test_bad_ranges_and_settings_are_refused():
    with pytest.raises(ValueError, match="increasing"):
        trace_boundaries(MathieuFactory(), (1.0, 0.0), (0.0, 1.0))
    with pytest.raises(ValueError, match="scan"):
        trace_boundaries(MathieuFactory(), (0.0, 1.0), (0.0, 1.0), settings=TraceSettings(scan=(1, 5)))
    with pytest.raises(ValueError, match="settings must be a TraceSettings"):
        trace_boundaries(MathieuFactory(), (0.0, 1.0), (0.0, 1.0), settings={"scan": (5, 5)})


def test_labels_from_a_local_labeler_and_a_failing_one():
    # labels run in the calling process, so a lambda labels under a process
    # pool; a labeler that raises leaves the curves unlabelled with a warning
    from concurrent.futures import ProcessPoolExecutor

    kw = dict(settings=TraceSettings(scan=(7, 9)), names=("q", "a"))
    with ProcessPoolExecutor(2) as ex:
        got = trace_boundaries(MathieuFactory(), (0.5, 2.0), (-1.0, 2.0), executor=ex,
                               labeler=lambda b: f"tongue {b.crossing}", **kw)
    assert got and all(b.label == f"tongue {b.crossing}" for b in got)

    def broken(b):
        raise KeyError("no model")

    with pytest.warns(RuntimeWarning, match="could not label a boundary"):
        got = trace_boundaries(MathieuFactory(), (0.5, 2.0), (-1.0, 2.0), executor=SerialExecutor(),
                               labeler=broken, **kw)
    assert got and all(b.label == "" for b in got)


@pytest.fixture(scope="module")
def torsion_bending_tongue():
    # The first torsion-bending zone of Fig. 4(d), (f_phi+f1)/2 at f0 = 0.5624
    # (Eq. 29), in a window around it, by the default call
    from hill.models import driveline_factory

    fac = driveline_factory(c_d=0.004)
    return fac, hill.trace_boundaries(fac, (0.50, 0.64), (0.0, 10.0))


def test_driveline_tongue_is_labelled_certified_and_its_tip_found(torsion_bending_tongue):
    _, bounds = torsion_bending_tongue
    assert [b.label for b in bounds] == ["(f_phi+f1)/2, torsion-bending"]
    assert bounds.info["unconverged"] == 0
    b = bounds[0]
    # one polyline up one side and down the other; the tip lies below 1 deg
    # (the paper's Fig. 4(d) shows the zone from below 1 deg; docs/model.md:
    # unstable at 1 deg)
    assert b.ends == ("edge", "edge") and 0.0 < b.y.min() < 1.0
    assert 0.53 < b.x.min() < b.x.max() < 0.60
    assert b.certified.mean() > 0.2  # every 4th point and the ends
    # certified bounds: |Re lam| + error over the gradient, or the 1e-7
    # bracket (1e-7 of |(0.14, 10)| = 1.0e-6 in the plane)
    assert np.nanmax(b.errors[b.certified]) < 1.1e-6


def test_driveline_boundary_agrees_with_the_time_domain(torsion_bending_tongue):
    # Independent check of traced points: the monodromy matrix (DOP853) must
    # give opposite verdicts 2e-6 either side in f0.  The tongue's sides rise
    # steeply (f0 changes by ~0.03 over 10 deg), so a point within 1e-6 of
    # the boundary in the plane is within ~1e-6 of it along f0 above the
    # tip; across the boundary the growth rate changes by ~0.004 per unit f0,
    # i.e. by 8e-9 over 2e-6, well above the reference's own error (~1e-10)
    fac, bounds = torsion_bending_tongue
    b = bounds[0]
    rows = np.flatnonzero(b.y > 2.0)
    for i in rows[:: max(1, len(rows) // 4)]:
        f0, off = b.points[i]
        verdicts = [floquet_ref.analyze(fac(f0 + d, off)).stable for d in (-2e-6, 2e-6)]
        assert verdicts[0] != verdicts[1], (f0, off)


def test_library_calls_print_nothing_by_default(capsys):
    # charts and traces long enough for a progress line (over 2 s) must
    # still print nothing unless asked
    import time

    class Slow(MathieuFactory):
        def __call__(self, q, a):
            time.sleep(0.05)
            return super().__call__(q, a)

    stability_chart(Slow(), ("q", np.linspace(0.5, 2, 8)), ("a", np.linspace(-1, 2, 6)), executor=SerialExecutor())
    out, err = capsys.readouterr()
    assert out == "" and err == ""


@pytest.fixture(scope="module")
def fig4d_trace():
    from hill.models import driveline_factory

    fac = driveline_factory(c_d=0.004)
    return fac, hill.trace_boundaries(fac, (0.05, 4.0), (0.0, 10.0))


def test_fig4d_classified_like_an_independent_grid(fig4d_trace):
    # The default call on the whole Fig. 4(d) chart against an 80 x 21 grid of
    # full analyses.  What this guards: the whirl band above f0 = 2 (the two
    # bending planes' nearly degenerate pairs, whose curves run within ~1e-6
    # of each other and must count as one boundary; the band's top must be
    # traced, not taken as inside the other plane's zone) and the zones the
    # scan misses (hints).  Each of those failures misclassified 1.5-3% of a
    # 400 x 100 grid; the remaining 0.28% lie at the theta = pi ends
    # (docs/charts.md), so 1% of the cells is the bound here.
    fac, bl = fig4d_trace
    xs, ys = np.linspace(0.05, 4.0, 80), np.linspace(0.0, 10.0, 21)
    grid = stability_chart(fac, ("f0", xs), ("offset_deg", ys))
    disagree = float((bl.stable_mask(xs, ys) != grid.stable).mean())
    assert disagree < 0.01, disagree
    labels = {b.label.split(",")[0] for b in bl}
    # the paper's Eq. 29 zones of Fig. 4(d), including the narrow ones only the hints find
    assert {"whirl", "(f_phi+f1)/2", "(f_phi+f2)/2", "(f1+f2)/2", "f_phi", "(f_phi+f1)/4"} <= labels


def test_classifier_counts_each_cell_against_its_own_segments_only(fig4d_trace):
    """The classifier, as documented, from every traced segment: the same verdicts as the per-cell one.

    Brute force here: every good corner of a point's scan cell votes with its
    verdict flipped per crossing with any segment of any traced polyline
    (ends on the domain edge extended as the classifier does), the nearest
    scan point breaks ties.  Points are drawn at random and on the scan
    lines themselves, where cells meet.
    """
    from hill.trace.results import _extend_ends, _parity_stable, _segments_intersect

    _, bl = fig4d_trace
    scan = bl.scan
    nx, ny = scan.x.size, scan.y.size
    span = np.array([scan.x[-1] - scan.x[0], scan.y[-1] - scan.y[0]])
    lines = [_extend_ends((b.points - [scan.x[0], scan.y[0]]) / span) for b in bl]
    sa = np.concatenate([l[:-1] for l in lines])
    sb = np.concatenate([l[1:] for l in lines])
    rng = np.random.default_rng(2)
    u = np.concatenate([rng.uniform(0, 1, (1500, 2)),
                        np.column_stack([rng.integers(0, nx, 300) / (nx - 1), rng.uniform(0, 1, 300)])])
    good = ~np.isnan(scan.growth)
    expect = np.zeros(len(u), bool)
    for i, p in enumerate(u):
        fx, fy = p[0] * (nx - 1), p[1] * (ny - 1)
        x0, y0 = min(int(fx), nx - 2), min(int(fy), ny - 2)
        votes, own = 0, {}
        for cx, cy in ((x0, y0), (x0 + 1, y0), (x0, y0 + 1), (x0 + 1, y0 + 1)):
            if not good[cy, cx]:
                continue
            corner = np.array([cx / (nx - 1), cy / (ny - 1)])
            flips = int(_segments_intersect(corner[None], p[None], sa, sb).sum()) % 2
            own[(cx, cy)] = bool(scan.stable[cy, cx]) ^ bool(flips)
            votes += 1 if own[(cx, cy)] else -1
        nearest = (int(round(fx)), int(round(fy)))
        expect[i] = votes > 0 if votes else own[nearest]
    got = _parity_stable(bl, scan, scan.x[0] + u[:, 0] * span[0], scan.y[0] + u[:, 1] * span[1])
    assert np.array_equal(got, expect)


def test_fig4d_points_bracketed_by_the_time_domain(fig4d_trace):
    # 12 certified traced points (not ends) drawn at random: the monodromy's
    # growth rate must change sign between h either side along the
    # polyline's normal for h = 2e-6 (twice the 1e-6), or for a
    # smaller h, or vanish at the point itself within the reference's own
    # error estimate.  The smaller brackets are for the tips of stable
    # slivers: where a complex pair meets -1 beside the two f1 tongues
    # (f0 = 1.002, 6.495 deg) the stable set between two zones is narrower
    # than 1e-7, and the monodromy finds both sides unstable at 2e-6 and
    # 1e-7 (growth 3e-5 and 2e-4; 2e-6 and 2e-5) but a stable side at 2e-8.
    # The last case is a tangency, two zones' closures touching (growth
    # 7e-14 at the point).  A point off the zero set has a growth rate of
    # |grad| * its distance there, far above the reference's ~1e-12 error.
    # Uncertified points between certified ones are not claimed to that
    # accuracy: next to the theta = pi ends they can lie inside the zone that
    # starts there (docs/charts.md)
    fac, bl = fig4d_trace
    pts = [(b, i) for b in bl for i in range(1, len(b.points) - 1) if b.certified[i] and b.errors[i] < 1e-6]
    rng = np.random.default_rng(5)
    for k in rng.choice(len(pts), size=12, replace=False):
        b, i = pts[k]
        chord = b.points[i + 1] - b.points[i - 1]
        normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
        at = floquet_ref.analyze(fac(*b.points[i]), tol=1e-10)
        seen = []
        for h in (2e-6, 2e-7, 2e-8):
            lo, hi = (floquet_ref.analyze(fac(*(b.points[i] + s * h * normal)), tol=1e-10) for s in (-1, 1))
            seen.append((h, lo.growth_rate, hi.growth_rate))
            if lo.growth_rate * hi.growth_rate < 0:
                break
        else:
            assert abs(at.growth_rate) <= at.error_estimate, (b.label, b.points[i], seen, at.growth_rate,
                                                               at.error_estimate)


def test_mean_system_hints_find_a_zone_the_scan_misses():
    # Mathieu offers no hints of its own: the mean system's conditions
    # 2 = 2 sqrt(a) / k put hints at a = 1, 4 on the right edge (q = 0.6).
    # The k = 2 tongue there lies between b2 and a2, 0.17 wide in a: a 5 x 5
    # scan (a spacing 1.1) sees no change of verdict across it
    from hill.trace.hints import mean_system_hints

    fac = MathieuFactory()
    hints = mean_system_hints(fac, (0.05, 0.6), (0.5, 5.0))
    # the condition is exact for the mean system: linear interpolation of
    # sqrt(a) between 64 samples is good to ~1e-3 in a
    assert [h[2] for h in hints] == [1, 1] and np.allclose([h[1] for h in hints], [1.0, 4.0], atol=1e-3)
    kw = dict(executor=SerialExecutor())
    without = trace_boundaries(fac, (0.05, 0.6), (0.5, 5.0), settings=TraceSettings(scan=(5, 5), hints=False), **kw)
    found = trace_boundaries(fac, (0.05, 0.6), (0.5, 5.0), settings=TraceSettings(scan=(5, 5)), **kw)
    assert not any(b.y.min() > 3.5 for b in without)
    near4 = [b for b in found if b.y.min() > 3.5]
    assert {b.crossing for b in near4} == {"+1"}
    # both edges of the tongue, on scipy's b2 and a2 (vertices 1e-8, as above)
    for kind in ("a", "b"):
        errs = [np.max(np.abs(_exact(kind, 2, b.x) - b.y)) for b in near4]
        assert min(errs) < 1e-8


def test_bracket_verdicts_need_a_deciding_analysis():
    """An analysis that missed its tolerance decides a bracket side only where its
    growth rate is farther from the threshold than its error estimate."""
    from types import SimpleNamespace

    from hill.result import STABILITY_TOL
    from hill.trace.tracer import _verdict

    def result(growth, error, converged):
        return SimpleNamespace(converged=converged, growth_rate=growth, omega=2.0, error_estimate=error,
                               stable=growth <= STABILITY_TOL * 2.0)

    assert _verdict(None) is None
    assert _verdict(result(1e-3, 1e-12, True)) is False
    assert _verdict(result(-1e-3, 1e-12, True)) is True
    # unconverged: decides when |growth - threshold| > error, not otherwise
    assert _verdict(result(-1e-3, 1e-5, False)) is True
    assert _verdict(result(1e-3, 1e-5, False)) is False
    assert _verdict(result(5.7e-4, 0.31, False)) is None  # the nearly singular M(t) of Fig. 9(d) at 8 deg
    assert _verdict(result(-1e-6, 1e-5, False)) is None


def test_vertices_between_disagreeing_ones_are_certified_unless_undecided():
    from types import SimpleNamespace

    from hill.trace.tracer import CERTIFIED, COVERED, UNVERIFIED, _between_disagreeing

    def vert(status, undecided=False):
        data = {"status": (status, 0.0)}
        if undecided:
            data["undecided"] = True
        return SimpleNamespace(data=data)

    verts = [vert(CERTIFIED)] + [vert(None) for _ in range(3)] + [vert(COVERED)] + [vert(None) for _ in range(3)] \
        + [vert(COVERED)] + [vert(None) for _ in range(3)] + [vert(UNVERIFIED, undecided=True)]
    idx = [0, 4, 8, 12]
    # 0 -> 4 disagree: 1, 2, 3; 4 -> 8 agree; 8 -> 12 disagree, but 12 decides nothing
    assert _between_disagreeing(idx, verts) == [1, 2, 3]
    verts[12].data.pop("undecided")
    assert _between_disagreeing(idx, verts) == [1, 2, 3, 9, 10, 11]


class _BandVerdicts:
    """A stand-in tracer whose analyses see an unstable band ``lo < x < hi`` of the unit square."""

    def __init__(self, lo, hi):
        self.lo, self.hi, self.calls = lo, hi, 0

    def analyse(self, w):
        self.calls += 1
        return type("R", (), {"stable": not (self.lo < w[0] < self.hi)})()

    def analyse_many(self, ws):
        pass  # the tracer's prefetch on the pool; here each analyse call is the analysis


def _band_scan(nx=5, ny=3, lo=0.30, hi=0.62):
    x, y = np.linspace(0, 1, nx), np.linspace(0, 1, ny)
    stable = ~((x[None, :] > lo) & (x[None, :] < hi)) & np.ones((ny, 1), bool)
    return type("S", (), {"x": x, "y": y, "stable": stable, "failed": np.zeros_like(stable)})()


def test_parity_check_finds_the_missing_side_of_a_zone():
    # An unstable band 0.30 < x < 0.62 whose right side was never traced:
    # the scan edges from x = 0.5 to 0.75 change verdict with no curve
    # between them.  The check bisects each to a bracket whose ends the
    # analyses put on either side of x = 0.62, with no traced curve inside
    from hill.trace.tracer import PARITY_BISECTIONS, _parity_seeds

    left = [np.array([[0.30, -0.1], [0.30, 1.1]])]
    probe = _BandVerdicts(0.30, 0.62)
    seeds = _parity_seeds(probe, _band_scan(), left, set())
    assert len(seeds) == 3  # one per scan row
    for stable_end, unstable_end in seeds:
        assert stable_end[0] >= 0.62 > unstable_end[0] > 0.30
        assert stable_end[1] == unstable_end[1]
    # each bisection ends as soon as no curve lies between its ends
    assert probe.calls <= 3 * (PARITY_BISECTIONS + 2)
    # with both sides traced every edge is explained: no analysis at all
    both = left + [np.array([[0.62, -0.1], [0.62, 1.1]])]
    probe = _BandVerdicts(0.30, 0.62)
    assert _parity_seeds(probe, _band_scan(), both, set()) == [] and probe.calls == 0


def test_parity_check_gives_no_seed_for_a_misplaced_curve():
    # The band's left side traced twice, misplaced, at x = 0.28 and 0.45:
    # the edge 0.25 -> 0.5 is crossed twice between different verdicts.
    # The bisection closes onto the traced crossing at 0.45, where a seed
    # would only retrace that curve: no seed, and the edge is remembered
    # and not bisected again
    from hill.trace.tracer import _parity_seeds

    lines = [np.array([[x, -0.1], [x, 1.1]]) for x in (0.28, 0.45, 0.62)]
    tried: set = set()
    probe = _BandVerdicts(0.30, 0.62)
    assert _parity_seeds(probe, _band_scan(), lines, tried) == []
    assert len(tried) == 3 and probe.calls > 0
    probe = _BandVerdicts(0.30, 0.62)
    assert _parity_seeds(probe, _band_scan(), lines, tried) == [] and probe.calls == 0


def test_fig4d_stable_sliver_between_the_f1_tongues(fig4d_trace):
    # At 7 deg the two bending planes' f1 tongues leave a stable sliver
    # 2e-4 wide in f0 (0.99916-0.99936 by a 1e-5 sweep of full analyses),
    # narrower than the scan sees and than two chord tolerances: its right
    # side is found by the parity check and must not be merged with the left
    # side's curve, which comes back (covered) along it.  Before both, the
    # classifier called the whole tongue above 6.2 deg stable.  Verdicts of
    # the independent monodromy (DOP853); the points lie 7e-5 or more from
    # the sliver's sides, whose growth rates there are 1e-5-1e-2 omega
    fac, bl = fig4d_trace
    pts = [(0.990, 7.0), (0.9990, 7.0), (0.99926, 7.0), (0.9996, 7.0), (0.98, 8.0), (0.97, 7.5), (0.9985, 8.0)]
    x, y = np.array(pts).T
    reference = np.array([not floquet_ref.analyze(fac(*p)).stable for p in pts])
    assert reference.tolist() == [True, True, False, True, True, True, True]
    assert np.array_equal(bl.unstable(x, y), reference)


def test_fig4d_sliver_side_kept_where_the_other_tongue_side_is_nearer_by_vertex(fig4d_trace):
    # At 7.4-7.6 deg the sliver (0.99889-0.99903 in f0 at 7.5 deg, by a 2e-5
    # sweep of full analyses) has on its left the right side of the first
    # tongue, traced in long steps (0.05 of the unit square), and that
    # curve's nearest vertex to the sliver's right side lay across the
    # tongue, on its left side at f0 = 0.96, whose unstable side faces the
    # same way: the sliver's right side was taken for one boundary with it
    # and cut from 7.2 to 7.8 deg, and 4 of these 5 points were classified
    # wrong.  The side is now that of the segment beside the point.  Verdicts
    # of the independent monodromy (DOP853)
    fac, bl = fig4d_trace
    pts = [(0.9986, 7.5), (0.99896, 7.5), (0.9993, 7.5), (0.99892, 7.6), (0.9990, 7.4)]
    reference = [not floquet_ref.analyze(fac(*p)).stable for p in pts]
    assert reference == [True, False, True, False, False]
    x, y = np.array(pts).T
    assert bl.unstable(x, y).tolist() == reference


def test_complete_charts_leave_no_scan_edge_unexplained(mathieu_trace):
    # Every transition curve of the Mathieu window is traced (the test above
    # checks them against scipy), so every scan edge's verdicts must follow
    # from the curves crossing it; the count is made from the returned
    # curves, as the classifier sees them
    from hill.trace.tracer import _unexplained_edges

    assert mathieu_trace.info["unexplained_edges"] == 0
    assert mathieu_trace.info["parity_seeds"] == 0
    # the count itself: the band stand-in with one side missing leaves its
    # three crossing rows unexplained, and none with both sides
    left = [np.array([[0.30, -0.1], [0.30, 1.1]])]
    assert len(_unexplained_edges(_band_scan(), left)) == 3
    assert _unexplained_edges(_band_scan(), left + [np.array([[0.62, -0.1], [0.62, 1.1]])]) == []


class _Verdicts:
    """A stand-in tracer whose analyses are converged and stable exactly where ``stable(w)`` says."""

    def __init__(self, stable):
        self.stable, self.calls = stable, 0

    def analyse(self, w):
        self.calls += 1
        ok = bool(self.stable(np.asarray(w)))
        return type("R", (), {"stable": ok, "converged": True, "growth_rate": -1.0 if ok else 1.0,
                              "omega": 1.0, "error_estimate": 1e-12})()


def test_verdict_test_tells_one_boundary_from_the_sides_of_a_sliver():
    # Two vertical curves 5e-5 apart (within SHARED of each other).  Where the
    # plane is unstable right of them both, the pair is one boundary (the
    # verdicts either side differ); where only the gap between them is stable
    # (a sliver), each is a boundary (the same verdict either side); a third
    # curve between the test points, or a tracer that decides nothing, leaves
    # the test undecided
    from hill.trace.tracer import SHARED, SIDE_STEP, _one_boundary

    y = np.linspace(0.2, 0.8, 31)
    own, line = (np.column_stack([np.full_like(y, x), y]) for x in (0.5 + 5e-5, 0.5))
    assert 5e-5 < SHARED < SIDE_STEP
    w, t = own[15], np.array([0.0, 1.0])
    one = _Verdicts(lambda w: w[0] < 0.5)
    assert _one_boundary(one, w, t, line, own, []) is True and one.calls == 2
    sliver = _Verdicts(lambda w: 0.5 < w[0] < 0.5 + 5e-5)
    assert _one_boundary(sliver, w, t, line, own, []) is False
    third = [np.column_stack([np.full_like(y, 0.5 + 0.5 * SIDE_STEP + 5e-5), y])]
    assert _one_boundary(one, w, t, line, own, third) is None
    undecided = _Verdicts(lambda w: w[0] < 0.5)
    undecided.analyse = lambda w: None
    assert _one_boundary(undecided, w, t, line, own, []) is None


def test_a_curve_coming_back_along_itself_is_found_and_a_tongue_is_not():
    # Up x = 0.2 and back down 2e-5 beside it (two boundaries joined at a
    # turn): the way back is one run beside the way up.  A tongue whose two
    # sides leave its tip at 60 degrees to each other has no such run
    from hill.trace.tracer import SELF_GAP, _self_runs

    up = np.column_stack([np.full(61, 0.2), np.linspace(0.2, 0.8, 61)])
    turn = np.array([[0.20001, 0.8002]])
    back = np.column_stack([np.full(51, 0.2 + 2e-5), np.linspace(0.8, 0.3, 51)])
    poly = np.vstack([up, turn, back])
    runs = _self_runs(poly)
    assert len(runs) == 1
    run, k = runs[0]
    assert run[0] >= 61 and run[-1] == len(poly) - 1  # the way back, to its end
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    i = run[len(run) // 2]
    assert arc[i] - arc[k] >= SELF_GAP and k < 61  # beside the way up
    assert abs(poly[k, 1] - poly[i, 1]) <= 0.01 + 1e-12  # at the same height, within a step
    s = np.linspace(0.0, 0.3, 61)
    tongue = np.vstack([np.column_stack([0.5 - s[::-1] * 0.5, 0.2 + s[::-1] * 0.866]),
                        np.column_stack([0.5 + s[1:] * 0.5, 0.2 + s[1:] * 0.866])])
    assert _self_runs(tongue) == []


def test_fig5f_classified_where_two_bending_planes_tongues_run_together():
    # Fig. 5(f) (tau = tau_max / 2, c_d = 0.02) by the figure's call: the two
    # bending planes' (f_phi+f2)/2 tongue boundaries run within 1e-5 of each
    # other, and the follower joined them at a turn into one curve that
    # comes back along itself.  Both parts were kept, their crossings
    # cancelled in every parity count, and the classifier got 7 of these 8
    # points wrong (14 scan edges unexplained).  Verdicts of the independent
    # monodromy (DOP853); the points lie 5e-3 to 2e-2 of the unit square from
    # every traced curve, where growth rates are 3e-5 to 1e-2
    from hill.figures import FIGURE_MAX_HARMONICS, _panels
    from hill.models import driveline_factory

    model = hill.Driveline()
    panel = _panels(model)["5f"]
    fac = driveline_factory(model, x="f0", y=panel.y, **panel.fixed[0])
    bl = hill.trace_boundaries(fac, panel.f0_range, panel.y_range, options={"max_harmonics": FIGURE_MAX_HARMONICS})
    pts = [(1.90, 9.5), (1.92, 8.5), (1.96, 6.0), (2.15, 5.5), (2.25, 5.5), (2.05, 3.0), (2.12, 6.5), (2.0, 4.2)]
    reference = [not floquet_ref.analyze(fac(*p)).stable for p in pts]
    assert reference == [True, True, False, False, True, True, False, False]
    x, y = np.array(pts).T
    assert bl.unstable(x, y).tolist() == reference
    assert bl.info["unexplained_edges"] < 14


def test_fig5b_notch_side_traced_where_its_seeds_land_on_a_covered_curve():
    # Fig. 5(b) (tau = tau_max / 2, c_d = 5e-4): the right side of the stable
    # notch at f0 2.1-2.25, 6.2-7.5 deg is the boundary of an exponent whose
    # curve nearly coincides with another one, traced and covered there (the
    # other exponent unstable).  The seeds of the missing side converged onto
    # that covered curve and were dropped as duplicates, and 5 of these 7
    # points were classified wrong.  Such a seed's edge is now bisected to
    # 1.25e-5 of the unit square and seeded again from the exponent unstable
    # at its end.  Verdicts of the independent monodromy (DOP853)
    from hill.figures import FIGURE_MAX_HARMONICS, _panels
    from hill.models import driveline_factory

    model = hill.Driveline()
    panel = _panels(model)["5b"]
    fac = driveline_factory(model, x="f0", y=panel.y, **panel.fixed[0])
    bl = hill.trace_boundaries(fac, panel.f0_range, panel.y_range, options={"max_harmonics": FIGURE_MAX_HARMONICS})
    pts = [(2.175, 7.25), (2.18, 7.1), (2.18, 6.9), (2.19, 6.5), (2.20, 6.3), (2.16, 7.2), (2.17, 6.6)]
    reference = [not floquet_ref.analyze(fac(*p)).stable for p in pts]
    assert reference == [True, True, True, False, False, False, False]
    x, y = np.array(pts).T
    assert bl.unstable(x, y).tolist() == reference


def test_bracket_analyses_prefetched_on_the_pool_leave_every_status_and_count_unchanged(monkeypatch):
    # The statuses' bracket analyses are found by a recording pass and run on
    # the pool together (hill.trace.tracer._Tracer.prefetch_statuses); the
    # statuses worked out afterwards must be those of the plain sequential
    # pass, from the same number of analyses (the recording must neither
    # leave a trace on a vertex nor ask for an analysis the statuses would
    # not), and on the Mathieu window (undamped: bracketed vertices near the
    # Jordan blocks) there must be some to prefetch.
    from concurrent.futures import ProcessPoolExecutor

    import hill.trace.tracer as tracer_mod

    prefetched = []
    original = tracer_mod._Tracer.prefetch_statuses

    def counting(self, items, rounds=2):
        before = self.probe.evaluations
        original(self, items, rounds)
        prefetched.append(self.probe.evaluations - before)

    monkeypatch.setattr(tracer_mod._Tracer, "prefetch_statuses", counting)
    with ProcessPoolExecutor(2) as ex:
        fetched = trace_boundaries(MathieuFactory(), Q_RANGE, A_RANGE, executor=ex)
    monkeypatch.setattr(tracer_mod._Tracer, "prefetch_statuses", lambda self, items, rounds=2: None)
    with ProcessPoolExecutor(2) as ex:
        plain = trace_boundaries(MathieuFactory(), Q_RANGE, A_RANGE, executor=ex)
    assert sum(prefetched) > 0
    assert fetched.evaluations == plain.evaluations
    assert len(fetched) == len(plain)
    for a, b in zip(fetched, plain):
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.certified, b.certified)


def test_the_scans_analyses_are_kept_for_the_seeds_and_not_run_again(monkeypatch):
    # The scan's results (run_points(keep_results=True)) are adopted by the
    # probe under the keys the seeds' unit coordinates give back: no full
    # analysis of the trace may fall on a scan point, and the adopted ones
    # are the scan's own (the verdict the chart holds).
    import hill.trace.probe as probe_mod

    analysed, adopted = [], []
    keep, adopt = probe_mod.Probe._keep, probe_mod.Probe.adopt

    def counting_keep(self, key, reason, result):
        analysed.append(key)
        return keep(self, key, reason, result)

    def counting_adopt(self, key, result):
        adopted.append((key, result))
        return adopt(self, key, result)

    monkeypatch.setattr(probe_mod.Probe, "_keep", counting_keep)
    monkeypatch.setattr(probe_mod.Probe, "adopt", counting_adopt)
    settings = TraceSettings(scan=(9, 7))
    bl = trace_boundaries(MathieuFactory(), Q_RANGE, A_RANGE, settings=settings, executor=SerialExecutor())
    scan = bl.scan
    assert len(adopted) == scan.x.size * scan.y.size
    # none analysed again, under its own key or one a rounding away
    grid = np.array([k for k, _ in adopted])
    assert analysed
    for q, a in analysed:
        assert np.min(np.abs(grid[:, 0] - q) + np.abs(grid[:, 1] - a)) > 1e-9
    for (q, a), r in adopted:
        iy, ix = int(np.argmin(np.abs(scan.y - a))), int(np.argmin(np.abs(scan.x - q)))
        assert r.stable == bool(scan.stable[iy, ix])
    assert bl.evaluations == scan.evaluations + len(set(analysed))
