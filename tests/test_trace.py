"""Boundary tracing against exact transition curves and an independent method."""

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.special import mathieu_a, mathieu_b

import floquet_ref
import hill
from hill.chart import stability_chart
from hill.models import MathieuFactory
from hill.sweep import SerialExecutor
from hill.trace import Boundary, _root, trace_boundaries

#: Required accuracy of traced points, in the corrected parameter.
POINT_ACCURACY = 1e-6

#: Mathieu domain (q, a): curves a0, b1, a1, b2, a2 cross it edge to edge.
Q_RANGE = (0.6, 3.0)
A_RANGE = (-1.5, 7.0)

#: Expected curves in that domain with the multiplier at each.
EXPECTED = {"a0": "+1", "b1": "-1", "a1": "-1", "b2": "+1", "a2": "+1"}


def _curves(q):
    out = {f"a{m}": mathieu_a(m, q) for m in range(4)}
    out.update({f"b{m}": mathieu_b(m, q) for m in range(1, 4)})
    return out


def _errors(boundary):
    """Name of the exact curve a boundary follows, and each point's error in its corrected parameter."""
    q, a = boundary.points.T
    name = min(_curves(q), key=lambda k: np.abs(a - _curves(q)[k]).max())
    exact = {"a": mathieu_a, "b": mathieu_b}[name[0]]
    m = int(name[1:])
    dq = 1e-5
    slope = (exact(m, q + dq) - exact(m, q - dq)) / (2 * dq)
    da = a - exact(m, q)
    # an a-correction errs in a; a q-correction errs in q, i.e. da / slope
    err = np.where(boundary.corrected == 1, np.abs(da), np.abs(da / slope))
    return name, err


@pytest.fixture(scope="module")
def mathieu_boundaries():
    return trace_boundaries(MathieuFactory(), Q_RANGE, A_RANGE, names=("q", "a"), scan=(7, 15),
                            progress=False)


def test_mathieu_curves_exact(mathieu_boundaries):
    found = {}
    for b in mathieu_boundaries:
        assert isinstance(b, Boundary)
        if len(b.points) < 2:
            continue
        name, err = _errors(b)
        assert err.max() < POINT_ACCURACY, (name, err.max())
        found[name] = b
    assert set(found) == set(EXPECTED)
    for name, b in found.items():
        assert b.crossing == EXPECTED[name], name
        assert b.theta == pytest.approx(0.0 if EXPECTED[name] == "+1" else math.pi, abs=1e-6)
        assert b.ends == ("edge", "edge") and not b.closed
        # each curve spans the domain: it ends on two different edges or far apart
        assert np.linalg.norm((b.points[-1] - b.points[0]) / [2.4, 8.5]) > 0.2


def test_mathieu_tracing_is_cheap(mathieu_boundaries):
    # the scan alone on a grid fine enough for 1e-6 would need ~1e12 points;
    # the tracing needs a few thousand evaluations
    bs = mathieu_boundaries
    assert bs.scan.evaluations < bs.evaluations < 3000
    assert bs.scan.shape == (15, 7)


def test_parity_mask_matches_chart(mathieu_boundaries):
    q = np.linspace(*Q_RANGE, 31)
    a = np.linspace(*A_RANGE, 23)
    chart = stability_chart(MathieuFactory(), ("q", q), ("a", a), progress=False)
    traced = mathieu_boundaries.stable_mask(q, a)
    assert (traced != chart.stable).mean() < 0.005


# ------------------------------------------------------ damped 2-DOF system
@dataclass(frozen=True)
class CoupledDampedMathieu:
    """Two damped Mathieu oscillators, coupled by a 30 degree rotation of coordinates.

    In modal coordinates ``p'' + 2 zeta p' + diag(a - 2q cos 2t, 5.5 - 0.6 q cos 2t) p = 0``;
    the physical coordinates ``x = R p`` see full matrices.
    """

    zeta: float = 0.05

    def __call__(self, q, a):
        c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
        R = np.array([[c, -s], [s, c]])
        K0 = R @ np.diag([a, 5.5]) @ R.T
        Kc = R @ np.diag([-2 * q, -0.6 * q]) @ R.T
        return hill.PeriodicSystem.from_fourier(
            2.0, M=np.eye(2), C=2 * self.zeta * np.eye(2), K={0: K0, 1: (Kc, np.zeros((2, 2)))})


def _reference_growth(system):
    return floquet_ref.analyze(system, tol=1e-9).growth_rate


def test_damped_two_dof_transversal_and_accurate():
    f = CoupledDampedMathieu()
    bs = trace_boundaries(f, (0.3, 2.0), (-0.5, 3.0), names=("q", "a"), scan=(6, 8),
                          executor=SerialExecutor(), progress=False)
    curves = [b for b in bs if len(b.points) >= 3]
    assert len(curves) >= 3
    step = POINT_ACCURACY
    for b in curves:
        for point, axis in list(zip(b.points, b.corrected))[:: max(1, len(b.points) // 4)]:
            e = np.zeros(2)
            e[axis] = step * (1.7 if axis == 0 else 3.5)  # 1e-6 of each axis's range
            g0 = _reference_growth(f(*point))
            lo = _reference_growth(f(*(point - e)))
            hi = _reference_growth(f(*(point + e)))
            # an independent method brackets the root within the claimed accuracy
            assert lo * hi < 0, (point, lo, hi)
            assert abs(g0) <= max(abs(lo), abs(hi))
            # transversal: a real slope, not a one-sided square root
            assert abs(hi - lo) / (2 * np.linalg.norm(e)) > 1e-3
    # damping shifts the undamped curve b1 up and a1 down, so the damped
    # tongue is narrower than the Ince-Strutt one at every traced q
    for b in curves:
        q, a = b.points.T
        assert not np.any(np.abs(a - mathieu_b(1, q)) < 1e-4)


# --------------------------------------------------------- root finder
@pytest.mark.parametrize("one_sided", [False, True])
def test_root_finder_square_root_and_linear(one_sided):
    r = 0.3141592653589793
    calls = []

    def fun(s):
        calls.append(s)
        if one_sided:
            return math.sqrt(max(s - r, 0.0)) * 2 - 2e-9
        return 0.7 * (s - r) + 0.2 * (s - r) ** 2

    root = _root(fun, 0.0, 1.0, fun(0.0), fun(1.0), 1e-9, one_sided)
    assert abs(root - r) < 2e-9
    assert len(calls) < 30


@dataclass(frozen=True)
class WarnsNearB1:
    """Mathieu, but building the system warns (as a solver would) within 0.05 of b1."""

    def __call__(self, q, a):
        if abs(a - mathieu_b(1, q)) < 0.05:
            warnings.warn("pretend the analysis missed its tolerance", hill.ConvergenceWarning)
        return MathieuFactory()(q, a)


def test_convergence_warning_is_recorded_not_raised():
    # pytest turns ConvergenceWarning into an error; the tracer must catch it
    # where it probes the boundary and count the point
    bs = trace_boundaries(WarnsNearB1(), (0.5, 1.5), (-1.0, 1.0), names=("q", "a"), scan=(5, 9),
                          executor=SerialExecutor(), progress=False)
    b1 = [b for b in bs if b.crossing == "-1"]
    assert b1 and b1[0].info["unconverged"] > 0
    assert np.abs(b1[0].y - mathieu_b(1, b1[0].x)).max() < POINT_ACCURACY * 10


def test_bad_ranges():
    with pytest.raises(ValueError):
        trace_boundaries(MathieuFactory(), (1.0, 0.0), (0.0, 1.0))
    with pytest.raises(ValueError):
        trace_boundaries(MathieuFactory(), (0.0, 1.0), (0.0, 1.0), scan=(1, 5))


# ------------------------------------------------------------ row tracer
@dataclass(frozen=True)
class MathieuAQ:
    """Mathieu with the axes swapped, ``(a, q)``: the transition curves are graphs over
    the row parameter q, the shape the row tracer is made for (like the driveline's
    tongues over misalignment)."""

    def __call__(self, a, q):
        return MathieuFactory()(q, a)


@pytest.fixture(scope="module")
def mathieu_rows():
    return trace_boundaries(MathieuAQ(), A_RANGE, Q_RANGE, names=("a", "q"), algorithm="rows",
                            rows=(5, 2), columns=20, xtol=1e-8, executor=SerialExecutor(), progress=False)


def _swapped(b):
    return Boundary(points=b.points[:, ::-1], crossing=b.crossing, theta=b.theta,
                    corrected=1 - b.corrected)


def _point_errors(boundary):
    """Each point's error in its corrected parameter against the nearest exact curve.

    A row-traced polyline may run up one side of a tongue and down the other
    (two exact curves joined at the tip), so the curve is chosen per point.
    """
    q, a = boundary.points.T
    errs, names = [], []
    for name in _curves(q):
        exact = {"a": mathieu_a, "b": mathieu_b}[name[0]]
        m = int(name[1:])
        dq = 1e-5
        slope = (exact(m, q + dq) - exact(m, q - dq)) / (2 * dq)
        da = a - exact(m, q)
        errs.append(np.where(boundary.corrected == 1, np.abs(da), np.abs(da / slope)))
        names.append(name)
    errs = np.array(errs)
    return [names[k] for k in errs.argmin(axis=0)], errs.min(axis=0)


def test_rows_mathieu_points_exact(mathieu_rows):
    names = set()
    for b in mathieu_rows:
        near, err = _point_errors(_swapped(b))
        assert err.max() < POINT_ACCURACY, (near, err.max())
        names.update(near)
    assert set(EXPECTED) <= names
    assert mathieu_rows.settings["algorithm"] == "rows"
    # every root's bracketing evaluations have signs their own error
    # estimates settle (refined where they did not)
    assert mathieu_rows.settings["uncertified"] == 0


def test_rows_mathieu_mask(mathieu_rows):
    q = np.linspace(*Q_RANGE, 23)
    a = np.linspace(*A_RANGE, 31)
    chart = stability_chart(MathieuAQ(), ("a", a), ("q", q), progress=False)
    assert (mathieu_rows.stable_mask(a, q) != chart.stable).mean() < 0.005


def test_match_rows_pairs_and_edges():
    from hill.row_tracer import _match_rows

    a = [(0.1, 1), (0.2, -1), (0.5, 1), (0.7, -1)]
    b = [(0.52, 1), (0.69, -1)]
    matches, ua, ub = _match_rows(a, b, 0.08)
    assert matches == [(2, 0), (3, 1)] and ua == [[0, 1]] and ub == []
    # a zone through the right edge that vanishes: one unmatched root
    matches, ua, ub = _match_rows([(0.1, 1), (0.2, -1), (0.8, 1)], [(0.11, 1), (0.19, -1)], 0.08)
    assert matches == [(0, 0), (1, 1)] and ua == [[2]]


def test_match_rows_uses_the_crossing_angle():
    # The roots of the Fig. 4(d) scan rows at 6 and 8 deg near f0 = 1
    # (unit x = (f0 - 0.05) / 3.95; |theta| in rad).  Row 6 holds the f1
    # zone split by a narrow stable gap (0.9995-1.0015); row 8 holds the f1
    # zone and the (f1+f2)/4 zone (1.2248-1.2776, crossing at 2.5 rad
    # against 3.1 and 0.4).  By position alone, shifting three roots costs
    # less than leaving two pairs unmatched, and the gap is matched into the
    # other zone; with the angles the gap and the other zone are the
    # unmatched pairs.
    from hill.row_tracer import _match_rows

    def unit(rows):
        return [((f0 - 0.05) / 3.95, d, th) for f0, d, th in rows]

    a = unit([(0.9746, 1, 3.137), (0.9995, -1, 3.139), (1.0015, 1, 3.140), (1.0413, -1, 0.378)])
    b = unit([(0.9556, 1, 3.127), (1.0581, -1, 0.373), (1.2248, 1, 2.464), (1.2776, -1, 2.567)])
    matches, ua, ub = _match_rows(a, b, 0.08)
    assert matches == [(0, 0), (3, 1)] and ua == [[1, 2]] and ub == [[2, 3]]
    matches, _, _ = _match_rows([r[:2] for r in a], [r[:2] for r in b], 0.08)
    assert matches != [(0, 0), (3, 1)]  # what the angle term is there to prevent


def test_rows_follow_narrow_tongues_to_rows_the_regular_samples_miss(monkeypatch):
    # Mathieu over (a, q): tongue 3 (between b3 and a3, near a = 9) is
    # 0.43 wide at q = 2.5 but 0.02 at q = 0.9, far narrower than the
    # regular column spacing (1.0 in a), so only the tip search finds it on
    # the lower scan rows.  Its traced boundary must reach lower with the
    # search than without, and every point must still lie on scipy's curves.
    import hill.row_tracer as T

    def trace():
        return trace_boundaries(MathieuAQ(), (3.5, 17.5), (0.1, 3.3), names=("a", "q"), algorithm="rows",
                                rows=(5, 1), columns=15, tol=1e-8, executor=SerialExecutor(), progress=False,
                                xtol=(POINT_ACCURACY / 14.0, POINT_ACCURACY / 3.2))  # 1e-6 in a and in q

    def lowest_q_of_tongue_3(bounds):
        return min(b.y.min() for b in bounds if 8.9 < np.median(b.x) < 10.5)

    with_tips = trace()
    monkeypatch.setattr(T, "TIP_ROUNDS", 0)
    without = trace()
    assert lowest_q_of_tongue_3(with_tips) < lowest_q_of_tongue_3(without) - 0.3
    for b in with_tips:
        _, err = _point_errors(_swapped(b))
        assert err.max() < POINT_ACCURACY, err.max()


@pytest.mark.parametrize("xtol, algorithm", [((1e-7,), "rows"), ((1e-7, 1e-7), "continuation"),
                                             (0.0, "rows"), ((1e-7, -1.0), "rows"), ("fine", "rows")])
def test_bad_xtol_is_refused(xtol, algorithm):
    with pytest.raises(ValueError, match="xtol must be"):
        trace_boundaries(MathieuAQ(), (3.5, 17.5), (0.1, 3.3), algorithm=algorithm, xtol=xtol,
                         executor=SerialExecutor(), progress=False)


class _FakeProbe:
    """A probe on the line y = 0 whose exponents are given functions of x."""

    def __init__(self, exponents, omega=2.0):
        self.exponents, self.omega, self.memo = exponents, omega, {}

    def __call__(self, x, y):
        key = (float(x), float(y))
        if key not in self.memo:
            lam = np.asarray(self.exponents(key[0]), complex)
            g = lam.real.max() - hill.result.STABILITY_TOL * self.omega
            self.memo[key] = (g, 2, 1.0, None, (lam, self.omega))
        return self.memo[key]


@pytest.mark.parametrize("kind", ["kink", "sqrt"])
def test_branch_root_through_a_kink_and_a_collision(kind):
    # "kink": a flat exponent at -1e-4 and a steep one, 50 (x - 0.3), that
    # overtakes it just before crossing zero; the largest real part is
    # kinked at x = 0.299998, 2e-6 before the root.  The max-of-lines model
    # is exact for this, so the root is found in a few evaluations.
    # "sqrt": a -1 collision at x_b = 0.3 with damping 1e-4: real parts
    # -1e-4 +- sqrt(0.01 (x - x_b)) on the unstable side, equal before; the
    # root is at x_b + 1e-6.  Either way the result must be within xtol of
    # the exact root and the bracket must not need more than bisection would.
    from hill.row_tracer import _branch_root

    off = hill.result.STABILITY_TOL * 2.0
    if kind == "kink":
        def lam(x):
            return [-1e-4 + 1j, 50.0 * (x - 0.3) - 0.3j]
        exact = 0.3 + off / 50.0
    else:
        def lam(x):
            d = x - 0.3
            if d <= 0:
                return [-1e-4 + 1j * (1 - np.sqrt(-0.01 * d)), -1e-4 + 1j * (1 + np.sqrt(-0.01 * d))]
            return [-1e-4 + np.sqrt(0.01 * d) + 1j, -1e-4 - np.sqrt(0.01 * d) + 1j]
        exact = 0.3 + (1e-4 + off) ** 2 / 0.01
    probe = _FakeProbe(lam)
    xtol = 1e-9
    root = _branch_root(probe, lambda s: (s, 0.0), 0.2, 0.5, xtol)
    assert abs(root - exact) <= xtol
    bisection = math.ceil(math.log2(0.3 / (2 * xtol)))
    n = len(probe.memo) - 2
    assert n <= (6 if kind == "kink" else bisection), n


def test_rows_labels_with_a_local_labeler_and_a_failing_one():
    # Labels run on the executor when the labeler pickles; a lambda does
    # not, and must still label (in the calling process).  A labeler that
    # raises leaves the curves unlabelled, with a warning, never lost.
    from concurrent.futures import ProcessPoolExecutor

    kw = dict(names=("a", "q"), algorithm="rows", rows=(3, 0), columns=12, tol=1e-8, progress=False)
    with ProcessPoolExecutor(2) as ex:
        got = trace_boundaries(MathieuAQ(), (3.5, 10.0), (1.0, 3.0), executor=ex,
                               labeler=lambda b: f"tongue {b.crossing}", **kw)
    assert got and all(b.label == f"tongue {b.crossing}" for b in got)

    def broken(b):
        raise KeyError("no model")

    with pytest.warns(RuntimeWarning, match="could not label a boundary"):
        got = trace_boundaries(MathieuAQ(), (3.5, 10.0), (1.0, 3.0), executor=SerialExecutor(),
                               labeler=broken, **kw)
    assert got and all(b.label == "" for b in got)


@pytest.fixture(scope="module")
def torsion_bending_tongue():
    # The first torsion-bending zone of Fig. 4(d), (f_phi+f1)/2 at f0 = 0.5624
    # (Eq. 29), in a window around it.
    from hill.models import driveline_factory

    fac = driveline_factory(c_d=0.004)
    return fac, trace_boundaries(fac, (0.50, 0.64), (0.0, 10.0), algorithm="rows", rows=(4, 1), columns=16,
                                 tol=1e-6, xtol=(1e-6 / 0.14, 1e-6 / 10.0), progress=False)


def test_rows_driveline_tongue_is_labelled_and_its_tip_found(torsion_bending_tongue):
    _, bounds = torsion_bending_tongue
    assert [b.label for b in bounds] == ["(f_phi+f1)/2, torsion-bending"]
    assert bounds.settings["uncertified"] == 0 and bounds.settings["unconverged"] == 0
    b = bounds[0]
    # one polyline up one side and down the other; the tip lies between the
    # rows at 0 and 3.3 deg (the paper's Fig. 4(d) shows the zone from
    # below 1 deg; docs/model.md: unstable at 1 deg)
    assert b.ends == ("edge", "edge") and 0.0 < b.y.min() < 1.0
    assert 0.53 < b.x.min() < b.x.max() < 0.60


def test_rows_driveline_boundary_agrees_with_the_time_domain(torsion_bending_tongue):
    # Independent check of traced row roots: the monodromy matrix (DOP853)
    # must give opposite verdicts 2e-6 either side in f0, twice the accuracy
    # the tracer was asked for (xtol = 1e-6 in f0).  Across this zone's
    # boundary the growth rate changes by ~0.004 per unit f0 (the slopes the
    # tracer records), i.e. by 8e-9 over 2e-6, well above the reference's
    # own error (~1e-10); both methods use the same verdict offset.  So the
    # check fails only if a root is off by more than 2e-6.
    fac, bounds = torsion_bending_tongue
    b = bounds[0]
    rows = [i for i in range(len(b.points)) if b.corrected[i] == 0]
    for i in rows[:: max(1, len(rows) // 4)]:
        f0, off = b.points[i]
        verdicts = [floquet_ref.analyze(fac(f0 + d, off)).stable for d in (-2e-6, 2e-6)]
        assert verdicts[0] != verdicts[1], (f0, off)
