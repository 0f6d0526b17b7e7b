"""Factories (hill.models.factories): the moved driveline and Mathieu factories, hints, TwoDofFactory.

* The factories that moved out of ``hill.chart`` build the same systems as the
  model itself, and the old names still resolve (lazily) from ``hill.chart``.
* ``hill/chart.py`` imports no model code (checked on its source with ``ast``:
  ``import hill`` imports ``hill.models`` itself, so ``sys.modules`` cannot tell).
* ``hints`` of the driveline factory are the Eq. 28 speeds of
  ``hill.resonance.predict``; those of ``TwoDofFactory`` the closed-form
  first-order speeds, which are checked physically: ``hill.analyze`` and the
  time-domain reference ``floquet_ref.analyze`` both find each predicted zone
  unstable, with the multiplier crossing its kind implies, and the system
  stable between the zones.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

import floquet_ref
import hill
import hill.chart
from hill.examples import mathieu
from hill.models import DRIVELINE_PARAMETERS, DrivelineFactory, MathieuFactory, TwoDofFactory, driveline_factory
from hill.resonance import predict

CHART_SOURCE = Path(hill.chart.__file__)


def _same_system(a: hill.PeriodicSystem, b: hill.PeriodicSystem) -> None:
    # The factory applies the same parameter changes to the same dataclass as
    # building the model directly, so the floating-point operations are the
    # same and the coefficients must be bit-identical: no tolerance.
    assert a.omega == b.omega and a.order == b.order
    assert sorted(a.coefficients) == sorted(b.coefficients)
    for name in a.coefficients:
        np.testing.assert_array_equal(a.coefficients[name], b.coefficients[name], err_msg=name)


def _harmonic(system, name: str, h: int) -> np.ndarray:
    """Exponential Fourier coefficient ``h`` of coefficient ``name``."""
    c = system.fourier(name)
    return c[h + c.shape[0] // 2]


# ------------------------------------------------------------ the move
def test_chart_source_imports_no_model_code():
    tree = ast.parse(CHART_SOURCE.read_text())
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level == 0:
                assert not module.startswith(("hill.models", "hill.resonance")), ast.unparse(node)
            else:
                assert not module.startswith(("models", "resonance")), ast.unparse(node)
                assert node.level == 1, ast.unparse(node)  # nothing from above hill/
        elif isinstance(node, ast.Import):
            for alias in node.names:
                assert not alias.name.startswith(("hill.models", "hill.resonance")), ast.unparse(node)
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module":
            # the only dynamic import is the compatibility __getattr__'s
            scope = node
            while scope in parents and not isinstance(scope, ast.FunctionDef):
                scope = parents[scope]
            assert isinstance(scope, ast.FunctionDef) and scope.name == "__getattr__", ast.unparse(node)


def test_old_names_resolve_lazily_from_chart():
    from hill.models import factories

    for name in ("driveline_factory", "DrivelineFactory", "MathieuFactory", "DRIVELINE_PARAMETERS"):
        assert getattr(hill.chart, name) is getattr(factories, name), name
        assert name not in vars(hill.chart), name  # resolved on demand, not bound at import
    from hill.chart import DrivelineFactory as Old

    assert Old is DrivelineFactory
    assert hill.driveline_factory is driveline_factory
    with pytest.raises(AttributeError, match="no_such_name"):
        hill.chart.no_such_name  # noqa: B018


def test_pickles_naming_the_old_module_still_load():
    # A factory pickled before the move names hill.chart; protocol 0 writes the
    # class path as text, so the old pickle can be made by rewriting it.
    f = driveline_factory(c_d=0.004)
    old = pickle.dumps(f, protocol=0).replace(b"hill.models.factories", b"hill.chart")
    assert b"hill.chart" in old
    assert pickle.loads(old) == f


@pytest.mark.parametrize("x, y, fixed, point, direct", [
    ("f0", "offset_deg", {"c_d": 0.004}, (1.2, 3.0),
     lambda: hill.Driveline(c_d=0.004, delta=math.radians(3.0), gamma=-math.radians(3.0)).system(1.2)),
    ("f0", "tau_frac", {"offset_deg": 2.0, "c_d": 0.01}, (0.9, 0.5),
     lambda: hill.Driveline(c_d=0.01, delta=math.radians(2.0), gamma=-math.radians(2.0),
                            tau=0.5 * hill.Driveline().tau_max).system(0.9)),
    ("delta_deg", "gamma_deg", {"f0": 1.7}, (4.0, -1.5),
     lambda: hill.Driveline(delta=math.radians(4.0), gamma=math.radians(-1.5)).system(1.7)),
    ("f0", "r_d", {}, (2.1, 0.5),
     lambda: hill.Driveline(c_d=0.5 * hill.Driveline().xi_v).system(2.1)),
    ("c_d", "f0", {"offset_deg": 1.0}, (0.02, 0.6),
     lambda: hill.Driveline(c_d=0.02, delta=math.radians(1.0), gamma=-math.radians(1.0)).system(0.6)),
])
def test_driveline_factory_builds_the_models_system(x, y, fixed, point, direct):
    factory = driveline_factory(x=x, y=y, **fixed)
    assert isinstance(factory, DrivelineFactory) and factory.axes == (x, y)
    _same_system(factory(*point), direct())
    assert pickle.loads(pickle.dumps(factory)) == factory
    assert set(factory.axes) <= set(DRIVELINE_PARAMETERS)


def test_mathieu_factory_is_the_damped_mathieu_equation():
    _same_system(MathieuFactory()(0.7, 1.3), mathieu(1.3, 0.7))
    damped = MathieuFactory(0.05)(0.7, 1.3)
    np.testing.assert_array_equal(damped.coefficients["K"], mathieu(1.3, 0.7).coefficients["K"])
    np.testing.assert_array_equal(_harmonic(damped, "C", 0), [[0.1]])
    assert MathieuFactory().axes == ("q", "a") and MathieuFactory(0.05).fixed == {"zeta": 0.05}


# ---------------------------------------------------- driveline hints
def test_driveline_hints_are_the_predicted_speeds():
    f0_range, offset_range = (0.05, 4.0), (0.0, 10.0)
    hints = driveline_factory(c_d=0.004).hints(f0_range, offset_range)
    rows = predict(hill.Driveline(c_d=0.004), f0_range).rows
    speeds = sorted({r.f0 for r in rows if f0_range[0] < r.f0 < f0_range[1]})
    assert len(speeds) > 10  # the Fig. 4(d) range holds many zones
    assert hints == sorted(set(hints))
    assert all(y == offset_range[1] for _, y in hints)  # top of the chart
    # Misalignment does not enter Eq. 28 and the factory's model differs from
    # Driveline(c_d=0.004) only in it, so the speeds agree to rounding; 1e-12
    # relative allows for nothing more than a reordered sum.
    np.testing.assert_allclose([x for x, _ in hints], speeds, rtol=1e-12, atol=0)


def test_driveline_hints_with_f0_vertical_and_without_f0():
    across = driveline_factory(x="offset_deg", y="f0", c_d=0.004).hints((0.0, 10.0), (0.05, 4.0))
    along = driveline_factory(c_d=0.004).hints((0.05, 4.0), (0.0, 10.0))
    assert across == [(10.0, f0) for f0, _ in along]
    assert driveline_factory(x="offset_deg", y="tau_frac", f0=1.2).hints((0.0, 10.0), (0.0, 1.0)) == []


@pytest.mark.parametrize("x_range, y_range", [((4.0, 0.05), (0.0, 10.0)), (("a", "b"), (0.0, 1.0)),
                                              (None, None), ((-1.0, -0.5), (0.0, 1.0)), ((0.05, 4.0), (1,))])
def test_hints_never_raise(x_range, y_range):
    assert driveline_factory(c_d=0.004).hints(x_range, y_range) == []
    assert TwoDofFactory().hints(x_range, y_range) == []


# ------------------------------------------------------------- two DOF
def test_two_dof_factory_system_and_attributes():
    f = TwoDofFactory(w1=1.5, w2=2.0, zeta=0.02)
    s = f(3.0, 0.1)
    assert s.omega == 3.0 and s.n == 2
    np.testing.assert_array_equal(_harmonic(s, "M", 0), np.eye(2))
    np.testing.assert_allclose(_harmonic(s, "C", 0), [[0.06, 0.0], [0.0, 0.08]], rtol=1e-15, atol=0)
    np.testing.assert_array_equal(_harmonic(s, "K", 0), [[2.25, 0.0], [0.0, 4.0]])
    # K(t) = K0 + eps K1 cos(omega t): exponential coefficients eps K1 / 2 at
    # +-1 (1e-15: one rounding in eps * K1 and in the halving)
    for h in (1, -1):
        np.testing.assert_allclose(_harmonic(s, "K", h), 0.05 * np.array([[2.25, 3.0], [3.0, 4.0]]),
                                   rtol=1e-15, atol=0)
    assert f.axes == ("omega", "eps")
    assert f.fixed == {"w1": 1.5, "w2": 2.0, "zeta": 0.02}
    assert pickle.loads(pickle.dumps(f)) == f
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.w1 = 2.0


@pytest.mark.parametrize("kwargs, name", [
    ({"w1": 0.0}, "w1"), ({"w2": -1.0}, "w2"), ({"w1": math.inf}, "w1"), ({"w2": math.nan}, "w2"),
    ({"zeta": -0.01}, "zeta"), ({"zeta": math.nan}, "zeta"), ({"w1": "fast"}, "w1"), ({"zeta": True}, "zeta"),
])
def test_two_dof_factory_validates(kwargs, name):
    with pytest.raises(ValueError, match=name):
        TwoDofFactory(**kwargs)


def test_two_dof_hints_are_the_closed_form_speeds():
    w1, w2 = 1.0, 2.3
    f = TwoDofFactory(w1, w2)
    expected = sorted({2 * w1 / k for k in (1, 2)} | {2 * w2 / k for k in (1, 2)} | {(w1 + w2) / k for k in (1, 2)})
    hints = f.hints((0.5, 5.0), (0.0, 0.3))
    assert [y for _, y in hints] == [0.3] * 6
    # closed form against closed form: equal to rounding of one division
    np.testing.assert_allclose([x for x, _ in hints], expected, rtol=1e-15)
    # strictly inside the range; coinciding zones (w2 = 2 w1 puts 2 w1 = w2 = 2 w2 / 2) give one point
    assert [x for x, _ in f.hints((1.65, 4.6), (0.0, 1.0))] == pytest.approx([2.0, 2.3, 3.3])
    assert len(TwoDofFactory(1.0, 2.0).hints((0.1, 10.0), (0.0, 1.0))) == 5


#: Depth at which every predicted zone of order k <= 2 is open against the
#: default damping zeta = 0.01 (the order-2 zones open near eps = 0.2).
EPS = 0.3


def _expected_crossing(formula: str) -> str:
    # Principal zone of order k: multipliers leave through -1 (k odd) or +1
    # (k even); a sum combination: through a complex pair.
    if formula.startswith("(w1+w2)"):
        return "complex"
    return "+1" if formula.endswith("/2") else "-1"


def _verdicts(system):
    # Hill converged to 1e-10 and DOP853 to 1e-8 on a two-DOF system with
    # simple exponents: both accurate to ~1e-9, so their growth rates agree to
    # 1e-7 (margin 100 over the reference's requested accuracy) and the
    # verdicts must agree wherever |growth| is above that.
    h = hill.analyze(system, tol=1e-10)
    r = floquet_ref.analyze(system, tol=1e-8)
    assert abs(h.growth_rate - r.growth_rate) < 1e-7
    assert h.stable == r.stable
    return h


def test_two_dof_first_order_zones_are_unstable_at_the_predicted_speed():
    f = TwoDofFactory()
    for omega, formula in f.resonances():
        if formula.endswith("/2"):
            continue
        h = _verdicts(f(omega, EPS))
        # first-order zones are O(eps) wide and centred on omega_r to O(eps^2),
        # so the predicted speed itself lies inside; growth minus damping
        # exceeds 0.01 at eps = 0.3 (1e2 times the verdicts' accuracy)
        assert h.growth_rate > 1e-2, formula
        assert h.crossing == _expected_crossing(formula), formula


def test_two_dof_second_order_zones_lie_near_the_predicted_speed():
    f = TwoDofFactory()
    speeds = [w for w, _ in f.resonances()]
    for omega_r, formula in f.resonances():
        if not formula.endswith("/2"):
            continue
        # Order-2 zones are O(eps^2) wide and their centres move by O(eps^2)
        # from the first-order speed (mean-square modulation and the coupling
        # to the other mode; the 2 w1/2 zone sits at 0.92-0.96 for eps = 0.3),
        # so look within a relative distance eps^2 of it, a window that holds
        # no other predicted speed; zones that reach into the window from
        # outside (2 w1 = 2.0 up to 2.15, the order-3 zone 2 w2/3 = 1.53 down
        # to 1.50) are told apart by their crossing type.
        lo, hi = omega_r * (1 - EPS**2), omega_r * (1 + EPS**2)
        assert not [w for w in speeds if lo <= w <= hi and w != omega_r]
        expected = _expected_crossing(formula)
        found = None
        for omega in np.linspace(lo, hi, 41):
            h = hill.analyze(f(omega, EPS), tol=1e-10)
            if not h.stable and h.crossing == expected:
                found = omega
                break
        assert found is not None, formula
        h = _verdicts(f(found, EPS))
        assert not h.stable and h.crossing == expected, formula


@pytest.mark.parametrize("omega", [0.8, 2.8, 3.9, 5.5])
def test_two_dof_is_stable_between_the_zones(omega):
    # More than 0.1 from every zone of order <= 3 and at small depth, where
    # only orders above 3 (width O(eps^4)) could act: damped at about
    # zeta * w1 = 0.01, far beyond the 1e-7 agreement of the two methods.
    f = TwoDofFactory()
    w1, w2 = f.w1, f.w2
    zones = [s / k for s in (2 * w1, 2 * w2, w1 + w2) for k in (1, 2, 3)]
    assert min(abs(omega - w) for w in zones) > 0.1
    h = _verdicts(f(omega, 0.05))
    assert h.stable and h.growth_rate < -5e-3


def test_shipped_factories_satisfy_the_protocol():
    from hill.models import MathieuFactory, TwoDofFactory, driveline_factory
    from hill.trace import Factory

    for fac in (MathieuFactory(), TwoDofFactory(), driveline_factory(c_d=0.004)):
        assert isinstance(fac, Factory)
        assert len(fac.axes) == 2 and isinstance(fac.fixed, dict)
    assert callable(TwoDofFactory().hints) and callable(driveline_factory().label)
    assert not isinstance(3.0, Factory)
